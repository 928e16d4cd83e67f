"""WMO sea-state codes 0-6 as wave filters for this hull (docs/model.md#sea-states).

A code gives a significant wave height H_s and a modal period T_p (:data:`WMO_SEA_STATES`).
From them the modified Pierson-Moskowitz spectrum of the wave elevation, the force spectrum on
the hull (long-wave inertia force: the hull is pushed with the water's particle acceleration,
averaged over its length or beam) and the paper's second-order wave filter fitted to that
spectrum: its peak frequency w0 at the force spectrum's peak, its damping zeta from the
half-power bandwidth, and per axis the white-noise intensity q_j that gives the force
spectrum's variance. The wave part is zero-mean (no bias): the second-order drift of a 5 m hull
in waves 90 m long and more is left out.
"""

from __future__ import annotations

import math
from functools import cache
from typing import NamedTuple

import numpy as np

from usv_envs.model.params import VesselParams
from usv_envs.model.sea import SeaParams, sea_params

GRAVITY = 9.81  # [m/s^2]


class SeaState(NamedTuple):
    """One WMO sea-state code (WMO code table 3700, with the modal periods of the North
    Atlantic table of Lee and Bales, as Fossen's handbook lists it)."""

    code: int
    name: str
    height: float  # significant wave height H_s: the middle of the code's range [m]
    period: float  # modal (peak) period T_p [s]


# Code 1 (ripples) has no period in the table: a fully developed Pierson-Moskowitz sea of its
# height peaks at w_p = 0.4 sqrt(g / H_s), T_p = 1.12 s.
WMO_SEA_STATES = (
    SeaState(0, "calm (glassy)", 0.0, 0.0),
    SeaState(1, "calm (rippled)", 0.05, 2.0 * math.pi / (0.4 * math.sqrt(GRAVITY / 0.05))),
    SeaState(2, "smooth (wavelets)", 0.3, 7.5),
    SeaState(3, "slight", 0.875, 7.5),
    SeaState(4, "moderate", 1.875, 8.8),
    SeaState(5, "rough", 3.25, 9.7),
    SeaState(6, "very rough", 5.0, 12.4),
)
MAX_SEA_STATE = len(WMO_SEA_STATES) - 1


class HullShape(NamedTuple):
    """The hull's main dimensions, for the forces of waves and wind on it."""

    length: float = 5.2  # length over all L [m]
    beam: float = 2.0  # beam B [m]


HULL = HullShape()  # the hull of Table 1


def elevation_spectrum(w: np.ndarray, height: float, period: float) -> np.ndarray:
    """Modified Pierson-Moskowitz spectrum S(w) of the wave elevation [m^2 s] at w [rad/s]:
    5/16 H_s^2 w_p^4 w^-5 exp(-5/4 (w_p/w)^4), w_p = 2 pi / T_p."""
    wp = 2.0 * math.pi / period
    return 5.0 / 16.0 * height**2 * wp**4 * w**-5.0 * np.exp(-1.25 * (wp / w) ** 4)


def _along_hull_mean(z: np.ndarray) -> np.ndarray:
    """The mean of cos(k x) over a hull of length l, z = k l: sin(z/2) / (z/2)."""
    return np.sinc(z / (2.0 * math.pi))


def _along_hull_moment(z: np.ndarray) -> np.ndarray:
    """The yaw moment of a lateral load a cos(k x) along a slender hull of length l, over
    that of a uniform rotation k a of the same inertia m l^2 / 12, z = k l (1 at z = 0)."""
    h = 0.5 * z
    return np.where(z > 1e-3, 24.0 * (np.sin(h) - h * np.cos(h)) / np.maximum(z, 1e-3) ** 3, 1.0)


# Frequencies of the spectral integrals [rad/s]: the force spectra vanish below 0.1 w_p and
# fall as w^-1 (or faster) above it until the hull averages the waves out.
_W = np.geomspace(0.02, 60.0, 20000)


def force_spectra(state: SeaState, hull: HullShape = HULL) -> np.ndarray:
    """The spectra of the wave force per unit mass on the three axes, (3, len(_W)): surge and
    sway [(m/s^2)^2 s], yaw [(rad/s^2)^2 s] (docs/model.md#sea-states).

    A hull much shorter than the waves is pushed with the water's particle acceleration w^2 zeta
    (the Froude-Krylov and added-mass forces: m_jj a); over its length the acceleration is
    averaged (surge, sway along the beam), and its gradient k a along the hull turns it (yaw).
    Waves come from every direction relative to the hull: half the variance on each horizontal
    axis, an eighth (the mean of cos^2 sin^2) on yaw.
    """
    if state.height == 0.0:
        return np.zeros((3, _W.size))
    k = _W**2 / GRAVITY  # deep-water wave number [1/m]
    acc = _W**4 * elevation_spectrum(_W, state.height, state.period)
    return np.stack(
        [
            0.5 * acc * _along_hull_mean(k * hull.length) ** 2,
            0.5 * acc * _along_hull_mean(k * hull.beam) ** 2,
            0.125 * k**2 * acc * _along_hull_moment(k * hull.length) ** 2,
        ]
    )


class WaveFit(NamedTuple):
    """The wave filter fitted to a sea state's force spectra."""

    w0: float  # peak frequency [rad/s]
    zeta: float  # relative damping [-]
    std: tuple[float, float, float]  # stationary std per axis [m/s^2, m/s^2, rad/s^2]


@cache
def wave_fit(code: int, hull: HullShape = HULL) -> WaveFit:
    """Filter peak w0 and damping zeta from the surge force spectrum (its peak, and its half-
    power bandwidth 2 zeta w0, which the filter's bandpass shares exactly), and the std of
    each axis's spectrum."""
    spectra = force_spectra(WMO_SEA_STATES[code], hull)
    if not spectra.any():
        return WaveFit(0.8, 0.3, (0.0, 0.0, 0.0))  # calm: the filter is never run
    surge = spectra[0]
    peak = int(np.argmax(surge))
    above = _W[surge >= 0.5 * surge[peak]]
    w0 = float(_W[peak])
    zeta = float((above[-1] - above[0]) / (2.0 * w0))
    std = np.sqrt(np.sum(0.5 * (spectra[:, 1:] + spectra[:, :-1]) * np.diff(_W), axis=1))
    return WaveFit(w0, zeta, (float(std[0]), float(std[1]), float(std[2])))


def sea_state_params(code: int, dt: float, scale: float = 1.0) -> SeaParams:
    """The wave filter of WMO code ``code`` for physics step ``dt`` [s]: unit gain K_w,
    no bias, and per axis the intensity q_j = 4 zeta w0 std_j^2 whose stationary std of x2 is
    the force spectrum's; ``scale`` multiplies the amplitude (0 = calm)."""
    fit = wave_fit(code)
    q = tuple(4.0 * fit.zeta * fit.w0 * s**2 for s in fit.std)
    on = scale if WMO_SEA_STATES[code].height > 0.0 else 0.0
    base = sea_params(dt, scale=on, zeta=fit.zeta, w0=fit.w0, k_w=1.0)
    return base._replace(q=q, gain=(1.0, 1.0, 1.0), bias=(0.0, 0.0, 0.0))


def sea_state_table(dt: float, scale: float = 1.0) -> tuple[SeaParams, ...]:
    """The filters of every code 0 .. MAX_SEA_STATE, in order."""
    return tuple(sea_state_params(c, dt, scale) for c in range(MAX_SEA_STATE + 1))


def sea_states_table() -> str:
    """The Markdown table of the codes and what they give on this hull (docs/model.md)."""
    rows = [
        "| code | WMO name | H_s [m] | T_p [s] | filter w0 [rad/s] | zeta | "
        "std surge, sway [m/s^2] | std yaw [deg/s^2] | std force on this hull [N, N, N m] |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    table1 = VesselParams()  # the plant of Table 1
    masses = (table1.m11, table1.m22, table1.m33)  # [kg, kg, kg m^2]
    for s in WMO_SEA_STATES:
        fit = wave_fit(s.code)
        forces = ", ".join(f"{m * a:.0f}" for m, a in zip(masses, fit.std, strict=True))
        period = f"{s.period:.2f}" if s.height else "-"
        filt = f"{fit.w0:.3f} | {fit.zeta:.3f}" if s.height else "- | -"
        rows.append(
            f"| {s.code} | {s.name} | {s.height:g} | {period} | {filt} | "
            f"{fit.std[0]:.3f}, {fit.std[1]:.3f} | {math.degrees(fit.std[2]):.2f} | {forces} |"
        )
    return "\n".join(rows) + "\n"

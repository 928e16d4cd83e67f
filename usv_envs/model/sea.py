"""Stochastic sea disturbance: the paper's wave filter, simulated exactly
(docs/model.md#sea-disturbance).

Each vessel and channel j (surge, sway, yaw) has an independent second-order wave filter

    x1' = x2,  x2' = -w0^2 x1 - 2 zeta w0 x2 + w_j,   E[w_j(t) w_j(t')] = q_j delta(t - t')

and the disturbance is tau_ej = scale * m_jj * (g_j K_w x2_j + b_j) [N, N, N m]. The filter is
discretised exactly (Van Loan) on a grid of half physics steps so that every RK4 stage time
falls on a sample, and the state starts from the stationary covariance. Statistics therefore
do not depend on the step.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import prange
from scipy.linalg import expm

from usv_envs.jit.boundary import (
    COMPILED_GENERATORS,
    COUNTED,
    draw_normals,
    generator_at,
    inlined,
    jit,
    kernel,
)

CALIBRATIONS = ("calibrated", "literal_deg", "literal_rad")
# The env's sea_state argument: name -> (calibration, whether the sea acts).
SEA_STATES = {
    "calm": ("calibrated", False),
    "paper": ("calibrated", True),
    "paper_literal": ("literal_deg", True),
    "paper_literal_rad": ("literal_rad", True),
}

_DEG = math.pi / 180.0
# Literal reading of eq. (27-28) in acceleration units (docs/model.md#corrections, C2): PSD q
# and bias b per channel.
_Q_LITERAL_DEG = (0.01, 0.005, 0.1 * _DEG**2)  # [(m/s^2)^2 s, (m/s^2)^2 s, (rad/s^2)^2 s]
_B_LITERAL_DEG = (0.01, 0.005, 0.1 * _DEG)  # [m/s^2, m/s^2, rad/s^2]
_Q_LITERAL_RAD = (0.01, 0.005, 0.1)
_B_LITERAL_RAD = (0.01, 0.005, 0.1)
# Gains that bring E[max |tau/m|] over 500 s to the stated 0.1, 0.1 m/s^2, 0.5 deg/s^2.
_G_CALIBRATED = (1.018, 1.502, 1.437)


class SeaParams(NamedTuple):
    """Wave-filter parameters and the exact discretisation on a half-step grid."""

    zeta: float  # relative damping of the wave filter [-]
    w0: float  # peak frequency [rad/s]
    k_w: float  # filter gain K_w [-]
    q: tuple[float, float, float]  # two-sided PSD of w per channel, acceleration units
    gain: tuple[float, float, float]  # calibration gain g_j on the wave part [-]
    bias: tuple[float, float, float]  # constant part b_j [m/s^2, m/s^2, rad/s^2]
    scale: float  # amplitude factor on the whole disturbance [-] (0 = calm)
    half_step: float  # sample interval of the discretisation: dt / 2 [s]
    phi: np.ndarray  # (2, 2) transition matrix over half_step
    chol: np.ndarray  # (2, 2) Cholesky factor of Q_d for unit PSD over half_step

    @property
    def enabled(self) -> bool:
        return self.scale > 0.0

    def stationary_std(self) -> np.ndarray:
        """Analytic stationary std of the wave part, per channel [acceleration units]."""
        q = np.asarray(self.q)
        return (
            self.scale * np.asarray(self.gain) * self.k_w * np.sqrt(q / (4 * self.zeta * self.w0))
        )


def _filter_matrices(zeta: float, w0: float) -> tuple[np.ndarray, np.ndarray]:
    a = np.array([[0.0, 1.0], [-(w0**2), -2.0 * zeta * w0]])
    b = np.array([[0.0], [1.0]])
    return a, b


def van_loan(zeta: float, w0: float, h: float, q: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Exact discretisation (Phi, Q_d) of the wave filter over step h [s] for PSD q."""
    a, b = _filter_matrices(zeta, w0)
    n = a.shape[0]
    big = np.zeros((2 * n, 2 * n))
    big[:n, :n] = -a
    big[:n, n:] = q * (b @ b.T)
    big[n:, n:] = a.T
    f = expm(big * h)
    phi = f[n:, n:].T
    qd = phi @ f[:n, n:]
    return phi, 0.5 * (qd + qd.T)


def stationary_covariance(zeta: float, w0: float, q: float = 1.0) -> np.ndarray:
    """Stationary covariance of (x1, x2): q diag(1/(4 zeta w0^3), 1/(4 zeta w0))."""
    return q * np.diag([1.0 / (4 * zeta * w0**3), 1.0 / (4 * zeta * w0)])


def sea_params(
    dt: float,
    calibration: str = "calibrated",
    scale: float = 1.0,
    zeta: float = 0.3,
    w0: float = 0.8,
    k_w: float = 0.25,
) -> SeaParams:
    """Sea parameters for physics step ``dt`` [s].

    Args:
        dt: physics step; the filter is sampled every dt/2.
        calibration: ``calibrated`` (default, docs/model.md#sea-disturbance), ``literal_deg``
            (printed numbers, yaw read in deg), ``literal_rad`` (printed numbers, yaw in rad: a
            stress test).
        scale: amplitude factor on wave and bias parts; 0 switches the sea off.
        zeta, w0, k_w: wave-filter damping [-], peak frequency [rad/s] and gain [-].
    """
    if calibration not in CALIBRATIONS:
        raise ValueError(f"calibration={calibration!r} is not one of {list(CALIBRATIONS)}")
    if not (dt > 0 and math.isfinite(dt)):
        raise ValueError(f"dt must be positive and finite, got {dt}")
    if not (scale >= 0 and math.isfinite(scale)):
        raise ValueError(f"sea scale must be >= 0 and finite, got {scale}")
    if calibration == "literal_rad":
        q, bias, gain = _Q_LITERAL_RAD, _B_LITERAL_RAD, (1.0, 1.0, 1.0)
    elif calibration == "literal_deg":
        q, bias, gain = _Q_LITERAL_DEG, _B_LITERAL_DEG, (1.0, 1.0, 1.0)
    else:
        q, bias, gain = _Q_LITERAL_DEG, _B_LITERAL_DEG, _G_CALIBRATED
    phi, qd = van_loan(zeta, w0, 0.5 * dt)
    return SeaParams(
        zeta=zeta,
        w0=w0,
        k_w=k_w,
        q=q,
        gain=gain,
        bias=bias,
        scale=float(scale),
        half_step=0.5 * dt,
        phi=phi,
        chol=np.linalg.cholesky(qd),
    )


def initial_sea_state(
    params: SeaParams, rng: np.random.Generator, shape: tuple[int, ...]
) -> np.ndarray:
    """Draw filter states (shape + (3, 2)) from the stationary distribution of each channel."""
    state = np.zeros((*shape, 3, 2))
    if not params.enabled:
        return state
    unit = np.linalg.cholesky(stationary_covariance(params.zeta, params.w0))
    eps = rng.standard_normal((*shape, 3, 2))
    sqrt_q = np.sqrt(np.asarray(params.q))
    state[:] = np.einsum("ij,...kj->...ki", unit, eps) * sqrt_q[:, None]
    return state


@inlined
def sea_advance(x, b, i, j, phi, chol, sqrt_q, e0, e1):  # pragma: no cover - compiled
    """Advance filter state x[b, i, j] (length 2; x has shape (B, N, 3, 2)) by one half step
    with unit normals e0, e1 (indices, not a view: no reference counting in the hot loop)."""
    a = x[b, i, j, 0]
    c = x[b, i, j, 1]
    x[b, i, j, 0] = phi[0, 0] * a + phi[0, 1] * c + sqrt_q * chol[0, 0] * e0
    x[b, i, j, 1] = phi[1, 0] * a + phi[1, 1] * c + sqrt_q * (chol[1, 0] * e0 + chol[1, 1] * e1)


@inlined
def wave_force(sea_p, w_u: float, w_v: float, w_r: float) -> tuple[float, float, float]:
    """The wave force on the hull [N, N, N m] from the wave filters' outputs x2 of the three
    axes (docs/model.md#sea-disturbance): scale * m_jj * (g_j K_w x2_j + b_j), through the
    kernel's sea record ``sea_p`` (core.state.SEA_BLOCKS); zero when the sea is off."""
    if not sea_p.enabled:
        return 0.0, 0.0, 0.0
    gain, bias = sea_p.force_gain, sea_p.force_bias
    return gain[0] * w_u + bias[0], gain[1] * w_v + bias[1], gain[2] * w_r + bias[2]


@jit(**COUNTED)
def fill_standard_normal(rng, out):  # pragma: no cover - compiled
    """Fill the C-contiguous float64 array ``out`` with ``rng.standard_normal(out.shape)``.

    numba's Generator support ports numpy's ziggurat: the numbers and the generator state
    after the call are bit-identical to numpy's (tested), at about a quarter of the cost
    per normal. The call itself costs a few microseconds (typing the Generator), so callers
    draw in chunks.
    """
    flat = out.reshape(-1)
    for k in range(flat.shape[0]):
        flat[k] = rng.standard_normal()


def _compiled_refill(parallel: bool):
    """:func:`refill_noise`, compiled threaded (``parallel``) or serially from one source
    (numba's disk cache keys a function by its name, code and closure: the closure's
    ``parallel`` keeps the two apart)."""

    def refill(
        generators, envs, noise, noise_pos, noise_end, chunk, n_steps
    ):  # pragma: no cover - compiled
        """Make n_steps unread noise rows ready for each env b in ``envs``.

        noise (B, rows, ...) float64 holds env b's unread rows in [noise_pos[b], noise_end[b]);
        they move to the front and whole chunks of ``chunk`` rows of standard normals, drawn from
        the generator of address row generators[b] (usv_envs.jit.boundary), follow until at least
        n_steps rows are unread; then noise_pos[b] = 0. The buffer must hold the result (at most
        n_steps + chunk - 1 rows). The numbers drawn are numpy's ``standard_normal``, bit for
        bit: one call for k chunks draws what k calls of one chunk would.
        """
        _ = parallel  # read here, so that it is part of the closure (see above)
        for c in prange(envs.shape[0]):  # each env its own generator: envs may go to other threads
            b = envs[c]
            pos, end = noise_pos[b], noise_end[b]
            left = end - pos
            chunks = -(-(n_steps - left) // chunk)
            new_end = left + chunks * chunk
            flat = noise[b].reshape(-1)
            width = flat.shape[0] // noise.shape[1]  # numbers per row
            for k in range(left * width):  # forward copy: the source lies ahead
                flat[k] = flat[pos * width + k]
            draw_normals(generator_at(generators[b]), flat, left * width, new_end * width)
            noise_pos[b] = 0
            noise_end[b] = new_end

    if not COMPILED_GENERATORS:  # the plain fallback draws in Python (usv_envs.jit.boundary)
        return refill
    # The threaded variant counts references, as the other prange loops over kernels do.
    return jit(parallel=True, **COUNTED)(refill) if parallel else kernel(refill)


refill_noise = _compiled_refill(False)
# The same on numba's threads, one env per iteration: for a threaded step of many envs,
# where a serial refill took a fifth of the step. Each env's generator must be its own
# object (no two rows of ``envs`` may share a bit generator).
refill_noise_parallel = _compiled_refill(True)


def simulate_sea(
    params: SeaParams, rng: np.random.Generator, n_half_steps: int, shape: tuple[int, ...] = ()
) -> np.ndarray:
    """Wave part g_j K_w x2_j (no bias, no scale) on the half-step grid, for tests and figures.

    Returns an array of shape (n_half_steps + 1, *shape, 3) [acceleration units]; the first
    sample is the stationary initial state. Uses the same update as the closed-loop kernel.
    """
    state = initial_sea_state(params._replace(scale=1.0), rng, shape).reshape(1, -1, 3, 2)
    out = np.empty((n_half_steps + 1, state.shape[1], 3))
    noise = rng.standard_normal((n_half_steps, state.shape[1], 3, 2))
    _simulate_sea(state, params.phi, params.chol, np.sqrt(np.asarray(params.q)), noise, out)
    out *= np.asarray(params.gain) * params.k_w
    return out.reshape(n_half_steps + 1, *shape, 3)


@kernel
def _simulate_sea(state, phi, chol, sqrt_q, noise, out):  # pragma: no cover - compiled
    """state (1, n, 3, 2) advanced over the half steps of noise (K, n, 3, 2) into out."""
    for n in range(state.shape[1]):
        for j in range(3):
            out[0, n, j] = state[0, n, j, 1]
    for k in range(noise.shape[0]):
        for n in range(state.shape[1]):
            for j in range(3):
                e0, e1 = noise[k, n, j, 0], noise[k, n, j, 1]
                sea_advance(state, 0, n, j, phi, chol, sqrt_q[j], e0, e1)
                out[k + 1, n, j] = state[0, n, j, 1]

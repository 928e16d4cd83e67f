"""The paper scenario (docs/model.md#paper-scenario) and a configuration builder with its
options."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from usv_envs.core.sim import PAPER_OFFSETS, SimConfig, default_offsets
from usv_envs.model.params import (
    DAMPING_FACTOR,
    MASS_FACTOR,
    MAX_THRUST,
    MAX_TORQUE,
    controller_params,
    model_pair,
)
from usv_envs.model.path_library import PAPER_START, make_path
from usv_envs.model.paths import Path
from usv_envs.model.sea import sea_params
from usv_envs.model.sea_states import sea_state_table
from usv_envs.model.weather import weather_params

PAPER_ETA0 = (*PAPER_START, 0.0)  # all vessels start here [m, m, rad]
PAPER_NU0 = (10.0, 0.0, 0.0)  # [m/s, m/s, rad/s]
PAPER_HORIZON = 500.0  # [s]


def build_config(
    *,
    n_vessels: int = 3,
    dt: float = 0.05,
    path: str | Path | Sequence[Sequence[float]] = "paper",
    offsets: Sequence[Sequence[float]] | None = None,
    offset_frame: str = "earth",
    disturbance: bool = True,
    calibration: str = "calibrated",
    sea_scale: float = 1.0,
    model_error_side: str = "controller",
    mass_factor: float = MASS_FACTOR,
    damping_factor: float = DAMPING_FACTOR,
    observer: bool = True,
    heading_law: str = "corrected",
    rd_source: str = "analytic",
    sync_gain: float = 0.0,
    max_thrust: float = MAX_THRUST,
    max_torque: float = MAX_TORQUE,
    current_variation: Mapping[str, float] | None = None,
    wind_gusts: Mapping[str, float] | None = None,
    **gains: float,
) -> SimConfig:
    """A :class:`SimConfig` from the options of docs/model.md (defaults: the paper scenario).

    Args:
        n_vessels: vessels; ``offsets`` defaults to the paper's for 3 and to
            :func:`default_offsets` otherwise.
        dt: physics step [s] (the reference controller is sampled every step).
        path: ``paper`` | ``uturn`` | ``line`` | waypoints | a :class:`Path`.
        offset_frame: ``earth`` (default, as printed) | ``path``.
        disturbance: False switches the sea off (``calm``).
        calibration: ``calibrated`` | ``literal_deg`` | ``literal_rad`` (#sea-disturbance).
        sea_scale: amplitude factor on the disturbance (the named sea's and the WMO codes').
        model_error_side: ``controller`` | ``plant`` | ``none`` (#model-uncertainty).
        observer: use the disturbance observer in the laws.
        heading_law: ``corrected`` | ``printed`` (#corrections, C10).
        rd_source: ``analytic`` | ``prefilter`` | ``numerical`` (#heading-law).
        sync_gain: coordination gain k_s [1/s] (0 = paper; 0.05 recommended).
        max_thrust, max_torque: actuator limits [N, N m].
        current_variation, wind_gusts: the current's Gauss-Markov variation and the wind's
            gusts (model/weather.py; None: off).
        **gains: overrides of :class:`ControllerParams` gains (k_u, lam, k_tr, delta, ...).
    """
    plant, model = model_pair(model_error_side, mass_factor, damping_factor)
    ctrl = controller_params(
        heading_law=heading_law,
        rd_source=rd_source,
        offset_frame=offset_frame,
        observer=bool(observer),
        k_s=float(sync_gain),
        max_thrust=float(max_thrust),
        max_torque=float(max_torque),
        **gains,
    )
    if offsets is None:
        offsets = PAPER_OFFSETS if n_vessels == 3 else default_offsets(n_vessels)
    offsets = tuple((float(o[0]), float(o[1])) for o in offsets)
    sea = sea_params(dt, calibration, sea_scale if disturbance else 0.0)
    sea_states = sea_state_table(dt, sea_scale)
    return SimConfig(
        n_vessels=n_vessels,
        dt=float(dt),
        path=make_path(path),
        offsets=offsets,
        plant=plant,
        model=model,
        gains=ctrl,
        sea=sea,
        sea_states=sea_states,
        weather=weather_params(dt, current_variation, wind_gusts),
    )


def paper_initial_state(n_vessels: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """(eta0, nu0), each (n_vessels, 3): every vessel at (-1000, 200), heading 0, 10 m/s."""
    return np.tile(PAPER_ETA0, (n_vessels, 1)), np.tile(PAPER_NU0, (n_vessels, 1))

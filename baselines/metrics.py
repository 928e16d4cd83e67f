"""Metrics of a rollout, in the windows of docs/model.md#paper-scenario (SI units)."""

from __future__ import annotations

import math

import numpy as np

from baselines.rollout import Trajectory
from usv_envs.model.paths import KAPPA, LENGTH, S0

STEADY_STATE_START = 200.0  # SS window t >= 200 s
OBSERVER_START = 20.0  # observer ratio window t >= 20 s
ARCS_START = 40.0  # arcs window: on an arc and t >= 40 s
KINK_WINDOW = 400.0  # kink window: the first 400 m of path after the kink [m]


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else math.nan


def _max_abs(x: np.ndarray) -> float:
    return float(np.max(np.abs(x))) if x.size else math.nan


def vessel_metrics(traj: Trajectory) -> list[dict[str, object]]:
    """One dict per vessel with the metrics of ``metrics.json`` (see README)."""
    t = traj.time
    ss = t >= STEADY_STATE_START
    obs = t >= OBSERVER_START
    path = traj.config.path
    kinks = path.kinks()
    arcs = [(seg[S0], seg[S0] + seg[LENGTH]) for seg in path.segments if seg[KAPPA] != 0.0]
    y_e = traj.c("y_e")
    x_e = traj.c("x_e")
    surge_error = traj.nu[..., 0] - traj.c("u_d")
    lumped = np.stack([traj.r("lumped_u"), traj.r("lumped_v"), traj.r("lumped_r")], axis=-1)
    estimate = np.stack([traj.r("hat_u"), traj.r("hat_v"), traj.r("hat_r")], axis=-1)
    out = []
    for i in range(traj.config.n_vessels):
        theta = traj.theta[:, i]
        if kinks:
            s_kink = kinks[0][0]
            in_kink = (theta >= s_kink) & (theta <= s_kink + KINK_WINDOW)
        else:
            in_kink = np.zeros_like(ss)
        on_arc = np.zeros_like(ss)
        for lo, hi in arcs:
            on_arc |= (theta >= lo) & (theta < hi)
        on_arc &= t >= ARCS_START
        # The observer runs even when the laws ignore it (--no-observer), so this is defined.
        err = estimate[obs, i] - lumped[obs, i]
        ratio = [_rms(err[:, j]) / max(_rms(lumped[obs, i, j]), 1e-12) for j in range(3)]
        out.append(
            {
                "name": f"usv_{i}",
                "cross_track_rms_ss": _rms(y_e[ss, i]),
                "along_track_rms_ss": _rms(x_e[ss, i]),
                "cross_track_max_arcs": _max_abs(y_e[on_arc, i]),
                "cross_track_max_kink": _max_abs(y_e[in_kink, i]),
                "formation_error_rms_ss": _rms(traj.formation_error[ss, i]),
                "surge_error_rms_ss": _rms(surge_error[ss, i]),
                "observer_error_ratio": ratio,
                "peak_thrust": _max_abs(traj.r("tau_u")[:, i]),
                "peak_torque": _max_abs(traj.r("tau_r")[:, i]),
            }
        )
    return out


def finite_or_none(value: object) -> object:
    """JSON-safe: NaN/inf become None, recursively."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, list):
        return [finite_or_none(v) for v in value]
    if isinstance(value, dict):
        return {k: finite_or_none(v) for k, v in value.items()}
    return value

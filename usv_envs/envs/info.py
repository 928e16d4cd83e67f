"""Per-agent diagnostics of the formation env's ``info`` dicts, gathered in one compiled call.

Building a dozen dict entries per agent from numpy reads cost more than the physics of a
step; the scalars are gathered here into one (B, N, K) array, and the env turns each row
into a dict with one ``tolist``.
"""

from __future__ import annotations

import math

from numba import njit

from usv_envs.control import C
from usv_envs.envs.features import REWARD_TERMS

# Scalar info entries, in the column order of :func:`gather_info`; reward terms follow.
INFO_SCALARS = (
    "time",  # [s]
    "cross_track_error",  # y_e [m]
    "along_track_error",  # x_e [m]
    "formation_error",  # distance to the leader's structure point [m]
    "heading_error",  # psi - psi_ref [rad]
    "speed",  # |(u, v)| [m/s]
    "control_energy",  # int (tau_u/max_thrust)^2 + (tau_r/max_torque)^2 dt so far [s]
)
# Every scalar key of a step's info, in the column order of the gathered array.
INFO_KEYS = (*INFO_SCALARS, *(f"reward_{name}" for name in REWARD_TERMS))
# Vector entries: (key, first, last + 1) columns of the simulator's record.
INFO_RECORD_SLICES = (
    ("tau", 0, 2),  # applied input [N, N m]
    ("disturbance", 2, 5),  # lumped disturbance the observer targets [N, N, N m]
    ("disturbance_estimate", 5, 8),  # observer estimate [N, N, N m]
    ("external_disturbance", 8, 11),  # sea forces [N, N, N m]
)
_XE, _YE, _PSIT, _FX, _FY = C["x_e"], C["y_e"], C["psi_t"], C["form_x"], C["form_y"]


@njit(cache=True)
def gather_info(time, ctrl, nu, energy, terms, n_terms, out):  # pragma: no cover - compiled
    """out (B, N, len(INFO_SCALARS) + n_terms): the scalars, then the first n_terms columns
    of terms (B, N, T) (n_terms = 0 at reset, when there are no rewards yet)."""
    k0 = len(INFO_SCALARS)
    for b in range(ctrl.shape[0]):
        for i in range(ctrl.shape[1]):
            o = out[b, i]
            o[0] = time[b]
            o[1] = ctrl[b, i, _YE]
            o[2] = ctrl[b, i, _XE]
            o[3] = math.hypot(ctrl[b, i, _FX], ctrl[b, i, _FY])
            o[4] = ctrl[b, i, _PSIT]
            o[5] = math.hypot(nu[b, i, 0], nu[b, i, 1])
            o[6] = energy[b, i]
            for k in range(n_terms):
                o[k0 + k] = terms[b, i, k]

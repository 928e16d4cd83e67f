"""The compiled function of each built-in term row (:mod:`usv_envs.terms.tables`).

Every function works on vessel i of env b. Its leading parameters name the inputs it reads,
from :data:`INPUTS` (the batch's arrays and constants) and :data:`ENV_INPUTS` (per-env
quantities several rows share); the generated callers in
:mod:`usv_envs.terms.kernel` pass them by these names, in row order, and inline the
functions. The trailing parameters are fixed: an observation row ``(b, i, o, k)`` writes its
entries into the vessel's observation ``o`` from column ``k`` and returns the next column; a
reward row ``(b, i, w)`` returns its term given its weight ``w``; a termination row ``(b, i)``
says whether the vessel meets its condition.

The rows are inlined by numba (``inline="always"``), not compiled on their own and inlined
by LLVM as the physics laws are (``usv_envs.jit.boundary.inlined``): inlined by LLVM, the
observation loops compiled to AVX-512 vector code, and a single-env step ran 25-35 % slower.
Their scalar helpers (:func:`clipped`, :func:`cost`) are laws: numba's copy of each at
their 31 call sites, each with its branches, made a third of the features kernel's compile
time.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from usv_envs.jit.boundary import inlined, jit
from usv_envs.model.control import C
from usv_envs.model.paths import curvature_at, offset_speed_factor

# Normalisation scales; path and formation errors use the error_obs_scale option (E).
NBR_POS_SCALE = 200.0  # neighbour relative positions [m]
NBR_VEL_SCALE = 5.0  # neighbour relative velocities [m/s]
U_SCALE = 8.0  # surge [m/s]
V_SCALE = 2.0  # sway [m/s]
R_SCALE = 0.5  # yaw rate [rad/s]
SURGE_ERR_SCALE = 2.0  # surge error [m/s]
KAPPA_SCALE = 200.0  # curvature x 200 m (the paper's radius) [-]
DIST_SCALE = np.array([1000.0, 1000.0, 10000.0])  # observer estimate [N, N, N m]
WIND_SCALE = 20.0  # apparent wind speed [m/s]
OBS_LIMIT = 10.0  # every observation is clipped to [-10, 10]
# Reward scales: each error term is -w * min(error / scale, REWARD_CLIP).
REWARD_ERR_SCALE = 10.0  # [m]
REWARD_SPEED_SCALE = 1.0  # [m/s]
REWARD_CLIP = 10.0
PROGRESS_MIN, PROGRESS_MAX = -1.0, 1.0  # progress term: path-parameter rate / 8 m/s, clipped
# Termination thresholds.
SPIN_OUT_RATE = 1.5  # |r| above this is a spin-out [rad/s]
OVERSPEED = 25.0  # |(u, v)| above this is a blow-up [m/s]

# The scale vector of the compiled features, declared once: (name, value), None for the env's
# error_obs_scale. The kernels read entries by name (SCALE_INDEX).
SCALES = (
    ("error", None),  # path, formation and lag errors [m]
    ("nbr_pos", NBR_POS_SCALE),
    ("nbr_vel", NBR_VEL_SCALE),
    ("u", U_SCALE),
    ("v", V_SCALE),
    ("r", R_SCALE),
    ("surge_err", SURGE_ERR_SCALE),
    ("kappa", KAPPA_SCALE),
    ("dist_u", DIST_SCALE[0]),  # the three observer estimates follow one another
    ("dist_v", DIST_SCALE[1]),
    ("dist_r", DIST_SCALE[2]),
    ("wind", WIND_SCALE),
    ("obs_limit", OBS_LIMIT),
    ("reward_err", REWARD_ERR_SCALE),
    ("reward_speed", REWARD_SPEED_SCALE),
    ("reward_clip", REWARD_CLIP),
    ("spin_out", SPIN_OUT_RATE),
    ("overspeed", OVERSPEED),
    ("progress_min", PROGRESS_MIN),
    ("progress_max", PROGRESS_MAX),
)
SCALE_INDEX = {name: k for k, (name, _) in enumerate(SCALES)}

_XE, _YE, _PSIT, _UD, _CHID = C["x_e"], C["y_e"], C["psi_t"], C["u_d"], C["chi_d"]
_FX, _FY, _HU, _TD = C["form_x"], C["form_y"], C["tau_hat_u"], C["theta_dot"]
_TAU_U, _TAU_R = C["tau_u"], C["tau_r"]
# Entries of the scale vector (numba reads these globals as constants).
_S_ERR, _S_NBR_POS, _S_NBR_VEL = (
    SCALE_INDEX["error"],
    SCALE_INDEX["nbr_pos"],
    SCALE_INDEX["nbr_vel"],
)
_S_U, _S_V, _S_R = SCALE_INDEX["u"], SCALE_INDEX["v"], SCALE_INDEX["r"]
_S_SURGE_ERR, _S_KAPPA, _S_DIST_U = (
    SCALE_INDEX["surge_err"],
    SCALE_INDEX["kappa"],
    SCALE_INDEX["dist_u"],
)
_S_REWARD_ERR, _S_REWARD_SPEED = SCALE_INDEX["reward_err"], SCALE_INDEX["reward_speed"]
_S_REWARD_CLIP, _S_SPIN_OUT = SCALE_INDEX["reward_clip"], SCALE_INDEX["spin_out"]
_S_OVERSPEED, _S_WIND = SCALE_INDEX["overspeed"], SCALE_INDEX["wind"]
_S_PROGRESS_MIN, _S_PROGRESS_MAX = SCALE_INDEX["progress_min"], SCALE_INDEX["progress_max"]


class FeatureState(NamedTuple):
    """The simulation arrays the features read (SimState fields of the same names)."""

    eta: Any
    nu: Any
    mu: Any
    ctrl: Any
    theta: Any
    segments: Any
    n_segments: Any
    offsets: Any
    current: Any
    wind: Any


class FeatureActions(NamedTuple):
    """The step's action bookkeeping the features read, (B, N, ...)."""

    last_action: Any
    energy_rate: Any
    action_change: Any


# What a row may read, by parameter name (B envs x N vessels): (name, where the features
# take it from (``state`` a FeatureState, ``actions`` FeatureActions, ``constants``
# tables.FeatureConstants, ``cos_psi``/``sin_psi`` per-env scratch), meaning). The
# generated caller builds them from these sources: a new input is one row.
INPUTS = (
    ("eta", "state.eta", "(B, N, 3) x [m], y [m], psi [rad]"),
    ("nu", "state.nu", "(B, N, 3) u [m/s], v [m/s], r [rad/s]"),
    ("mu", "state.mu", "(B, N, 3) observer states"),
    ("ctrl", "state.ctrl", "(B, N, N_CTRL) reference controller at the current state"),
    ("theta", "state.theta", "(B, N) path parameters [m]"),
    ("offsets", "state.offsets", "(B, N, 2) formation offsets [m]"),
    ("current", "state.current", "(B, 2) the current acting now, earth frame [m/s]"),
    ("wind", "state.wind", "(B, 2) the wind acting now, earth frame [m/s]"),
    ("lookahead", "constants.lookahead", "(L,) preview distances [m]"),
    ("last_action", "actions.last_action", "(B, N, 2) previous actions [-]"),
    ("energy_rate", "actions.energy_rate", "(B, N) mean normalised effort over the step [-]"),
    ("action_change", "actions.action_change", "(B, N, 2) action minus previous action [-]"),
    ("limits", "constants.limits", "(2,) max thrust [N], max torque [N m]"),
    ("scales", "constants.scales", "SCALES, read by SCALE_INDEX"),
    ("cos_psi", "cos_psi", "(N,) cos(psi) of env b's vessels"),
    ("sin_psi", "sin_psi", "(N,) sin(psi)"),
    ("corridor", "constants.corridor", "[m]; < 0: no corridor check"),
    ("frame", "constants.frame", "offset frame code"),
    ("lim", f"constants.scales[{SCALE_INDEX['obs_limit']}]", "observation clip"),
)
INPUT_NAMES = tuple(name for name, _, _ in INPUTS)
ENV_INPUTS = (
    "seg_b",  # env b's path segment table
    "nseg_b",  # its number of segments
    "theta_mean",  # mean path parameter [m]
    "team",  # mean formation cost [-]
    "terminated",  # the env terminates at this step
)


@inlined
def clipped(x: float, limit: float) -> float:
    if x != x:  # NaN
        return 0.0
    return min(max(x, -limit), limit)


@inlined
def cost(x: float, scale: float, clip: float) -> float:
    a = abs(x) / scale
    if a != a:
        return clip
    return min(a, clip)


# ---------------------------------------------------------------- observation rows
@jit(inline="always")
def obs_path_errors(ctrl, scales, lim, b, i, o, k):  # pragma: no cover - compiled
    o[k] = clipped(ctrl[b, i, _YE] / scales[_S_ERR], lim)
    o[k + 1] = clipped(ctrl[b, i, _XE] / scales[_S_ERR], lim)
    return k + 2


@jit(inline="always")
def obs_heading_error(ctrl, lim, b, i, o, k):  # pragma: no cover - compiled
    o[k] = clipped(math.sin(ctrl[b, i, _PSIT]), lim)
    o[k + 1] = clipped(math.cos(ctrl[b, i, _PSIT]), lim)
    return k + 2


@jit(inline="always")
def obs_heading_to_path(eta, ctrl, lim, b, i, o, k):  # pragma: no cover - compiled
    htp = eta[b, i, 2] - ctrl[b, i, _CHID]
    o[k] = clipped(math.sin(htp), lim)
    o[k + 1] = clipped(math.cos(htp), lim)
    return k + 2


@jit(inline="always")
def obs_surge_error(nu, ctrl, scales, lim, b, i, o, k):  # pragma: no cover - compiled
    o[k] = clipped((nu[b, i, 0] - ctrl[b, i, _UD]) / scales[_S_SURGE_ERR], lim)
    return k + 1


@jit(inline="always")
def obs_velocities(nu, scales, lim, b, i, o, k):  # pragma: no cover - compiled
    o[k] = clipped(nu[b, i, 0] / scales[_S_U], lim)
    o[k + 1] = clipped(nu[b, i, 1] / scales[_S_V], lim)
    o[k + 2] = clipped(nu[b, i, 2] / scales[_S_R], lim)
    return k + 3


@jit(inline="always")
def obs_curvature(seg_b, nseg_b, theta, lookahead, scales, lim, b, i, o, k):  # pragma: no cover
    for m in range(lookahead.shape[0]):
        kappa = curvature_at(seg_b, nseg_b, theta[b, i] + lookahead[m])
        o[k + m] = clipped(kappa * scales[_S_KAPPA], lim)
    return k + lookahead.shape[0]


@jit(inline="always")
def obs_formation_error(ctrl, cos_psi, sin_psi, scales, lim, b, i, o, k):  # pragma: no cover
    cp, sp = cos_psi[i], sin_psi[i]
    fx, fy = ctrl[b, i, _FX], ctrl[b, i, _FY]
    o[k] = clipped((cp * fx + sp * fy) / scales[_S_ERR], lim)
    o[k + 1] = clipped((-sp * fx + cp * fy) / scales[_S_ERR], lim)
    return k + 2


@jit(inline="always")
def obs_path_lags(theta, theta_mean, scales, lim, b, i, o, k):  # pragma: no cover - compiled
    o[k] = clipped((theta[b, 0] - theta[b, i]) / scales[_S_ERR], lim)
    o[k + 1] = clipped((theta_mean - theta[b, i]) / scales[_S_ERR], lim)
    return k + 2


@jit(inline="always")
def obs_leader_rate(ctrl, scales, lim, b, i, o, k):  # pragma: no cover - compiled
    o[k] = clipped(ctrl[b, 0, _TD] / scales[_S_U], lim)
    return k + 1


@jit(inline="always")
def obs_speed_factor(
    seg_b, nseg_b, theta, offsets, lookahead, frame, lim, b, i, o, k
):  # pragma: no cover - compiled
    ox, oy = offsets[b, i, 0], offsets[b, i, 1]
    for m in range(lookahead.shape[0]):
        s = theta[b, i] + lookahead[m]
        sf = offset_speed_factor(seg_b, nseg_b, s, ox, oy, frame)
        o[k + m] = clipped(sf - 1.0, lim)
    return k + lookahead.shape[0]


@jit(inline="always")
def obs_neighbours(eta, nu, cos_psi, sin_psi, scales, lim, b, i, o, k):  # pragma: no cover
    cp, sp = cos_psi[i], sin_psi[i]
    u, v = nu[b, i, 0], nu[b, i, 1]
    vx_i = u * cp - v * sp
    vy_i = u * sp + v * cp
    for j in range(eta.shape[1]):
        if j == i:
            continue
        dx = eta[b, j, 0] - eta[b, i, 0]
        dy = eta[b, j, 1] - eta[b, i, 1]
        cj = cos_psi[j]
        sj = sin_psi[j]
        dvx = nu[b, j, 0] * cj - nu[b, j, 1] * sj - vx_i
        dvy = nu[b, j, 0] * sj + nu[b, j, 1] * cj - vy_i
        o[k] = clipped((cp * dx + sp * dy) / scales[_S_NBR_POS], lim)
        o[k + 1] = clipped((-sp * dx + cp * dy) / scales[_S_NBR_POS], lim)
        o[k + 2] = clipped((cp * dvx + sp * dvy) / scales[_S_NBR_VEL], lim)
        o[k + 3] = clipped((-sp * dvx + cp * dvy) / scales[_S_NBR_VEL], lim)
        k += 4
    return k


@jit(inline="always")
def obs_last_action(last_action, lim, b, i, o, k):  # pragma: no cover - compiled
    o[k] = clipped(last_action[b, i, 0], lim)
    o[k + 1] = clipped(last_action[b, i, 1], lim)
    return k + 2


@jit(inline="always")
def obs_disturbance_estimate(ctrl, scales, lim, b, i, o, k):  # pragma: no cover - compiled
    for j in range(3):
        o[k + j] = clipped(ctrl[b, i, _HU + j] / scales[_S_DIST_U + j], lim)
    return k + 3


@jit(inline="always")
def obs_weather(
    nu, ctrl, current, wind, cos_psi, sin_psi, scales, lim, b, i, o, k
):  # pragma: no cover - compiled
    """What a GNSS receiver and an anemometer on board measure: the speed over ground, the
    course over ground relative to the path tangent, and the apparent wind's speed and the
    angle it comes from off the bow (positive to port); (0, 0) for the angle in still air."""
    c, s = cos_psi[i], sin_psi[i]
    u, v = nu[b, i, 0], nu[b, i, 1]
    vx = c * u - s * v + current[b, 0]  # velocity over ground [m/s]
    vy = s * u + c * v + current[b, 1]
    course = math.atan2(vy, vx) - ctrl[b, i, _CHID]
    ax, ay = wind[b, 0] - vx, wind[b, 1] - vy  # the air over the hull, earth frame [m/s]
    a_u, a_v = c * ax + s * ay, -s * ax + c * ay
    apparent = math.hypot(a_u, a_v)
    o[k] = clipped(math.hypot(vx, vy) / scales[_S_U], lim)
    o[k + 1] = clipped(math.sin(course), lim)
    o[k + 2] = clipped(math.cos(course), lim)
    o[k + 3] = clipped(apparent / scales[_S_WIND], lim)
    o[k + 4] = -a_v / apparent if apparent > 0.0 else 0.0  # it comes from -a
    o[k + 5] = -a_u / apparent if apparent > 0.0 else 0.0
    return k + 6


@jit(inline="always")
def obs_reference_input(ctrl, limits, lim, b, i, o, k):  # pragma: no cover - compiled
    o[k] = clipped(ctrl[b, i, _TAU_U] / limits[0], lim)
    o[k + 1] = clipped(ctrl[b, i, _TAU_R] / limits[1], lim)
    return k + 2


# ---------------------------------------------------------------- reward rows
@jit(inline="always")
def formation_cost(ctrl, scales, b, i):  # pragma: no cover - compiled
    """min(e_f / 10 m, 10) of vessel i (the formation and team terms)."""
    e_f = math.hypot(ctrl[b, i, _FX], ctrl[b, i, _FY])
    return cost(e_f, scales[_S_REWARD_ERR], scales[_S_REWARD_CLIP])


@jit(inline="always")
def reward_cross_track(ctrl, scales, b, i, w):  # pragma: no cover - compiled
    return -w * cost(ctrl[b, i, _YE], scales[_S_REWARD_ERR], scales[_S_REWARD_CLIP])


@jit(inline="always")
def reward_along_track(ctrl, scales, b, i, w):  # pragma: no cover - compiled
    return -w * cost(ctrl[b, i, _XE], scales[_S_REWARD_ERR], scales[_S_REWARD_CLIP])


@jit(inline="always")
def reward_formation(ctrl, scales, b, i, w):  # pragma: no cover - compiled
    return -w * formation_cost(ctrl, scales, b, i)


@jit(inline="always")
def reward_speed(nu, ctrl, scales, b, i, w):  # pragma: no cover - compiled
    u_err = nu[b, i, 0] - ctrl[b, i, _UD]
    return -w * cost(u_err, scales[_S_REWARD_SPEED], scales[_S_REWARD_CLIP])


@jit(inline="always")
def reward_effort(energy_rate, b, i, w):  # pragma: no cover - compiled
    rate = energy_rate[b, i]
    return -w * (rate if rate == rate else 2.0)


@jit(inline="always")
def reward_action_rate(action_change, b, i, w):  # pragma: no cover - compiled
    da0, da1 = action_change[b, i, 0], action_change[b, i, 1]
    return -w * 0.5 * (da0 * da0 + da1 * da1)


@jit(inline="always")
def reward_team(team, b, i, w):  # pragma: no cover - compiled
    return -w * team


@jit(inline="always")
def reward_progress(ctrl, scales, b, i, w):  # pragma: no cover - compiled
    rate = ctrl[b, i, _TD]
    rate = 0.0 if rate != rate else rate / scales[_S_U]
    return w * min(max(rate, scales[_S_PROGRESS_MIN]), scales[_S_PROGRESS_MAX])


@jit(inline="always")
def reward_alive(terminated, b, i, w):  # pragma: no cover - compiled
    return 0.0 if terminated else w


@jit(inline="always")
def reward_termination(terminated, b, i, w):  # pragma: no cover - compiled
    return -w if terminated else 0.0


# ---------------------------------------------------------------- termination rows
@jit(inline="always")
def ends_corridor(ctrl, corridor, b, i):  # pragma: no cover - compiled
    return corridor > 0.0 and abs(ctrl[b, i, _YE]) > corridor


@jit(inline="always")
def ends_spin_out(nu, scales, b, i):  # pragma: no cover - compiled
    return abs(nu[b, i, 2]) > scales[_S_SPIN_OUT]


@jit(inline="always")
def ends_overspeed(nu, scales, b, i):  # pragma: no cover - compiled
    return math.hypot(nu[b, i, 0], nu[b, i, 1]) > scales[_S_OVERSPEED]


@jit(inline="always")
def ends_non_finite(eta, nu, mu, b, i):  # pragma: no cover - compiled
    for j in range(3):
        if not (
            math.isfinite(eta[b, i, j])
            and math.isfinite(nu[b, i, j])
            and math.isfinite(mu[b, i, j])
        ):
            return True
    return False

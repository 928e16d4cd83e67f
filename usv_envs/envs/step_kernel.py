"""One compiled call per env step: actions to applied input, physics, energy rate,
observations, rewards, terminations and (optionally) the info scalars.

Each compiled call from Python costs its dispatch: about 65 ns per array argument and 15 ns
per scalar to type and unbox, plus a fixed part. The five calls of a step (input, physics,
energy, features, info) unboxed the same arrays several times over; on a 3-vessel step that
was half of the compiled time. Here they are chained inside one call, which is what
:class:`usv_envs.envs.pipeline.StepPipeline` runs for the serial numba backend, and the
arguments are packed: every constant of the step in one float64 array
(:func:`pack_step_constants`), and the per-step action bookkeeping in one buffer
(:func:`action_views`). The functions chained are the same ones the separate calls use, so
both paths compute the same numbers (tested).
"""

from __future__ import annotations

import math

import numpy as np

from usv_envs.envs.actions import energy_rate_since, record_actions
from usv_envs.envs.features_kernel import compute_features
from usv_envs.envs.info import gather_info
from usv_envs.layout import Block, size_function, views_function
from usv_envs.numba_ext import inline_jitable, kernel
from usv_envs.sim_state import state_picker, state_views
from usv_envs.simulator import _advance_range
from usv_envs.threads import chunk_bounds

# Scalars at the head of the packed constants, in this order; the arrays follow.
CONSTANT_SCALARS = (
    "n_steps",  # physics steps per env step
    "dt",  # physics step [s]
    "use_reference",  # residual mode: the reference input is added (0 / 1)
    "n_vessels",
    "max_segments",  # path table capacity per env
    "inv_period",  # 1 / agent period [1/s]
    "corridor",  # [m]; < 0: no corridor check
    "observe_dist",  # (0 / 1)
    "observe_coord",  # (0 / 1)
    "frame",  # offset frame code (0 earth, 1 path)
    "residual",  # observe the reference input (0 / 1)
    "n_scales",
    "n_weights",
    "n_lookahead",
)
N_CONSTANT_SCALARS = len(CONSTANT_SCALARS)


# The arrays after the scalars, in this order; their sizes are scalars of the head.
CONSTANT_BLOCKS = (
    Block("head", (N_CONSTANT_SCALARS,), "the CONSTANT_SCALARS"),
    Block("action_scale", (2,), "action -> [N, N m] (thrust, torque)"),
    Block("limits", (2,), "actuator limits [N, N m]"),
    Block("scales", ("n_scales",), "the observations' scales (term_kernels.SCALES)"),
    Block("weights", ("n_weights",), "the reward weights, in REWARDS order"),
    Block("lookahead", ("n_lookahead",), "curvature preview distances [m]"),
)
_constant_views = views_function(
    "constant_views",
    CONSTANT_BLOCKS,
    ("n_scales", "n_weights", "n_lookahead"),
    "The blocks of a pack_step_constants array (CONSTANT_BLOCKS) as views of it.",
)


def pack_step_constants(
    n_steps: int,
    dt: float,
    use_reference: bool,
    n_vessels: int,
    max_segments: int,
    inv_period: float,
    action_scale: np.ndarray,
    feature_constants: tuple,
) -> np.ndarray:
    """Every constant of an :func:`env_step` call in one float64 array, the blocks of
    ``CONSTANT_BLOCKS`` in order: the ``CONSTANT_SCALARS``, action_scale, limits, scales,
    weights and lookahead (``feature_constants`` is
    :attr:`usv_envs.envs.features.Features.constants`)."""
    lookahead, limits, scales, weights, corridor, dist, coord, frame, residual = feature_constants
    scalars = {
        "n_steps": n_steps,
        "dt": dt,
        "use_reference": use_reference,
        "n_vessels": n_vessels,
        "max_segments": max_segments,
        "inv_period": inv_period,
        "corridor": corridor,
        "observe_dist": dist,
        "observe_coord": coord,
        "frame": frame,
        "residual": residual,
        "n_scales": len(scales),
        "n_weights": len(weights),
        "n_lookahead": len(lookahead),
    }
    head = [scalars[name] for name in CONSTANT_SCALARS]
    parts = [head, action_scale, limits, scales, weights, lookahead]
    return np.concatenate([np.asarray(p, dtype=np.float64).ravel() for p in parts])


# Positions of the scalars in the packed constants (numba reads the globals as constants).
(
    _N_STEPS, _DT, _USE_REFERENCE, _N_VESSELS, _MAX_SEGMENTS, _INV_PERIOD, _CORRIDOR,
    _OBSERVE_DIST, _OBSERVE_COORD, _FRAME, _RESIDUAL, _N_SCALES, _N_WEIGHTS, _N_LOOKAHEAD,
) = range(N_CONSTANT_SCALARS)  # fmt: skip


@inline_jitable
def _step_constants(c):  # pragma: no cover - compiled
    """The constants of a :func:`pack_step_constants` array: the step's scalars, the action
    scale, and the features' constants (borrowed views and scalars, as Features.constants)."""
    _, action_scale, limits, scales, weights, lookahead = _constant_views(
        c, int(c[_N_SCALES]), int(c[_N_WEIGHTS]), int(c[_N_LOOKAHEAD])
    )
    features = (  # in the order of Features.constants
        lookahead,
        limits,
        scales,
        weights,
        c[_CORRIDOR],
        c[_OBSERVE_DIST] != 0.0,
        c[_OBSERVE_COORD] != 0.0,
        int(c[_FRAME]),
        c[_RESIDUAL] != 0.0,
    )
    scalars = (int(c[_N_STEPS]), c[_DT], c[_USE_REFERENCE] != 0.0, int(c[_N_VESSELS]))
    return (*scalars, int(c[_MAX_SEGMENTS]), c[_INV_PERIOD], action_scale, features)


# The step's action bookkeeping, views of one flat float64 buffer (see StepPipeline).
ACTION_BLOCKS = (
    Block("last_action", ("n_envs", "n_vessels", 2), "the previous (clipped) actions [-]"),
    Block("tau", ("n_envs", "n_vessels", 2), "offset applied over the step [N, N m]"),
    Block("change", ("n_envs", "n_vessels", 2), "action minus previous action [-]"),
    Block("energy_prev", ("n_envs", "n_vessels"), "energy integral at the last step [s]"),
    Block("energy_rate", ("n_envs", "n_vessels"), "energy over the last step / its period [-]"),
)
action_views = views_function(
    "action_views",
    ACTION_BLOCKS,
    ("n_envs", "n_vessels"),
    "The action bookkeeping (ACTION_BLOCKS) as views of one flat float64 buffer. Python and "
    "the kernel cut the same views with this one function.",
)
action_buffer_size = size_function(ACTION_BLOCKS, ("n_envs", "n_vessels"))


_feature_state = state_picker(
    "eta", "nu", "mu", "theta", "time", "energy", "ctrl", "kin", "record", "segments",
    "offsets", "current", "effectiveness",
)  # fmt: skip

# env_step's status codes. Both refusals come before any write: the call changed nothing.
STEP_DONE = 0
STEP_BAD_ACTION = 1  # an action entry is NaN or infinite
STEP_NOISE_SHORT = 2  # an active env has fewer unread noise rows than the step needs


@inline_jitable
def _refusal(action, noise_pos, noise_end, active, n_steps):  # pragma: no cover - compiled
    flat = action.reshape(-1)
    for k in range(flat.shape[0]):
        if not math.isfinite(flat[k]):
            return STEP_BAD_ACTION
    for b in range(noise_pos.shape[0]):
        if active[b] and noise_end[b] - noise_pos[b] < n_steps:
            return STEP_NOISE_SHORT
    return STEP_DONE


@kernel
def env_step(
    action,
    noise,
    noise_pos,
    noise_end,
    info_terms,
    constants,
    action_buf,
    params,
    nseg,
    active,
    buf,
    work,
    obs,
    terms,
    reason,
    vessel,
    info_out,
    info_vec,
):  # pragma: no cover - compiled
    """The env step of ``record_actions``, ``simulator._advance_range``, ``energy_rate_since``,
    ``compute_features`` and, when ``info_terms`` >= 0, ``gather_info`` (with that many
    reward terms), in that order, with their arguments (see each): ``constants`` from
    :func:`pack_step_constants`, ``action_buf`` cut by :func:`action_views`, ``buf`` the state
    buffer of ``sim_state.state_views``. The arguments that change from step to step come
    first; the rest are the same arrays every step (StepPipeline builds them once).

    Returns STEP_DONE, or refuses before writing anything: STEP_BAD_ACTION (a non-finite
    action; finite ones are clipped to [-1, 1] here) or STEP_NOISE_SHORT (refill the noise
    of ``noise_end``, then call again). Checking here saves two compiled calls a step."""
    n_steps, dt, use_reference, n_vessels, max_segments, inv_period, action_scale, features = (
        _step_constants(constants)
    )
    refusal = _refusal(action, noise_pos, noise_end, active, n_steps)
    if refusal != STEP_DONE:
        return refusal
    n_envs = nseg.shape[0]
    last_action, tau, change, energy_prev, energy_rate = action_views(action_buf, n_envs, n_vessels)
    record_actions(action, action_scale, last_action, tau, change)
    # All envs as one chunk: int64 bounds, as a call from Python passes them (a literal 0
    # would compile a second specialisation of the physics and features kernels).
    lo, hi = chunk_bounds(0, n_envs, 1)
    _advance_range(
        n_steps,
        dt,
        params,
        use_reference,
        tau,
        noise,
        noise_pos,
        nseg,
        active,
        buf,
        work,
        n_vessels,
        max_segments,
        lo,
        hi,
    )
    st = state_views(buf, n_envs, n_vessels, max_segments)
    (eta, nu, mu, theta, time, energy, ctrl, kin, record, seg, offsets, current,
     effect) = _feature_state(st)  # fmt: skip
    energy_rate_since(energy, energy_prev, inv_period, energy_rate)
    state = (eta, nu, mu, ctrl, theta, seg, nseg, offsets)
    outputs = (obs, terms, reason, vessel)
    compute_features(state, (last_action, energy_rate, change), features, outputs, lo, hi)
    if info_terms >= 0:
        gather_info(
            time, eta, ctrl, kin, nu, energy, record, current, effect, terms, info_terms,
            info_out, info_vec,
        )  # fmt: skip
    return STEP_DONE

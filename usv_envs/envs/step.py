"""The env step shared by the PettingZoo env, the vector env and the Gymnasium envs.

Per step: actions in [-1, 1] become the applied offset (full thrust/torque or the residual
on the reference), the simulation advances ``steps_per_action`` physics steps, the mean
normalised effort over the step is taken from the energy integral, and the features give
observations, reward terms and terminations (and, on request, the info scalars).

With the numba backend and a serial kernel all of this is one compiled call,
:func:`env_step`; otherwise (threaded kernel, numpy reference features)
:class:`StepPipeline` calls the same functions one by one. Both give the same numbers
(tested).

Each compiled call from Python costs its dispatch: about 65 ns per array argument and 15 ns
per scalar to type and unbox, plus a fixed part. The five calls of a step (input, physics,
energy, features, info) unboxed the same arrays several times over; on a 3-vessel step that
was half of the compiled time. :func:`env_step` chains them inside one call, and the
arguments are packed: every constant of the step in one float64 array
(:func:`pack_step_constants`), and the per-step action bookkeeping in one buffer
(:func:`action_views`).
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator, Sequence
from typing import TYPE_CHECKING

import numpy as np

from usv_envs.core.advance import _advance_range
from usv_envs.core.layout import (
    Block,
    chunk_bounds,
    column_index,
    generated_function,
    size_function,
    views_function,
)
from usv_envs.core.sim import FormationSim
from usv_envs.core.state import condition_views, state_picker, state_views
from usv_envs.jit.boundary import inline_jitable, kernel
from usv_envs.terms.features import REWARD_TERMS, Features
from usv_envs.terms.info import InfoGatherer, gather_info
from usv_envs.terms.kernel import compute_features
from usv_envs.terms.rows import FeatureActions, FeatureState
from usv_envs.terms.tables import FEATURE_ARRAYS, FEATURE_FLAGS, FEATURE_SCALARS, FeatureConstants

if TYPE_CHECKING:
    from usv_envs.envs.config import EnvConfig

StepOutput = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]

# Scalars at the head of the packed constants, in this order; the arrays follow. The
# features' scalars and flags are those FeatureConstants declares (terms/tables.py).
CONSTANT_SCALARS = (
    "n_steps",  # physics steps per env step
    "dt",  # physics step [s]
    "use_reference",  # residual mode: the reference input is added (0 / 1)
    "n_vessels",
    "max_segments",  # path table capacity per env
    "inv_period",  # 1 / agent period [1/s]
    *(name for name, _ in FEATURE_SCALARS),  # corridor [m] (< 0: none), frame code
    *FEATURE_FLAGS,  # one per observation option (0 / 1)
    "n_scales",
    "n_weights",
    "n_lookahead",
)
N_CONSTANT_SCALARS = len(CONSTANT_SCALARS)
_AT = column_index(CONSTANT_SCALARS)


# The arrays after the scalars, in this order; their sizes are scalars of the head.
CONSTANT_BLOCKS = (
    Block("head", (N_CONSTANT_SCALARS,), "the CONSTANT_SCALARS"),
    Block("action_scale", (2,), "action -> [N, N m] (thrust, torque)"),
    Block("limits", (2,), "actuator limits [N, N m]"),
    Block("scales", ("n_scales",), "the observations' scales (terms.rows.SCALES)"),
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
    feature_constants: FeatureConstants,
) -> np.ndarray:
    """Every constant of an :func:`env_step` call in one float64 array, the blocks of
    ``CONSTANT_BLOCKS`` in order: the ``CONSTANT_SCALARS``, action_scale, limits, scales,
    weights and lookahead (``feature_constants`` is
    :attr:`usv_envs.terms.features.Features.constants`)."""
    fc = feature_constants
    scalars = {
        "n_steps": n_steps,
        "dt": dt,
        "use_reference": use_reference,
        "n_vessels": n_vessels,
        "max_segments": max_segments,
        "inv_period": inv_period,
        **{name: getattr(fc, name) for name, _ in FEATURE_SCALARS},
        **{flag: getattr(fc, flag) for flag in FEATURE_FLAGS},
        "n_scales": len(fc.scales),
        "n_weights": len(fc.weights),
        "n_lookahead": len(fc.lookahead),
    }
    head = [scalars[name] for name in CONSTANT_SCALARS]
    parts = [head, action_scale, fc.limits, fc.scales, fc.weights, fc.lookahead]
    return np.concatenate([np.asarray(p, dtype=np.float64).ravel() for p in parts])


def _feature_reader():
    """``feature_constants(c, lookahead, limits, scales, weights)``: the FeatureConstants of
    a packed array ``c``, its scalars and flags read from the head by name and converted back
    to their kinds (jitable, inlined)."""
    kinds = {**dict(FEATURE_SCALARS), **dict.fromkeys(FEATURE_FLAGS, bool)}
    convert = {float: "c[{}]", int: "int(c[{}])", bool: "bool(c[{}] != 0.0)"}
    fields = [
        name if name in FEATURE_ARRAYS else convert[kinds[name]].format(_AT[name])
        for name in FeatureConstants._fields
    ]
    source = (
        "def feature_constants(c, lookahead, limits, scales, weights):\n"
        f"    return FeatureConstants({', '.join(fields)})\n"
    )
    namespace = {"FeatureConstants": FeatureConstants}
    return inline_jitable(generated_function("feature_constants", source, namespace))


_feature_constants = _feature_reader()
_N_STEPS, _DT, _USE_REFERENCE = _AT["n_steps"], _AT["dt"], _AT["use_reference"]
_N_VESSELS, _MAX_SEGMENTS, _INV_PERIOD = _AT["n_vessels"], _AT["max_segments"], _AT["inv_period"]
_N_SCALES, _N_WEIGHTS, _N_LOOKAHEAD = _AT["n_scales"], _AT["n_weights"], _AT["n_lookahead"]


@inline_jitable
def _step_constants(c):  # pragma: no cover - compiled
    """The constants of a :func:`pack_step_constants` array: the step's scalars, the action
    scale, and the features' constants (borrowed views and scalars, a FeatureConstants)."""
    _, action_scale, limits, scales, weights, lookahead = _constant_views(
        c, int(c[_N_SCALES]), int(c[_N_WEIGHTS]), int(c[_N_LOOKAHEAD])
    )
    features = _feature_constants(c, lookahead, limits, scales, weights)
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
    "offsets", "current", "wind",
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
    """The env step of ``record_actions``, ``core.advance._advance_range``, ``energy_rate_since``,
    ``compute_features`` and, when ``info_terms`` >= 0, ``gather_info`` (with that many
    reward terms), in that order, with their arguments (see each): ``constants`` from
    :func:`pack_step_constants`, ``action_buf`` cut by :func:`action_views`, ``buf`` the state
    buffer of ``core.state.state_views``. The arguments that change from step to step come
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
    (eta, nu, mu, theta, time, energy, ctrl, kin, record, seg, offsets, current, wind) = (
        _feature_state(st)
    )
    energy_rate_since(energy, energy_prev, inv_period, energy_rate)
    state = FeatureState(eta, nu, mu, ctrl, theta, seg, nseg, offsets, current, wind)
    actions = FeatureActions(last_action, energy_rate, change)
    compute_features(state, actions, features, (obs, terms, reason, vessel), lo, hi)
    if info_terms >= 0:
        gather_info(
            time, eta, ctrl, kin, nu, energy, record, condition_views(st), terms, info_terms,
            info_out, info_vec,
        )  # fmt: skip
    return STEP_DONE


# The action bookkeeping of a step, also called on their own (StepPipeline's separate
# calls); a numpy isfinite + clip pair costs several microseconds on a 3-agent step.
@kernel
def finite_then_clip(a, limit: float) -> bool:  # pragma: no cover - compiled
    """If every entry of the float64 array ``a`` is finite, clip it to [-limit, limit] in
    place and return True; otherwise leave it untouched and return False."""
    flat = a.reshape(-1)
    for k in range(flat.shape[0]):
        if not math.isfinite(flat[k]):
            return False
    for k in range(flat.shape[0]):
        flat[k] = min(max(flat[k], -limit), limit)
    return True


@kernel
def record_actions(action, scale, last_action, tau, change):  # pragma: no cover - compiled
    """For (B, N, 2) finite actions, clipped to [-1, 1]: tau = action * scale [N, N m],
    change = action - last_action, then last_action = action."""
    for b in range(action.shape[0]):
        for i in range(action.shape[1]):
            for j in range(2):
                a = min(max(action[b, i, j], -1.0), 1.0)
                tau[b, i, j] = a * scale[j]
                change[b, i, j] = a - last_action[b, i, j]
                last_action[b, i, j] = a


@kernel
def energy_rate_since(energy, energy_prev, inv_period, out):  # pragma: no cover - compiled
    """out = (energy - energy_prev) * inv_period [1], then energy_prev = energy; (B, N)."""
    for b in range(energy.shape[0]):
        for i in range(energy.shape[1]):
            out[b, i] = (energy[b, i] - energy_prev[b, i]) * inv_period
            energy_prev[b, i] = energy[b, i]


class StepPipeline:
    """Action bookkeeping and the per-step calls for a (B, N) batch.

    Attributes:
        last_action: (B, N, 2) the previous (clipped) actions, observed by the agents.
        tau: (B, N, 2) offset applied over the step [N, N m].
        change: (B, N, 2) action minus previous action (for the action-rate term).
        info: the info gatherer whose buffers the step fills when asked.
    """

    def __init__(self, cfg: EnvConfig, sim: FormationSim, features: Features) -> None:
        b, n = sim.n_envs, sim.n_vessels
        self.sim = sim
        self.features = features
        self.residual = cfg.action_mode == "residual"
        limits = np.array([cfg.max_thrust, cfg.max_torque])
        self.action_scale = limits * (np.array(cfg.residual_scales) if self.residual else 1.0)
        self.steps_per_action = cfg.steps_per_action
        self.inv_period = 1.0 / cfg.agent_period  # [1/s]
        # last_action, tau, change, energy_prev, energy_rate: views of one buffer (one kernel
        # argument instead of five); _bind cuts them.
        self._action_buf = np.zeros(action_buffer_size(b, n))
        self.info = InfoGatherer(b, n, features.custom.reward_keys, cfg.reported_conditions)
        self._fused = features.backend == "numba" and not sim.parallel
        self._n_terms = len(REWARD_TERMS)  # reward columns of the info scalars
        self._constants = pack_step_constants(
            self.steps_per_action,
            sim.config.dt,
            self.residual,
            n,
            sim.state.max_segments,
            self.inv_period,
            self.action_scale,
            features.constants,
        )
        self._bind()

    def _bind(self) -> None:
        """Cut the views of the action buffer and collect env_step's fixed arguments."""
        sim, features = self.sim, self.features
        (
            self.last_action,
            self.tau,
            self.change,
            self.energy_prev,  # energy integral at the step start [s]
            self.energy_rate,  # its mean rate over the step [1]
        ) = action_views(self._action_buf, sim.n_envs, sim.n_vessels)
        nseg, active, buf, work = sim.kernel_args()[:4]
        # env_step's arguments after the first four: the same arrays every step (the
        # simulation state, the noise excepted, is never reallocated).
        self._fixed_args = (
            self._constants,
            self._action_buf,
            sim.packed_params,
            nseg,
            active,
            buf,
            work,
            *features.outputs,
            *self.info.buffers,
        )

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        for name in ("last_action", "tau", "change", "energy_prev", "energy_rate", "_fixed_args"):
            del state[name]  # pickled apart, the views would stop sharing the buffer
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._bind()

    def checkpoint(self) -> tuple:
        """Everything a step or a reset changes, saved for :meth:`restore`: the simulation's
        (:meth:`FormationSim.checkpoint`), the action bookkeeping, the features' outputs,
        the info buffers and the custom terms' values. The envs take one before a call that
        runs user code (custom terms, a scenario's hooks), so that an exception from it
        changes nothing."""
        copies = [self._action_buf, *self.features.outputs, *self.info.buffers]
        copies.append(self.features.custom.values)
        return self.sim.checkpoint(), [(a, a.copy()) for a in copies]

    def restore(self, saved: tuple) -> None:
        """Undo everything since :meth:`checkpoint` returned ``saved``."""
        sim_saved, copies = saved
        self.sim.restore(sim_saved)
        for array, copy in copies:
            array[...] = copy

    @contextlib.contextmanager
    def undone_on_error(
        self, guarded: bool, rngs: Sequence[np.random.Generator | None], extra: Sequence = ()
    ) -> Iterator[None]:
        """Undo what the body changes if it raises, when ``guarded`` (user code runs in it):
        everything :meth:`checkpoint` saves, the states of the generators ``rngs`` (a
        scenario draws from them) and the arrays ``extra`` (an env's counters). Unguarded, a
        call refuses before it changes anything, and nothing is saved."""
        if not guarded:
            yield
            return
        saved = self.checkpoint()
        states = [(r, r.bit_generator.state) for r in rngs if r is not None]
        copies = [(a, a.copy()) for a in extra]
        try:
            yield
        except BaseException:
            self.restore(saved)
            for rng, state in reversed(states):  # the first saved state of a shared one
                rng.bit_generator.state = state
            for array, copy in copies:
                array[...] = copy
            raise
        self.sim.release()

    def restart(self, envs: np.ndarray | slice) -> None:
        """Forget the previous actions and effort of ``envs`` (after their reset)."""
        self.last_action[envs] = 0.0
        self.energy_prev[envs] = 0.0

    def observe(self) -> np.ndarray:
        """Observations at the current state (after a reset: zero effort and action change)."""
        return self.features.compute(self.sim, self.last_action)[0]

    def step(
        self, action: np.ndarray, rngs: Sequence[np.random.Generator], gather_info: bool
    ) -> StepOutput | None:
        """Apply (B, N, 2) float64 actions (shape checked; clipped to [-1, 1] here) for one
        env step.

        Returns (obs, terms, reason, vessel) as :meth:`Features.compute`, but all four are
        the buffers of ``features.outputs`` (valid until the next step: copy what you keep).
        With ``gather_info`` the info buffers hold this step's entries (:meth:`infos`).
        Returns None, having changed nothing, if an action is not finite.
        """
        sim, features = self.sim, self.features
        if self._fused:
            info_terms = self._n_terms if gather_info else -1
            args = self._fixed_args
            status = env_step(action, *sim.noise_buffers, info_terms, *args)
            if status == STEP_NOISE_SHORT:  # refill (from each env's generator), then step
                sim.noise_for(self.steps_per_action, rngs)
                status = env_step(action, *sim.noise_buffers, info_terms, *args)
            if status == STEP_BAD_ACTION:
                return None
            if features.has_custom:
                features.apply_custom(sim, self.last_action, self.energy_rate, self.change)
                if gather_info:
                    self._set_custom_infos()
            return features.outputs
        if not finite_then_clip(action, 1.0):
            return None
        record_actions(action, self.action_scale, self.last_action, self.tau, self.change)
        sim.step(self.tau, self.residual, self.steps_per_action, rngs)
        energy_rate_since(sim.state.energy, self.energy_prev, self.inv_period, self.energy_rate)
        obs, terms, _, reason, vessel = features.compute(
            sim, self.last_action, self.energy_rate, self.change
        )
        outputs = features.outputs
        if features.backend == "numpy":  # the reference returns fresh arrays: into the buffers
            for buffer, result in zip(outputs, (obs, terms, reason, vessel), strict=True):
                buffer[...] = result
        if gather_info:
            self.info.gather(sim.state, terms)
            if features.has_custom:
                self._set_custom_infos()
        return outputs

    def _set_custom_infos(self) -> None:
        """The info entries of the custom terms (a custom termination may have changed the
        built-in reward terms too)."""
        custom = self.features.custom
        if custom.terminations:
            self.info.set_rewards(self.features.outputs[1])
        self.info.set_custom(custom.values)

    def infos(self, after_step: bool = True) -> tuple[np.ndarray, tuple, np.ndarray]:
        """(scalars, keys, vectors) as :meth:`InfoGatherer.gather`: those the last
        ``step(gather_info=True)`` filled, or (``after_step=False``) gathered now, with
        reward entries of 0 (at reset)."""
        if after_step:
            return self.info.results()
        return self.info.gather(self.sim.state, None)

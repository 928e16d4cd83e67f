"""The PettingZoo parallel formation env (``usv_formation_v0``)."""

from __future__ import annotations

import operator
from collections.abc import Mapping
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv

from usv_envs.core.sim import FormationSim
from usv_envs.envs.config import EnvConfig
from usv_envs.envs.inputs import checked_seed, real_action_array
from usv_envs.envs.setup import reset_envs, scenario_max_segments, sim_config
from usv_envs.envs.step import StepPipeline
from usv_envs.terms.features import OBS_LIMIT, Features

TRAIL_LENGTH = 4000  # rendered trail, in env steps


def render_fps(cfg: EnvConfig) -> float:
    """Env steps per simulated second: 4 in residual mode, 10 in full mode by default."""
    fps = 1.0 / cfg.agent_period
    return round(fps) if abs(fps - round(fps)) < 1e-9 else fps


_MASKED = np.ma.MaskedArray


class FormationParallelEnv(ParallelEnv):
    """## Description

    Several underactuated surface vessels (3-DOF surge/sway/yaw, Table 1 of Sun et al. 2022)
    follow a path in a line-abreast virtual structure under a stochastic sea and a 10 % model
    error. Vessel ``usv_0`` is the leader; every other vessel follows its own offset copy of the
    path and is scored against the leader's virtual-structure point P_d(theta_0) + L_i. Inside
    the env the paper's controller (LOS guidance, disturbance observer, surge law, corrected
    heading law: docs/model.md) runs at every physics step; it is the reference policy.

    ## Action Space

    Per agent ``Box(-1, 1, (2,), float32)``: normalised (thrust, torque).

    * ``action_mode="full"``: tau = a * (max_thrust, max_torque).
    * ``action_mode="residual"`` (default): tau = tau_ref + a * residual_scale *
      (max_thrust, max_torque), where tau_ref is the reference controller re-evaluated at every
      physics step while the action is held. A zero action reproduces the paper controller.

    The applied input is then saturated at (max_thrust, max_torque). An env step lasts
    ``decimation`` physics steps of ``dt``: default 5 x 0.05 s in residual mode (the reference
    keeps running at 20 Hz underneath) and 2 x 0.05 s in full mode, because the agent's period
    is the control period there and docs/model.md#sampled-control shows the heading loop
    losing damping when the input is held for 0.2 s or more. Actions outside [-1, 1] are
    clipped; NaN/inf or wrongly shaped actions, and missing or unknown agents, raise
    ``ValueError`` and change nothing.

    ## Observation Space

    Per agent ``Box(-10, 10, (obs_dim,), float32)``, in the agent's own frame, clipped to
    [-10, 10]: the vessel's own path errors, heading errors, surge error and velocities, the
    path curvature ahead, its formation error, its neighbours' relative positions and
    velocities, its last action, and, as options allow, coordination terms, the observer's
    disturbance estimate and the reference input. ``env.unwrapped.observation_names`` lists
    the entries; docs/environment.md#observations gives each one's meaning and scale.

    ``state()`` concatenates all agents' observations and the elapsed episode fraction, for
    centralised critics (``state_space``).

    ## Rewards

    Per agent and env step, a sum of weighted named terms (``usv_envs.terms.features.
    REWARD_TERMS``: cross_track, along_track, formation, speed, effort, action_rate, team,
    progress, alive, termination), each reported in ``info`` as ``reward_<term>`` (they add
    up to the reward) and weighted by the argument ``w_<term>``; docs/environment.md#rewards
    gives the formulas.

    ## Starting State

    ``scenario="paper"``: every vessel at the start of ``path`` with its heading and 10 m/s
    (for the paper path (-1000, 200) m, heading east; docs/model.md#paper-scenario), path
    parameters at their projections, observers at tau_hat = 0; the sea starts from its
    stationary distribution.
    ``scenario="random"``: each reset draws from the env's RNG a waypoint path (legs, corner
    turns to either side and radii in the ``random_*`` ranges), each vessel near its own
    structure point (position, heading and surge scatter) and a sea realisation.

    ## Episode End

    Truncation after ``max_cycles`` env steps (default ``episode_time`` / agent period:
    500 s for paper, 250 s for random). Termination, for all agents at once, when a vessel
    leaves the ``corridor`` (|y_e| > corridor m; None disables), spins out (|r| > 1.5 rad/s),
    exceeds 25 m/s or its state stops being finite. ``info["termination_reason"]`` is an int
    code into ``usv_envs.TERMINATION_REASONS`` (0 while running; 1 ``corridor``, 2
    ``spin_out``, 3 ``overspeed``, 4 ``non_finite``; ``usv_envs.termination_reason(code)``
    names it; the codes of ``termination_terms``, your own conditions, follow, and
    ``env.termination_reasons`` names them all) and ``info["terminated_by"]`` the index of
    the vessel (-1 while running).

    ## Info

    Per agent, after ``reset`` and every step (``usv_envs.terms.info`` lists them with units):
    ``time``, ``cross_track_error``, ``along_track_error``, ``formation_error``,
    ``heading_error``, ``speed``, ``speed_over_ground``, ``control_energy``, the reward
    terms ``reward_<term>`` (0 after a reset), the arrays ``tau``, ``tau_reference``,
    ``disturbance``, ``disturbance_estimate``, ``external_disturbance`` and ``position``
    (with conditions also ``tau_commanded`` and one entry per condition: ``current``,
    ``actuator_effectiveness``, ``actuator_bias``, ... as docs/model.md#conditions lists),
    and ``termination_reason`` and ``terminated_by``. With ``diagnostics=False`` only the
    last two (and on an episode's last step ``formation_error``): a training loop that logs
    nothing else saves the cost of gathering the rest (about 40 % of a step).

    ## Arguments

    Flat keyword arguments, validated at construction: an unknown key or a bad value raises
    ``ConfigError`` naming the argument. Each is declared once, with its default and meaning,
    in ``usv_envs.envs.config.EnvConfig``; ``docs/environment.md#arguments`` lists them all
    (``EnvConfig.arguments_table()`` generates that table).

    ## Version History

    * v0: initial release.
    """

    metadata = {
        "name": "usv_formation_v0",
        "render_modes": ["human", "rgb_array"],
        "render_fps": 4,  # per instance: 1 / (dt decimation), see render_fps
        "is_parallelizable": True,
    }
    _fixed: Mapping[str, Any] = {}

    def __init__(self, **kwargs: Any) -> None:
        cfg = EnvConfig.from_kwargs(kwargs, fixed=self._fixed)
        self.cfg = cfg
        # A rendered frame per env step: videos play in real time at the agent's rate.
        self.metadata = {**type(self).metadata, "render_fps": render_fps(cfg)}
        self.render_mode = cfg.render_mode
        self.max_cycles = cfg.cycles
        self._sim_config = sim_config(cfg)
        segments = scenario_max_segments(cfg)
        self.sim = FormationSim(self._sim_config, n_envs=1, max_segments=segments)
        self.features = Features(cfg, n_envs=1, backend=cfg.backend)
        self.observation_names = self.features.names
        # names of info["termination_reason"]'s codes: TERMINATION_REASONS, then the custom
        self.termination_reasons = self.features.termination_reasons
        n = cfg.n_vessels
        self.possible_agents = [f"usv_{i}" for i in range(n)]
        self.agents: list[str] = []
        # One space object per agent: seeding one agent's space leaves the others' alone.
        obs_shape = (self.features.obs_dim,)
        self._observation_spaces = {
            a: spaces.Box(-OBS_LIMIT, OBS_LIMIT, obs_shape, np.float32)
            for a in self.possible_agents
        }
        self._action_spaces = {
            a: spaces.Box(-1.0, 1.0, (2,), np.float32) for a in self.possible_agents
        }
        self.observation_spaces = self._observation_spaces
        self.action_spaces = self._action_spaces
        self.state_space = spaces.Box(
            -OBS_LIMIT, OBS_LIMIT, (n * self.features.obs_dim + 1,), np.float32
        )
        self._pipeline = StepPipeline(cfg, self.sim, self.features)
        self._custom = self.features.has_custom  # user code runs in steps and resets
        self._obs = np.zeros((n, self.features.obs_dim), np.float32)  # the last observations
        self._cycle = 0
        self._rngs: list[np.random.Generator] = []
        self._action_shape = (n, 2)
        # The agents' actions in agent order, in one C call (of one key, itemgetter returns
        # the bare value: _validate wraps it).
        self._actions_in_order = operator.itemgetter(*self.possible_agents)
        self._agent_set = frozenset(self.possible_agents)  # keys of a Mapping other than dict
        # Keys of a step's per-agent info dict, in the order _infos fills them.
        self._scalar_keys = self._pipeline.info.keys
        slices = self._pipeline.info.vector_slices
        self._vector_keys = tuple(key for key, _, _ in slices)
        # Agent i's vector entries, as views of the (N, K) block in one C call each.
        self._agent_parts = tuple(
            operator.itemgetter(*((i, slice(lo, hi)) for _, lo, hi in slices)) for i in range(n)
        )
        # numpy ints for the termination entries, made once (immutable, so shared):
        # _codes[c] is code c, _by[i + 1] vessel i (-1: none)
        self._codes = tuple(np.int64(c) for c in range(len(self.termination_reasons)))
        self._by = tuple(np.int64(i) for i in range(-1, n))
        self._no_end = {"termination_reason": self._codes[0], "terminated_by": self._by[0]}
        # terminations / truncations templates, indexed by the flag (copied every step)
        self._flag_dicts = tuple(dict.fromkeys(self.possible_agents, f) for f in (False, True))
        self._trail: list[np.ndarray] = []
        self._renderer = None
        self.np_random: np.random.Generator | None = None
        self._np_random_seed: int | None = None
        self._bind_views()

    def _bind_views(self) -> None:
        """Views of the step's output buffers that every step reads (cut once: a numpy view
        costs about 0.15 us, a sizeable part of a step)."""
        obs, terms, reason, vessel = self.features.outputs
        self._obs_rows = obs[0]  # (N, obs_dim)
        self._rewards_row = terms[0, :, -1]  # (N,) the summed reward
        self._reason, self._vessel = reason, vessel
        scalars, vectors = self._pipeline.info.buffers
        self._info_flat, self._info_vectors = scalars[0].reshape(-1), vectors[0]

    # ------------------------------------------------------------------ spaces
    def observation_space(self, agent: str) -> spaces.Box:
        return self._observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Box:
        return self._action_spaces[agent]

    # ------------------------------------------------------------------ API
    def reset(
        self, seed: int | None = None, options: dict | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict]]:
        seed = checked_seed(seed)
        before = (self.np_random, self._np_random_seed, self._rngs)
        try:
            with self._pipeline.undone_on_error(self._custom, [self.np_random]):
                if seed is not None or self.np_random is None:
                    self.np_random, self._np_random_seed = seeding.np_random(seed)
                self._rngs = [self.np_random]
                reset_envs(self.sim, self.cfg, self._sim_config, [0], self._rngs)
                self._pipeline.restart(slice(None))
                obs = self._pipeline.observe()[0]  # runs the custom terms
        except BaseException:  # a scenario hook or a custom term refused: nothing changes
            self.np_random, self._np_random_seed, self._rngs = before
            raise
        self._obs = obs
        self.agents = list(self.possible_agents)
        self._cycle = 0
        self._trail = [np.array(self.sim.state.eta[0, :, :2])]
        infos = self._reset_infos() if self.cfg.diagnostics else self._lean_infos(0)
        if self.render_mode == "human":
            self.render()
        return self._obs_dict(), infos

    def step(self, actions: Mapping[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        if not self.agents:
            raise RuntimeError("step() called on a finished episode: call reset() first")
        action = self._validate(actions)
        diagnostics = self.cfg.diagnostics
        if self._custom:  # user code runs in the step: undo it all if that raises
            done = self._guarded_step(action, diagnostics)
        else:
            done = self._pipeline.step(action, self._rngs, diagnostics)  # fills the views
        if done is None:
            self._explain_bad_action(actions)  # not finite (and nothing changed): raises
        obs_rows = self._obs_rows.copy()  # the caller's; state() reads the buffer itself
        self._obs = self._obs_rows
        self._cycle += 1
        code = self._reason.item()
        terminated = code > 0
        truncated = (not terminated) and self._cycle >= self.max_cycles
        agents = self.agents  # agents leave together: live = possible
        # Every zip in the step pairs the N agents with N rows of the (N, ...) buffers, so
        # none checks lengths, and none takes a keyword: zip(strict=...) takes zip's keyword
        # path, about 0.15 us a call (pyproject.toml exempts this file from ruff's B905).
        obs = dict(zip(agents, obs_rows))
        rewards = dict(zip(agents, self._rewards_row.tolist()))
        if diagnostics:
            infos = self._infos(code, self._vessel.item())
        else:
            infos = self._lean_infos(code)
            if terminated or truncated:  # the episode's last step: its formation error too
                for agent, error in zip(agents, self.sim.formation_error[0]):
                    infos[agent]["formation_error"] = error
        # Copies of the all-False / all-True templates (a dict copy costs a quarter of a
        # fromkeys; live agents = possible agents while stepping).
        flags = self._flag_dicts
        terminations = flags[terminated].copy()
        truncations = terminations.copy() if truncated == terminated else flags[truncated].copy()
        if self.render_mode is not None:
            self._trail.append(np.array(self.sim.state.eta[0, :, :2]))
            del self._trail[:-TRAIL_LENGTH]
        if terminated or truncated:
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return obs, rewards, terminations, truncations, infos

    def _guarded_step(self, action: np.ndarray, diagnostics: bool) -> tuple | None:
        """The pipeline's step, undone if a custom term raises (or returns what the env
        refuses)."""
        with self._pipeline.undone_on_error(True, self._rngs):
            return self._pipeline.step(action, self._rngs, diagnostics)

    def state(self) -> np.ndarray:
        frac = np.float32(min(self._cycle / self.max_cycles, 1.0))
        return np.concatenate([self._obs.reshape(-1), [frac]]).astype(np.float32)

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            return None
        if self._renderer is None:
            from usv_envs.rendering import FormationRenderer

            self._renderer = FormationRenderer(self.render_mode)
        return self._renderer.draw(self)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # ------------------------------------------------------------------ helpers
    def _validate(self, actions: Mapping[str, Any]) -> np.ndarray:
        """(1, N, 2) float64 actions; raises ValueError (and changes nothing) on bad keys,
        types or shapes. The step checks finiteness (and clips) in its compiled call."""
        n = self._action_shape[0]
        # Agents leave together: the live agents are the possible ones.
        if type(actions) is dict:  # a plain dict: a missing key raises KeyError
            try:
                ordered = self._actions_in_order(actions)
                keys_ok = len(actions) == n  # every agent's key there: any other is extra
            except KeyError:
                keys_ok = False
        elif isinstance(actions, Mapping):  # e.g. a defaultdict: reading would add keys
            keys_ok = actions.keys() == self._agent_set
            if keys_ok:
                ordered = self._actions_in_order(actions)
        else:
            raise ValueError(
                f"actions must be a dict mapping each agent to an array of shape (2,), "
                f"got {type(actions).__name__}"
            )
        if not keys_ok:
            missing = [a for a in self.agents if a not in actions]
            unknown = [a for a in actions if a not in self.agents]
            raise ValueError(
                f"actions must have exactly the live agents {self.agents}; "
                f"missing {missing}, unknown {unknown}"
            )
        if n == 1:  # one agent: itemgetter gave the bare value
            ordered = (ordered,)
        if _MASKED in map(type, ordered):
            self._explain_bad_action(actions)
        try:
            # (N, 2) and then a view with the env axis: numpy builds it in half the time of
            # the nested (1, N, 2). same_kind casting refuses strings, bytes, complex and
            # objects, which a float64 conversion would parse or truncate.
            out = np.array(ordered).astype(np.float64, casting="same_kind", copy=False)
        except (TypeError, ValueError, RuntimeError):  # RuntimeError: a tensor needing grad
            out = None
        if out is None or out.shape != self._action_shape:
            self._explain_bad_action(actions)
        return out[None]

    def _explain_bad_action(self, actions: Mapping[str, Any]) -> None:
        for agent in self.possible_agents:
            a = real_action_array(actions[agent], f"action of {agent}", (2,))
            if not np.all(np.isfinite(a)):
                raise ValueError(f"action of {agent} must be finite, got {a.tolist()}")
        raise ValueError("actions must be finite arrays of shape (2,)")  # pragma: no cover

    def _obs_dict(self) -> dict[str, np.ndarray]:
        """Rows of a copy: editing a returned observation changes nothing here."""
        return dict(zip(self.possible_agents, self._obs.copy()))  # N, N rows

    def _infos(self, code: int, by: int) -> dict[str, dict]:
        """The per-agent info dicts of the step just taken, after a
        step that ended with termination ``code`` caused by vessel ``by`` (-1: none)."""
        scalar_keys, vector_keys = self._scalar_keys, self._vector_keys
        reason, vessel = self._codes[code], self._by[by + 1]
        # The scalars agent after agent: iterating the flat (N K,) block gives numpy scalars,
        # which are copies (readers such as TorchRL's take their dtype), and each dict takes
        # exactly its K (zip stops at the keys before it reads on). The per-agent arrays are
        # views of this step's copy, cut from the (N, K) block without per-agent rows (a
        # numpy view costs about 0.3 us; there are N + N K' of them otherwise). N agents, N
        # getters (see step): no zip checks lengths or takes a keyword (see step).
        scalars = iter(self._info_flat)
        vectors = self._info_vectors.copy()
        infos = {}
        for agent, parts in zip(self.possible_agents, self._agent_parts):
            info = dict(zip(scalar_keys, scalars))
            info.update(zip(vector_keys, parts(vectors)))
            info["termination_reason"] = reason
            info["terminated_by"] = vessel
            infos[agent] = info
        return infos

    def _lean_infos(self, code: int) -> dict[str, dict]:
        """The info dicts with ``diagnostics=False`` after a step that ended with
        termination ``code`` (0: none, as after a reset): the termination entries only."""
        if code == 0:  # every step but the last: copies of one template
            no_end = self._no_end
            return {agent: no_end.copy() for agent in self.agents}
        end = {
            "termination_reason": self._codes[code],
            "terminated_by": self._by[self._vessel.item() + 1],
        }
        return {agent: end.copy() for agent in self.agents}

    def _reset_infos(self) -> dict[str, dict]:
        """The info dicts after a reset: those of a step (reward entries 0)."""
        self._pipeline.infos(after_step=False)  # fills the buffers _infos reads
        return self._infos(0, -1)

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_renderer"] = None
        for name in ("_obs_rows", "_rewards_row", "_info_flat", "_info_vectors"):
            del state[name]  # pickled apart, the views would stop sharing the buffers
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._bind_views()

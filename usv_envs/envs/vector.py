"""FormationVectorEnv: many independent formation envs stepped in one batched call."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from usv_envs.core.sim import FormationSim
from usv_envs.envs.config import ConfigError, EnvConfig
from usv_envs.envs.inputs import checked_seeds, real_action_array
from usv_envs.envs.setup import reset_envs, scenario_max_segments, sim_config
from usv_envs.envs.step import StepPipeline
from usv_envs.terms.features import OBS_LIMIT, TERMINATION_REASONS, Features

MAX_ENVS = 1 << 20  # sub-envs
MAX_VESSELS = 1 << 22  # vessels in all sub-envs together (about 2 kB of state each)
MAX_PATH_ROWS = 1 << 24  # path segments in all sub-envs' tables together (64 B each)


class FormationVectorEnv(VectorEnv):
    """``num_envs`` formation envs (``usv_formation_v0`` semantics) in one batch.

    A ``gymnasium.vector.VectorEnv`` whose sub-env is one formation: ``single_observation_space``
    is ``Box(-10, 10, (n_vessels, obs_dim))`` and ``single_action_space``
    ``Box(-1, 1, (n_vessels, 2))`` (one agent's: ``single_agent_observation_space``,
    ``single_agent_action_space``). Rewards have one column per vessel, so wrappers that
    expect one reward per sub-env need :class:`usv_envs.AgentVectorEnv`, which makes every
    vessel a sub-env. Sub-envs reset in the step that ends them (Gymnasium's
    ``AutoresetMode.SAME_STEP``, in ``metadata["autoreset_mode"]``).

    Arrays have leading axes (num_envs, n_vessels). ``reset(seed=s)`` seeds sub-env i with
    ``s + i``: sub-env i then behaves exactly like ``formation_v0.parallel_env(**kwargs)``
    reset with ``seed=s + i`` and, after each episode end, reset again without a seed (its
    generator carries on). A list of seeds seeds each sub-env explicitly.

    ``step(actions)`` takes float actions of shape (num_envs, n_vessels, 2) in [-1, 1] and
    returns ``obs`` (num_envs, n_vessels, obs_dim) float32, ``rewards`` (num_envs, n_vessels),
    ``terminations`` and ``truncations`` (num_envs,) and ``infos``: a dict of batched arrays
    (the per-agent info of the formation env, one array per key; ``termination_reason`` as
    an int code into ``TERMINATION_REASONS``), each key ``k`` with Gymnasium's mask ``_k``.
    Finished sub-envs reset in the same step, as Gymnasium's own vector envs do it
    (``AutoresetMode.SAME_STEP``): their rows of ``obs`` and of the top-level infos are the
    new episode's, and the ended episode's last observation and infos are in
    ``infos["final_obs"]`` (an object array: the sub-env's (n_vessels, obs_dim) observation,
    None where no episode ended) and ``infos["final_info"]`` (its arrays zero where no
    episode ended), masked by ``infos["_final_obs"]`` and ``infos["_final_info"]``. Bad
    actions raise ``ValueError`` and change nothing.
    """

    metadata = {"name": "usv_formation_vector_v0", "autoreset_mode": AutoresetMode.SAME_STEP}
    render_mode = None

    def __init__(self, num_envs: int, **kwargs: Any) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, int | np.integer):
            raise ConfigError(f"num_envs must be an integer >= 1, got {type(num_envs).__name__}")
        num_envs = int(num_envs)
        if not 1 <= num_envs <= MAX_ENVS:
            raise ConfigError(f"num_envs must be in [1, {MAX_ENVS}], got {num_envs}")
        cfg = self.config_of(kwargs)
        if num_envs * cfg.n_vessels > MAX_VESSELS:
            raise ConfigError(
                f"num_envs x n_vessels must be <= {MAX_VESSELS}, got {num_envs * cfg.n_vessels}"
            )
        self.cfg = cfg
        self.num_envs = num_envs
        self.n_vessels = cfg.n_vessels
        self.max_cycles = cfg.cycles
        self._sim_config = sim_config(cfg)
        segments = scenario_max_segments(cfg)
        rows = num_envs * max(self._sim_config.path.n_segments, segments or 0)
        if rows > MAX_PATH_ROWS:
            raise ConfigError(
                f"num_envs x the scenario's max_segments must be <= {MAX_PATH_ROWS}, got {rows}"
            )
        self.sim = FormationSim(
            self._sim_config, n_envs=num_envs, max_segments=segments, num_threads=cfg.num_threads
        )
        self.features = Features(cfg, n_envs=num_envs, backend=cfg.backend)
        self.observation_names = self.features.names
        self.termination_reasons = self.features.termination_reasons  # names of the codes
        self.obs_dim = self.features.obs_dim
        b, n = num_envs, cfg.n_vessels
        self.single_agent_observation_space = spaces.Box(
            -OBS_LIMIT, OBS_LIMIT, (self.obs_dim,), np.float32
        )
        self.single_agent_action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.single_observation_space = spaces.Box(
            -OBS_LIMIT, OBS_LIMIT, (n, self.obs_dim), np.float32
        )
        self.single_action_space = spaces.Box(-1.0, 1.0, (n, 2), np.float32)
        self.observation_space = batch_space(self.single_observation_space, b)
        self.action_space = batch_space(self.single_action_space, b)
        self._pipeline = StepPipeline(cfg, self.sim, self.features)
        # User code runs in steps (custom terms, a scenario's hooks at an autoreset): a call
        # that raises is undone (checkpoint and restore).
        self._guarded = self.features.has_custom or cfg.user_scenario
        self._cycles = np.zeros(b, dtype=np.int64)
        self._all = np.ones(b, dtype=bool)  # the info masks of a key every sub-env has
        self._all.flags.writeable = False
        self._obs = np.zeros((b, n, self.obs_dim), np.float32)
        self._rngs: list[np.random.Generator | None] = [None] * b

    @staticmethod
    def config_of(kwargs: dict[str, Any]) -> EnvConfig:
        """The validated configuration of the sub-envs of ``kwargs`` (a ``ConfigError``
        for a bad one: also what the envs built on this one, such as the TorchRL env and the
        BenchMARL task, check before they build anything)."""
        if kwargs.get("render_mode") is not None:
            raise ConfigError(
                "render_mode: the vector envs (and the TorchRL env and BenchMARL task built "
                "on them) do not render; render a formation_v0.parallel_env"
            )
        return EnvConfig.from_kwargs(dict(kwargs))

    # ------------------------------------------------------------------ API
    def reset(
        self, seed: int | Sequence[int] | None = None, options: dict | None = None
    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        seeds = checked_seeds(seed, self.num_envs)  # all checked before any generator changes
        before = (self._np_random, self._np_random_seed, list(self._rngs))
        with self._undone_on_error(before):
            if seeds[0] is not None or self._np_random is None:  # VectorEnv.np_random
                self._np_random, self._np_random_seed = seeding.np_random(seeds[0])
            for b, s in enumerate(seeds):
                if s is not None or self._rngs[b] is None:
                    self._rngs[b] = seeding.np_random(s)[0]
            self._reset_envs(np.arange(self.num_envs))
            obs = self._pipeline.observe()
        self._obs = obs
        no_reason = np.zeros(self.num_envs, np.int64)
        if not self.cfg.diagnostics:
            infos = self._lean_infos(no_reason, np.full(self.num_envs, -1))
        else:
            infos = self._infos(no_reason, after_step=False)
        return self._obs.copy(), _masked(infos, self._all)

    @contextlib.contextmanager
    def _undone_on_error(self, generators: tuple | None = None) -> Iterator[None]:
        """Undo the simulation, the step's bookkeeping, the episode counters and the
        generators' states if user code raises in the body (scenario hooks and custom terms
        in a reset; custom terms and the hooks of an autoreset in a step:
        StepPipeline.undone_on_error), and (given ``generators``: the env's and the sub-envs'
        generator objects) put those objects back."""
        try:
            with self._pipeline.undone_on_error(self._guarded, self._rngs, [self._cycles]):
                yield
        except BaseException:
            if generators is not None:
                self._np_random, self._np_random_seed, rngs = generators
                self._rngs[:] = rngs
            raise

    def step(
        self, actions: np.ndarray, diagnostics: bool | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every sub-env; see the class docstring.

        ``diagnostics=False`` (default: the constructor's ``diagnostics``, True) leaves out
        the per-step diagnostic arrays (errors, reward terms, forces): ``infos`` then holds
        ``termination_reason`` and ``terminated_by`` (with their masks), and where a sub-env
        ended, ``final_obs`` and a ``final_info`` with those two keys and
        ``formation_error``. The arrays returned are the same. Training loops that read
        nothing else (the SB3 bridge) save the cost of gathering them.
        """
        if self._rngs[0] is None:
            raise RuntimeError("call reset() before step()")
        action = self._validate(actions)
        if diagnostics is None:
            diagnostics = self.cfg.diagnostics
        with self._undone_on_error():
            outputs = self._pipeline.step(action, self._rngs, diagnostics)
            if outputs is None:  # an action is not finite (and nothing changed)
                bad = ~np.isfinite(action).all(axis=-1)
                env, vessel = np.argwhere(bad)[0]
                got = action[env, vessel].tolist()
                raise ValueError(f"actions must be finite: env {env}, agent usv_{vessel} got {got}")
            obs, rewards, terminated, truncated, infos = self._finish_step(outputs, diagnostics)
        self._obs = obs
        return obs.copy(), rewards, terminated, truncated, infos

    def _finish_step(self, outputs: tuple, diagnostics: bool) -> tuple:
        """The step's results from the pipeline's outputs, with the sub-envs that ended reset
        in the same step, as Gymnasium's own vector envs do it (``AutoresetMode.SAME_STEP``):
        their rows of the observations and the top-level infos are the new episode's (its
        reset infos), the ended episode's last observation and infos are in ``final_obs``
        (an object array, None where no episode ended) and ``final_info`` (its arrays zero
        where no episode ended), and every info key ``k`` has its mask ``_k``."""
        obs, terms, reason, vessel = outputs
        obs = obs.copy()
        self._cycles += 1
        rewards = terms[..., -1].copy()
        terminated = reason > 0
        truncated = ~terminated & (self._cycles >= self.max_cycles)
        infos = self._infos(reason, vessel) if diagnostics else self._lean_infos(reason, vessel)
        done = terminated | truncated
        if not done.any():
            return obs, rewards, terminated, truncated, _masked(infos, self._all)
        final_obs = np.full(self.num_envs, None, dtype=object)
        envs = np.flatnonzero(done)
        for b in envs.tolist():
            final_obs[b] = obs[b].copy()
        if not diagnostics:
            infos["formation_error"] = self.sim.formation_error
        final_info = _masked({k: _where(done, v) for k, v in infos.items()}, done)
        self._reset_envs(envs)
        obs[envs] = self._pipeline.observe()[envs]
        no_reason = np.zeros(self.num_envs, np.int64)
        if diagnostics:
            fresh = self._infos(no_reason, after_step=False)
        else:
            fresh = self._lean_infos(no_reason, np.full(self.num_envs, -1))
            del infos["formation_error"]
        for key, value in infos.items():
            value[envs] = fresh[key][envs]
        infos = _masked(infos, self._all)
        infos.update(final_obs=final_obs, _final_obs=done, final_info=final_info, _final_info=done)
        return obs, rewards, terminated, truncated, infos

    def reset_envs(self, envs: Sequence[int] | np.ndarray) -> np.ndarray:
        """Reset sub-envs ``envs`` now, each continuing its generator (as after an episode
        end); returns a copy of every sub-env's current observation."""
        if self._rngs[0] is None:
            raise RuntimeError("call reset() before reset_envs()")
        envs = np.unique(np.asarray(envs, dtype=np.int64))
        if envs.size and not (0 <= envs[0] and envs[-1] < self.num_envs):
            raise ValueError(
                f"sub-env indices must be in [0, {self.num_envs}), got {envs.tolist()}"
            )
        with self._undone_on_error():
            self._reset_envs(envs)
            fresh = self._pipeline.observe()[envs]
        self._obs[envs] = fresh
        return self._obs.copy()

    def close_extras(self, **kwargs: Any) -> None:
        pass  # nothing held outside the arrays

    # ------------------------------------------------------------------ helpers
    def _reset_envs(self, envs: np.ndarray) -> None:
        rngs = [self._rngs[b] for b in envs]
        reset_envs(self.sim, self.cfg, self._sim_config, envs, rngs)
        self._cycles[envs] = 0
        self._pipeline.restart(envs)

    def _validate(self, actions: Any) -> np.ndarray:
        # A new C-ordered copy: the caller's array is not clipped, and the compiled step
        # takes C-contiguous actions (numba raised on a Fortran-ordered copy).
        expected = (self.num_envs, self.n_vessels, 2)
        return real_action_array(actions, "actions", expected)  # the step checks finiteness

    @staticmethod
    def _lean_infos(reason: np.ndarray, vessel: np.ndarray) -> dict[str, Any]:
        return {"termination_reason": reason.copy(), "terminated_by": vessel.copy()}

    def _infos(
        self, reason: np.ndarray, vessel: np.ndarray | None = None, after_step: bool = True
    ) -> dict[str, Any]:
        scalars, keys, vectors = self._pipeline.infos(after_step)
        scalars = scalars.copy()  # every entry is a view of this copy or of ``vectors``
        infos: dict[str, Any] = {key: scalars[..., k] for k, key in enumerate(keys)}
        infos["time"] = scalars[:, 0, 0]  # one time per env
        for key, lo, hi in self._pipeline.info.vector_slices:
            infos[key] = vectors[..., lo:hi]
        infos["termination_reason"] = reason.copy()
        infos["terminated_by"] = np.full(self.num_envs, -1) if vessel is None else vessel.copy()
        return infos


def _where(mask: np.ndarray, value: np.ndarray) -> np.ndarray:
    """``value``'s rows where ``mask`` (num_envs,) is True, zeros elsewhere."""
    return np.where(mask.reshape(-1, *([1] * (value.ndim - 1))), value, 0).astype(value.dtype)


def _masked(infos: dict[str, Any], mask: np.ndarray) -> dict[str, Any]:
    """``infos`` with Gymnasium's mask ``_k`` beside each key ``k``: the sub-envs whose info
    has the key."""
    return {**infos, **{f"_{key}": mask for key in infos}}


__all__ = ["TERMINATION_REASONS", "FormationVectorEnv"]

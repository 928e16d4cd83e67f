"""AgentVectorEnv: a FormationVectorEnv seen as one Gymnasium sub-env per vessel."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from usv_envs.envs.vector import FormationVectorEnv


class AgentVectorEnv(VectorEnv):
    """``num_formations`` formations of ``n_vessels`` vessels as ``num_formations x
    n_vessels`` Gymnasium sub-envs, one per vessel (parameter sharing).

    Sub-env ``f * n_vessels + i`` is vessel ``i`` of formation ``f``: its observation is that
    vessel's (``Box(-10, 10, (obs_dim,))``), its action the vessel's (``Box(-1, 1, (2,))``),
    its reward the vessel's reward. A formation's vessels terminate and truncate together, and
    reset together in the step that ends them (``AutoresetMode.SAME_STEP``, as Gymnasium's
    own vector envs: the top-level infos are the new episode's, ``infos["final_obs"]`` (an
    object array) holds each ended sub-env's last observation and ``infos["final_info"]``
    its last info, masked by ``infos["_final_obs"]`` and ``infos["_final_info"]``). Info
    arrays have one row per sub-env (a formation's ``time`` repeated for its vessels).

    With one reward per sub-env, Gymnasium's per-sub-env vector wrappers (episode statistics,
    reward normalisation, action wrappers) apply; its observation wrappers accept next-step
    autoreset only and refuse this env.
    """

    metadata = {"name": "usv_agent_vector_v0", "autoreset_mode": AutoresetMode.SAME_STEP}
    render_mode = None

    def __init__(self, num_formations: int, **kwargs: Any) -> None:
        self.formations = FormationVectorEnv(num_formations, **kwargs)
        self.n_vessels = self.formations.n_vessels
        self.num_envs = num_formations * self.n_vessels
        self.single_observation_space = self.formations.single_agent_observation_space
        self.single_action_space = self.formations.single_agent_action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_names = self.formations.observation_names
        self.termination_reasons = self.formations.termination_reasons

    def reset(
        self, seed: int | Sequence[int] | None = None, options: dict | None = None
    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """``seed`` seeds the formations as :meth:`FormationVectorEnv.reset` does (an int
        s gives formation f the seed s + f; a sequence has one seed per formation)."""
        obs, infos = self.formations.reset(seed=seed, options=options)
        self._np_random = self.formations.np_random
        self._np_random_seed = self.formations.np_random_seed
        return self._flat(obs), self._per_vessel(infos)

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """``actions`` (num_envs, 2) in sub-env order; returns per-sub-env arrays."""
        actions = np.asarray(actions)
        if actions.shape != self.action_space.shape:
            raise ValueError(
                f"actions must have shape {self.action_space.shape}, got {actions.shape}"
            )
        batch = actions.reshape(-1, self.n_vessels, 2)
        obs, rewards, terminated, truncated, infos = self.formations.step(batch)
        n = self.n_vessels
        return (
            self._flat(obs),
            rewards.reshape(-1),
            np.repeat(terminated, n),
            np.repeat(truncated, n),
            self._per_vessel(infos),
        )

    def close_extras(self, **kwargs: Any) -> None:
        formations = getattr(self, "formations", None)  # None: the constructor refused
        if formations is not None:
            formations.close()

    # ------------------------------------------------------------------ helpers
    def _flat(self, batched: np.ndarray) -> np.ndarray:
        return batched.reshape(self.num_envs, *batched.shape[2:])

    def _per_vessel(self, infos: dict[str, Any]) -> dict[str, Any]:
        """Formation-level info arrays, (B, ...) or (B, N, ...), as (B N, ...) rows."""
        b, n = self.formations.num_envs, self.n_vessels
        out: dict[str, Any] = {}
        for key, value in infos.items():
            if isinstance(value, dict):  # final_info
                out[key] = self._per_vessel(value)
            elif value.dtype == object:  # final_obs: each ended formation's (n, obs_dim)
                rows = np.full(b * n, None, dtype=object)
                for f, last in enumerate(value):
                    if last is not None:
                        for i in range(n):
                            rows[f * n + i] = last[i]
                out[key] = rows
            elif value.shape[:2] == (b, n):
                out[key] = value.reshape(b * n, *value.shape[2:])
            else:  # one entry per formation: repeated for its vessels
                out[key] = np.repeat(value, n, axis=0)
        return out

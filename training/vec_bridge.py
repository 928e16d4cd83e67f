"""Parameter sharing for stable-baselines3: every vessel of every env is one SB3 env.

:class:`SharedPolicyVecEnv` presents a :class:`~usv_envs.FormationVectorEnv` of B envs with N
vessels as an SB3 ``VecEnv`` of B x N single-vessel envs (row b * N + i is vessel i of env b),
so one policy acts for all vessels. When a formation episode ends, all N rows of that env are
``done`` together, each with its own ``terminal_observation``; SB3's ``VecMonitor`` then keeps
per-vessel episode returns and lengths.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices

from usv_envs.envs.vector import FormationVectorEnv
from usv_envs.terms.features import TERMINATION_REASONS


class SharedPolicyVecEnv(VecEnv):
    """An SB3 VecEnv over the vessels of a FormationVectorEnv.

    Args:
        num_envs: formation envs B (SB3 sees B x n_vessels envs).
        seed: base seed; formation env b is seeded ``seed + b`` at the first reset. SB3's
            ``VecEnv.seed(s)`` overrides it for the next reset.
        **env_kwargs: formation env keyword arguments.
    """

    def __init__(self, num_envs: int, seed: int | None = None, **env_kwargs: Any) -> None:
        self.venv = FormationVectorEnv(num_envs, **env_kwargs)
        self.n_formations = num_envs
        self.n_vessels = self.venv.n_vessels
        self.render_mode = None
        self._base_seed = seed
        self._actions: np.ndarray | None = None
        self._returns = np.zeros(num_envs * self.n_vessels)
        super().__init__(
            num_envs * self.n_vessels,
            self.venv.single_agent_observation_space,
            self.venv.single_agent_action_space,
        )

    # ------------------------------------------------------------------ VecEnv API
    def reset(self) -> np.ndarray:
        seed = self._seeds[0] if self._seeds[0] is not None else self._base_seed
        self._base_seed = None  # later resets continue each sub-env's generator
        obs, _ = self.venv.reset(seed=seed)
        self._reset_seeds()
        self._reset_options()
        return obs.reshape(self.num_envs, -1)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions).reshape(self.n_formations, self.n_vessels, 2)

    def step_wait(self):
        assert self._actions is not None, "step_async first"
        # SB3 reads only what the done rows below carry: skip the per-step diagnostics.
        obs, rewards, terminated, truncated, info = self.venv.step(self._actions, diagnostics=False)
        n = self.n_vessels
        flat_obs = obs.reshape(self.num_envs, -1)
        done_env = terminated | truncated
        dones = np.repeat(done_env, n)
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for b in np.flatnonzero(done_env):
            final = info["final_info"]
            reason = TERMINATION_REASONS[int(final["termination_reason"][b])]
            for i in range(n):
                row = infos[b * n + i]
                row["terminal_observation"] = info["final_obs"][b][i]
                row["TimeLimit.truncated"] = bool(truncated[b])
                row["termination_reason"] = reason
                row["formation_error"] = float(final["formation_error"][b, i])
        return flat_obs, rewards.reshape(-1).astype(np.float32), dones, infos

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        value = getattr(self.venv, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        setattr(self.venv, attr_name, value)

    def env_method(
        self, method_name: str, *args, indices: VecEnvIndices = None, **kwargs
    ) -> list[Any]:
        result = getattr(self.venv, method_name)(*args, **kwargs)
        return [result for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None for _ in range(self.num_envs)]

"""The formation env as an RLlib ``MultiAgentEnv`` for MAPPO-style training.

Each agent observes its own observation followed by the global state
(``FormationParallelEnv.state()``): the policy reads the first ``obs_dim`` entries only
(decentralised execution), the value function the state (centralised critic); see
``training.rllib_module``. Rewards are divided by a running standard deviation of the
discounted return, as SB3's ``VecNormalize(norm_reward=True)`` does for the SB3 runs.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from ray.rllib.env.multi_agent_env import MultiAgentEnv

from usv_envs import FormationParallelEnv

REWARD_CLIP = 10.0  # normalised rewards are clipped to [-10, 10], as VecNormalize's


class ReturnScale:
    """Running variance of the discounted return per agent (Chan's parallel update)."""

    def __init__(self, n: int, gamma: float) -> None:
        self.gamma = gamma
        self.returns = np.zeros(n)
        self.mean, self.var, self.count = 0.0, 1.0, 1e-4

    def __call__(self, rewards: np.ndarray) -> np.ndarray:
        self.returns = self.returns * self.gamma + rewards
        batch_mean, batch_var, n = self.returns.mean(), self.returns.var(), self.returns.size
        delta, total = batch_mean - self.mean, self.count + n
        m2 = self.var * self.count + batch_var * n + delta**2 * self.count * n / total
        self.mean, self.var, self.count = self.mean + delta * n / total, m2 / total, total
        return np.clip(rewards / np.sqrt(self.var + 1e-8), -REWARD_CLIP, REWARD_CLIP)

    def episode_end(self) -> None:
        self.returns[:] = 0.0


class FormationMultiAgentEnv(MultiAgentEnv):
    """``config``: the formation env's keyword arguments, plus ``gamma`` (for the reward
    scale, default 0.99) and ``normalize_reward`` (default True)."""

    def __init__(self, config: dict[str, Any] | None = None) -> None:
        super().__init__()
        config = dict(config or {})
        gamma = float(config.pop("gamma", 0.99))
        normalize = bool(config.pop("normalize_reward", True))
        self.env = FormationParallelEnv(diagnostics=False, **config)
        self.possible_agents = list(self.env.possible_agents)
        self.agents = list(self.possible_agents)
        self.obs_dim = self.env.features.obs_dim
        size = self.obs_dim + self.env.state_space.shape[0]
        box = spaces.Box(-10.0, 10.0, (size,), np.float32)
        self.observation_spaces = {a: box for a in self.possible_agents}
        self.action_spaces = {a: self.env.action_space(a) for a in self.possible_agents}
        self._scale = ReturnScale(len(self.possible_agents), gamma) if normalize else None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, _ = self.env.reset(seed=seed, options=options)
        self.agents = list(self.possible_agents)
        if self._scale is not None:
            self._scale.episode_end()
        return self._joined(obs), {}

    def step(self, actions: dict[str, np.ndarray]):
        obs, rewards, terms, truncs, _ = self.env.step(actions)
        values = np.array([rewards[a] for a in self.possible_agents])
        if self._scale is not None:
            values = self._scale(values)
        rewards = dict(zip(self.possible_agents, values.tolist(), strict=True))
        terminated, truncated = any(terms.values()), any(truncs.values())
        if terminated or truncated:
            self.agents = []
        return (
            self._joined(obs),
            rewards,
            {**terms, "__all__": terminated},
            {**truncs, "__all__": truncated},
            {},
        )

    def _joined(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        state = self.env.state()
        return {a: np.concatenate([obs[a], state]) for a in self.possible_agents}

"""MAPPO for RLlib: a shared actor on each vessel's own observation and a centralised
critic on the global state (the two parts of ``FormationMultiAgentEnv``'s observation)."""

from __future__ import annotations

from typing import Any

import torch
from ray.rllib.core.columns import Columns
from ray.rllib.core.rl_module.apis.value_function_api import ValueFunctionAPI
from ray.rllib.core.rl_module.torch import TorchRLModule
from torch import nn

from training.policy_net import mlp


class CentralCriticModule(TorchRLModule, ValueFunctionAPI):
    """``model_config``: ``obs_dim`` (the local part of the observation), ``hidden`` (layer
    sizes of both networks) and ``log_std_init`` (the Gaussian's starting log std)."""

    def setup(self) -> None:
        cfg = self.model_config
        self.obs_dim = int(cfg["obs_dim"])
        hidden = list(cfg["hidden"])
        act_dim = self.action_space.shape[0]
        state_dim = self.observation_space.shape[0] - self.obs_dim
        self.actor = mlp([self.obs_dim, *hidden, act_dim])
        self.log_std = nn.Parameter(torch.full((act_dim,), float(cfg["log_std_init"])))
        self.critic = mlp([state_dim, *hidden, 1])

    def _forward(self, batch: dict[str, Any], **kwargs: Any) -> dict[str, Any]:
        mean = self.actor(batch[Columns.OBS][..., : self.obs_dim])
        log_std = self.log_std.expand_as(mean)
        return {Columns.ACTION_DIST_INPUTS: torch.cat([mean, log_std], dim=-1)}

    def compute_values(self, batch: dict[str, Any], embeddings: Any = None) -> torch.Tensor:
        return self.critic(batch[Columns.OBS][..., self.obs_dim :]).squeeze(-1)

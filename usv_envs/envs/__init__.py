"""Environments: the PettingZoo formation env and its Gymnasium single-agent views."""

from usv_envs.envs.config import ConfigError, EnvConfig
from usv_envs.envs.formation import FormationParallelEnv
from usv_envs.envs.gym_envs import USVFormationEnv, USVPathFollowingEnv

__all__ = [
    "ConfigError",
    "EnvConfig",
    "FormationParallelEnv",
    "USVFormationEnv",
    "USVPathFollowingEnv",
]

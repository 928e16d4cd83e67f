"""Gymnasium registration, idempotent: ``import usv_envs`` makes the ids available."""

from __future__ import annotations

import gymnasium

ENV_IDS = {
    "USVPathFollowing-v0": "usv_envs.envs.gym_envs:USVPathFollowingEnv",
    "USVFormation-v0": "usv_envs.envs.gym_envs:USVFormationEnv",
}


def register_envs() -> None:
    for env_id, entry_point in ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=entry_point)

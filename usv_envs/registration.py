"""Gymnasium registration, idempotent: ``import usv_envs`` makes the ids available.

Each env is registered in the ``usv_envs`` namespace (``usv_envs/USVPathFollowing-v0``, the
form rl-zoo3 and ``gymnasium.make`` with ``--gym-packages usv_envs`` expect) and under its
bare name, so ``gymnasium.make("usv_envs:USVPathFollowing-v0")`` keeps working.
``max_episode_steps`` is the longest default episode (the paper scenario in full mode:
500 s of 0.1 s steps); the env truncates shorter configurations itself. A configuration with
longer episodes passes ``max_episode_steps`` to ``gymnasium.make`` as well.
"""

from __future__ import annotations

import gymnasium

NAMESPACE = "usv_envs"
MAX_EPISODE_STEPS = 5000
ENV_IDS = {
    "USVPathFollowing-v0": "usv_envs.envs.gym_envs:USVPathFollowingEnv",
    "USVFormation-v0": "usv_envs.envs.gym_envs:USVFormationEnv",
}


def register_envs() -> None:
    for name, entry_point in ENV_IDS.items():
        for env_id in (f"{NAMESPACE}/{name}", name):
            if env_id not in gymnasium.registry:
                gymnasium.register(
                    id=env_id, entry_point=entry_point, max_episode_steps=MAX_EPISODE_STEPS
                )

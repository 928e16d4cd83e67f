"""``usv_formation_v0``: the PettingZoo formation env (see ``FormationParallelEnv``).

from usv_envs import formation_v0
env = formation_v0.parallel_env(n_vessels=3, action_mode="residual")
aec = formation_v0.env()  # AEC view through PettingZoo's conversion
"""

from __future__ import annotations

from typing import Any

from pettingzoo.utils.conversions import parallel_to_aec

from usv_envs.envs.formation import FormationParallelEnv

raw_env = FormationParallelEnv


def parallel_env(**kwargs: Any) -> FormationParallelEnv:
    """The parallel env; keyword arguments as documented on ``FormationParallelEnv``."""
    return FormationParallelEnv(**kwargs)


def env(**kwargs: Any):
    """The AEC env (PettingZoo's ``parallel_to_aec`` over the parallel env)."""
    return parallel_to_aec(FormationParallelEnv(**kwargs))


__all__ = ["env", "parallel_env", "raw_env"]

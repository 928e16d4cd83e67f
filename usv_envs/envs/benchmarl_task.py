"""The formation env as a BenchMARL task (``[benchmarl]`` extra).

    from benchmarl.algorithms import MappoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models import MlpConfig
    from usv_envs.envs.benchmarl_task import formation_task

    Experiment(
        task=formation_task(action_mode="residual", scenario="random"),
        algorithm_config=MappoConfig.get_from_yaml(),
        model_config=MlpConfig.get_from_yaml(),
        critic_model_config=MlpConfig.get_from_yaml(),
        seed=0,
        config=ExperimentConfig.get_from_yaml(),
    ).run()

Every vessel is an agent of the one group ``"agents"``; the global ``state`` (all
observations and the episode's time fraction) feeds centralised critics (MAPPO, MASAC).
Each BenchMARL worker steps its envs in one batched call (:mod:`usv_envs.envs.torchrl_env`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

try:
    from benchmarl.environments.common import TaskClass
except ImportError as error:  # pragma: no cover - depends on the installed extras
    raise ImportError(
        'usv_envs.envs.benchmarl_task needs BenchMARL: pip install "usv-envs[benchmarl]"'
    ) from error
from torchrl.data import Composite
from torchrl.envs import EnvBase

from usv_envs.envs.torchrl_env import GROUP, FormationTorchRLEnv
from usv_envs.envs.vector import FormationVectorEnv


class FormationTask(TaskClass):
    """A BenchMARL task whose config is the formation env's keyword arguments."""

    def get_env_fun(
        self, num_envs: int, continuous_actions: bool, seed: int | None, device: Any
    ) -> Callable[[], EnvBase]:
        if not continuous_actions:
            raise ValueError("the formation env has continuous actions only")
        config = dict(self.config)

        def make() -> EnvBase:
            env = FormationTorchRLEnv(num_envs, device=device, **config)
            if seed is not None:
                env.set_seed(seed)
            return env

        return make

    def supports_continuous_actions(self) -> bool:
        return True

    def supports_discrete_actions(self) -> bool:
        return False

    def has_render(self, env: EnvBase) -> bool:
        return False

    def max_steps(self, env: EnvBase) -> int:
        return env.vector_env.max_cycles

    def group_map(self, env: EnvBase) -> dict[str, list[str]]:
        return {GROUP: [f"usv_{i}" for i in range(env.n_vessels)]}

    def observation_spec(self, env: EnvBase) -> Composite:
        spec = env.full_observation_spec_unbatched.clone()
        del spec["state"]
        return spec

    def state_spec(self, env: EnvBase) -> Composite:
        return Composite({"state": env.full_observation_spec_unbatched["state"].clone()})

    def info_spec(self, env: EnvBase) -> None:
        return None

    def action_mask_spec(self, env: EnvBase) -> None:
        return None

    def action_spec(self, env: EnvBase) -> Composite:
        return env.full_action_spec_unbatched

    @staticmethod
    def env_name() -> str:
        return "usv_envs"


def formation_task(name: str = "formation", **kwargs: Any) -> FormationTask:
    """A :class:`FormationTask` with the formation env's keyword arguments (checked now:
    a bad one raises ``ConfigError`` here, not in BenchMARL's workers)."""
    FormationVectorEnv.config_of(kwargs)
    return FormationTask(name, kwargs)

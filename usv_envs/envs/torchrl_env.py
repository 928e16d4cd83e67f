"""FormationTorchRLEnv: the vector env as a batched TorchRL ``EnvBase`` (``[torchrl]`` extra).

One agent group, ``"agents"``, holds every vessel: per env and vessel an ``observation``
(obs_dim,) float32, an ``action`` (2,) in [-1, 1] and a ``reward`` (1,). The root holds the
global ``state`` (all observations and the episode's time fraction, as
``FormationParallelEnv.state()``) for centralised critics, and ``done``, ``terminated`` and
``truncated`` (1,) per env. Every step is one call of the vector env over all envs; tensors
share memory with its numpy outputs on the CPU.

Sub-envs that end are reset by the vector env in the same call (its seeded generators carry
on, as in ``FormationVectorEnv``); the ``"next"`` entry holds their last observation, and
TorchRL's partial reset (``"_reset"``) then hands out the observation of the new episode.
"""

from __future__ import annotations

from typing import Any

import numpy as np

try:
    import torch
    from tensordict import TensorDict, TensorDictBase
    from torchrl.data import Bounded, Categorical, Composite, Unbounded
    from torchrl.envs import EnvBase
except ImportError as error:  # pragma: no cover - depends on the installed extras
    raise ImportError(
        'usv_envs.envs.torchrl_env needs TorchRL: pip install "usv-envs[torchrl]"'
    ) from error

from usv_envs.envs.vector import FormationVectorEnv
from usv_envs.terms.features import OBS_LIMIT

GROUP = "agents"


class FormationTorchRLEnv(EnvBase):
    """``num_envs`` formation envs as one TorchRL env of batch size ``(num_envs,)``.

    Args:
        num_envs: sub-envs (formations) stepped together.
        device: where the returned tensors live (the simulation runs on the CPU).
        **kwargs: the formation env's keyword arguments (``formation_v0.parallel_env``).

    ``set_seed(s)`` (or ``reset`` after it) seeds sub-env i with ``s + i``: sub-env i then
    follows ``formation_v0.parallel_env(**kwargs)`` reset with seed ``s + i``.
    """

    batch_locked = True

    def __init__(self, num_envs: int, device: str | torch.device = "cpu", **kwargs: Any) -> None:
        kwargs.setdefault("diagnostics", False)  # the tensors carry no per-step diagnostics
        self.vector_env = FormationVectorEnv(num_envs, **kwargs)
        super().__init__(device=device, batch_size=torch.Size([num_envs]))
        venv = self.vector_env
        self.n_vessels = venv.n_vessels
        self.observation_names = venv.observation_names
        self._max_cycles = venv.max_cycles
        self._cycles = np.zeros(num_envs, dtype=np.int64)
        self._seed: int | None = None
        self._next_obs: np.ndarray | None = None  # observations of the episodes now running
        self._reset_pending = np.zeros(num_envs, dtype=bool)  # reset already, by the vector env
        self._make_specs(num_envs, venv.n_vessels, venv.obs_dim)

    def _make_specs(self, b: int, n: int, obs_dim: int) -> None:
        device = self.device
        agents = (b, n)
        self.full_observation_spec = Composite(
            {
                GROUP: Composite(
                    {"observation": _box(OBS_LIMIT, (*agents, obs_dim), device)},
                    shape=agents,
                ),
                "state": _box(OBS_LIMIT, (b, n * obs_dim + 1), device),
            },
            shape=(b,),
            device=device,
        )
        self.full_action_spec = Composite(
            {
                GROUP: Composite(
                    {"action": _box(1.0, (*agents, 2), device)},
                    shape=agents,
                )
            },
            shape=(b,),
            device=device,
        )
        self.full_reward_spec = Composite(
            {
                GROUP: Composite(
                    {"reward": Unbounded(shape=(*agents, 1), device=device)}, shape=agents
                )
            },
            shape=(b,),
            device=device,
        )
        flag = Categorical(2, shape=(b, 1), device=device, dtype=torch.bool)
        self.full_done_spec = Composite(
            {"done": flag.clone(), "terminated": flag.clone(), "truncated": flag.clone()},
            shape=(b,),
            device=device,
        )

    # ------------------------------------------------------------------ EnvBase
    def _set_seed(self, seed: int | None) -> None:
        self._seed = seed

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs: Any) -> TensorDictBase:
        mask = None if tensordict is None else tensordict.get("_reset", None)
        venv = self.vector_env
        if self._next_obs is None or self._seed is not None:  # a seeded (or first) start
            self._next_obs, _ = venv.reset(seed=self._seed)
            self._seed = None
            self._cycles[:] = 0
            self._reset_pending[:] = False
        else:
            envs = np.ones(self.batch_size[0], bool) if mask is None else mask.reshape(-1).numpy()
            fresh = envs & ~self._reset_pending  # running episodes the caller ends
            if fresh.any():
                self._next_obs = venv.reset_envs(np.flatnonzero(fresh))
            self._cycles[envs] = 0
            self._reset_pending[envs] = False
        no = np.zeros((self.batch_size[0], 1), dtype=bool)
        return self._output(self._next_obs, None, no, no)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get((GROUP, "action"))
        actions = action.detach().cpu().numpy()
        obs, rewards, terminated, truncated, infos = self.vector_env.step(actions)
        self._cycles += 1
        # Every sub-env has moved on: one reset (by the vector env) when it ended before
        # this step is past, and a reset() now restarts it.
        self._reset_pending[:] = False
        done = terminated | truncated
        last_obs = obs
        if done.any():
            last_obs = obs.copy()
            for b in np.flatnonzero(done).tolist():
                last_obs[b] = infos["final_obs"][b]
            self._reset_pending |= done
        self._next_obs = obs
        out = self._output(last_obs, rewards, terminated[:, None], truncated[:, None])
        self._cycles[done] = 0
        return out

    # ------------------------------------------------------------------ helpers
    def _output(
        self,
        obs: np.ndarray,
        rewards: np.ndarray | None,
        terminated: np.ndarray,
        truncated: np.ndarray,
    ) -> TensorDictBase:
        b = self.batch_size[0]
        frac = np.minimum(self._cycles / self._max_cycles, 1.0).astype(np.float32)
        state = np.concatenate([obs.reshape(b, -1), frac[:, None]], axis=1)
        group = {"observation": torch.from_numpy(obs)}
        if rewards is not None:
            group["reward"] = torch.from_numpy(rewards.astype(np.float32)[..., None])
        done = terminated | truncated
        source = {
            GROUP: TensorDict(group, batch_size=(b, self.n_vessels)),
            "state": torch.from_numpy(state),
            "done": torch.from_numpy(done),
            "terminated": torch.from_numpy(terminated),
            "truncated": torch.from_numpy(truncated),
        }
        return TensorDict(source, batch_size=self.batch_size).to(self.device)


def _box(limit: float, shape: tuple[int, ...], device: torch.device) -> Bounded:
    """float32 values in [-limit, limit]."""
    return Bounded(-limit, limit, shape=shape, device=device, dtype=torch.float32)

"""The actor network of the RLlib runs, in plain torch: built the same way when training
(``training.rllib_module``) and when evaluating a run's ``policy.pt`` without Ray."""

from __future__ import annotations

import itertools
from pathlib import Path as FsPath
from typing import Any

import torch
from torch import nn


def mlp(sizes: list[int]) -> nn.Sequential:
    """Linear layers of ``sizes`` with tanh between them (none after the last)."""
    layers: list[nn.Module] = []
    for k, (a, b) in enumerate(itertools.pairwise(sizes)):
        layers.append(nn.Linear(a, b))
        if k < len(sizes) - 2:
            layers.append(nn.Tanh())
    return nn.Sequential(*layers)


def save_actor(path: FsPath, actor: nn.Sequential, obs_dim: int, hidden: list[int]) -> None:
    """``policy.pt``: the actor's weights and the sizes that rebuild it."""
    from training.run_files import write_atomically

    state = {k: v.detach().cpu() for k, v in actor.state_dict().items()}
    data = {"obs_dim": obs_dim, "hidden": list(hidden), "actor": state}
    write_atomically(path, lambda tmp: torch.save(data, tmp))


def load_actor(path: FsPath) -> tuple[nn.Sequential, dict[str, Any]]:
    """The actor of a ``policy.pt`` (in eval mode) and its sizes."""
    data = torch.load(path, map_location="cpu", weights_only=True)
    act_dim = data["actor"][f"{2 * len(data['hidden'])}.bias"].shape[0]
    actor = mlp([data["obs_dim"], *data["hidden"], act_dim])
    actor.load_state_dict(data["actor"])
    return actor.eval(), data

"""Learned policies for ``usv-envs evaluate``: SB3 and RLlib runs and their checkpoints.

``--policy`` accepts:

- ``pretrained:NAME``: ``training/pretrained/NAME``;
- an SB3 run directory (``model.zip``, ``vecnormalize.pkl``, ``config.yaml``) or its
  ``model.zip``, or a checkpoint ``RUN/checkpoints/model_N_steps.zip`` (with its
  ``model_vecnormalize_N_steps.pkl``);
- an RLlib run directory (``policy.pt``, ``config.yaml``) or a checkpoint
  ``RUN/checkpoints/iter_K`` (its ``policy.pt``).

Actions are deterministic: SB3's ``predict(deterministic=True)``, the Gaussian's mean for
RLlib runs.
"""

from __future__ import annotations

import pickle
import re
from dataclasses import dataclass
from pathlib import Path as FsPath
from typing import Any

import numpy as np

from training.configs_io import load_run_config

PRETRAINED_DIR = FsPath(__file__).parent / "pretrained"
SB3_CHECKPOINT = re.compile(r"(?P<prefix>.+)_(?P<steps>\d+)_steps\.zip")


@dataclass(frozen=True)
class PolicyFiles:
    """Where a learned policy's files are."""

    name: str
    config: FsPath  # the run's config.yaml
    model: FsPath  # model.zip (SB3) or policy.pt (RLlib)
    stats: FsPath | None  # SB3's VecNormalize statistics, if any


def policy_files(spec: str) -> PolicyFiles:
    if spec.startswith("pretrained:"):
        name = spec.split(":", 1)[1]
        path = PRETRAINED_DIR / name
        if not (path / "model.zip").is_file():
            available = sorted(p.name for p in PRETRAINED_DIR.glob("*/model.zip"))
            raise FileNotFoundError(f"no pretrained model {name!r}; available: {available}")
        return PolicyFiles(
            spec, path / "config.yaml", path / "model.zip", path / "vecnormalize.pkl"
        )
    path = FsPath(spec)
    if not path.exists():
        raise FileNotFoundError(f"{path} does not exist (expected a run directory or checkpoint)")
    if path.is_dir():
        for model in ("model.zip", "policy.pt"):
            if (path / model).is_file():
                return _files(path / model)
        raise FileNotFoundError(f"no model.zip or policy.pt in {path}")
    if path.is_file() and path.suffix in (".zip", ".pt"):
        return _files(path)
    raise FileNotFoundError(f"{path}: expected a run directory, a checkpoint or a model file")


def _files(model: FsPath) -> PolicyFiles:
    """The files of a run's ``model`` (in the run directory or two levels below it, as
    checkpoints are)."""
    where = model.parent
    runs = [where, where.parent, where.parent.parent]
    run = next((d for d in runs if (d / "config.yaml").is_file()), None)
    if run is None:
        raise FileNotFoundError(f"no config.yaml in {where} or the two directories above it")
    stats = where / "vecnormalize.pkl"
    checkpoint = SB3_CHECKPOINT.fullmatch(model.name)
    if (
        checkpoint
    ):  # SB3's CheckpointCallback names: model_N_steps.zip, model_vecnormalize_N_steps.pkl
        stats = where / f"{checkpoint['prefix']}_vecnormalize_{checkpoint['steps']}_steps.pkl"
    name = run.name if run == where else f"{run.name}/{model.relative_to(run).with_suffix('')}"
    return PolicyFiles(name, run / "config.yaml", model, stats if stats.is_file() else None)


def learned_policy(spec: str) -> tuple[str, dict[str, Any], Any]:
    """(name, env keyword arguments, act(env, obs) -> actions) of a learned policy."""
    files = policy_files(spec)
    cfg = load_run_config(files.config, None)
    env_kwargs = {k: v for k, v in cfg["env"].items() if k != "scenario"}
    act = _torch_actor(files) if files.model.suffix == ".pt" else _sb3_actor(files, cfg)
    return files.name, env_kwargs, act


def _sb3_actor(files: PolicyFiles, cfg: dict[str, Any]):
    from stable_baselines3 import PPO, SAC

    model = {"ppo": PPO, "sac": SAC}[cfg["algo"]].load(files.model, device="cpu")
    obs_rms = None
    if files.stats is not None:
        with open(files.stats, "rb") as fh:
            vn = pickle.load(fh)
        obs_rms = (vn.obs_rms, vn.epsilon, vn.clip_obs) if vn.norm_obs else None
    expected = model.observation_space.shape

    def act(env, obs):
        x = np.stack([obs[a] for a in env.agents]).astype(np.float64)
        if x.shape[1:] != expected:
            raise ValueError(
                f"model expects observations of shape {expected}, env gives {x.shape[1:]}"
            )
        if obs_rms is not None:
            rms, eps, clip = obs_rms
            x = np.clip((x - rms.mean) / np.sqrt(rms.var + eps), -clip, clip)
        actions, _ = model.predict(x.astype(np.float32), deterministic=True)
        return {a: actions[i] for i, a in enumerate(env.agents)}

    return act


def _torch_actor(files: PolicyFiles):
    import torch

    from training.policy_net import load_actor

    actor, sizes = load_actor(files.model)

    def act(env, obs):
        x = np.stack([obs[a] for a in env.agents]).astype(np.float32)
        if x.shape[1] != sizes["obs_dim"]:
            raise ValueError(
                f"policy expects observations of size {sizes['obs_dim']}, env gives {x.shape[1]}"
            )
        with torch.no_grad():
            actions = actor(torch.from_numpy(x)).numpy()
        return {a: actions[i] for i, a in enumerate(env.agents)}

    return act

"""Throughput of the TorchRL env against the raw vector env, and of BenchMARL's MAPPO.

``python -m benchmarks.bench_frameworks [--envs 1024] [--frames 60000]`` (the ``[benchmarl]``
extra). Prints JSON:

- ``torchrl``: vessel-steps/s of ``FormationVectorEnv.step(diagnostics=False)`` and of
  ``FormationTorchRLEnv.step_and_maybe_reset`` (what TorchRL's collectors call), at the same
  settings, in alternating blocks; the best block of each and their ratio;
- ``benchmarl_mappo``: vessel-steps/s of a MAPPO run (collection and training, 4 formation
  envs per batch of 6000 frames, BenchMARL's default MAPPO and MLP configs otherwise).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from typing import Any

import numpy as np

KWARGS = {"action_mode": "residual", "scenario": "random", "max_cycles": 1000}


def _rate(step, calls: int) -> float:
    start = time.perf_counter()
    for _ in range(calls):
        step()
    return calls / (time.perf_counter() - start)


def bench_torchrl(num_envs: int, blocks: int = 6, calls: int = 40) -> dict[str, Any]:
    import torch

    from usv_envs import FormationVectorEnv
    from usv_envs.envs.torchrl_env import FormationTorchRLEnv

    torch.set_num_threads(1)
    actions = np.random.default_rng(0).uniform(-0.2, 0.2, (num_envs, 3, 2)).astype(np.float32)
    raw = FormationVectorEnv(num_envs, diagnostics=False, **KWARGS)
    raw.reset(seed=0)
    env = FormationTorchRLEnv(num_envs, **KWARGS)
    env.set_seed(0)
    state = {"td": env.reset()}

    def torchrl_step() -> None:
        state["td"].set(("agents", "action"), torch.from_numpy(actions))
        _, state["td"] = env.step_and_maybe_reset(state["td"])

    best_raw = best_torchrl = 0.0
    for _ in range(blocks):  # alternating: both see the same load
        best_raw = max(best_raw, _rate(lambda: raw.step(actions, diagnostics=False), calls))
        best_torchrl = max(best_torchrl, _rate(torchrl_step, calls))
    vessels = num_envs * 3
    return {
        "num_envs": num_envs,
        "vector_env_vessel_steps_per_s": round(best_raw * vessels),
        "torchrl_env_vessel_steps_per_s": round(best_torchrl * vessels),
        "ratio": round(best_torchrl / best_raw, 3),
    }


def bench_benchmarl_mappo(frames: int) -> dict[str, Any]:
    import torch
    from benchmarl.algorithms import MappoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models import MlpConfig

    from usv_envs.envs.benchmarl_task import formation_task

    torch.set_num_threads(1)
    config = ExperimentConfig.get_from_yaml()
    config.max_n_frames = frames
    config.on_policy_n_envs_per_worker = 4
    config.evaluation = False
    config.render = False
    config.loggers = []
    with tempfile.TemporaryDirectory() as folder:
        config.save_folder = folder
        experiment = Experiment(
            task=formation_task(**KWARGS),
            algorithm_config=MappoConfig.get_from_yaml(),
            model_config=MlpConfig.get_from_yaml(),
            critic_model_config=MlpConfig.get_from_yaml(),
            seed=0,
            config=config,
        )
        start = time.perf_counter()
        experiment.run()
        wall = time.perf_counter() - start
    return {
        "frames": experiment.total_frames,
        "wall_time_s": round(wall, 1),
        "vessel_steps_per_s": round(experiment.total_frames * 3 / wall),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", type=int, default=1024)
    parser.add_argument("--frames", type=int, default=60_000, help="MAPPO env steps")
    args = parser.parse_args()
    result = {"torchrl": bench_torchrl(args.envs)}
    try:
        import benchmarl  # noqa: F401
    except ImportError:
        result["benchmarl_mappo"] = None
    else:
        result["benchmarl_mappo"] = bench_benchmarl_mappo(args.frames)
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()

"""RLlib sample throughput of the formation env with 0, 1, 2, ... env runners.

``python -m benchmarks.bench_rllib [--runners 0,1,2] [--iterations 4]``: for each runner count
it builds the MAPPO algorithm of ``usv-envs train --framework rllib`` (PPO config [residual])
on a local Ray, trains a few iterations, and reports vessel-steps sampled per second of
sampling time (RLlib's ``env_runner_sampling_timer``) and per second of wall time (sampling
and learning), best iteration after the first. Prints JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path as FsPath
from typing import Any

from training.configs_io import load_run_config


def measure(runners: int, iterations: int) -> dict[str, Any]:
    from training.rllib_train import POLICY, _build

    cfg = load_run_config(FsPath(__file__).parent / "configs" / "ppo.yaml", "residual")
    cfg["seed"] = 0
    args = argparse.Namespace(num_env_runners=runners)
    algo = _build(cfg, args)
    sampled, wall = [], []
    before = 0
    for _ in range(iterations):
        start = time.perf_counter()
        result = algo.train()
        wall_s = time.perf_counter() - start
        steps = int(result["env_runners"]["num_module_steps_sampled_lifetime"][POLICY])
        new, before = steps - before, steps
        sampled.append(new / result["timers"]["env_runner_sampling_timer"])
        wall.append(new / wall_s)
    algo.stop()
    return {
        "env_runners": runners,
        "vessel_steps_per_iteration": new,
        "sample_vessel_steps_per_s": round(max(sampled[1:] or sampled)),
        "train_vessel_steps_per_s": round(max(wall[1:] or wall)),
    }


def main() -> None:
    import ray

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runners", default="0,1,2")
    parser.add_argument("--iterations", type=int, default=4)
    args = parser.parse_args()
    ray.init(num_cpus=os.cpu_count(), include_dashboard=False, log_to_driver=False)
    try:
        rows = [measure(int(r), args.iterations) for r in args.runners.split(",")]
    finally:
        ray.shutdown()
    print(json.dumps({"cpus": os.cpu_count(), "rows": rows}, indent=2))


if __name__ == "__main__":
    main()

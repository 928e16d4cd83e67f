"""``usv-envs soak``: random full-mode actions on rough random scenarios, checked for NaN/inf.

Steps a FormationVectorEnv with uniform random actions in [-1, 1] and a scaled-up sea, and
fails (exit 1) if any observation or reward is not finite or a termination has no reason.
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

from usv_envs.envs.vector import FormationVectorEnv
from usv_envs.terms.features import TERMINATION_REASONS


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--vessel-steps", type=int, default=10_000_000)
    parser.add_argument("--num-envs", type=int, default=256)
    parser.add_argument("--sea-scale", type=float, default=5.0)
    parser.add_argument("--seed", type=int, default=0)


def soak(
    vessel_steps: int, num_envs: int = 256, sea_scale: float = 5.0, seed: int = 0
) -> dict[str, Any]:
    """Run the soak; returns counts of steps, terminations by reason and non-finite values."""
    venv = FormationVectorEnv(num_envs, scenario="random", action_mode="full", sea_scale=sea_scale)
    obs, _ = venv.reset(seed=seed)
    rng = np.random.default_rng(seed)
    n_calls = max(1, vessel_steps // (num_envs * venv.n_vessels))
    reasons = dict.fromkeys(TERMINATION_REASONS[1:], 0)
    bad_obs = bad_rew = unexplained = 0
    truncations = 0
    start = time.perf_counter()
    for _ in range(n_calls):
        actions = rng.uniform(-1, 1, size=(num_envs, venv.n_vessels, 2))
        obs, rew, term, trunc, info = venv.step(actions)
        bad_obs += int(np.count_nonzero(~np.isfinite(obs)))
        bad_rew += int(np.count_nonzero(~np.isfinite(rew)))
        ended = term | trunc
        if ended.any():
            last = np.stack(list(info["final_obs"][ended]))
            bad_obs += int(np.count_nonzero(~np.isfinite(last)))
            codes = info["final_info"]["termination_reason"][term]
        else:
            codes = np.zeros(0, np.int64)
        unexplained += int(np.count_nonzero(codes == 0))
        for code in codes[codes > 0]:
            reasons[TERMINATION_REASONS[int(code)]] += 1
        truncations += int(trunc.sum())
    return {
        "vessel_steps": n_calls * num_envs * venv.n_vessels,
        "wall_time_s": round(time.perf_counter() - start, 1),
        "terminations": reasons,
        "truncations": truncations,
        "non_finite_observations": bad_obs,
        "non_finite_rewards": bad_rew,
        "terminations_without_reason": unexplained,
    }


def main(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    if args.vessel_steps < 1 or args.num_envs < 1:
        parser.error("--vessel-steps and --num-envs must be >= 1")
    if not (args.sea_scale >= 0 and np.isfinite(args.sea_scale)):
        parser.error("--sea-scale must be >= 0 and finite")
    result = soak(args.vessel_steps, args.num_envs, args.sea_scale, args.seed)
    for key, value in result.items():
        print(f"{key}: {value}")
    ok = (
        result["non_finite_observations"] == 0
        and result["non_finite_rewards"] == 0
        and result["terminations_without_reason"] == 0
    )
    print("soak passed" if ok else "soak FAILED")
    return 0 if ok else 1

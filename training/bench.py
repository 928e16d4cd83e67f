"""``usv-envs bench``: throughput of the envs, with same-run comparisons.

Every figure is measured in this run, on the host it runs on, with pre-drawn actions (sampling a
Gymnasium Box costs about 18 us, more than the env step we measure). Rates:

* ParallelEnv: env steps/s of one 3-vessel ``formation_v0.parallel_env`` (full, residual).
* FormationVectorEnv: vessel-steps/s (env steps x vessels; controller, observation, reward
  and auto-reset included) at several num_envs and n_vessels; and two lower bounds per
  vessel and physics step (the sea's normals, the bare plant's RK4) beside the budget the
  budget of 10 M vessel-steps/s leaves.
* The time to draw one ``rgb_array`` frame.
* MPE2 ``simple_spread_v3`` (parallel API) and Gymnasium ``Pendulum-v1``, when installed.
* The env's share of wall time in SB3 PPO training with the shipped residual config.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")
    parser.add_argument("--quick", action="store_true", help="shorter runs (noisier numbers)")
    parser.add_argument("--no-ppo", action="store_true", help="skip the SB3 PPO share measurement")


def _rate(step, n_calls: int, blocks: int = 12) -> float:
    """Calls per second of ``step(k)``: the best of ``blocks`` blocks of ``n_calls / 4``
    calls each. A shared host's speed can swing by tens of percent within seconds; the fastest
    of many short blocks is the rate least disturbed by other load."""
    per_block = max(1, n_calls // 4)
    best = 0.0
    for b in range(blocks):
        start = time.perf_counter()
        for k in range(b * per_block, (b + 1) * per_block):
            step(k)
        best = max(best, per_block / (time.perf_counter() - start))
    return best


def bench_parallel(mode: str, n_calls: int, diagnostics: bool = True) -> float:
    from usv_envs import formation_v0

    env = formation_v0.parallel_env(action_mode=mode, max_cycles=10**9, diagnostics=diagnostics)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = [
        {a: rng.uniform(-0.2, 0.2, 2).astype(np.float32) for a in env.possible_agents}
        for _ in range(64)
    ]
    env.step(actions[0])  # warm-up (compilation is cached on disk after the first run)
    return _rate(lambda k: env.step(actions[k & 63]), n_calls)


def bench_vector(num_envs: int, n_vessels: int, n_vessel_steps: int, num_threads: int = 1) -> float:
    from usv_envs import FormationVectorEnv

    venv = FormationVectorEnv(
        num_envs,
        n_vessels=n_vessels,
        action_mode="residual",
        scenario="random",
        num_threads=num_threads,
    )
    venv.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-0.2, 0.2, size=(8, num_envs, n_vessels, 2)).astype(np.float32)
    venv.step(actions[0])
    calls = max(3, n_vessel_steps // (num_envs * n_vessels))
    return _rate(lambda k: venv.step(actions[k & 7]), calls) * num_envs * n_vessels


VECTOR_TARGET = 10_000_000  # vessel-steps/s: the rate the floor rows are compared against


def best_time(fn: Callable[[], object], reps: int) -> float:
    """The shortest of ``reps`` timed calls of ``fn`` [s]."""
    times = []
    for _ in range(reps):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def bench_floor(reps: int = 7) -> dict[str, float]:
    """Lower bounds on the vector env's cost per vessel and physics step [ns], and the budget
    VECTOR_TARGET leaves.

    Two parts that every physics step must run, timed alone with the shipped kernels (best of
    ``reps``): drawing the sea's unit normals (12 per vessel and physics step: the exact
    half-step discretisation of docs/model.md#sea-disturbance) and the bare plant's RK4 step
    with the input held (no sea filter, observer, controller, path or features). The budget is
    what VECTOR_TARGET leaves on all of the host's cores in residual mode (default decimation).
    """
    from usv_envs.core.state import NOISE_WIDTH
    from usv_envs.envs.config import EnvConfig
    from usv_envs.model.dynamics import plant_rk4
    from usv_envs.model.sea import fill_standard_normal

    rng = np.random.default_rng(0)
    normals = np.empty(500_000)
    fill_standard_normal(rng, normals[:8])  # load the compiled kernel
    per_normal = best_time(lambda: fill_standard_normal(rng, normals), reps) / normals.size
    n_vessels, n_steps = 3072, 50
    eta = np.zeros((n_vessels, 3))
    nu = np.tile([8.0, 0.0, 0.0], (n_vessels, 1))  # [m/s, m/s, rad/s]
    tau = np.tile([3400.0, 500.0], (n_vessels, 1))  # steady thrust, a turn [N, N m]
    plant_rk4(eta, nu, tau, 0.05, 1)
    per_step = best_time(lambda: plant_rk4(eta, nu, tau, 0.05, n_steps), reps)
    per_step /= n_vessels * n_steps
    physics_steps = EnvConfig(action_mode="residual").steps_per_action
    return {
        "sea_normals": 1e9 * NOISE_WIDTH * per_normal,
        "plant_rk4": 1e9 * per_step,
        "budget_for_target": 1e9 * (os.cpu_count() or 1) / (VECTOR_TARGET * physics_steps),
    }


def bench_render(frames: int = 30, warm_steps: int = 400) -> float:
    """Median milliseconds per ``rgb_array`` frame of a 3-vessel env whose trail holds
    ``warm_steps`` steps (the frame is drawn after each step; the step is not timed)."""
    from usv_envs import formation_v0

    env = formation_v0.parallel_env(render_mode="rgb_array", max_cycles=10**9)
    env.reset(seed=0)
    zero = {a: np.zeros(2) for a in env.possible_agents}
    for _ in range(warm_steps):
        env.step(zero)
    env.render()
    times = []
    for _ in range(frames):
        env.step(zero)
        start = time.perf_counter()
        env.render()
        times.append(time.perf_counter() - start)
    env.close()
    return 1e3 * float(np.median(times))


def mpe_simple_spread() -> tuple[str, Any] | None:
    """(name, module) of MPE2's simple_spread: v3, or v4 (mpe2 >= 1.2
    renamed it); None without mpe2."""
    import importlib

    for name in ("simple_spread_v3", "simple_spread_v4"):
        try:
            return name, importlib.import_module(f"mpe2.{name}")
        except ImportError:
            continue
    return None


def bench_mpe(n_calls: int) -> float | None:
    found = mpe_simple_spread()
    if found is None:
        return None
    env = found[1].parallel_env(max_cycles=10**9)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = [{a: int(rng.integers(0, 5)) for a in env.possible_agents} for _ in range(64)]
    env.step(actions[0])
    return _rate(lambda k: env.step(actions[k & 63]), n_calls)


def bench_pendulum(n_calls: int) -> float | None:
    import gymnasium

    env = gymnasium.make("Pendulum-v1", max_episode_steps=10**9)
    env.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-2, 2, size=(64, 1)).astype(np.float32)
    return _rate(lambda k: env.step(actions[k & 63]), n_calls)


def bench_ppo_share(total_timesteps: int, num_threads: int = 1) -> dict[str, Any] | None:
    """Env share of wall time in SB3 PPO training with the shipped residual configuration.

    The run is what ``usv-envs train --algo ppo --action-mode residual`` builds (the
    ``training/configs/ppo.yaml`` section: VecNormalize over the shared-policy bridge, the
    same env options and PPO hyperparameters), without its evaluation and checkpoint
    callbacks. "Env" is the bridge's ``step_wait`` (vector env, auto-reset and SB3 info
    lists); SB3's own wrappers count as training. ``num_threads`` > 1 steps the envs on
    that many numba threads (torch keeps one; the two alternate, they do not overlap).
    """
    try:
        import torch
        from stable_baselines3 import PPO
    except ImportError:
        return None
    from pathlib import Path as FsPath

    from training.configs_io import load_run_config, resolve_schedules
    from training.train import make_vec_envs

    torch.set_num_threads(1)
    cfg = load_run_config(FsPath(__file__).parent / "configs" / "ppo.yaml", "residual")
    cfg["env"]["num_threads"] = num_threads
    train_env, eval_env = make_vec_envs(cfg, seed=0)
    eval_env.close()
    bridge = train_env.venv.venv  # VecNormalize -> VecMonitor -> SharedPolicyVecEnv
    untimed = bridge.step_wait
    env_time = [0.0]

    def timed_step_wait():
        start = time.perf_counter()
        out = untimed()
        env_time[0] += time.perf_counter() - start
        return out

    bridge.step_wait = timed_step_wait
    model = PPO(
        cfg.get("policy", "MlpPolicy"),
        train_env,
        policy_kwargs=cfg.get("policy_kwargs"),
        device="cpu",
        seed=0,
        verbose=0,
        **resolve_schedules(cfg["hyperparams"]),
    )
    start = time.perf_counter()
    model.learn(total_timesteps)
    wall = time.perf_counter() - start
    return {
        "env_share": env_time[0] / wall,
        "ppo_steps_per_s": model.num_timesteps / wall,
        "config": "training/configs/ppo.yaml [residual]",
        "n_envs": cfg["n_envs"],
        "num_threads": num_threads,
    }


def run(quick: bool, ppo: bool) -> dict[str, Any]:
    if ppo:
        # Load torch (and its OpenMP runtime) before numba starts its threads, as
        # `usv-envs train` does: numba's threads then run on torch's runtime. Started the
        # other way round, two OpenMP runtimes shared the process and two numba threads no
        # longer beat one between policy calls (measured: 198 against 194 us per 16-env step).
        try:
            import torch  # noqa: F401
        except ImportError:
            pass
    scale = 0.25 if quick else 1.0
    n = int(20000 * scale)
    result: dict[str, Any] = {
        "machine": {
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "platform": platform.platform(),
        },
        "parallel_env_steps_per_s": {m: bench_parallel(m, n) for m in ("full", "residual")},
        "parallel_env_steps_per_s_no_diagnostics": {
            m: bench_parallel(m, n, diagnostics=False) for m in ("full", "residual")
        },
        "vector_vessel_steps_per_s": {},
        "vector_scaling_vessel_steps_per_s": {},
    }
    for num_envs in (1, 64, 1024, 4096):
        result["vector_vessel_steps_per_s"][str(num_envs)] = bench_vector(
            num_envs, 3, int(600_000 * scale)
        )
    threads = min(os.cpu_count() or 1, 2)
    result["vector_threads"] = threads
    result["vector_vessel_steps_per_s_threaded"] = {
        str(b): bench_vector(b, 3, int(600_000 * scale), num_threads=threads) for b in (1024, 4096)
    }
    for n_vessels in (3, 6, 12, 24):
        result["vector_scaling_vessel_steps_per_s"][str(n_vessels)] = bench_vector(
            64, n_vessels, int(300_000 * scale)
        )
    result["vector_floor_ns_per_vessel_physics_step"] = bench_floor()
    result["render_rgb_array_ms_per_frame"] = bench_render()
    mpe = bench_mpe(n)
    pendulum = bench_pendulum(n)
    found = mpe_simple_spread()
    result["mpe2_env"] = found[0] if found else None
    result["mpe2_simple_spread_steps_per_s"] = mpe
    result["pendulum_v1_steps_per_s"] = pendulum
    ours = result["parallel_env_steps_per_s"]
    result["ratio_parallel_full_to_mpe2"] = ours["full"] / mpe if mpe else None
    result["ratio_parallel_full_to_pendulum"] = ours["full"] / pendulum if pendulum else None
    lean = result["parallel_env_steps_per_s_no_diagnostics"]["full"]
    result["ratio_parallel_full_no_diagnostics_to_mpe2"] = lean / mpe if mpe else None
    result["ppo"] = bench_ppo_share(int(200_000 * scale)) if ppo else None
    result["ppo_threaded"] = (
        bench_ppo_share(int(200_000 * scale), num_threads=threads) if ppo and threads > 1 else None
    )
    return result


def format_table(r: dict[str, Any]) -> str:
    def f(v):
        return "n/a" if v is None else f"{v:,.0f}"

    lines = ["| measurement | rate |", "|---|---|"]
    for mode, v in r["parallel_env_steps_per_s"].items():
        lines.append(f"| ParallelEnv, 3 vessels, {mode} mode | {f(v)} env steps/s |")
    for mode, v in r.get("parallel_env_steps_per_s_no_diagnostics", {}).items():
        lines.append(
            f"| ParallelEnv, 3 vessels, {mode} mode, diagnostics=False | {f(v)} env steps/s |"
        )
    for k, v in r["vector_vessel_steps_per_s"].items():
        lines.append(
            f"| FormationVectorEnv, residual, num_envs={k}, 3 vessels | {f(v)} vessel-steps/s |"
        )
    for k, v in r["vector_vessel_steps_per_s_threaded"].items():
        threads = r["vector_threads"]
        lines.append(f"| same, num_envs={k}, {threads} numba threads | {f(v)} vessel-steps/s |")
    for k, v in r["vector_scaling_vessel_steps_per_s"].items():
        lines.append(
            f"| FormationVectorEnv, residual, num_envs=64, n_vessels={k} | {f(v)} vessel-steps/s |"
        )
    floor = r.get("vector_floor_ns_per_vessel_physics_step")
    if floor:
        for key, label in (
            ("sea_normals", "floor: the sea's 12 unit normals"),
            ("plant_rk4", "floor: bare plant RK4, input held"),
            ("budget_for_target", f"budget at {VECTOR_TARGET / 1e6:.0f} M vessel-steps/s"),
        ):
            lines.append(f"| {label}, per vessel and physics step | {floor[key]:.1f} ns |")
    if r.get("render_rgb_array_ms_per_frame") is not None:
        ms = r["render_rgb_array_ms_per_frame"]
        lines.append(f"| rgb_array frame, 600 x 600 px, 3 vessels (median) | {ms:.1f} ms |")
    mpe = f(r["mpe2_simple_spread_steps_per_s"])
    lines.append(f"| MPE2 {r.get('mpe2_env') or 'simple_spread'} (parallel) | {mpe} steps/s |")
    lines.append(f"| Gymnasium Pendulum-v1 | {f(r['pendulum_v1_steps_per_s'])} steps/s |")
    for key, label in (
        ("ratio_parallel_full_to_mpe2", "MPE2"),
        ("ratio_parallel_full_to_pendulum", "Pendulum-v1"),
        ("ratio_parallel_full_no_diagnostics_to_mpe2", "MPE2 (diagnostics=False)"),
    ):
        if key not in r:
            continue
        v = r[key]
        lines.append(f"| ParallelEnv full / {label} | {'n/a' if v is None else f'{v:.2f}x'} |")
    if r["ppo"]:
        lines.append(f"| env share of SB3 PPO wall time | {100 * r['ppo']['env_share']:.1f} % |")
        rate = f(r["ppo"]["ppo_steps_per_s"])
        where = r["ppo"].get("config", "PPO")
        lines.append(f"| SB3 PPO throughput ({where}) | {rate} vessel-steps/s |")
    if r.get("ppo_threaded"):
        t = r["ppo_threaded"]
        lines.append(
            f"| same, envs on {t['num_threads']} numba threads: env share | "
            f"{100 * t['env_share']:.1f} % ({f(t['ppo_steps_per_s'])} vessel-steps/s) |"
        )
    return "\n".join(lines)


def main(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    result = run(args.quick, not args.no_ppo)
    if args.json:
        json.dump(result, sys.stdout, indent=2)
        print()
    else:
        print(format_table(result))
    return 0

"""``usv-envs evaluate``: score a policy on the paper scenario or held-out random scenarios.

Policies: ``reference`` (the paper's controller), ``reference-sync`` (with the coordination
gain k_s = 0.05 1/s, docs/model.md#formation-and-coordination), ``no-observer``, ``zero``
(no input), ``random``
(uniform full-mode actions), a saved run (``PATH`` to an SB3 or RLlib run directory or one
of its checkpoints, :mod:`training.policies`) or ``pretrained:NAME``
(``training/pretrained/NAME``). Writes ``results.json``, ``results.md``
and comparison plots (tracks and errors against the reference) into ``--out``.

Metrics per episode, averaged over vessels (SI units): ``cross_track_rms`` and
``formation_error_rms`` over the steady window (t >= 200 s on the paper scenario, t >= 50 s
on random ones); ``kink_max``: max |y_e| in the first 400 m after the kink (paper) or max |y_e|
in the steady window (random paths have no kinks); ``control_energy``: the integral of
(tau_u/max_thrust)^2 + (tau_r/max_torque)^2 dt per vessel [s]; ``mean_speed``: mean surge
speed [m/s] (a policy that stops has small errors: this shows it); ``terminated`` (0/1).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path as FsPath
from typing import Any

import numpy as np

from baselines.metrics import finite_or_none
from training.configs_io import one_line
from training.train import TEST_SEED_BASE

SCRIPTED = ("reference", "reference-sync", "no-observer", "zero", "random")
STEADY_START = {"paper": 200.0, "random": 50.0}
KINK_WINDOW = 400.0  # [m]
SYNC_GAIN = 0.05  # [1/s], docs/model.md#formation-and-coordination


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--policy",
        default="reference",
        help=f"one of {', '.join(SCRIPTED)}, a run directory or checkpoint, or pretrained:NAME",
    )
    parser.add_argument("--scenario", choices=("paper", "random"), default="random")
    parser.add_argument(
        "--seeds", default=None, help="comma-separated episode seeds (default 101, 102, ...)"
    )
    parser.add_argument(
        "--episodes", type=int, default=None, help="episodes (seeds 101 .. 100 + K)"
    )
    parser.add_argument("--out", type=FsPath, default=FsPath("results/evaluate"))
    parser.add_argument("--no-plots", action="store_true")


@dataclass
class Policy:
    """How to act: env keyword arguments and an action function of (env, obs)."""

    name: str
    env_kwargs: dict[str, Any]
    act: Any  # callable(env, obs dict) -> action dict
    reset: Any = None  # callable(seed) before each episode


def _zero(env, obs):
    return {a: np.zeros(2, np.float32) for a in env.agents}


def scripted_policy(name: str) -> Policy:
    if name == "reference":
        return Policy(name, {"action_mode": "residual"}, _zero)
    if name == "reference-sync":
        return Policy(name, {"action_mode": "residual", "sync_gain": SYNC_GAIN}, _zero)
    if name == "no-observer":
        return Policy(name, {"action_mode": "residual", "observer": False}, _zero)
    if name == "zero":
        return Policy(name, {"action_mode": "full"}, _zero)
    state = {"rng": np.random.default_rng(0)}

    def act(env, obs):
        return {a: state["rng"].uniform(-1, 1, 2).astype(np.float32) for a in env.agents}

    def reset(seed):
        state["rng"] = np.random.default_rng(seed)

    return Policy(name, {"action_mode": "full"}, act, reset)


def make_policy(spec: str) -> Policy:
    if spec in SCRIPTED:
        return scripted_policy(spec)
    from training.policies import learned_policy

    return Policy(*learned_policy(spec))


def run_episode(
    policy: Policy, scenario: str, seed: int
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """One episode; returns its metrics and its logs (time, positions, errors)."""
    from usv_envs import formation_v0, termination_reason

    env = formation_v0.parallel_env(scenario=scenario, **policy.env_kwargs)
    if policy.reset is not None:
        policy.reset(seed)
    obs, _ = env.reset(seed=seed)
    logs: dict[str, list] = {"time": [], "pos": [], "y_e": [], "form": [], "theta": [], "u": []}
    terminated = False
    reason = ""
    while env.agents:
        obs, _, terms, _, infos = env.step(policy.act(env, obs))
        st = env.sim.state
        logs["time"].append(st.time[0])
        logs["pos"].append(st.eta[0, :, :2].copy())
        logs["y_e"].append(env.sim.ctrl("y_e")[0].copy())
        logs["form"].append(env.sim.formation_error[0].copy())
        logs["theta"].append(st.theta[0].copy())
        logs["u"].append(st.nu[0, :, 0].copy())
        if any(terms.values()):
            terminated = True
            reason = termination_reason(infos["usv_0"]["termination_reason"])
    arrays = {k: np.array(v) for k, v in logs.items()}
    t = arrays["time"]
    steady = t >= STEADY_START[scenario]
    y_e, form = arrays["y_e"], arrays["form"]

    def rms(x):
        return float(np.sqrt(np.mean(np.square(x)))) if x.size else math.nan

    kinks = env.sim.paths[0].kinks()
    if scenario == "paper" and kinks:
        s_k = kinks[0][0]
        theta = arrays["theta"]
        window = (theta >= s_k) & (theta <= s_k + KINK_WINDOW)
        kink_max = float(np.max(np.abs(y_e[window]))) if window.any() else math.nan
    else:
        kink_max = float(np.max(np.abs(y_e[steady]))) if steady.any() else math.nan
    metrics = {
        "seed": seed,
        "cross_track_rms": rms(y_e[steady]),
        "formation_error_rms": rms(form[steady]),
        "kink_max": kink_max,
        "control_energy": float(np.mean(env.sim.state.energy[0])),
        "mean_speed": float(np.mean(arrays["u"])) if t.size else math.nan,
        "terminated": int(terminated),
        "termination_reason": reason,
        "duration": float(t[-1]) if t.size else 0.0,
        "per_vessel": {
            "cross_track_rms": [rms(y_e[steady, i]) for i in range(y_e.shape[1])],
            "formation_error_rms": [rms(form[steady, i]) for i in range(y_e.shape[1])],
            "control_energy": env.sim.state.energy[0].tolist(),
        },
    }
    arrays["path"] = np.stack(
        [
            env.sim.paths[0].evaluate(
                np.linspace(0, float(np.max(arrays["theta"])) + 50, 800), o, env.cfg.frame
            )[k]
            for o in env.sim.state.offsets[0]
            for k in ("x", "y")
        ]
    ).reshape(-1, 2, 800)
    return metrics, arrays


def summarise(episodes: list[dict[str, Any]]) -> dict[str, Any]:
    def mean(key):
        vals = [e[key] for e in episodes if e[key] is not None and not math.isnan(e[key])]
        return float(np.mean(vals)) if vals else None

    return {
        "cross_track_rms": mean("cross_track_rms"),
        "formation_error_rms": mean("formation_error_rms"),
        "kink_max": mean("kink_max"),
        "control_energy": mean("control_energy"),
        "mean_speed": mean("mean_speed"),
        "terminations": int(sum(e["terminated"] for e in episodes)),
        "episodes": len(episodes),
    }


def _plots(out: FsPath, name: str, logs: dict, ref_logs: dict) -> None:
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 7))
    for i in range(logs["pos"].shape[1]):
        path = logs["path"][i]
        ax.plot(path[0], path[1], color="0.7", ls="--", lw=0.8)
        ax.plot(
            ref_logs["pos"][:, i, 0],
            ref_logs["pos"][:, i, 1],
            color="tab:gray",
            lw=1.0,
            label="reference" if i == 0 else None,
        )
        ax.plot(
            logs["pos"][:, i, 0],
            logs["pos"][:, i, 1],
            color=f"C{i}",
            lw=1.2,
            label=f"{name} usv_{i}",
        )
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(fontsize=7)
    ax.set_title(f"tracks: {name} vs reference (first episode)")
    fig.tight_layout()
    fig.savefig(out / "tracks.png", dpi=100)
    plt.close(fig)
    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for key, ax, label in (
        ("y_e", axes[0], "cross-track error [m]"),
        ("form", axes[1], "formation error [m]"),
    ):
        for i in range(logs[key].shape[1]):
            ax.plot(
                ref_logs["time"],
                ref_logs[key][:, i],
                color="tab:gray",
                lw=0.7,
                label="reference" if i == 0 else None,
            )
            ax.plot(logs["time"], logs[key][:, i], color=f"C{i}", lw=0.9, label=f"{name} usv_{i}")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, ncol=2)
    axes[1].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(out / "errors.png", dpi=100)
    plt.close(fig)


def markdown_table(name: str, scenario: str, summary: dict[str, Any]) -> str:
    def f(v, fmt):
        return "n/a" if v is None else format(v, fmt)

    return (
        "| policy | scenario | episodes | cross-track RMS [m] | formation RMS [m] | kink max [m] "
        "| control energy [s] | mean speed [m/s] | terminations |\n"
        "|---|---|---|---|---|---|---|---|---|\n"
        f"| {name} | {scenario} | {summary['episodes']} | {f(summary['cross_track_rms'], '.3f')} "
        f"| {f(summary['formation_error_rms'], '.2f')} | {f(summary['kink_max'], '.2f')} "
        f"| {f(summary['control_energy'], '.2f')} | {f(summary['mean_speed'], '.2f')} "
        f"| {summary['terminations']} |\n"
    )


MAX_EPISODES = 100_000  # an evaluation's episodes (each a few seconds): more never ends


def parse_seeds(args: argparse.Namespace, parser: argparse.ArgumentParser) -> Sequence[int]:
    if args.seeds is not None and args.episodes is not None:
        parser.error("give --seeds or --episodes, not both")
    if args.seeds is not None:
        try:
            seeds = [int(s) for s in args.seeds.split(",") if s.strip()]
        except ValueError:
            parser.error(f"--seeds must be comma-separated integers, got {args.seeds!r}")
        if not seeds:
            parser.error("--seeds is empty")
        if len(seeds) > MAX_EPISODES:
            parser.error(f"--seeds must list at most {MAX_EPISODES} episodes")
        if min(seeds) < 0:
            parser.error(f"--seeds must be >= 0, got {min(seeds)}")
        return seeds
    k = 1 if args.scenario == "paper" else 8
    if args.episodes is not None:
        if not 1 <= args.episodes <= MAX_EPISODES:
            parser.error(f"--episodes must be in [1, {MAX_EPISODES}]")
        k = args.episodes
    return range(TEST_SEED_BASE + 1, TEST_SEED_BASE + 1 + k)  # lazily: nothing built up front


def main(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    seeds = parse_seeds(args, parser)
    if args.out.exists() and not args.out.is_dir():
        parser.error(f"--out {args.out} is a file, not a directory")
    try:
        policy = make_policy(args.policy)
    except (FileNotFoundError, ValueError, KeyError) as exc:
        print(f"usv-envs evaluate: {one_line(exc)}", file=sys.stderr)
        return 2
    except Exception as exc:  # a corrupt or foreign model file
        print(
            f"usv-envs evaluate: cannot load policy {args.policy!r}: {one_line(exc)}",
            file=sys.stderr,
        )
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    episodes, first_logs = [], None
    for seed in seeds:
        try:
            metrics, logs = run_episode(policy, args.scenario, seed)
        except ValueError as exc:
            print(f"usv-envs evaluate: {exc}", file=sys.stderr)
            return 2
        episodes.append(metrics)
        first_logs = first_logs if first_logs is not None else logs
    summary = summarise(episodes)
    wall = time.perf_counter() - start
    result = {
        "policy": policy.name,
        "scenario": args.scenario,
        "summary": summary,
        "episodes": episodes,
        "wall_time_s": round(wall, 2),
    }
    (args.out / "results.json").write_text(json.dumps(finite_or_none(result), indent=2) + "\n")
    table = markdown_table(policy.name, args.scenario, summary)
    (args.out / "results.md").write_text(table)
    if not args.no_plots and first_logs is not None:
        ref = (
            first_logs
            if policy.name == "reference"
            else run_episode(scripted_policy("reference"), args.scenario, seeds[0])[1]
        )
        _plots(args.out, policy.name, first_logs, ref)
    print(table, end="")
    print(f"wrote {args.out / 'results.json'} ({len(seeds)} episodes, {wall:.1f} s)")
    return 0

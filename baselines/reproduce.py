"""``usv-envs reproduce``: the paper scenario with the reference controller (docs/reproduction.md).

Writes PNG analogues of Figures 2-7 and ``metrics.json`` into ``--out`` and prints a table.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path as FsPath

import numpy as np

from baselines.figures import save_figures
from baselines.metrics import finite_or_none, vessel_metrics
from baselines.outputs import made_out_dir
from baselines.policies import ReferencePolicy
from baselines.rollout import Trajectory, rollout
from usv_envs import EnvConfig, PaperScenario
from usv_envs.core.sim_config import PAPER_HORIZON, build_config
from usv_envs.model.conditions import current_velocity, wind_velocity
from usv_envs.model.params import MAX_THRUST, MAX_TORQUE
from usv_envs.model.sea_states import MAX_SEA_STATE
from usv_envs.model.weather import MAX_CURRENT_SPEED, MAX_WIND_SPEED


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seed", type=int, default=1, help="sea realisation seed (default 1)")
    parser.add_argument("--out", type=FsPath, default=FsPath("results"), help="output folder")
    parser.add_argument("--no-observer", action="store_true", help="laws ignore the observer")
    parser.add_argument("--no-disturbance", action="store_true", help="calm sea")
    parser.add_argument("--path", choices=("paper", "uturn"), default="paper")
    parser.add_argument(
        "--offsets",
        choices=("earth", "path"),
        default="earth",
        help="frame of the formation offsets (docs/model.md#formation-and-coordination)",
    )
    parser.add_argument(
        "--sync",
        type=float,
        default=0.0,
        metavar="K",
        help="coordination gain k_s [1/s] (0 = paper; 0.05 recommended)",
    )
    parser.add_argument("--dt", type=float, default=0.05, help="physics step [s] (default 0.05)")
    parser.add_argument("--horizon", type=float, default=PAPER_HORIZON, help="simulated time [s]")
    parser.add_argument(
        "--model-error",
        choices=("controller", "plant", "none"),
        default="controller",
        help="which side carries the 10%% model error (docs/model.md#model-uncertainty)",
    )
    parser.add_argument(
        "--calibration",
        choices=("calibrated", "literal_deg", "literal_rad"),
        default="calibrated",
        help="disturbance calibration (docs/model.md#sea-disturbance)",
    )
    parser.add_argument(
        "--rd-source",
        choices=("analytic", "prefilter", "numerical"),
        default="analytic",
        help="how r_d and its derivative are obtained (docs/model.md#heading-law)",
    )
    parser.add_argument("--heading-law", choices=("corrected", "printed"), default="corrected")
    parser.add_argument("--max-torque", type=float, default=MAX_TORQUE, help="|tau_r| limit [N m]")
    parser.add_argument("--max-thrust", type=float, default=MAX_THRUST, help="|tau_u| limit [N]")
    parser.add_argument(
        "--sea-state",
        type=int,
        default=None,
        metavar="CODE",
        help="WMO sea-state code 0-6 instead of the paper's sea (docs/model.md#sea-states)",
    )
    parser.add_argument("--current-speed", type=float, default=0.0, help="[m/s] (default 0)")
    parser.add_argument(
        "--current-direction", type=float, default=0.0, help="[deg] the current flows toward"
    )
    parser.add_argument("--wind-speed", type=float, default=0.0, help="[m/s] (default 0)")
    parser.add_argument(
        "--wind-direction", type=float, default=0.0, help="[deg] the wind comes from"
    )
    parser.add_argument("--no-figures", action="store_true", help="write metrics.json only")


def _check(args: argparse.Namespace, parser: argparse.ArgumentParser) -> None:
    def positive(name: str, value: float) -> None:
        if not (value > 0 and math.isfinite(value)):
            parser.error(f"{name} must be a positive finite number, got {value}")

    positive("--dt", args.dt)
    positive("--horizon", args.horizon)
    positive("--max-torque", args.max_torque)
    positive("--max-thrust", args.max_thrust)
    if args.dt > 1.0:
        parser.error(
            f"--dt {args.dt} s is too coarse for this vessel (use <= 1 s; 0.05 recommended)"
        )
    if args.horizon < args.dt:
        parser.error("--horizon must be at least one step")
    if not (args.sync >= 0 and math.isfinite(args.sync)):
        parser.error(f"--sync must be >= 0 and finite, got {args.sync}")
    if args.sea_state is not None and not 0 <= args.sea_state <= MAX_SEA_STATE:
        parser.error(f"--sea-state must be a WMO code 0-{MAX_SEA_STATE}, got {args.sea_state}")
    for flag, value, limit in (
        ("--current-speed", args.current_speed, MAX_CURRENT_SPEED),
        ("--wind-speed", args.wind_speed, MAX_WIND_SPEED),
    ):
        if not 0 <= value <= limit:
            parser.error(f"{flag} must be in [0, {limit:g}] m/s, got {value}")
    for flag in ("current_direction", "wind_direction"):
        if not math.isfinite(getattr(args, flag)):
            parser.error(f"--{flag.replace('_', '-')} must be finite")


def config_dict(args: argparse.Namespace) -> dict[str, object]:
    return {
        "seed": args.seed,
        "horizon": args.horizon,
        "dt": args.dt,
        "path": args.path,
        "offset_frame": args.offsets,
        "observer": not args.no_observer,
        "disturbance": not args.no_disturbance and args.sea_state is None,
        "calibration": args.calibration,
        "model_error_side": args.model_error,
        "sync_gain": args.sync,
        "rd_source": args.rd_source,
        "heading_law": args.heading_law,
        "max_thrust": args.max_thrust,
        "max_torque": args.max_torque,
        "control_period": args.dt,
        "sea_state": args.sea_state,
        "current_speed": args.current_speed,
        "current_direction": args.current_direction,
        "wind_speed": args.wind_speed,
        "wind_direction": args.wind_direction,
    }


def conditions(args: argparse.Namespace) -> dict[str, np.ndarray]:
    """The conditions the flags set (docs/model.md#conditions)."""
    return {
        "sea_state": np.array([-1.0 if args.sea_state is None else float(args.sea_state)]),
        "current": current_velocity(args.current_speed, args.current_direction),
        "wind": wind_velocity(args.wind_speed, args.wind_direction),
    }


def run(args: argparse.Namespace) -> tuple[Trajectory, dict[str, object]]:
    """Simulate the scenario described by ``args``; returns the trajectory and metrics.json."""
    config = build_config(
        dt=args.dt,
        path=args.path,
        offset_frame=args.offsets,
        disturbance=not args.no_disturbance and args.sea_state is None,
        calibration=args.calibration,
        model_error_side=args.model_error,
        observer=not args.no_observer,
        heading_law=args.heading_law,
        rd_source=args.rd_source,
        sync_gain=args.sync,
        max_thrust=args.max_thrust,
        max_torque=args.max_torque,
    )
    # The paper's task: its start (every vessel at the path's start with its heading, 10 m/s)
    # is the one PaperScenario gives the envs.
    task = EnvConfig(n_vessels=config.n_vessels, scenario="paper", path=args.path)
    eta0, nu0 = PaperScenario().initial_state(task, config, config.path, None)
    traj = rollout(config, args.seed, args.horizon, eta0, nu0, ReferencePolicy(), conditions(args))
    metrics = {"vessels": vessel_metrics(traj), "config": config_dict(args)}
    return traj, finite_or_none(metrics)


# (header, unit, metrics.json key, scale, format) of each printed column
_COLUMNS = (
    ("y_e RMS SS", "[m]", "cross_track_rms_ss", 1.0, ".3f"),
    ("y_e max kink", "[m]", "cross_track_max_kink", 1.0, ".2f"),
    ("form err SS", "[m]", "formation_error_rms_ss", 1.0, ".2f"),
    ("u_e RMS SS", "[m/s]", "surge_error_rms_ss", 1.0, ".4f"),
    ("NDO err/lumped u,v,r", "[-]", "observer_error_ratio", 1.0, ".3f"),
    ("peak tau_u", "[kN]", "peak_thrust", 1e-3, ".2f"),
    ("peak tau_r", "[kN m]", "peak_torque", 1e-3, ".2f"),
)


def _cell(value: object, scale: float, fmt: str) -> str:
    if value is None:
        return "n/a"
    if isinstance(value, list):
        return "/".join(_cell(v, scale, fmt) for v in value)
    return format(value * scale, fmt)


def format_table(metrics: dict[str, object]) -> str:
    """The printed metrics table, one row per vessel."""
    widths = [max(len(c[0]), 10) for c in _COLUMNS]
    rows = [
        ["vessel", *(c[0] for c in _COLUMNS)],
        ["", *(c[1] for c in _COLUMNS)],
    ]
    for v in metrics["vessels"]:
        rows.append([v["name"], *(_cell(v[key], sc, fmt) for _, _, key, sc, fmt in _COLUMNS)])
    return "\n".join(
        f"{row[0]:<7} " + " ".join(f"{cell:>{w}}" for cell, w in zip(row[1:], widths, strict=True))
        for row in rows
    )


def main(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    _check(args, parser)
    if not made_out_dir("reproduce", args.out):
        return 2
    start = time.perf_counter()
    traj, metrics = run(args)
    sim_s = time.perf_counter() - start
    (args.out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    written = [] if args.no_figures else save_figures(traj, args.out)
    cfg = metrics["config"]
    settings = ["path", "offset_frame", "observer", "disturbance", "sync_gain", "dt", "seed"]
    settings += [k for k in ("sea_state", "current_speed", "wind_speed") if cfg[k]]
    settings += [k.replace("speed", "direction") for k in settings if k.endswith("_speed")]
    print(
        "Paper scenario: "
        + " ".join(f"{k}={cfg[k]}" for k in settings)
        + f" horizon={cfg['horizon']} s (simulated in {sim_s:.2f} s)"
    )
    print(format_table(metrics))
    print(
        f"wrote {args.out / 'metrics.json'}" + (f" and {len(written)} figures" if written else "")
    )
    return 0

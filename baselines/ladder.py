"""``usv-envs ladder``: the reference controller, with and without its observer, on a ladder of
disturbances: the WMO sea states 0-6, currents up to 1 m/s at 0, 45 and 90 degrees to the
path and winds up to 15 m/s (docs/reproduction.md#disturbance-ladder); with ``--faults``,
with and without coordination under actuator faults (docs/reproduction.md#fault-ladder).

Every rung runs as sub-envs of one batched env per observer setting, on a straight path, and
reports steady-state errors, the control effort and how many episodes ended early.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path as FsPath
from typing import Any, NamedTuple

import numpy as np

from baselines.outputs import made_out_dir
from usv_envs import TERMINATION_REASONS, FormationVectorEnv, PaperScenario
from usv_envs.model.conditions import current_velocity, faults_of, wind_velocity

HORIZON = 300.0  # [s]
STEADY_FROM = 150.0  # [s]: the steady-state window is the second half


class Rung(NamedTuple):
    """One disturbance of the ladder: a sea-state code, a current, a wind and actuator
    faults (``actuator_faults`` entries as (agent, key, value))."""

    group: str  # "sea", "current", "wind" or "fault"
    label: str
    sea_state: int = 0
    current_speed: float = 0.0  # [m/s]
    current_angle: float = 0.0  # [deg] to the path (flowing toward)
    wind_speed: float = 0.0  # [m/s]
    wind_from: float = 0.0  # [deg] off the bow of a vessel on the path (0: head wind)
    faults: tuple[tuple[str, str, float], ...] = ()

    def conditions(self, n_vessels: int) -> dict[str, Any]:
        # The path runs along +x: angles to it are directions measured like psi.
        spec: dict[str, dict[str, float]] = {}
        for agent, key, value in self.faults:
            spec.setdefault(agent, {})[key] = value
        return {
            "sea_state": [float(self.sea_state)],
            "current": current_velocity(self.current_speed, self.current_angle),
            "wind": wind_velocity(self.wind_speed, self.wind_from),
            **faults_of(spec, n_vessels),
        }


# What a ladder compares: the env arguments of each setting of the reference controller.
SETTINGS = {
    "observer": {"observer": True},
    "no observer": {"observer": False},
    "reference": {},
    "reference-sync": {"sync_gain": 0.05},
}


def ladder() -> tuple[Rung, ...]:
    """The rungs: every code in a calm current and still air, then currents and winds in a
    calm sea."""
    seas = [Rung("sea", f"sea state {c}", sea_state=c) for c in range(7)]
    currents = [
        Rung("current", f"current {v:g} m/s at {a:g} deg", current_speed=v, current_angle=a)
        for a in (0.0, 45.0, 90.0)
        for v in (0.25, 0.5, 0.75, 1.0)
    ]
    winds = [
        Rung("wind", f"wind {w:g} m/s from {d:g} deg", wind_speed=w, wind_from=d)
        for d in (0.0, 90.0, 180.0)
        for w in (5.0, 10.0, 15.0)
    ]
    return (*seas, *currents, *winds)


def fault_ladder() -> tuple[Rung, ...]:
    """Actuator faults on a follower (usv_1) and on the leader (usv_0), in a calm sea."""

    def rung(label: str, *faults: tuple[str, str, float]) -> Rung:
        return Rung("fault", label, faults=faults)

    return (
        *(rung(f"usv_1 thrust effectiveness {e:g}", ("usv_1", "thrust_effectiveness", e))
          for e in (1.0, 0.8, 0.6, 0.45, 0.3)),
        *(rung(f"usv_1 torque effectiveness {e:g}", ("usv_1", "torque_effectiveness", e))
          for e in (0.5, 0.3)),
        rung("usv_1 torque stuck at 0 from 100 s", ("usv_1", "torque_stuck_at", 0.0),
             ("usv_1", "onset", 100.0)),
        rung("usv_1 thrust bias 1 kN", ("usv_1", "thrust_bias", 1000.0)),
        rung("usv_0 thrust effectiveness 0.6", ("usv_0", "thrust_effectiveness", 0.6)),
        rung("usv_0 thrust lost from 100 s", ("usv_0", "thrust_effectiveness", 0.0),
             ("usv_0", "onset", 100.0)),
    )  # fmt: skip


class LadderScenario(PaperScenario):
    """The paper's start and formation on the path argument, sub-env b in ``rungs[b]``."""

    name = "ladder"

    def __init__(self, rungs: tuple[Rung, ...]) -> None:
        self.rungs = rungs

    def conditions(self, cfg, env_index, rng):
        rung = self.rungs[env_index]
        return {**super().conditions(cfg, env_index, rng), **rung.conditions(cfg.n_vessels)}


def run(setting: str, rungs: tuple[Rung, ...], seed: int) -> list[dict[str, Any]]:
    """Each rung's steady-state metrics with the reference controller (zero residual) in
    ``setting`` (a key of SETTINGS)."""
    env = FormationVectorEnv(
        len(rungs),
        scenario=LadderScenario(rungs),
        path="line",
        sea_state="calm",
        episode_time=HORIZON,
        **SETTINGS[setting],
    )
    _, infos = env.reset(seed=seed)
    n, steps = len(rungs), env.cfg.cycles
    running = np.ones(n, dtype=bool)
    ended = [""] * n
    sq_cross = np.zeros(n)
    formation = np.zeros(n)
    samples = np.zeros(n)
    energy_start = np.zeros(n)
    energy_end = np.zeros(n)
    action = np.zeros((n, env.cfg.n_vessels, 2))
    for _ in range(steps):
        _, _, terminated, truncated, infos = env.step(action)
        done = terminated | truncated
        # On the step an episode ends, the infos are the final ones (Gymnasium's autoreset).
        final = infos.get("final_info")
        view = infos if final is None else _final_or_current(infos, done)
        steady = running & (view["time"] >= STEADY_FROM)
        sq_cross += np.where(steady, np.mean(view["cross_track_error"] ** 2, axis=1), 0.0)
        formation += np.where(steady, np.mean(view["formation_error"][:, 1:], axis=1), 0.0)
        samples += steady
        start = running & (np.abs(view["time"] - STEADY_FROM) < 0.5 * env.cfg.agent_period)
        energy_start[start] = infos["control_energy"][start].mean(axis=1)
        for b in np.flatnonzero(running & terminated):
            ended[b] = TERMINATION_REASONS[int(view["termination_reason"][b])] or "terminated"
        energy_end = np.where(running, view["control_energy"].mean(axis=1), energy_end)
        running &= ~done
    env.close()
    window = HORIZON - STEADY_FROM
    out = []
    for b, rung in enumerate(rungs):
        ok = samples[b] > 0 and not ended[b]
        out.append(
            {
                "rung": rung.label,
                "group": rung.group,
                "setting": setting,
                "cross_track_rms": float(np.sqrt(sq_cross[b] / samples[b])) if ok else None,
                "formation_error": float(formation[b] / samples[b]) if ok else None,
                "effort": float((energy_end[b] - energy_start[b]) / window) if ok else None,
                "ended": ended[b],
                **{k: v for k, v in rung._asdict().items() if k not in ("group", "label")},
                "faults": [list(f) for f in rung.faults],
            }
        )
    return out


def _final_or_current(infos: dict, done: np.ndarray) -> dict:
    """The infos with each done env's entries replaced by its final ones."""
    view = {}
    for key in ("time", "cross_track_error", "formation_error", "control_energy",
                "termination_reason"):  # fmt: skip
        value = np.array(infos[key], copy=True)
        for b in np.flatnonzero(done):
            value[b] = infos["final_info"][key][b]
        view[key] = value
    return view


def table(
    results: list[dict[str, Any]], settings: tuple[str, str] = ("observer", "no observer")
) -> str:
    """The Markdown table: one row per rung, the two ``settings`` side by side."""
    rows = [
        f"| disturbance | y_e RMS [m], {settings[0]} / {settings[1]} | formation error [m] | "
        "effort [-] | ended early |",
        "|---|---|---|---|---|",
    ]
    by_rung: dict[str, dict[str, dict]] = {}
    for r in results:
        by_rung.setdefault(r["rung"], {})[r["setting"]] = r

    def pair(rung, key, fmt):
        cells = []
        for setting in settings:
            value = rung[setting][key]
            cells.append("-" if value is None else format(value, fmt))
        return " / ".join(cells)

    for label, rung in by_rung.items():
        ended = " / ".join(rung[setting]["ended"] or "no" for setting in settings)
        rows.append(
            f"| {label} | {pair(rung, 'cross_track_rms', '.2f')} | "
            f"{pair(rung, 'formation_error', '.2f')} | {pair(rung, 'effort', '.3f')} | {ended} |"
        )
    return "\n".join(rows) + "\n"


def plot(results: list[dict[str, Any]], path: FsPath) -> None:
    """One figure: the steady cross-track error along each group of rungs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    groups = (
        ("sea", "sea_state", "WMO sea-state code", (("", lambda r: True),)),
        ("current", "current_speed", "current speed [m/s]",
         tuple((f"{a:g} deg", lambda r, a=a: r["current_angle"] == a) for a in (0, 45, 90))),
        ("wind", "wind_speed", "wind speed [m/s]",
         tuple((f"from {d:g} deg", lambda r, d=d: r["wind_from"] == d) for d in (0, 90, 180))),
    )  # fmt: skip
    for ax, (group, x_key, x_label, series) in zip(axes, groups, strict=True):
        for name, keep in series:
            for setting, style in (("observer", "-o"), ("no observer", "--x")):
                rows = [r for r in results if r["group"] == group and r["setting"] == setting]
                rows = [r for r in rows if keep(r) and r["cross_track_rms"] is not None]
                label = f"{setting} {name}".strip()
                ax.plot([r[x_key] for r in rows], [r["cross_track_rms"] for r in rows], style,
                        label=label, markersize=4)  # fmt: skip
        ax.set_xlabel(x_label)
        ax.set_ylim(bottom=0.0)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    axes[0].set_ylabel("steady cross-track error, RMS [m]")
    fig.suptitle("Reference controller on the disturbance ladder (straight path, 8 m/s)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seed", type=int, default=1, help="seed of sub-env 0 (default 1)")
    parser.add_argument("--out", type=FsPath, default=FsPath("results"), help="output folder")
    parser.add_argument("--no-figure", action="store_true", help="write the table only")
    parser.add_argument(
        "--faults",
        action="store_true",
        help="the fault ladder instead: reference and reference-sync under actuator faults",
    )


def main(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    if not made_out_dir("ladder", args.out):
        return 2
    start = time.perf_counter()
    rungs, settings, name = ladder(), ("observer", "no observer"), "ladder"
    if args.faults:
        rungs, settings, name = fault_ladder(), ("reference", "reference-sync"), "fault_ladder"
    results = [r for setting in settings for r in run(setting, rungs, args.seed)]
    (args.out / f"{name}.json").write_text(json.dumps(results, indent=2) + "\n")
    text = table(results, settings)
    (args.out / f"{name}.md").write_text(text)
    if not args.no_figure and not args.faults:
        plot(results, args.out / "ladder.png")
    print(text, end="")
    print(f"wrote {args.out / (name + '.md')} ({len(rungs)} rungs x 2, "
          f"{time.perf_counter() - start:.1f} s)")  # fmt: skip
    return 0

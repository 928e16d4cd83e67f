"""The built-in observation entries, reward terms and termination conditions, declared once.

Each is one row of a table: its name(s), when it is present, its meaning and its scale or
weight. ``observation_names``, the reward-term order (the info keys ``reward_<term>`` and the
``w_<term>`` arguments), the termination codes and the tables of docs/environment.md are
derived from these rows. The numbers are computed by the compiled kernel
(:mod:`usv_envs.envs.features_kernel`, in row order) and by the numpy reference
(:class:`usv_envs.envs.features.Features`), which the tests hold against each other.
User-defined terms are added at construction instead (:mod:`usv_envs.envs.custom_terms`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

# Normalisation scales; path and formation errors use the error_obs_scale option (E).
NBR_POS_SCALE = 200.0  # neighbour relative positions [m]
NBR_VEL_SCALE = 5.0  # neighbour relative velocities [m/s]
U_SCALE = 8.0  # surge [m/s]
V_SCALE = 2.0  # sway [m/s]
R_SCALE = 0.5  # yaw rate [rad/s]
SURGE_ERR_SCALE = 2.0  # surge error [m/s]
KAPPA_SCALE = 200.0  # curvature x 200 m (the paper's radius) [-]
DIST_SCALE = np.array([1000.0, 1000.0, 10000.0])  # observer estimate [N, N, N m]
OBS_LIMIT = 10.0  # every observation is clipped to [-10, 10]

# Reward scales: each error term is -w * min(error / scale, REWARD_CLIP).
REWARD_ERR_SCALE = 10.0  # [m]
REWARD_SPEED_SCALE = 1.0  # [m/s]
REWARD_CLIP = 10.0
PROGRESS_MIN, PROGRESS_MAX = -1.0, 1.0  # progress term: path-parameter rate / 8 m/s, clipped

# Termination thresholds.
SPIN_OUT_RATE = 1.5  # |r| above this is a spin-out [rad/s]
OVERSPEED = 25.0  # |(u, v)| above this is a blow-up [m/s]


def _always(cfg) -> bool:
    return True


def _coordination(cfg) -> bool:
    return bool(cfg.observe_coordination)


def _disturbance(cfg) -> bool:
    return bool(cfg.observe_disturbance_estimate)


def _residual(cfg) -> bool:
    return cfg.action_mode == "residual"


class ObservationRow(NamedTuple):
    """Entries of the observation, in order. ``entries`` are name templates: ``{d}`` repeats
    them for each lookahead distance d [m], ``{k}`` for each other vessel k."""

    entries: tuple[str, ...]
    meaning: str
    scale: str
    present: Callable = _always  # f(cfg) -> bool
    when: str = ""  # the condition of ``present``, for the docs


E = "E"  # error_obs_scale in the docs
OBSERVATIONS = (
    ObservationRow(
        ("cross_track", "along_track"), "y_e, x_e on the vessel's own offset path", f"/ {E}"
    ),
    ObservationRow(("sin_heading_error", "cos_heading_error"), "psi - psi_d (LOS heading)", "-"),
    ObservationRow(
        ("sin_heading_to_path", "cos_heading_to_path"), "psi - chi_d (path tangent)", "-"
    ),
    ObservationRow(("surge_error",), "u - u_d", f"/ {SURGE_ERR_SCALE:g} m/s"),
    ObservationRow(
        ("surge", "sway", "yaw_rate"),
        "u, v, r",
        f"/ {U_SCALE:g} m/s, {V_SCALE:g} m/s, {R_SCALE:g} rad/s",
    ),
    ObservationRow(
        ("curvature_{d}m",),
        "path curvature at theta + d, each d in `lookahead`",
        f"x {KAPPA_SCALE:g} m",
    ),
    ObservationRow(
        ("formation_error_fwd", "formation_error_left"),
        "offset from the leader's structure point",
        f"/ {E}",
    ),
    ObservationRow(
        ("path_lag_to_leader", "path_lag_to_team"),
        "theta_0 - theta_i, mean(theta) - theta_i",
        f"/ {E}",
        _coordination,
        "`observe_coordination`",
    ),
    ObservationRow(
        ("leader_path_rate",),
        "theta_0'",
        f"/ {U_SCALE:g} m/s",
        _coordination,
        "`observe_coordination`",
    ),
    ObservationRow(
        ("speed_factor_{d}m",),
        "abs(dp_i/ds) - 1 of the own offset path at theta + d",
        "-",
        _coordination,
        "`observe_coordination`",
    ),
    ObservationRow(
        ("neighbour{k}_fwd", "neighbour{k}_left", "neighbour{k}_vfwd", "neighbour{k}_vleft"),
        "position and velocity of vessel k relative to this one",
        f"/ {NBR_POS_SCALE:g} m, / {NBR_VEL_SCALE:g} m/s",
    ),
    ObservationRow(("last_thrust", "last_torque"), "the previous action", "-"),
    ObservationRow(
        ("disturbance_estimate_u", "disturbance_estimate_v", "disturbance_estimate_r"),
        "observer estimate",
        "/ {:g} kN, {:g} kN, {:g} kN m".format(*(DIST_SCALE / 1000.0)),
        _disturbance,
        "`observe_disturbance_estimate`",
    ),
    ObservationRow(
        ("reference_thrust", "reference_torque"),
        "tau_ref / limits",
        "-",
        _residual,
        '`action_mode="residual"`',
    ),
)


def observation_names(cfg) -> list[str]:
    """Names of the per-agent observation entries of the built-in rows, in order."""
    names: list[str] = []
    for row in OBSERVATIONS:
        if not row.present(cfg):
            continue
        if any("{d}" in e for e in row.entries):
            names += [e.format(d=f"{d:g}") for d in cfg.lookahead for e in row.entries]
        elif any("{k}" in e for e in row.entries):
            names += [e.format(k=k) for k in range(1, cfg.n_vessels) for e in row.entries]
        else:
            names += list(row.entries)
    return names


class RewardRow(NamedTuple):
    """One reward term: info key ``reward_<name>``, weighted by the argument ``weight``."""

    name: str
    formula: str  # with w its weight
    weight: str  # the EnvConfig argument


REWARDS = (
    RewardRow(
        "cross_track",
        f"-w min(abs(y_e) / {REWARD_ERR_SCALE:g} m, {REWARD_CLIP:g})",
        "w_cross_track",
    ),
    RewardRow(
        "along_track",
        f"-w min(abs(x_e) / {REWARD_ERR_SCALE:g} m, {REWARD_CLIP:g})",
        "w_along_track",
    ),
    RewardRow(
        "formation",
        f"-w min(e_f / {REWARD_ERR_SCALE:g} m, {REWARD_CLIP:g}), e_f the formation error",
        "w_formation",
    ),
    RewardRow(
        "speed",
        f"-w min(abs(u - u_d) / {REWARD_SPEED_SCALE:g} m/s, {REWARD_CLIP:g})",
        "w_speed",
    ),
    RewardRow(
        "effort",
        "-w mean over the step of (tau_u/max_thrust)^2 + (tau_r/max_torque)^2",
        "w_effort",
    ),
    RewardRow("action_rate", "-w abs(a - a_prev)^2 / 2", "w_action_rate"),
    RewardRow(
        "team",
        f"-w mean over vessels of min(e_f / {REWARD_ERR_SCALE:g} m, {REWARD_CLIP:g}) (shared)",
        "w_team",
    ),
    RewardRow(
        "progress",
        f"+w clip(theta' / {U_SCALE:g} m/s, {PROGRESS_MIN:g}, {PROGRESS_MAX:g})",
        "w_progress",
    ),
    RewardRow("alive", "+w on every step that does not terminate", "w_alive"),
    RewardRow("termination", "-w on the terminating step", "termination_penalty"),
)
REWARD_TERMS = tuple(row.name for row in REWARDS)
TERM_INDEX = {name: k for k, name in enumerate(REWARD_TERMS)}
WEIGHT_KEYS = tuple(row.weight for row in REWARDS)


class TerminationRow(NamedTuple):
    """One termination condition; its code is its position + 1 (0: the episode goes on).
    Later rows are more severe: when several hold, the last one is reported."""

    name: str
    condition: str


TERMINATIONS = (
    TerminationRow("corridor", "abs(y_e) > `corridor` (None switches it off)"),
    TerminationRow("spin_out", f"abs(r) > {SPIN_OUT_RATE:g} rad/s"),
    TerminationRow("overspeed", f"abs((u, v)) > {OVERSPEED:g} m/s"),
    TerminationRow("non_finite", "a position, velocity or observer state is not finite"),
)
# Names of the integer codes of info["termination_reason"] (0: the episode goes on).
TERMINATION_REASONS = ("", *(row.name for row in TERMINATIONS))


def termination_reason(code: int) -> str:
    """The name of ``info["termination_reason"]`` code ``code`` ("" for 0, no termination)."""
    if isinstance(code, bool) or not 0 <= int(code) < len(TERMINATION_REASONS):
        raise ValueError(
            f"termination reason codes are 0..{len(TERMINATION_REASONS) - 1}, got {code!r}"
        )
    return TERMINATION_REASONS[int(code)]


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def observation_table() -> str:
    """The markdown table of the observation rows (docs/environment.md)."""
    lines = ["| entries | meaning | scale |", "|---|---|---|"]
    for row in OBSERVATIONS:
        meaning = row.meaning + (f" (with {row.when})" if row.when else "")
        entries = ", ".join(f"`{e}`" for e in row.entries)
        lines.append(f"| {entries} | {_cell(meaning)} | {row.scale} |")
    return "\n".join(lines) + "\n"


def reward_table(defaults: dict[str, float]) -> str:
    """The markdown table of the reward terms, with the default weights ``defaults``."""
    lines = ["| term | value | weight (default) |", "|---|---|---|"]
    for row in REWARDS:
        weight = f"`{row.weight}` ({defaults[row.weight]:g})"
        lines.append(f"| `{row.name}` | {_cell(row.formula)} | {weight} |")
    return "\n".join(lines) + "\n"


def termination_table() -> str:
    """The markdown table of the termination codes."""
    lines = ["| code | reason | condition, on any vessel |", "|---|---|---|"]
    for code, row in enumerate(TERMINATIONS, start=1):
        lines.append(f"| {code} | `{row.name}` | {_cell(row.condition)} |")
    return "\n".join(lines) + "\n"

"""The built-in observation entries, reward terms and termination conditions, declared once.

Each is one row of a table: its name(s), when it is present, its meaning, its scale or
weight, and the compiled function that computes it (:mod:`usv_envs.terms.rows`).
``observation_names``, the reward-term order (the info keys ``reward_<term>`` and the
``w_<term>`` arguments), the termination codes and the tables of docs/environment.md are
derived from these rows, and :mod:`usv_envs.terms.kernel` generates the code that
calls the functions in row order. The numpy reference
(:class:`usv_envs.terms.features.Features`) computes the same numbers, and the tests hold the
two against each other. User-defined terms are added at construction instead
(:mod:`usv_envs.terms.custom`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

from usv_envs.terms import rows as tk

# Options that switch observation rows on: the EnvConfig test of each, and the name of the
# compiled features' flag for it.
OPTIONS = {
    "observe_coordination": (lambda cfg: bool(cfg.observe_coordination), "observe_coord"),
    "observe_disturbance_estimate": (
        lambda cfg: bool(cfg.observe_disturbance_estimate),
        "observe_dist",
    ),
    "observe_weather": (lambda cfg: bool(cfg.observe_weather), "observe_weather"),
    "residual": (lambda cfg: cfg.action_mode == "residual", "residual"),
}
# The features' constants, declared once and read by name (Features.constants builds them, the
# fused env step packs them into its constants and rebuilds them, envs/step.py): the arrays,
# the scalars with their kinds, then one flag per option.
FEATURE_ARRAYS = ("lookahead", "limits", "scales", "weights")
FEATURE_SCALARS = (("corridor", float), ("frame", int))
FEATURE_FLAGS = tuple(flag for _, flag in OPTIONS.values())
FeatureConstants = NamedTuple(
    "FeatureConstants",
    [(name, Any) for name in (*FEATURE_ARRAYS, *(n for n, _ in FEATURE_SCALARS), *FEATURE_FLAGS)],
)
FeatureConstants.__doc__ = (
    "The features' constants: lookahead (L,) [m], limits (2,) [N, N m], scales (SCALES), "
    "weights (one per reward term), corridor [m] (< 0: none), frame (offset frame code), "
    "and one bool per option (OPTIONS)."
)

_WHEN = {
    "observe_coordination": "`observe_coordination`",
    "observe_disturbance_estimate": "`observe_disturbance_estimate`",
    "observe_weather": "`observe_weather`",
    "residual": '`action_mode="residual"`',
}


class ObservationRow(NamedTuple):
    """Entries of the observation, in order. ``entries`` are name templates: ``{d}`` repeats
    them for each lookahead distance d [m], ``{k}`` for each other vessel k. ``kernel``
    writes them (:mod:`usv_envs.terms.rows`); ``option`` (a key of OPTIONS) switches
    the row on, "" for always."""

    entries: tuple[str, ...]
    meaning: str
    scale: str
    kernel: Callable
    option: str = ""

    def present(self, cfg) -> bool:
        return not self.option or OPTIONS[self.option][0](cfg)


E = "E"  # error_obs_scale in the docs
_COORD = "observe_coordination"
OBSERVATIONS = (
    ObservationRow(
        ("cross_track", "along_track"),
        "y_e, x_e on the vessel's own offset path",
        f"/ {E}",
        tk.obs_path_errors,
    ),
    ObservationRow(
        ("sin_heading_error", "cos_heading_error"),
        "psi - psi_d (LOS heading)",
        "-",
        tk.obs_heading_error,
    ),
    ObservationRow(
        ("sin_heading_to_path", "cos_heading_to_path"),
        "psi - chi_d (path tangent)",
        "-",
        tk.obs_heading_to_path,
    ),
    ObservationRow(
        ("surge_error",), "u - u_d", f"/ {tk.SURGE_ERR_SCALE:g} m/s", tk.obs_surge_error
    ),
    ObservationRow(
        ("surge", "sway", "yaw_rate"),
        "u, v, r",
        f"/ {tk.U_SCALE:g} m/s, {tk.V_SCALE:g} m/s, {tk.R_SCALE:g} rad/s",
        tk.obs_velocities,
    ),
    ObservationRow(
        ("curvature_{d}m",),
        "path curvature at theta + d, each d in `lookahead`",
        f"x {tk.KAPPA_SCALE:g} m",
        tk.obs_curvature,
    ),
    ObservationRow(
        ("formation_error_fwd", "formation_error_left"),
        "offset from the leader's structure point",
        f"/ {E}",
        tk.obs_formation_error,
    ),
    ObservationRow(
        ("path_lag_to_leader", "path_lag_to_team"),
        "theta_0 - theta_i, mean(theta) - theta_i",
        f"/ {E}",
        tk.obs_path_lags,
        _COORD,
    ),
    ObservationRow(
        ("leader_path_rate",), "theta_0'", f"/ {tk.U_SCALE:g} m/s", tk.obs_leader_rate, _COORD
    ),
    ObservationRow(
        ("speed_factor_{d}m",),
        "abs(dp_i/ds) - 1 of the own offset path at theta + d",
        "-",
        tk.obs_speed_factor,
        _COORD,
    ),
    ObservationRow(
        ("neighbour{k}_fwd", "neighbour{k}_left", "neighbour{k}_vfwd", "neighbour{k}_vleft"),
        "position and velocity of vessel k relative to this one",
        f"/ {tk.NBR_POS_SCALE:g} m, / {tk.NBR_VEL_SCALE:g} m/s",
        tk.obs_neighbours,
    ),
    ObservationRow(("last_thrust", "last_torque"), "the previous action", "-", tk.obs_last_action),
    ObservationRow(
        ("disturbance_estimate_u", "disturbance_estimate_v", "disturbance_estimate_r"),
        "observer estimate",
        "/ {:g} kN, {:g} kN, {:g} kN m".format(*(tk.DIST_SCALE / 1000.0)),
        tk.obs_disturbance_estimate,
        "observe_disturbance_estimate",
    ),
    ObservationRow(
        (
            "speed_over_ground",
            "sin_course_to_path",
            "cos_course_to_path",
            "apparent_wind_speed",
            "sin_apparent_wind_angle",
            "cos_apparent_wind_angle",
        ),
        "speed and course (to the path tangent) over ground; the apparent wind's speed and "
        "the angle it comes from off the bow",
        f"/ {tk.U_SCALE:g} m/s, -, / {tk.WIND_SCALE:g} m/s, -",
        tk.obs_weather,
        "observe_weather",
    ),
    ObservationRow(
        ("reference_thrust", "reference_torque"),
        "tau_ref / limits",
        "-",
        tk.obs_reference_input,
        "residual",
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
    """One reward term: info key ``reward_<name>``, weighted by the EnvConfig argument
    ``weight`` (generated from this row: its default and one-line meaning); ``kernel``
    computes it (:mod:`usv_envs.terms.rows`)."""

    name: str
    formula: str  # with w its weight
    weight: str
    default: float
    meaning: str  # of the weight argument
    kernel: Callable


_ERR, _CLIP = f"{tk.REWARD_ERR_SCALE:g} m", f"{tk.REWARD_CLIP:g}"
REWARDS = (
    RewardRow(
        "cross_track",
        f"-w min(abs(y_e) / {_ERR}, {_CLIP})",
        "w_cross_track",
        1.0,
        "weight of the cross-track reward term",
        tk.reward_cross_track,
    ),
    RewardRow(
        "along_track",
        f"-w min(abs(x_e) / {_ERR}, {_CLIP})",
        "w_along_track",
        0.2,
        "weight of the along-track reward term",
        tk.reward_along_track,
    ),
    RewardRow(
        "formation",
        f"-w min(e_f / {_ERR}, {_CLIP}), e_f the formation error",
        "w_formation",
        1.0,
        "weight of the formation reward term",
        tk.reward_formation,
    ),
    RewardRow(
        "speed",
        f"-w min(abs(u - u_d) / {tk.REWARD_SPEED_SCALE:g} m/s, {_CLIP})",
        "w_speed",
        0.2,
        "weight of the surge-speed reward term",
        tk.reward_speed,
    ),
    RewardRow(
        "effort",
        "-w mean over the step of (tau_u/max_thrust)^2 + (tau_r/max_torque)^2",
        "w_effort",
        0.05,
        "weight of the control-effort reward term",
        tk.reward_effort,
    ),
    RewardRow(
        "action_rate",
        "-w abs(a - a_prev)^2 / 2",
        "w_action_rate",
        0.0,
        "weight of the action-change reward term",
        tk.reward_action_rate,
    ),
    RewardRow(
        "team",
        f"-w mean over vessels of min(e_f / {_ERR}, {_CLIP}) (shared)",
        "w_team",
        0.0,
        "weight of the shared team formation term",
        tk.reward_team,
    ),
    RewardRow(
        "progress",
        f"+w clip(theta' / {tk.U_SCALE:g} m/s, {tk.PROGRESS_MIN:g}, {tk.PROGRESS_MAX:g})",
        "w_progress",
        0.0,
        f"weight of the path-progress bonus (path rate / {tk.U_SCALE:g} m/s)",
        tk.reward_progress,
    ),
    RewardRow(
        "alive",
        "+w on every step that does not terminate",
        "w_alive",
        0.0,
        "bonus per step survived",
        tk.reward_alive,
    ),
    RewardRow(
        "termination",
        "-w on the terminating step",
        "termination_penalty",
        50.0,
        "penalty on the step that terminates the episode",
        tk.reward_termination,
    ),
)
REWARD_TERMS = tuple(row.name for row in REWARDS)
TERM_INDEX = {name: k for k, name in enumerate(REWARD_TERMS)}
WEIGHT_KEYS = tuple(row.weight for row in REWARDS)


class TerminationRow(NamedTuple):
    """One termination condition; its code is its position + 1 (0: the episode goes on).
    Later rows are more severe: when several hold, the last one is reported. ``kernel``
    tests one vessel (:mod:`usv_envs.terms.rows`)."""

    name: str
    condition: str
    kernel: Callable


TERMINATIONS = (
    TerminationRow("corridor", "abs(y_e) > `corridor` (None switches it off)", tk.ends_corridor),
    TerminationRow("spin_out", f"abs(r) > {tk.SPIN_OUT_RATE:g} rad/s", tk.ends_spin_out),
    TerminationRow("overspeed", f"abs((u, v)) > {tk.OVERSPEED:g} m/s", tk.ends_overspeed),
    TerminationRow(
        "non_finite", "a position, velocity or observer state is not finite", tk.ends_non_finite
    ),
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
        meaning = row.meaning + (f" (with {_WHEN[row.option]})" if row.option else "")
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

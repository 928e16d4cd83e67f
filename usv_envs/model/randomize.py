"""Per-episode domain randomisation: the ``randomize`` argument draws conditions from ranges
at every reset, from the env's generator (docs/environment.md#domain-randomisation).

Each row of :data:`RANDOMIZED` names a key of ``randomize``, the bounds its range must lie in
and how a drawn value becomes conditions. Keys are drawn in the rows' order, one uniform
number each (an integer for the sea-state code), so the same seed gives the same episodes;
a key left out keeps what the constructor's arguments set.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, NamedTuple

import numpy as np

from usv_envs.model.conditions import BY_NAME, current_velocity, wind_velocity
from usv_envs.model.random_faults import check_fault_draws, drawn_fault_names, drawn_faults
from usv_envs.model.sea_states import MAX_SEA_STATE
from usv_envs.model.weather import MAX_CURRENT_SPEED, MAX_WIND_SPEED


class Randomized(NamedTuple):
    """One key of ``randomize``: a range (low, high) within [lo, hi] [unit]."""

    key: str
    lo: float
    hi: float
    unit: str
    condition: str  # the condition it sets
    integer: bool = False


_MASS, _DAMPING = BY_NAME["plant_mass"], BY_NAME["plant_damping"]
RANDOMIZED = (
    Randomized("sea_state", 0, MAX_SEA_STATE, "WMO code", "sea_state", integer=True),
    Randomized("current_speed", 0.0, MAX_CURRENT_SPEED, "m/s", "current"),
    Randomized("current_direction", -1e4, 1e4, "deg, toward", "current"),
    Randomized("wind_speed", 0.0, MAX_WIND_SPEED, "m/s", "wind"),
    Randomized("wind_direction", -1e4, 1e4, "deg, from", "wind"),
    Randomized("mass_factor", _MASS.low, _MASS.high, "-", "plant_mass"),
    Randomized("damping_factor", _DAMPING.low, _DAMPING.high, "-", "plant_damping"),
)
KEYS = (*(r.key for r in RANDOMIZED), "faults")  # faults: model/random_faults.py
_FAULTS = '{"probability": 0.3, "onset": (0, 100), "torque_bias": (-500, 500)}'
_EXAMPLE = '{"sea_state": (0, 4), "current_speed": (0.0, 1.0), "mass_factor": (0.9, 1.1)}'


def check_randomize(check: Any, name: str) -> None:
    """None, or a mapping of :data:`KEYS` to ranges (low, high), low <= high, within the
    row's bounds (whole numbers for the sea state)."""
    value = check.value(name)
    if value is None:
        return
    if not isinstance(value, Mapping):
        check.fail(name, f"must be None or a mapping of ranges, e.g. {_EXAMPLE}")
    rows = {r.key: r for r in RANDOMIZED}
    for key, bounds in value.items():
        if key == "faults":
            check_fault_draws(check, name, bounds)
            continue
        if key not in rows:
            check.fail(name, f"unknown key {check.short_repr(key)}; keys: {list(KEYS)}")
        row = rows[key]
        check.entry_range(name, key, bounds, row.lo, row.hi, row.integer)


def randomized_names(ranges: Mapping[str, Any] | None) -> set[str]:
    """The conditions the ``randomize`` ranges ``ranges`` draw."""
    rows = {r.key: r for r in RANDOMIZED}
    names = {rows[key].condition for key in ranges or {} if key in rows}
    return names | (drawn_fault_names(ranges["faults"]) if "faults" in (ranges or {}) else set())


def randomized_conditions(cfg: Any, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """The conditions one episode draws from ``cfg.randomize`` (nothing without it): the
    sea-state code, the current, the wind and the plant's mass and damping factors, each
    key drawn uniformly from its range, the others as the arguments set them."""
    ranges = cfg.randomize or {}
    drawn: dict[str, float] = {}
    for row in RANDOMIZED:
        if row.key not in ranges:
            continue
        low, high = ranges[row.key]
        if row.integer:
            drawn[row.key] = float(rng.integers(int(low), int(high) + 1))
        else:
            drawn[row.key] = float(rng.uniform(low, high))
    out: dict[str, np.ndarray] = {}
    if "sea_state" in drawn:
        out["sea_state"] = np.array([drawn["sea_state"]])
    if {"current_speed", "current_direction"} & drawn.keys():
        speed = drawn.get("current_speed", cfg.current_speed)
        out["current"] = current_velocity(
            speed, drawn.get("current_direction", cfg.current_direction)
        )
    if {"wind_speed", "wind_direction"} & drawn.keys():
        speed = drawn.get("wind_speed", cfg.wind_speed)
        out["wind"] = wind_velocity(speed, drawn.get("wind_direction", cfg.wind_direction))
    if "mass_factor" in drawn:
        out["plant_mass"] = np.array([drawn["mass_factor"]])
    if "damping_factor" in drawn:
        out["plant_damping"] = np.array([drawn["damping_factor"]])
    if "faults" in ranges:  # drawn after the ranges, vessel by vessel
        out.update(drawn_faults(cfg, ranges["faults"], rng))
    return out


def randomize_table() -> str:
    """The Markdown table of the keys (docs/environment.md#domain-randomisation)."""
    rows = ["| key | range within | unit | sets |", "|---|---|---|---|"]
    sets = {
        "sea_state": "`sea_state` (a whole code, both ends included)",
        "current_speed": "`current` (with the direction)",
        "current_direction": "`current` (with the speed)",
        "wind_speed": "`wind` (with the direction)",
        "wind_direction": "`wind` (with the speed)",
        "mass_factor": "`plant_mass`: the true hull's M times it",
        "damping_factor": "`plant_damping`: the true hull's D(nu) times it",
        "faults": "each vessel's actuator faults, with a probability (below)",
    }
    for r in RANDOMIZED:
        rows.append(f"| `{r.key}` | [{r.lo:g}, {r.hi:g}] | {r.unit} | {sets[r.key]} |")
    rows.append(f"| `faults` | a mapping, e.g. `{_FAULTS}` | - | {sets['faults']} |")
    return "\n".join(rows) + "\n"

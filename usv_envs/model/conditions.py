"""Conditions: the per-env and per-vessel physics a scenario sets at each reset
(docs/model.md#conditions).

A condition is a declared block of the simulation state with a declared default, written at
reset and read by name in the physics kernel. Each row of :data:`CONDITIONS` gives its name,
its shape per env (``"n_vessels"`` for one value per vessel), its default, its bounds, its
meaning and the info entry that reports it. From the rows derive the state layout
(:data:`usv_envs.core.state.STATE_BLOCKS`), the defaults a new state starts from, the record
of one vessel's conditions that the kernel's laws read by name
(:data:`usv_envs.core.state.Conditions`), the checks of what a :class:`~usv_envs.Scenario`
hands the env, the info entries and the docs table.

The rows of :data:`CONDITION_ARGUMENTS` are the constructor arguments that set conditions
for every episode (``EnvConfig`` declares one argument per row), and
:func:`argument_conditions` maps their values to conditions.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any, NamedTuple

import numpy as np

from usv_envs.model.sea_states import MAX_SEA_STATE
from usv_envs.model.weather import MAX_CURRENT_SPEED, MAX_WIND_SPEED

MAX_BIAS = 1e9  # [N, N m]: the largest actuator limits accepted (the applied force is clipped)
MAX_ONSET = 1e7  # [s]: the longest episode accepted


class Condition(NamedTuple):
    """One condition: a block of per-env state (``shape`` after the env axis)."""

    name: str
    shape: tuple[int | str, ...]
    default: float
    low: float  # bounds of each entry, or of the vector's length if it is ``norm``
    high: float
    doc: str
    info: str  # the info entry that reports it (in the infos of an env with conditions)
    norm: str = ""  # what the bounds hold if not each entry: the vector's length ("speed")
    integer: bool = False  # whether each entry must be a whole number (a code)


CONDITIONS = (
    Condition(
        "sea_state",
        (1,),
        -1.0,
        -1.0,
        float(MAX_SEA_STATE),
        "WMO sea-state code 0-6 of the waves (docs/model.md#sea-states), or -1 for the sea "
        "the env's sea_state name sets",
        info="sea_state",
        integer=True,
    ),
    Condition(
        "current",
        (2,),
        0.0,
        0.0,
        MAX_CURRENT_SPEED,
        "ocean current velocity over ground, earth frame (x east, y north) [m/s]",
        info="current",
        norm="speed",
    ),
    Condition(
        "wind",
        (2,),
        0.0,
        0.0,
        MAX_WIND_SPEED,
        "wind velocity over ground at 10 m, earth frame: where the air moves toward [m/s]",
        info="wind",
        norm="speed",
    ),
    Condition(
        "plant_mass",
        (1,),
        1.0,
        0.5,
        2.0,
        "factor on the true hull's mass and inertia M (the controller's model keeps its own) [-]",
        info="plant_mass",
    ),
    Condition(
        "plant_damping",
        (1,),
        1.0,
        0.5,
        2.0,
        "factor on the true hull's damping D(nu) [-]",
        info="plant_damping",
    ),
    Condition(
        "effectiveness",
        ("n_vessels", 2),
        1.0,
        0.0,
        1.0,
        "actuator effectiveness per vessel: applied / commanded (thrust, torque) [-]",
        info="actuator_effectiveness",
    ),
    Condition(
        "bias",
        ("n_vessels", 2),
        0.0,
        -MAX_BIAS,
        MAX_BIAS,
        "actuator bias per vessel, added to the applied (thrust [N], torque [N m])",
        info="actuator_bias",
    ),
    Condition(
        "saturation",
        ("n_vessels", 2),
        1.0,
        0.0,
        1.0,
        "actuator saturation per vessel: the fraction of the limits it can deliver [-]",
        info="actuator_saturation",
    ),
    Condition(
        "stuck",
        ("n_vessels", 2),
        0.0,
        0.0,
        1.0,
        "stuck actuators per vessel: 1 where it delivers stuck_at, whatever the command [-]",
        info="actuator_stuck",
    ),
    Condition(
        "stuck_at",
        ("n_vessels", 2),
        0.0,
        -MAX_BIAS,
        MAX_BIAS,
        "what a stuck actuator delivers per vessel (thrust [N], torque [N m])",
        info="actuator_stuck_at",
    ),
    Condition(
        "fault_onset",
        ("n_vessels", 1),
        0.0,
        0.0,
        MAX_ONSET,
        "when a vessel's actuator faults start, into the episode [s] (healthy before)",
        info="fault_onset",
    ),
    Condition(
        "fault_end",
        ("n_vessels", 1),
        MAX_ONSET,
        0.0,
        MAX_ONSET,
        "when a vessel's actuator faults end, into the episode [s] (healthy from then on)",
        info="fault_end",
    ),
    Condition(
        "fault_period",
        ("n_vessels", 1),
        0.0,
        0.0,
        MAX_ONSET,
        "period of an intermittent fault from its onset [s] (0: acts without a break)",
        info="fault_period",
    ),
    Condition(
        "fault_duty",
        ("n_vessels", 1),
        1.0,
        0.0,
        1.0,
        "share of each period an intermittent fault acts, at the period's start [-]",
        info="fault_duty",
    ),
)
CONDITION_NAMES = tuple(c.name for c in CONDITIONS)
BY_NAME = {c.name: c for c in CONDITIONS}
# The keys of an actuator_faults spec: the condition and column each sets (a stuck_at key
# also sets its channel's stuck flag: STUCK_KEYS).
FAULT_KEYS = {
    "thrust_effectiveness": ("effectiveness", 0),
    "torque_effectiveness": ("effectiveness", 1),
    "thrust_bias": ("bias", 0),  # [N]
    "torque_bias": ("bias", 1),  # [N m]
    "thrust_saturation": ("saturation", 0),  # [-] of max_thrust
    "torque_saturation": ("saturation", 1),  # [-] of max_torque
    "thrust_stuck_at": ("stuck_at", 0),  # [N]
    "torque_stuck_at": ("stuck_at", 1),  # [N m]
    "onset": ("fault_onset", 0),  # [s]
    "end": ("fault_end", 0),  # [s]
    "period": ("fault_period", 0),  # [s]
    "duty": ("fault_duty", 0),  # [-]
}
STUCK_KEYS = ("thrust_stuck_at", "torque_stuck_at")


def wind_velocity(speed: float, direction: float) -> np.ndarray:
    """The earth-frame wind (x, y) [m/s] of ``speed`` [m/s] coming from ``direction`` [deg,
    measured like psi: 0 from +x (east), 90 from +y (north)]: it blows toward direction + 180."""
    return current_velocity(speed, direction + 180.0)


def current_velocity(speed: float, direction: float) -> np.ndarray:
    """The earth-frame current (x, y) [m/s] of ``speed`` [m/s] flowing toward ``direction``
    [deg, measured like the heading psi: 0 along +x (east), 90 along +y (north)]."""
    quarter, rest = divmod(direction, 90.0)
    if rest == 0.0:  # exact along the axes (cos 90 deg is not 0 in floating point)
        unit = ((1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0))[int(quarter) % 4]
    else:
        angle = math.radians(direction)
        unit = (math.cos(angle), math.sin(angle))
    return np.array([speed * unit[0], speed * unit[1]])


def shape_of(condition: Condition, n_vessels: int) -> tuple[int, ...]:
    """The condition's shape for one env of ``n_vessels`` vessels."""
    return tuple(n_vessels if d == "n_vessels" else int(d) for d in condition.shape)


def default_conditions(n_vessels: int) -> dict[str, np.ndarray]:
    """Every condition at its declared default, for one env."""
    return {c.name: np.full(shape_of(c, n_vessels), c.default) for c in CONDITIONS}


def checked_conditions(values: Any, n_vessels: int, where: str) -> dict[str, np.ndarray]:
    """``values`` (a mapping of condition names to arrays, for one env) as float64 arrays of
    the declared shapes, conditions it leaves out at their defaults.

    Raises ValueError naming ``where`` (the method and the sub-env) for a value that is not a
    mapping of declared names to finite numbers of the declared shape within the bounds.
    """
    if not isinstance(values, Mapping):
        raise ValueError(
            f"{where} must return a mapping of conditions, got {type(values).__name__}"
        )
    unknown = [k for k in values if k not in CONDITION_NAMES]
    if unknown:
        raise ValueError(
            f"{where}: unknown condition {unknown[0]!r}; conditions: {CONDITION_NAMES}"
        )
    out = default_conditions(n_vessels)
    for condition in CONDITIONS:
        if condition.name not in values:
            continue
        name, shape = condition.name, shape_of(condition, n_vessels)
        try:
            value = np.array(values[name], dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"{where}: {name} must be numbers of shape {shape}") from None
        if value.shape != shape:
            raise ValueError(f"{where}: {name} has shape {value.shape}, expected {shape}")
        if not np.all(np.isfinite(value)):
            raise ValueError(f"{where}: {name} must be finite, got {value.tolist()}")
        if condition.integer and np.any(value != np.round(value)):
            raise ValueError(f"{where}: {name} must be whole numbers, got {value.tolist()}")
        size = np.linalg.norm(value) if condition.norm else value
        if np.any(size < condition.low) or np.any(size > condition.high):
            what = f"its {condition.norm}" if condition.norm else "each entry"
            raise ValueError(
                f"{where}: {name}: {what} must be in [{condition.low:g}, {condition.high:g}], "
                f"got {value.tolist()}"
            )
        out[name] = value
    return out


def conditions_table() -> str:
    """The Markdown table of the conditions (docs/model.md#conditions)."""
    rows = ["| condition | shape per env | default | bounds | meaning |", "|---|---|---|---|---|"]
    for c in CONDITIONS:
        shape = "(" + ", ".join(str(d) for d in c.shape) + ("," if len(c.shape) == 1 else "") + ")"
        bounds = f"{c.norm} <= {c.high:g}" if c.norm else f"[{c.low:g}, {c.high:g}]"
        rows.append(f"| `{c.name}` | `{shape}` | {c.default:g} | {bounds} | {c.doc} |")
    return "\n".join(rows) + "\n"


def faults_of(
    faults: Mapping[str, Mapping[str, float]] | None, n_vessels: int
) -> dict[str, np.ndarray]:
    """The conditions that ``faults`` (the ``actuator_faults`` argument: agent name -> a spec
    of FAULT_KEYS, e.g. {"thrust_effectiveness": 0.5, "torque_bias": 200.0}) sets; a vessel
    or a key it leaves out is at the condition's default."""
    names = dict.fromkeys([*(name for name, _ in FAULT_KEYS.values()), "stuck"])
    values = {name: np.full(shape_of(BY_NAME[name], n_vessels), BY_NAME[name].default)
              for name in names}  # fmt: skip
    for agent, spec in (faults or {}).items():
        i = int(agent.removeprefix("usv_"))
        for key, number in spec.items():
            name, column = FAULT_KEYS[key]
            values[name][i, column] = float(number)
            if key in STUCK_KEYS:
                values["stuck"][i, column] = 1.0
    return values


class ConditionArgument(NamedTuple):
    """A constructor argument that sets conditions for every episode.

    A number is checked against ``low`` and ``high`` [``unit``]; anything else by ``check``,
    called as ``check(checker, name, n_vessels)`` with the config's checker (its ``value``,
    ``number``, ``at_most`` and ``fail`` methods, usv_envs.config_checks.Checker)."""

    name: str
    default: Any
    doc: str
    low: float = -math.inf
    high: float = math.inf
    unit: str = ""
    check: Callable[[Any, str, int], None] | None = None


_FAULT_EXAMPLE = '{"thrust_effectiveness": 0.5}'


def _check_faults(check: Any, name: str, n_vessels: int) -> None:
    """None, or a mapping of agent names (``usv_0`` ...) to mappings of the effectiveness
    keys to numbers in the effectiveness row's bounds."""
    value = check.value(name)
    if value is None:
        return
    if not isinstance(value, Mapping):
        check.fail(name, "must be a mapping of agent names to fault specs")
    agents = [f"usv_{i}" for i in range(n_vessels)]
    for agent, spec in value.items():
        if agent not in agents:
            check.fail(name, f"{check.short_repr(agent)} is not an agent; agents: {agents}")
        if not isinstance(spec, Mapping):
            check.fail(name, f"the spec of {agent} must be a mapping, e.g. {_FAULT_EXAMPLE}")
        for key, number in spec.items():
            if key not in FAULT_KEYS:
                check.fail(
                    name, f"{agent}: unknown key {check.short_repr(key)}; keys: {list(FAULT_KEYS)}"
                )
            number = check.plain(number)
            if isinstance(number, bool) or not isinstance(number, int | float):
                check.fail(name, f"{agent}: {key} must be a number")
            row = BY_NAME[FAULT_KEYS[key][0]]
            if not row.low <= number <= row.high:
                check.fail(name, f"{agent}: {key} must be in [{row.low:g}, {row.high:g}]")


CONDITION_ARGUMENTS = (
    ConditionArgument(
        "current_speed",
        0.0,
        f"ocean current speed over ground [m/s], at most {MAX_CURRENT_SPEED:g}",
        0.0,
        MAX_CURRENT_SPEED,
        "m/s",
    ),
    ConditionArgument(
        "current_direction",
        0.0,
        "direction the current flows toward [deg], measured like the heading psi",
        -1e4,
        1e4,
        "degrees",
    ),
    ConditionArgument(
        "wind_speed",
        0.0,
        f"mean wind speed at 10 m [m/s], at most {MAX_WIND_SPEED:g}",
        0.0,
        MAX_WIND_SPEED,
        "m/s",
    ),
    ConditionArgument(
        "wind_direction",
        0.0,
        "direction the wind comes from [deg], measured like the heading psi",
        -1e4,
        1e4,
        "degrees",
    ),
    ConditionArgument(
        "actuator_faults",
        None,
        "per-vessel actuator faults from `onset` to `end` [s], intermittent with `period` [s] "
        "and `duty` [-]: effectiveness and saturation in [0, 1], bias and stuck_at [N, N m] "
        "per channel: "
        '`{"usv_1": {"thrust_effectiveness": 0.5, "torque_stuck_at": 0.0, "onset": 60.0}}`',
        check=_check_faults,
    ),
)


def argument_conditions(cfg: Any) -> dict[str, np.ndarray]:
    """The conditions that the arguments of :data:`CONDITION_ARGUMENTS` (attributes of
    ``cfg``, an EnvConfig) set for every episode."""
    code = cfg.sea_state if isinstance(cfg.sea_state, int) else -1  # a name: the named sea
    return {
        "sea_state": np.array([float(code)]),
        "current": current_velocity(cfg.current_speed, cfg.current_direction),
        "wind": wind_velocity(cfg.wind_speed, cfg.wind_direction),
        **faults_of(cfg.actuator_faults, cfg.n_vessels),
    }


def at_defaults(conditions: Mapping[str, np.ndarray]) -> bool:
    """Whether every condition of ``conditions`` (one env's) is at its declared default."""
    return all(np.all(np.asarray(v) == BY_NAME[k].default) for k, v in conditions.items())

"""Validated, flat constructor arguments of the formation envs."""

from __future__ import annotations

import dataclasses
import math
import reprlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from usv_envs.envs.scenario_base import Scenario
from usv_envs.params import MODEL_ERROR_SIDES, OFFSET_FRAMES, RD_SOURCES
from usv_envs.paths import PATHS, Path, make_path

SCENARIOS = ("paper", "random")
SEA_STATES = {  # name -> (calibration, enabled)
    "calm": ("calibrated", False),
    "paper": ("calibrated", True),
    "paper_literal": ("literal_deg", True),
    "paper_literal_rad": ("literal_rad", True),
}
ACTION_MODES = ("full", "residual")
RENDER_MODES = ("human", "rgb_array")


def short_repr(value: Any) -> str:
    """A repr for error messages, cut short: a huge value must not build a huge message."""
    return _REPR.repr(value)


_REPR = reprlib.Repr()
_REPR.maxstring = _REPR.maxother = 80


def _plain(value: Any) -> Any:
    """numpy scalars as the Python numbers they stand for (``np.int64(3)`` is an int here),
    numpy arrays as (nested) tuples of them: a config compares, hashes and prints plainly."""
    if isinstance(value, np.ndarray):
        items = value.tolist()
        return tuple(map(_tuples, items)) if isinstance(items, list) else items
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    return value


def _tuples(value: Any) -> Any:
    return tuple(map(_tuples, value)) if isinstance(value, list) else value


def _arg(default: Any, doc: str) -> Any:
    """A constructor argument: its default and its one-line meaning (docs/environment.md's
    arguments table is generated from these)."""
    return dataclasses.field(default=default, metadata={"doc": doc})


class ConfigError(ValueError, TypeError):
    """A bad constructor argument: an unknown key (TypeError) or a bad value (ValueError)."""


@dataclass(frozen=True)
class EnvConfig:
    """Every constructor argument of the formation envs, with its default.

    See the env docstring (``usv_envs.envs.formation.FormationParallelEnv``) for meanings.
    """

    n_vessels: int = _arg(3, "number of vessels; `usv_0` leads")
    scenario: Any = _arg(
        "paper", "`paper` (fixed start and path), `random` (drawn at each reset) or a `Scenario`"
    )
    path: Any = _arg(
        "paper", "`paper`, `uturn`, `line`, waypoints `[(x, y), ...]` or a `Path` (paper scenario)"
    )
    formation: Any = _arg(None, "offsets `[(x, y), ...]` [m], one per vessel; None: line abreast")
    offset_frame: str | None = _arg(None, "`earth` or `path`; None: earth (paper), path (random)")
    sea_state: str = _arg("paper", "`calm`, `paper`, `paper_literal` or `paper_literal_rad`")
    sea_scale: float = _arg(1.0, "amplitude factor on the whole sea disturbance")
    model_error: str = _arg(
        "controller", "which side carries the model error: `controller`, `plant`, `none`"
    )
    mass_factor: float = _arg(0.9, "mass factor of the erroneous model")
    damping_factor: float = _arg(1.1, "damping factor of the erroneous model")
    observer: bool = _arg(True, "the reference controller uses the disturbance observer")
    sync_gain: float = _arg(0.0, "reference controller's coordination gain k_s [1/s]")
    rd_source: str = _arg("analytic", "desired yaw rate: `analytic`, `prefilter` or `numerical`")
    action_mode: str = _arg("residual", "`residual` (added to the reference) or `full`")
    residual_scale: float | tuple[float, float] = _arg(
        0.2, "residual range as a fraction of the limits; one value or (thrust, torque)"
    )
    max_thrust: float = _arg(7000.0, "actuator limit abs(tau_u) [N]")
    max_torque: float = _arg(30000.0, "actuator limit abs(tau_r) [N m]")
    dt: float = _arg(0.05, "physics step [s]")
    decimation: int | None = _arg(None, "physics steps per env step; None: 5 (residual), 2 (full)")
    max_cycles: int | None = _arg(None, "env steps per episode; None: episode_time / agent period")
    episode_time: float | None = _arg(None, "episode length [s]; None: 500 (paper), 250 (random)")
    corridor: float | None = _arg(250.0, "termination distance from the path [m]; None: off")
    w_cross_track: float = _arg(1.0, "weight of the cross-track reward term")
    w_along_track: float = _arg(0.2, "weight of the along-track reward term")
    w_formation: float = _arg(1.0, "weight of the formation reward term")
    w_speed: float = _arg(0.2, "weight of the surge-speed reward term")
    w_effort: float = _arg(0.05, "weight of the control-effort reward term")
    w_action_rate: float = _arg(0.0, "weight of the action-change reward term")
    w_team: float = _arg(0.0, "weight of the shared team formation term")
    w_progress: float = _arg(0.0, "weight of the path-progress bonus (path rate / 8 m/s)")
    w_alive: float = _arg(0.0, "bonus per step survived")
    termination_penalty: float = _arg(50.0, "penalty on the step that terminates the episode")
    observe_disturbance_estimate: bool = _arg(False, "observations include the observer estimate")
    observe_coordination: bool = _arg(
        False, "observations include path lags, the leader's path rate and speed factors"
    )
    error_obs_scale: float = _arg(50.0, "divides path and formation errors in observations [m]")
    lookahead: tuple[float, ...] = _arg(
        (0.0, 25.0, 50.0, 100.0, 200.0), "distances of the curvature preview [m]"
    )
    random_legs: tuple[int, int] = _arg((3, 5), "random paths: number of legs (low, high)")
    random_leg_length: tuple[float, float] = _arg((300.0, 700.0), "random paths: leg length [m]")
    random_turn: tuple[float, float] = _arg((20.0, 110.0), "random paths: corner turn [deg]")
    random_radius: tuple[float, float] = _arg((150.0, 400.0), "random paths: corner radius [m]")
    random_position_spread: float = _arg(30.0, "random starts: position scatter [m]")
    random_heading_spread: float = _arg(30.0, "random starts: heading scatter [deg]")
    random_speed: tuple[float, float] = _arg((6.0, 10.0), "random starts: surge speed [m/s]")
    render_mode: str | None = _arg(None, "`rgb_array`, `human` or None")
    diagnostics: bool = _arg(True, "per-step info diagnostics; False: termination entries only")
    num_threads: int = _arg(1, "numba threads over sub-envs (vector env); keep 1 beside torch")
    backend: str = _arg("numba", "observations and rewards: `numba` or the `numpy` reference")

    # ------------------------------------------------------------------ derived
    @property
    def frame(self) -> str:
        if self.offset_frame is not None:
            return self.offset_frame
        return self.scenario_object.offset_frame(self)

    @property
    def steps_per_action(self) -> int:
        if self.decimation is not None:
            return self.decimation
        return 5 if self.action_mode == "residual" else 2

    @property
    def residual_scales(self) -> tuple[float, float]:
        """(thrust, torque) residual fractions of the actuator limits."""
        scale = self.residual_scale
        if isinstance(scale, Sequence | np.ndarray):
            return (float(scale[0]), float(scale[-1]))
        return (float(scale), float(scale))

    @property
    def agent_period(self) -> float:
        return self.dt * self.steps_per_action

    @property
    def horizon(self) -> float:
        if self.episode_time is not None:
            return self.episode_time
        return self.scenario_object.episode_time(self)

    @property
    def scenario_object(self) -> Scenario:
        """The :class:`Scenario` behind ``scenario`` (a built-in name or an instance)."""
        from usv_envs.envs.scenario import scenario_of

        return scenario_of(self)

    @property
    def cycles(self) -> int:
        if self.max_cycles is not None:
            return self.max_cycles
        return max(1, round(self.horizon / self.agent_period))

    # ------------------------------------------------------------------ construction
    @classmethod
    def keys(cls) -> list[str]:
        return [f.name for f in dataclasses.fields(cls)]

    @classmethod
    def arguments_table(cls) -> str:
        """The Markdown table of every argument, its default and meaning."""
        rows = ["| argument | default | meaning |", "|---|---|---|"]
        for f in dataclasses.fields(cls):
            rows.append(f"| `{f.name}` | `{f.default!r}` | {f.metadata['doc']} |")
        return "\n".join(rows) + "\n"

    @classmethod
    def from_kwargs(
        cls, kwargs: Mapping[str, Any], fixed: Mapping[str, Any] | None = None
    ) -> EnvConfig:
        """Validate ``kwargs``; unknown keys raise :class:`ConfigError` listing the valid ones.

        ``fixed`` holds arguments an env pins (e.g. ``n_vessels=1``); passing another value
        for them is an error.
        """
        valid = cls.keys()
        fixed = dict(fixed or {})
        unknown = sorted(set(kwargs) - set(valid), key=str)
        if unknown:
            raise ConfigError(
                f"got an unexpected keyword argument {unknown[0]!r} (unknown argument(s) "
                f"{', '.join(short_repr(k) for k in unknown)}; valid arguments: {valid})"
            )
        kwargs = {key: _plain(value) for key, value in kwargs.items()}
        for key, value in fixed.items():
            if key in kwargs and kwargs[key] != value:
                raise ConfigError(
                    f"{key} is fixed to {value!r} in this env, got {short_repr(kwargs[key])}"
                )
        config = cls(**{**kwargs, **fixed})
        config.validate()
        return config

    def validate(self) -> None:
        """Raise :class:`ConfigError` naming the first bad argument. Besides types and
        signs, sizes are bounded (``LIMITS``) so that no accepted value makes a reset or a
        step run out of memory or time, and every reward stays finite."""
        check = _Checker(self)
        check.integer("n_vessels", 1)
        for name, options in self._choices():
            check.choice(name, options)
        for name in ("sea_scale", "sync_gain", *WEIGHTS):
            check.number(name, 0.0)
        for name in ("mass_factor", "damping_factor", "max_thrust", "max_torque", "dt"):
            check.number(name, 0.0, strict=True)
        check.number("error_obs_scale", 0.0, strict=True)
        check.residual_scale()
        check.number("corridor", 0.0, strict=True, optional=True)
        check.number("episode_time", 0.0, strict=True, optional=True)
        check.number("random_position_spread", 0.0)
        check.number("random_heading_spread", 0.0)
        check.integer("decimation", 1, optional=True)
        check.integer("num_threads", 1)
        import numba

        check.at_most("num_threads", numba.config.NUMBA_NUM_THREADS, "numba's thread pool")
        check.integer("max_cycles", 1, optional=True)
        if self.dt > 1.0:
            check.fail("dt", "physics step above 1 s is too coarse for this vessel (0.05 s)")
        check.interval("random_legs", 2, 100, integer=True)
        check.interval("random_leg_length", 1.0)
        check.interval("random_turn", 0.0, 170.0)
        check.interval("random_radius", 1.0)
        check.interval("random_speed", 0.0, 20.0)
        for name in ("observer", "observe_disturbance_estimate", "observe_coordination"):
            check.boolean(name)
        check.boolean("diagnostics")
        check.distances("lookahead")
        check.offsets("formation", self.n_vessels)
        check.limits()
        check.path("path")

    def _choices(self) -> list[tuple[str, Sequence[str]]]:
        choices = [] if isinstance(self.scenario, Scenario) else [("scenario", SCENARIOS)]
        choices += [
            ("sea_state", list(SEA_STATES)),
            ("model_error", MODEL_ERROR_SIDES),
            ("action_mode", ACTION_MODES),
            ("rd_source", RD_SOURCES),
            ("backend", ("numba", "numpy")),
        ]
        if self.offset_frame is not None:
            choices.append(("offset_frame", OFFSET_FRAMES))
        if self.render_mode is not None:
            choices.append(("render_mode", RENDER_MODES))
        return choices


WEIGHTS = (
    "w_cross_track",
    "w_along_track",
    "w_formation",
    "w_speed",
    "w_effort",
    "w_action_rate",
    "w_team",
    "w_progress",
    "w_alive",
    "termination_penalty",
)
MAX_PATH_LENGTH = 200_000.0  # [m]: a path's projection grid grows with its length
# Upper bounds (argument, limit, why): beyond them a reset or step would not fit in memory
# or time, or a reward would overflow.
LIMITS = (
    ("n_vessels", 256, "vessels per formation"),
    ("decimation", 10_000, "physics steps per env step"),
    ("max_cycles", 10**9, "env steps per episode"),
    ("episode_time", 1e7, "seconds per episode"),
    ("sea_scale", 1e3, "times the paper's sea"),
    ("corridor", 1e5, "metres"),
    ("error_obs_scale", 1e5, "metres"),
    ("random_position_spread", 1e4, "metres"),
    ("random_heading_spread", 180.0, "degrees"),
    ("max_thrust", 1e8, "N"),
    ("max_torque", 1e9, "N m"),
    ("sync_gain", 1e3, "1/s"),
    *((name, 1e6, "so that every reward stays finite") for name in WEIGHTS),
)


class _Checker:
    """The checks of :meth:`EnvConfig.validate`, each raising ConfigError on ``config``."""

    def __init__(self, config: EnvConfig) -> None:
        self.config = config

    def fail(self, name: str, why: str) -> None:
        raise ConfigError(f"{name}={short_repr(getattr(self.config, name))}: {why}")

    def value(self, name: str) -> Any:
        return getattr(self.config, name)

    def choice(self, name: str, options: Sequence[str]) -> None:
        if not isinstance(self.value(name), str) or self.value(name) not in options:
            self.fail(name, f"must be one of {list(options)}")

    def number(self, name: str, lo: float, strict: bool = False, optional: bool = False) -> None:
        value = self.value(name)
        if value is None and optional:
            return
        if isinstance(value, bool) or not isinstance(value, int | float):
            self.fail(name, "must be a number")
        if not math.isfinite(value):
            self.fail(name, "must be finite")
        if value < lo or (strict and value == lo):
            self.fail(name, f"must be {'>' if strict else '>='} {lo}")

    def integer(self, name: str, lo: int, optional: bool = False) -> None:
        value = self.value(name)
        if value is None and optional:
            return
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(name, "must be an integer")
        if value < lo:
            self.fail(name, f"must be >= {lo}")

    def boolean(self, name: str) -> None:
        if not isinstance(self.value(name), bool):
            self.fail(name, "must be a bool")

    def at_most(self, name: str, limit: float, what: str) -> None:
        value = self.value(name)
        if value is not None and value > limit:
            self.fail(name, f"must be <= {limit:g} ({what})")

    def limits(self) -> None:
        for name, limit, what in LIMITS:
            self.at_most(name, limit, what)
        if self.config.dt < 1e-4:
            self.fail("dt", "must be >= 0.0001 s (episodes would take billions of steps)")

    def numbers(self, name: str) -> list[float]:
        """The entries of a sequence argument as floats (a string is not a sequence here)."""
        value = self.value(name)
        if isinstance(value, str | bytes) or not isinstance(value, Sequence | np.ndarray):
            self.fail(name, "must be a sequence of numbers")
        try:
            numbers = [float(_plain(v)) for v in value]
        except (TypeError, ValueError):
            self.fail(name, "must be a sequence of numbers")
        if any(isinstance(v, bool | str | bytes) for v in value):
            self.fail(name, "must be a sequence of numbers")
        if not all(math.isfinite(v) for v in numbers):
            self.fail(name, "must be finite")
        return numbers

    def interval(self, name: str, lo: float, hi: float = math.inf, integer: bool = False) -> None:
        numbers = self.numbers(name)
        if len(numbers) != 2:
            self.fail(name, "must be a (low, high) pair of numbers")
        a, b = numbers
        if integer and (a != int(a) or b != int(b)):
            self.fail(name, "must be a (low, high) pair of integers")
        if not (lo <= a <= b <= hi):
            self.fail(name, f"must satisfy {lo} <= low <= high <= {hi}")
        if b > MAX_PATH_LENGTH:
            self.fail(name, f"must be <= {MAX_PATH_LENGTH:g}")

    def residual_scale(self) -> None:
        scale = self.value("residual_scale")
        pair = self.numbers("residual_scale") if not isinstance(scale, int | float) else [scale]
        if isinstance(scale, bool) or len(pair) not in (1, 2) or not all(v >= 0 for v in pair):
            self.fail("residual_scale", "must be a number >= 0 or a (thrust, torque) pair")
        if not all(math.isfinite(v) and v <= 1e3 for v in pair):
            self.fail("residual_scale", "must be finite and <= 1000")

    def distances(self, name: str) -> None:
        numbers = self.numbers(name)
        if not numbers or not all(0 <= x <= MAX_PATH_LENGTH for x in numbers):
            self.fail(name, f"must be non-empty distances in [0, {MAX_PATH_LENGTH:g}] m")
        if len(numbers) > 64:
            self.fail(name, "must have at most 64 distances")

    def offsets(self, name: str, n_vessels: int) -> None:
        value = self.value(name)
        if value is None:
            return
        if isinstance(value, str | bytes) or not isinstance(value, Sequence | np.ndarray):
            self.fail(name, "must be a sequence of (x, y) offsets [m]")
        try:
            offsets = np.array(value, dtype=np.float64)
        except (TypeError, ValueError):
            self.fail(name, "must be a sequence of (x, y) offsets [m]")
        if offsets.ndim != 2 or offsets.shape[1] != 2:
            self.fail(name, "must be a sequence of (x, y) offsets [m]")
        if len(offsets) != n_vessels:
            self.fail(name, f"needs {n_vessels} offsets (one per vessel)")
        if not np.all(np.isfinite(offsets)) or np.abs(offsets).max() > 1e5:
            self.fail(name, "offsets must be finite and within 100 km")

    def path(self, name: str) -> None:
        value = self.value(name)
        if isinstance(value, str) and value not in PATHS:
            self.fail(name, f"must be one of {sorted(PATHS)}, waypoints or a Path")
        if not isinstance(value, str | Path):
            if value is None or isinstance(value, bytes) or not hasattr(value, "__len__"):
                self.fail(name, f"must be one of {sorted(PATHS)}, waypoints or a Path")
            if len(value) > 10_000:
                self.fail(name, "must have at most 10000 waypoints")
        try:
            path = make_path(value)
        except (TypeError, ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
            self.fail(name, f"not a valid path: {exc}")
        if not (path.length <= MAX_PATH_LENGTH):
            self.fail(name, f"path length must be <= {MAX_PATH_LENGTH:g} m")

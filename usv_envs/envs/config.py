"""Validated, flat constructor arguments of the formation envs."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from usv_envs.params import MODEL_ERROR_SIDES, OFFSET_FRAMES, RD_SOURCES
from usv_envs.paths import PATHS, Path

SCENARIOS = ("paper", "random")
SEA_STATES = {  # name -> (calibration, enabled)
    "calm": ("calibrated", False),
    "paper": ("calibrated", True),
    "paper_literal": ("literal_deg", True),
    "paper_literal_rad": ("literal_rad", True),
}
ACTION_MODES = ("full", "residual")
RENDER_MODES = ("human", "rgb_array")


class ConfigError(ValueError, TypeError):
    """A bad constructor argument: an unknown key (TypeError) or a bad value (ValueError)."""


@dataclass(frozen=True)
class EnvConfig:
    """Every constructor argument of the formation envs, with its default.

    See the env docstring (``usv_envs.envs.formation.FormationParallelEnv``) for meanings.
    """

    n_vessels: int = 3
    scenario: str = "paper"
    path: Any = "paper"  # name | waypoints | Path; the paper scenario's path
    formation: Any = None  # offsets [(x, y), ...] [m]; None = default for n and scenario
    offset_frame: str | None = None  # earth | path; None = earth (paper), path (random)
    sea_state: str = "paper"
    sea_scale: float = 1.0
    model_error: str = "controller"
    mass_factor: float = 0.9
    damping_factor: float = 1.1
    observer: bool = True
    sync_gain: float = 0.0  # reference controller's coordination gain k_s [1/s]
    rd_source: str = "analytic"
    action_mode: str = "residual"
    residual_scale: float | tuple[float, float] = 0.2  # one value, or (thrust, torque)
    max_thrust: float = 7000.0  # [N]
    max_torque: float = 30000.0  # [N m]
    dt: float = 0.05  # physics step [s]
    decimation: int | None = None  # physics steps per env step; None = 5 residual, 2 full
    max_cycles: int | None = None  # env steps; None = episode_time / (dt decimation)
    episode_time: float | None = None  # [s]; None = 500 (paper), 250 (random)
    corridor: float | None = 250.0  # termination distance from the path [m]; None = off
    w_cross_track: float = 1.0
    w_along_track: float = 0.2
    w_formation: float = 1.0
    w_speed: float = 0.2
    w_effort: float = 0.05
    w_action_rate: float = 0.0
    w_team: float = 0.0
    w_progress: float = 0.0  # reward for the path-parameter rate / 8 m/s
    w_alive: float = 0.0  # bonus per step survived (full mode from scratch needs it)
    termination_penalty: float = 50.0
    observe_disturbance_estimate: bool = False
    observe_coordination: bool = False  # path-parameter lags, leader rate, speed factors
    error_obs_scale: float = 50.0  # [m] divides path/formation errors and lags in observations
    lookahead: tuple[float, ...] = (0.0, 25.0, 50.0, 100.0, 200.0)  # curvature preview [m]
    random_legs: tuple[int, int] = (3, 5)
    random_leg_length: tuple[float, float] = (300.0, 700.0)  # [m]
    random_turn: tuple[float, float] = (20.0, 110.0)  # corner turn angle [deg]
    random_radius: tuple[float, float] = (150.0, 400.0)  # corner radius [m]
    random_position_spread: float = 30.0  # initial position scatter [m]
    random_heading_spread: float = 30.0  # initial heading scatter [deg]
    random_speed: tuple[float, float] = (6.0, 10.0)  # initial surge speed [m/s]
    render_mode: str | None = None
    diagnostics: bool = True  # per-step info diagnostics; False: termination entries only
    num_threads: int = 1  # numba threads over sub-envs (vector env); keep 1 beside torch
    backend: str = "numba"  # observation/reward computation: numba (fast) | numpy (reference)

    # ------------------------------------------------------------------ derived
    @property
    def frame(self) -> str:
        if self.offset_frame is not None:
            return self.offset_frame
        return "earth" if self.scenario == "paper" else "path"

    @property
    def steps_per_action(self) -> int:
        if self.decimation is not None:
            return self.decimation
        return 5 if self.action_mode == "residual" else 2

    @property
    def residual_scales(self) -> tuple[float, float]:
        """(thrust, torque) residual fractions of the actuator limits."""
        scale = self.residual_scale
        if isinstance(scale, list | tuple):
            return (float(scale[0]), float(scale[-1]))
        return (float(scale), float(scale))

    @property
    def agent_period(self) -> float:
        return self.dt * self.steps_per_action

    @property
    def horizon(self) -> float:
        if self.episode_time is not None:
            return self.episode_time
        return 500.0 if self.scenario == "paper" else 250.0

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
    def from_kwargs(
        cls, kwargs: Mapping[str, Any], fixed: Mapping[str, Any] | None = None
    ) -> EnvConfig:
        """Validate ``kwargs``; unknown keys raise :class:`ConfigError` listing the valid ones.

        ``fixed`` holds arguments an env pins (e.g. ``n_vessels=1``); passing another value
        for them is an error.
        """
        valid = cls.keys()
        fixed = dict(fixed or {})
        unknown = sorted(set(kwargs) - set(valid))
        if unknown:
            raise ConfigError(f"unknown argument(s) {unknown}; valid arguments: {valid}")
        for key, value in fixed.items():
            if key in kwargs and kwargs[key] != value:
                raise ConfigError(f"{key} is fixed to {value!r} in this env, got {kwargs[key]!r}")
        config = cls(**{**kwargs, **fixed})
        config.validate()
        return config

    def validate(self) -> None:
        def fail(name: str, why: str) -> None:
            raise ConfigError(f"{name}={getattr(self, name)!r}: {why}")

        def choice(name: str, options: Sequence[str]) -> None:
            if getattr(self, name) not in options:
                fail(name, f"must be one of {list(options)}")

        def number(name: str, lo: float = -math.inf, strict: bool = False, optional: bool = False):
            value = getattr(self, name)
            if value is None and optional:
                return
            if isinstance(value, bool) or not isinstance(value, int | float):
                fail(name, "must be a number")
            if not math.isfinite(value):
                fail(name, "must be finite")
            if value < lo or (strict and value == lo):
                fail(name, f"must be {'>' if strict else '>='} {lo}")

        def integer(name: str, lo: int, optional: bool = False) -> None:
            value = getattr(self, name)
            if value is None and optional:
                return
            if isinstance(value, bool) or not isinstance(value, int):
                fail(name, "must be an integer")
            if value < lo:
                fail(name, f"must be >= {lo}")

        def interval(name: str, lo: float, hi: float = math.inf) -> None:
            value = getattr(self, name)
            try:
                a, b = (float(v) for v in value)
            except (TypeError, ValueError):
                fail(name, "must be a (low, high) pair of numbers")
            if not (lo <= a <= b <= hi):
                fail(name, f"must satisfy {lo} <= low <= high <= {hi}")

        integer("n_vessels", 1)
        choice("scenario", SCENARIOS)
        choice("sea_state", list(SEA_STATES))
        choice("model_error", MODEL_ERROR_SIDES)
        choice("action_mode", ACTION_MODES)
        choice("rd_source", RD_SOURCES)
        choice("backend", ("numba", "numpy"))
        if self.offset_frame is not None:
            choice("offset_frame", OFFSET_FRAMES)
        if self.render_mode is not None:
            choice("render_mode", RENDER_MODES)
        if not isinstance(self.path, str | Path) and self.path is not None:
            try:
                if len(self.path) < 2:
                    fail("path", "waypoints need at least two points")
            except TypeError:
                fail("path", f"must be one of {sorted(PATHS)}, waypoints or a Path")
        elif isinstance(self.path, str) and self.path not in PATHS:
            fail("path", f"must be one of {sorted(PATHS)}, waypoints or a Path")
        for name in ("sea_scale", "sync_gain", "w_cross_track", "w_along_track", "w_formation"):
            number(name, 0.0)
        for name in ("w_speed", "w_effort", "w_action_rate", "w_team", "w_progress", "w_alive"):
            number(name, 0.0)
        for name in ("termination_penalty",):
            number(name, 0.0)
        for name in (
            "mass_factor",
            "damping_factor",
            "max_thrust",
            "max_torque",
            "dt",
            "error_obs_scale",
        ):
            number(name, 0.0, strict=True)
        scale = self.residual_scale
        pair = scale if isinstance(scale, list | tuple) else (scale,)
        if len(pair) not in (1, 2) or not all(
            isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) and v >= 0
            for v in pair
        ):
            fail("residual_scale", "must be a number >= 0 or a (thrust, torque) pair of them")
        number("corridor", 0.0, strict=True, optional=True)
        number("episode_time", 0.0, strict=True, optional=True)
        number("random_position_spread", 0.0)
        number("random_heading_spread", 0.0)
        integer("decimation", 1, optional=True)
        integer("num_threads", 1)
        import numba

        if self.num_threads > numba.config.NUMBA_NUM_THREADS:
            fail(
                "num_threads", f"must be <= {numba.config.NUMBA_NUM_THREADS} (numba's thread pool)"
            )
        integer("max_cycles", 1, optional=True)
        if self.dt > 1.0:
            fail("dt", "physics step above 1 s is too coarse for this vessel (0.05 s recommended)")
        interval("random_legs", 2)
        interval("random_leg_length", 1.0)
        interval("random_turn", 0.0, 170.0)
        interval("random_radius", 1.0)
        interval("random_speed", 0.0, 20.0)
        if not isinstance(self.observer, bool):
            fail("observer", "must be a bool")
        for name in ("observe_disturbance_estimate", "observe_coordination", "diagnostics"):
            if not isinstance(getattr(self, name), bool):
                fail(name, "must be a bool")
        try:
            lookahead = [float(x) for x in self.lookahead]
        except (TypeError, ValueError):
            fail("lookahead", "must be a sequence of distances [m]")
        if not lookahead or not all(math.isfinite(x) and x >= 0 for x in lookahead):
            fail("lookahead", "must be non-empty, finite and >= 0")
        if self.formation is not None:
            try:
                offsets = [(float(o[0]), float(o[1])) for o in self.formation]
            except (TypeError, ValueError, IndexError):
                fail("formation", "must be a sequence of (x, y) offsets [m]")
            if len(offsets) != self.n_vessels:
                fail("formation", f"needs {self.n_vessels} offsets (one per vessel)")
            if not all(math.isfinite(v) for o in offsets for v in o):
                fail("formation", "offsets must be finite")

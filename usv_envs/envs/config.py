"""Validated, flat constructor arguments of the formation envs."""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from usv_envs.config_checks import Checker, ConfigError, plain, short_repr
from usv_envs.envs.setup import scenario_episode_time, scenario_frame, scenario_of
from usv_envs.model.conditions import (
    CONDITION_ARGUMENTS,
    CONDITION_NAMES,
    argument_conditions,
    at_defaults,
)
from usv_envs.model.params import (
    DAMPING_FACTOR,
    MASS_FACTOR,
    MAX_THRUST,
    MAX_TORQUE,
    MODEL_ERROR_SIDES,
    OFFSET_FRAMES,
    RD_SOURCES,
)
from usv_envs.model.randomize import check_randomize, randomized_names
from usv_envs.model.sea import SEA_STATES
from usv_envs.model.sea_states import MAX_SEA_STATE
from usv_envs.model.weather import CURRENT_VARIATION_KEYS, GUST_KEYS, check_process
from usv_envs.scenarios.base import Scenario
from usv_envs.scenarios.paper import PaperScenario
from usv_envs.scenarios.random import (
    RANDOM_DEFAULTS,
    RANDOM_OPTIONS,
    RandomScenario,
    check_random_options,
)
from usv_envs.terms.custom import CUSTOM_TERM_KEYS, check_terms
from usv_envs.terms.tables import REWARDS, WEIGHT_KEYS, observation_names

SCENARIOS = ("paper", "random")
ACTION_MODES = ("full", "residual")
RENDER_MODES = ("human", "rgb_array")


def _arg(default: Any, doc: str) -> Any:
    """A constructor argument: its default and its one-line meaning (docs/environment.md's
    arguments table is generated from these)."""
    return dataclasses.field(default=default, metadata={"doc": doc})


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
    sea_state: str | int = _arg(
        "paper",
        "`calm`, `paper`, `paper_literal`, `paper_literal_rad`, or a WMO sea-state code 0-6 "
        "(docs/model.md#sea-states)",
    )
    sea_scale: float = _arg(1.0, "amplitude factor on the whole sea disturbance")
    # The arguments that set conditions (current_speed, current_direction, wind_speed,
    # wind_direction, actuator_faults): one per row of model/conditions.py::CONDITION_ARGUMENTS.
    for _row in CONDITION_ARGUMENTS:
        __annotations__[_row.name] = (
            type(_row.default).__name__ if _row.default is not None else "Any"
        )
        vars()[_row.name] = _arg(_row.default, _row.doc)
    del _row
    current_variation: Any = _arg(
        None,
        "the current's first-order Gauss-Markov variation: "
        '`{"speed_std": 0.1, "direction_std": 10.0, "time_constant": 300.0}` [m/s, deg, s]',
    )
    wind_gusts: Any = _arg(
        None,
        'first-order gusts along the mean wind: `{"intensity": 0.15, "time_constant": 10.0}` '
        "(std over the mean speed [-], [s])",
    )
    randomize: Any = _arg(
        None,
        "per-episode ranges of conditions drawn at each reset (docs/environment.md"
        '#domain-randomisation): `{"sea_state": (0, 4), "wind_speed": (0.0, 15.0)}`',
    )
    model_error: str = _arg(
        "controller", "which side carries the model error: `controller`, `plant`, `none`"
    )
    mass_factor: float = _arg(MASS_FACTOR, "mass factor of the erroneous model")
    damping_factor: float = _arg(DAMPING_FACTOR, "damping factor of the erroneous model")
    observer: bool = _arg(True, "the reference controller uses the disturbance observer")
    sync_gain: float = _arg(0.0, "reference controller's coordination gain k_s [1/s]")
    rd_source: str = _arg("analytic", "desired yaw rate: `analytic`, `prefilter` or `numerical`")
    action_mode: str = _arg("residual", "`residual` (added to the reference) or `full`")
    residual_scale: float | tuple[float, float] = _arg(
        0.2, "residual range as a fraction of the limits; one value or (thrust, torque)"
    )
    max_thrust: float = _arg(MAX_THRUST, "actuator limit abs(tau_u) [N]")
    max_torque: float = _arg(MAX_TORQUE, "actuator limit abs(tau_r) [N m]")
    dt: float = _arg(0.05, "physics step [s]")
    decimation: int | None = _arg(None, "physics steps per env step; None: 5 (residual), 2 (full)")
    max_cycles: int | None = _arg(None, "env steps per episode; None: episode_time / agent period")
    episode_time: float | None = _arg(None, "episode length [s]; None: 500 (paper), 250 (random)")
    corridor: float | None = _arg(250.0, "termination distance from the path [m]; None: off")
    # The reward weights (w_cross_track, ..., termination_penalty): one float argument per
    # row of terms/tables.py::REWARDS, with the row's default and meaning.
    for _row in REWARDS:
        __annotations__[_row.weight] = "float"
        vars()[_row.weight] = _arg(_row.default, _row.meaning)
    del _row
    observe_disturbance_estimate: bool = _arg(False, "observations include the observer estimate")
    observe_weather: bool = _arg(
        False,
        "observations include what GNSS and an anemometer measure: speed and course over "
        "ground, the apparent wind's speed and angle",
    )
    observe_coordination: bool = _arg(
        False, "observations include path lags, the leader's path rate and speed factors"
    )
    error_obs_scale: float = _arg(50.0, "divides path and formation errors in observations [m]")
    lookahead: tuple[float, ...] = _arg(
        (0.0, 25.0, 50.0, 100.0, 200.0), "distances of the curvature preview [m]"
    )
    # The random scenario's options (random_legs, ..., random_speed): one argument per row of
    # scenarios/random.py::RANDOM_OPTIONS, with the row's default and meaning.
    for _name, _default, _meaning in RANDOM_OPTIONS:
        __annotations__[f"random_{_name}"] = type(_default).__name__
        vars()[f"random_{_name}"] = _arg(_default, _meaning)
    del _name, _default, _meaning
    render_mode: str | None = _arg(None, "`rgb_array`, `human` or None")
    diagnostics: bool = _arg(True, "per-step info diagnostics; False: termination entries only")
    num_threads: int = _arg(1, "numba threads over sub-envs (vector env); keep 1 beside torch")
    backend: str = _arg("numba", "observations and rewards: `numba` or the `numpy` reference")
    observation_terms: tuple = _arg(
        (), "your own observation entries: `ObservationTerm`s, after the built-in ones"
    )
    reward_terms: tuple = _arg((), "your own reward terms: `RewardTerm`s, added to the reward")
    termination_terms: tuple = _arg(
        (), "your own termination conditions: `TerminationTerm`s, after the built-in ones"
    )

    # ------------------------------------------------------------------ derived
    @property
    def frame(self) -> str:
        if self.offset_frame is not None:
            return self.offset_frame
        return scenario_frame(self)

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
        return scenario_episode_time(self)

    @functools.cached_property
    def scenario_object(self) -> Scenario:
        """The :class:`Scenario` behind ``scenario`` (a built-in name or an instance), made
        once per config: a ``RandomScenario`` of the ``random_*`` arguments is built and
        checked once, not at every reset of every sub-env."""
        return scenario_of(self)

    def terms(self, kind: str) -> tuple:
        """The custom terms of ``kind`` (``observation_terms``, ``reward_terms`` or
        ``termination_terms``): the argument's, then the scenario's own."""
        return getattr(self, kind) + tuple(getattr(self.scenario_object, kind)(self))

    @property
    def user_scenario(self) -> bool:
        """Whether the scenario is user code (a class other than the built-in two), whose
        hooks a reset runs."""
        return type(self.scenario_object) not in (PaperScenario, RandomScenario)

    @property
    def reported_conditions(self) -> tuple[str, ...]:
        """The conditions an episode can move away from their defaults, whose entries the
        infos report: all of them with a scenario's own ``conditions`` method, else those
        the arguments set (a sea-state code, a current, a wind, a fault) or vary
        (``current_variation``, ``wind_gusts``, ``randomize``)."""
        if type(self.scenario_object).conditions is not Scenario.conditions:
            return CONDITION_NAMES
        conditions = argument_conditions(self)
        names = {name for name, value in conditions.items() if not at_defaults({name: value})}
        names |= {"current"} if self.current_variation is not None else set()
        names |= {"wind"} if self.wind_gusts is not None else set()
        names |= randomized_names(self.randomize)
        return tuple(name for name in CONDITION_NAMES if name in names)

    @property
    def has_conditions(self) -> bool:
        """Whether an episode can have a condition away from its default
        (:attr:`reported_conditions`)."""
        return bool(self.reported_conditions)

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
        kwargs = {key: plain(value) for key, value in kwargs.items()}
        faults = kwargs.get("actuator_faults")
        if isinstance(faults, Mapping):  # a copy: the caller's later edits change nothing
            kwargs["actuator_faults"] = {
                a: dict(spec) if isinstance(spec, Mapping) else spec for a, spec in faults.items()
            }
        for key in CUSTOM_TERM_KEYS:  # a list of terms is a tuple here
            if isinstance(kwargs.get(key), list):
                kwargs[key] = tuple(kwargs[key])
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
        signs, sizes are bounded (``config_checks.LIMITS`` and ``MAX_WEIGHT``) so that no
        accepted value makes a reset or a step run out of memory or time, and every reward
        stays finite."""
        check = Checker(self)
        check.integer("n_vessels", 1)
        if isinstance(self.sea_state, int) and not isinstance(self.sea_state, bool):
            check.integer("sea_state", 0)
            check.at_most("sea_state", MAX_SEA_STATE, "the highest WMO code of the table")
        for name, options in self._choices():
            check.choice(name, options)
        for name in ("sea_scale", "sync_gain", *WEIGHT_KEYS):
            check.number(name, 0.0)
        for name in ("mass_factor", "damping_factor", "max_thrust", "max_torque", "dt"):
            check.number(name, 0.0, strict=True)
        check.number("error_obs_scale", 0.0, strict=True)
        check.residual_scale()
        check.number("corridor", 0.0, strict=True, optional=True)
        check.number("episode_time", 0.0, strict=True, optional=True)
        for arg in CONDITION_ARGUMENTS:
            if arg.check is not None:
                arg.check(check, arg.name, self.n_vessels)
            else:
                check.number(arg.name, arg.low)
                check.at_most(arg.name, arg.high, arg.unit)
        check_process(check, "current_variation", CURRENT_VARIATION_KEYS)
        check_process(check, "wind_gusts", GUST_KEYS)
        check_randomize(check, "randomize")
        check.integer("decimation", 1, optional=True)
        check.integer("num_threads", 1)
        import numba

        check.at_most("num_threads", numba.config.NUMBA_NUM_THREADS, "numba's thread pool")
        check.integer("max_cycles", 1, optional=True)
        if self.dt > 1.0:
            check.fail("dt", "physics step above 1 s is too coarse for this vessel (0.05 s)")
        check_random_options(check, lambda option: f"random_{option}")
        self._check_random_scenario_options()
        for name in (
            "observer", "observe_disturbance_estimate", "observe_coordination", "observe_weather"
        ):  # fmt: skip
            check.boolean(name)
        check.boolean("diagnostics")
        check.distances("lookahead")
        check.offsets("formation", self.n_vessels)
        check.limits(WEIGHT_KEYS)
        check.path("path")
        why = check_terms(self, observation_names(self))
        if why is not None:
            raise ConfigError(why)

    def _check_random_scenario_options(self) -> None:
        """A RandomScenario instance brings its own options: the random_* arguments must
        then stay at their defaults (one place sets them)."""
        if not isinstance(self.scenario, RandomScenario):
            return
        for name, default in RANDOM_DEFAULTS.items():
            if getattr(self, f"random_{name}") != default:
                raise ConfigError(
                    f"random_{name} is an option of the scenario=RandomScenario(...) given: "
                    f"pass RandomScenario({name}=...) instead"
                )

    def _choices(self) -> list[tuple[str, Sequence[str]]]:
        choices = [] if isinstance(self.scenario, Scenario) else [("scenario", SCENARIOS)]
        choices += [
            ("model_error", MODEL_ERROR_SIDES),
            ("action_mode", ACTION_MODES),
            ("rd_source", RD_SOURCES),
            ("backend", ("numba", "numpy")),
        ]
        if not isinstance(self.sea_state, int) or isinstance(self.sea_state, bool):
            choices.append(("sea_state", [*SEA_STATES, *range(MAX_SEA_STATE + 1)]))
        if self.offset_frame is not None:
            choices.append(("offset_frame", OFFSET_FRAMES))
        if self.render_mode is not None:
            choices.append(("render_mode", RENDER_MODES))
        return choices


__all__ = ["ACTION_MODES", "SCENARIOS", "SEA_STATES", "ConfigError", "EnvConfig", "short_repr"]

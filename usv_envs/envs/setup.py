"""The set-up and reset steps every formation env shares: the simulated system of a config
and the reset of sub-envs as the scenario draws them."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from usv_envs.config_checks import ConfigError, plain, short_repr
from usv_envs.core.sim import FormationSim, SimConfig
from usv_envs.core.sim_config import build_config
from usv_envs.model.conditions import checked_conditions
from usv_envs.model.params import OFFSET_FRAMES
from usv_envs.model.paths import Path
from usv_envs.model.sea import SEA_STATES
from usv_envs.scenarios import BUILT_IN
from usv_envs.scenarios.base import Scenario
from usv_envs.scenarios.random import RANDOM_DEFAULTS, RandomScenario

if TYPE_CHECKING:
    from usv_envs.envs.config import EnvConfig


def scenario_of(cfg: EnvConfig) -> Scenario:
    """The Scenario object of ``cfg.scenario``: a user's instance, or the built-in one of
    that name (``random`` with the ``random_*`` arguments)."""
    if isinstance(cfg.scenario, Scenario):
        return cfg.scenario
    if cfg.scenario == "random":
        options = {name: getattr(cfg, f"random_{name}") for name in RANDOM_DEFAULTS}
        if options != RANDOM_DEFAULTS:
            return RandomScenario(**options)
    return BUILT_IN[cfg.scenario]


# What a scenario's construction-time methods may return: bounded like the arguments they
# stand for (config_checks.LIMITS), so that no scenario makes a build run out of memory.
MAX_SEGMENTS = 10_000  # path segments per env
MAX_EPISODE_TIME = 1e7  # [s]
MAX_OFFSET = 1e5  # [m]


def _refuse(cfg: EnvConfig, method: str, why: str) -> None:
    raise ConfigError(f"{type(cfg.scenario_object).__name__}.{method} {why}")


def _number(value: Any) -> float | None:
    """``value`` as a float if it is a real number (not a bool), else None."""
    value = plain(value)
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    return float(value)


def scenario_path(cfg: EnvConfig) -> Path:
    """The scenario's ``path``, checked."""
    path = cfg.scenario_object.path(cfg)
    if not isinstance(path, Path):
        _refuse(cfg, "path", f"must return a Path, got {type(path).__name__}")
    if path.n_segments > MAX_SEGMENTS:
        _refuse(cfg, "path", f"returned {path.n_segments} segments, more than {MAX_SEGMENTS}")
    return path


def scenario_max_segments(cfg: EnvConfig) -> int | None:
    """The scenario's ``max_segments``, checked: None or an integer in [1, MAX_SEGMENTS]."""
    value = plain(cfg.scenario_object.max_segments(cfg))
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= MAX_SEGMENTS:
        _refuse(cfg, "max_segments", f"must return None or an integer in [1, {MAX_SEGMENTS}], "
                f"got {short_repr(value)}")  # fmt: skip
    return value


def scenario_frame(cfg: EnvConfig) -> str:
    """The scenario's ``offset_frame``, checked."""
    frame = cfg.scenario_object.offset_frame(cfg)
    if not isinstance(frame, str) or frame not in OFFSET_FRAMES:
        _refuse(cfg, "offset_frame", f"must return one of {list(OFFSET_FRAMES)}, "
                f"got {short_repr(frame)}")  # fmt: skip
    return frame


def scenario_episode_time(cfg: EnvConfig) -> float:
    """The scenario's ``episode_time`` [s], checked: finite, > 0 and at most 1e7 s."""
    value = _number(cfg.scenario_object.episode_time(cfg))
    if value is None or not 0.0 < value <= MAX_EPISODE_TIME:
        _refuse(cfg, "episode_time", f"must return a number of seconds in (0, "
                f"{MAX_EPISODE_TIME:g}], got {short_repr(value)}")  # fmt: skip
    return value


def _tightest_radius(cfg: EnvConfig, path: Path) -> float:
    value = _number(cfg.scenario_object.tightest_radius(cfg, path))
    if value is None or math.isnan(value) or value <= 0.0:
        _refuse(cfg, "tightest_radius", f"must return a radius > 0 [m] (inf for none), got "
                f"{short_repr(value)}")  # fmt: skip
    return value


def formation_offsets(cfg: EnvConfig) -> tuple[tuple[float, float], ...]:
    """The formation: ``cfg.formation`` if given, else the scenario's (checked as the
    argument is)."""
    if cfg.formation is not None:
        offsets = cfg.formation
    else:
        value = cfg.scenario_object.formation(cfg)
        try:
            offsets = np.array(value, dtype=np.float64)
        except (TypeError, ValueError):
            offsets = None
        shape = (cfg.n_vessels, 2)
        if offsets is None or offsets.shape != shape:
            _refuse(cfg, "formation", f"must return {shape[0]} offsets (x, y) [m], got "
                    f"{short_repr(value)}")  # fmt: skip
        if not np.all(np.isfinite(offsets)) or np.abs(offsets).max() > MAX_OFFSET:
            _refuse(cfg, "formation", "must return finite offsets within 100 km")
    return tuple((float(o[0]), float(o[1])) for o in offsets)


def sim_config(cfg: EnvConfig) -> SimConfig:
    """The simulated system of an env config."""
    # A WMO code is a condition of every episode (model/conditions.py::argument_conditions):
    # the named sea is then calm.
    calibration, enabled = SEA_STATES.get(cfg.sea_state, ("calibrated", False))
    path = scenario_path(cfg)
    offsets = formation_offsets(cfg)
    if cfg.frame == "path":
        min_radius = _tightest_radius(cfg, path)
        widest = max(abs(o[1]) for o in offsets)
        if widest >= min_radius:
            raise ConfigError(
                f"formation: offset {widest:.0f} m to the side is wider than the tightest turn "
                f"radius ({min_radius:.0f} m): path-frame offsets would fold over"
            )
    return build_config(
        n_vessels=cfg.n_vessels,
        dt=cfg.dt,
        path=path,
        offsets=offsets,
        offset_frame=cfg.frame,
        disturbance=enabled and cfg.sea_scale > 0,
        calibration=calibration,
        sea_scale=cfg.sea_scale,
        model_error_side=cfg.model_error,
        mass_factor=cfg.mass_factor,
        damping_factor=cfg.damping_factor,
        observer=cfg.observer,
        rd_source=cfg.rd_source,
        sync_gain=cfg.sync_gain,
        max_thrust=cfg.max_thrust,
        max_torque=cfg.max_torque,
        current_variation=cfg.current_variation,
        wind_gusts=cfg.wind_gusts,
    )


def reset_envs(
    sim: FormationSim,
    cfg: EnvConfig,
    sim_cfg: SimConfig,
    envs: Sequence[int],
    rngs: Sequence[np.random.Generator],
) -> None:
    """Reset sub-envs ``envs`` of ``sim`` as the scenario draws them, env ``envs[k]`` from
    generator ``rngs[k]``: its path (if the scenario draws one), its vessels' states and path
    parameters and its conditions, then the simulation's own state (observers, filters,
    sea). One function for the PettingZoo and the vector env, so both draw the same episodes
    from the same seeds.

    Everything the scenario returns is drawn and checked for every env first: a scenario
    method that raises, or returns what the env refuses (:class:`ConfigError`, naming the
    method and the sub-env), leaves the simulation and the generators as they were."""
    saved = [rng.bit_generator.state for rng in rngs]
    try:
        draws = [_draw(sim, cfg, sim_cfg, int(b), rngs[k]) for k, b in enumerate(envs)]
    except BaseException:
        for rng, state in zip(reversed(rngs), reversed(saved), strict=True):
            rng.bit_generator.state = state  # the first saved state of a shared generator
        raise
    for b, (path, *_) in zip(envs, draws, strict=True):
        if path is not None:
            sim.set_path(int(b), path)
    thetas = [d[3] for d in draws]
    theta0 = None if any(t is None for t in thetas) else np.stack(thetas)
    sim.reset(
        rngs,
        np.stack([d[1] for d in draws]),
        np.stack([d[2] for d in draws]),
        envs=[int(b) for b in envs],
        theta0=theta0,
        conditions=[d[4] for d in draws],
    )


def _draw(
    sim: FormationSim, cfg: EnvConfig, sim_cfg: SimConfig, b: int, rng: np.random.Generator
) -> tuple:
    """(new path or None, eta0, nu0, theta0 or None, conditions) of sub-env b's next episode."""
    scenario = cfg.scenario_object
    name = type(scenario).__name__
    path = scenario.reset_path(cfg, rng)
    if path is not None and not isinstance(path, Path):
        raise ConfigError(
            f"{name}.reset_path for sub-env {b} must return a Path or None, got "
            f"{type(path).__name__}"
        )
    if path is not None and path.n_segments > sim.state.max_segments:
        raise ConfigError(
            f"{name}.reset_path for sub-env {b}: the path has {path.n_segments} segments, "
            f"more than max_segments ({sim.state.max_segments})"
        )
    episode_path = sim.paths[b] if path is None else path
    where = f"{name}.initial_state for sub-env {b}"
    start = scenario.initial_state(cfg, sim_cfg, episode_path, rng)
    if not isinstance(start, tuple | list) or len(start) != 2:
        raise ConfigError(f"{where} must return (eta0, nu0), got {type(start).__name__}")
    eta0 = _vessel_rows(start[0], cfg.n_vessels, f"{where}: eta0")
    nu0 = _vessel_rows(start[1], cfg.n_vessels, f"{where}: nu0")
    theta0 = scenario.initial_path_parameters(cfg, sim_cfg, episode_path, eta0)
    if theta0 is not None:
        theta0 = _path_parameters(theta0, cfg.n_vessels, f"{name}.initial_path_parameters "
                                  f"for sub-env {b}")  # fmt: skip
    try:
        conditions = checked_conditions(
            scenario.conditions(cfg, b, rng), cfg.n_vessels, f"{name}.conditions for sub-env {b}"
        )
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    return path, eta0, nu0, theta0, conditions


def _path_parameters(value: object, n_vessels: int, where: str) -> np.ndarray:
    """``value`` as a finite (n_vessels,) float64 array of arc lengths [m], or ConfigError
    naming ``where``."""
    try:
        theta = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ConfigError(f"{where} must be None or numbers of shape ({n_vessels},)") from None
    if theta.shape != (n_vessels,):
        raise ConfigError(f"{where} has shape {theta.shape}, expected ({n_vessels},)")
    if not np.all(np.isfinite(theta)):
        raise ConfigError(f"{where} must be finite")
    return theta


def _vessel_rows(value: object, n_vessels: int, where: str) -> np.ndarray:
    """``value`` as a finite (n_vessels, 3) float64 array, or ConfigError naming ``where``."""
    try:
        rows = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ConfigError(f"{where} must be numbers of shape ({n_vessels}, 3)") from None
    if rows.shape != (n_vessels, 3):
        raise ConfigError(f"{where} has shape {rows.shape}, expected ({n_vessels}, 3)")
    if not np.all(np.isfinite(rows)):
        raise ConfigError(f"{where} must be finite")
    return rows

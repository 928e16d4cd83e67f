"""The set-up and reset steps every formation env shares: the simulated system of a config
and the reset of sub-envs as the scenario draws them."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from usv_envs.config_checks import ConfigError
from usv_envs.core.sim import FormationSim, SimConfig
from usv_envs.core.sim_config import build_config
from usv_envs.model.conditions import checked_conditions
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


def formation_offsets(cfg: EnvConfig) -> tuple[tuple[float, float], ...]:
    """The formation: ``cfg.formation`` if given, else the scenario's."""
    offsets = cfg.formation if cfg.formation is not None else cfg.scenario_object.formation(cfg)
    return tuple((float(o[0]), float(o[1])) for o in offsets)


def sim_config(cfg: EnvConfig) -> SimConfig:
    """The simulated system of an env config."""
    calibration, enabled = SEA_STATES[cfg.sea_state]
    scenario = cfg.scenario_object
    path = scenario.path(cfg)
    offsets = formation_offsets(cfg)
    if cfg.frame == "path":
        min_radius = scenario.tightest_radius(cfg, path)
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
    try:
        conditions = checked_conditions(
            scenario.conditions(cfg, b, rng), cfg.n_vessels, f"{name}.conditions for sub-env {b}"
        )
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    return path, eta0, nu0, theta0, conditions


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

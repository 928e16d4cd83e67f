"""The built-in scenarios of the formation envs, the fixed paper scenario and the random
training one, and the construction and reset steps every env shares.

Everything random is drawn from the generator passed in (the env's ``np_random``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from types import SimpleNamespace
from typing import TYPE_CHECKING, Any

import numpy as np

from usv_envs.conditions import checked_conditions
from usv_envs.envs.config_checks import Checker, ConfigError, plain
from usv_envs.envs.scenario_base import Scenario
from usv_envs.formation_sim import PAPER_OFFSETS, FormationSim, SimConfig, default_offsets
from usv_envs.path_library import waypoint_path
from usv_envs.paths import Path
from usv_envs.scenarios import PAPER_NU0, build_config
from usv_envs.sea import SEA_STATES

if TYPE_CHECKING:
    from usv_envs.envs.config import EnvConfig

RANDOM_TAIL = 3000.0  # the last leg continues this far past the final waypoint [m]


# The random scenario's options, declared once: (name, default, meaning). RandomScenario takes
# them as keywords, and the envs as the flat arguments random_<name> (EnvConfig), which a
# scenario="random" env hands to its RandomScenario.
RANDOM_OPTIONS = (
    ("legs", (3, 5), "random paths: number of legs (low, high)"),
    ("leg_length", (300.0, 700.0), "random paths: leg length [m]"),
    ("turn", (20.0, 110.0), "random paths: corner turn [deg]"),
    ("radius", (150.0, 400.0), "random paths: corner radius [m]"),
    ("position_spread", 30.0, "random starts: position scatter [m]"),
    ("heading_spread", 30.0, "random starts: heading scatter [deg]"),
    ("speed", (6.0, 10.0), "random starts: surge speed [m/s]"),
)
RANDOM_DEFAULTS = {name: default for name, default, _ in RANDOM_OPTIONS}


def check_random_options(check: Checker, name: Callable[[str], str]) -> None:
    """The checks of the random scenario's options; ``name(option)`` is the attribute of
    ``check``'s object that holds it (``random_legs`` in an EnvConfig)."""
    check.interval(name("legs"), 2, 100, integer=True)
    check.interval(name("leg_length"), 1.0)
    check.interval(name("turn"), 0.0, 170.0)
    check.interval(name("radius"), 1.0)
    check.interval(name("speed"), 0.0, 20.0)
    check.number(name("position_spread"), 0.0)
    check.at_most(name("position_spread"), 1e4, "metres")
    check.number(name("heading_spread"), 0.0)
    check.at_most(name("heading_spread"), 180.0, "degrees")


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


class PaperScenario(Scenario):
    """The paper's scenario (docs/model.md#paper-scenario): every vessel at the start of the
    ``path`` argument with its heading and 10 m/s, earth-fixed line-abreast offsets, 500 s."""

    name = "paper"

    def formation(self, cfg: EnvConfig) -> tuple[tuple[float, float], ...]:
        """The paper's offsets for 3 vessels, otherwise 100 m spacing, narrowed so that the
        outermost vessel starts well inside the corridor (every vessel starts at the path's
        start, so its cross-track error is its offset)."""
        if cfg.n_vessels == 3:
            return PAPER_OFFSETS
        ranks = max(1, math.ceil((cfg.n_vessels - 1) / 2))  # vessels on each side
        corridor = math.inf if cfg.corridor is None else cfg.corridor
        return default_offsets(cfg.n_vessels, min(100.0, 0.8 * corridor / ranks))

    def offset_frame(self, cfg: EnvConfig) -> str:
        return "earth"

    def episode_time(self, cfg: EnvConfig) -> float:
        return 500.0

    def initial_state(
        self, cfg: EnvConfig, sim_cfg: SimConfig, path: Path, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray]:
        start = path.evaluate(0.0)
        pose = [float(start["x"]), float(start["y"]), float(start["chi"])]
        return np.tile(pose, (cfg.n_vessels, 1)), np.tile(PAPER_NU0, (cfg.n_vessels, 1))


class RandomScenario(Scenario):
    """The training distribution: at each reset a waypoint path (legs, corner turns to either
    side and radii in the ranges of its options) and each vessel near its own structure
    point, scattered in position, heading and surge speed; path-frame offsets, 250 s.

    Options (keywords, each defaulting to the row of ``RANDOM_OPTIONS``): ``legs`` (low,
    high), ``leg_length`` [m], ``turn`` [deg], ``radius`` [m] (each a (low, high) range),
    ``position_spread`` [m], ``heading_spread`` [deg] and ``speed`` (low, high) [m/s]. The
    envs' ``random_<option>`` arguments set them for ``scenario="random"``. Bad options raise
    ConfigError.
    """

    name = "random"

    def __init__(self, **options: Any) -> None:
        unknown = sorted(set(options) - set(RANDOM_DEFAULTS))
        if unknown:
            raise ConfigError(
                f"RandomScenario got an unknown option {unknown[0]!r}; options: "
                f"{list(RANDOM_DEFAULTS)}"
            )
        values = {**RANDOM_DEFAULTS, **{k: plain(v) for k, v in options.items()}}
        check_random_options(Checker(SimpleNamespace(**values), "RandomScenario "), str)
        for key, value in values.items():
            setattr(self, key, value)

    def options(self) -> dict[str, Any]:
        """The options, by name."""
        return {name: getattr(self, name) for name in RANDOM_DEFAULTS}

    def __repr__(self) -> str:
        changed = {k: v for k, v in self.options().items() if v != RANDOM_DEFAULTS[k]}
        return f"RandomScenario({', '.join(f'{k}={v!r}' for k, v in changed.items())})"

    def path(self, cfg: EnvConfig) -> Path:
        """A placeholder (every reset draws the episode's path)."""
        return waypoint_path([[0.0, 0.0], [1.0, 0.0]], tail=RANDOM_TAIL)

    def max_segments(self, cfg: EnvConfig) -> int:
        return 2 * int(self.legs[1]) + 1  # each leg a line, each corner an arc

    def formation(self, cfg: EnvConfig) -> tuple[tuple[float, float], ...]:
        """Spacing up to 40 m, narrowed so the outermost vessel stays inside the tightest
        turn."""
        ranks = max(1, math.ceil((cfg.n_vessels - 1) / 2))
        return default_offsets(cfg.n_vessels, min(40.0, 0.6 * self.radius[0] / ranks))

    def tightest_radius(self, cfg: EnvConfig, path: Path) -> float:
        return float(self.radius[0])

    def reset_path(self, cfg: EnvConfig, rng: np.random.Generator) -> Path:
        return random_path(self, rng)

    def initial_state(
        self, cfg: EnvConfig, sim_cfg: SimConfig, path: Path, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray]:
        n = cfg.n_vessels
        eta0 = np.empty((n, 3))
        nu0 = np.zeros((n, 3))
        for i, offset in enumerate(sim_cfg.offsets):
            p = path.evaluate(0.0, offset, cfg.frame)
            eta0[i, 0] = float(p["x"]) + rng.uniform(-1.0, 1.0) * self.position_spread
            eta0[i, 1] = float(p["y"]) + rng.uniform(-1.0, 1.0) * self.position_spread
            spread = math.radians(self.heading_spread)
            eta0[i, 2] = float(p["chi"]) + rng.uniform(-spread, spread)
            nu0[i, 0] = rng.uniform(*self.speed)
        return eta0, nu0

    def initial_path_parameters(
        self, cfg: EnvConfig, sim_cfg: SimConfig, path: Path, eta0: np.ndarray
    ) -> np.ndarray:
        """Each vessel's projection onto its own offset path, searched only near s = 0 where
        it was placed: a search over the whole path could pick a later leg that passes near
        the start, and the vessel would chase a structure point kilometres away."""
        window = 2.0 * self.position_spread + 50.0  # [m]
        return np.array(
            [
                path.project(eta0[i, :2], offset, cfg.frame, s_range=(-window, window))
                for i, offset in enumerate(sim_cfg.offsets)
            ]
        )


def random_path(scenario: RandomScenario, rng: np.random.Generator) -> Path:
    """Waypoint path: random heading, leg lengths, corner turns (either side) and radii in
    the ranges of ``scenario``'s options.

    Legs too short for their corner arcs are lengthened, so radii stay in range.
    """
    n_legs = int(rng.integers(scenario.legs[0], scenario.legs[1] + 1))
    heading = rng.uniform(-math.pi, math.pi)
    lengths = rng.uniform(*scenario.leg_length, size=n_legs)
    turns = np.radians(rng.uniform(*scenario.turn, size=n_legs - 1))
    turns *= rng.choice([-1.0, 1.0], size=n_legs - 1)
    radii = rng.uniform(*scenario.radius, size=n_legs - 1)
    tangent = radii * np.tan(np.abs(turns) / 2)
    need = np.concatenate([[0.0], tangent]) + np.concatenate([tangent, [0.0]]) + 20.0
    lengths = np.maximum(lengths, need)
    chi = heading + np.concatenate([[0.0], np.cumsum(turns)])
    steps = lengths[:, None] * np.stack([np.cos(chi), np.sin(chi)], -1)
    waypoints = np.vstack([[0.0, 0.0], np.cumsum(steps, axis=0)])
    return waypoint_path(waypoints, radii, tail=RANDOM_TAIL, name="random")


BUILT_IN: dict[str, Scenario] = {"paper": PaperScenario(), "random": RandomScenario()}

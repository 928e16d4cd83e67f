"""The random training scenario: a waypoint path, starts scattered around the formation and
the options that set their ranges. Everything random is drawn from the generator passed in
(the env's ``np_random``, or the sub-env's)."""

from __future__ import annotations

import math
from collections.abc import Callable
from types import SimpleNamespace
from typing import TYPE_CHECKING, Any

import numpy as np

from usv_envs.config_checks import Checker, ConfigError, plain
from usv_envs.core.sim import default_offsets
from usv_envs.model.path_library import waypoint_path
from usv_envs.model.paths import Path
from usv_envs.scenarios.base import Scenario

if TYPE_CHECKING:
    from usv_envs.core.sim import SimConfig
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

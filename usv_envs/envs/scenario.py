"""Scenarios of the formation envs: the fixed paper scenario and the random training one.

Everything random is drawn from the generator passed in (the env's ``np_random``).
"""

from __future__ import annotations

import math

import numpy as np

from usv_envs.envs.config import SEA_STATES, ConfigError, EnvConfig
from usv_envs.formation_sim import PAPER_OFFSETS, SimConfig, default_offsets
from usv_envs.paths import Path, make_path, waypoint_path
from usv_envs.scenarios import PAPER_NU0, build_config

RANDOM_TAIL = 3000.0  # the last leg continues this far past the final waypoint [m]


def formation_offsets(cfg: EnvConfig) -> tuple[tuple[float, float], ...]:
    """The formation: ``cfg.formation`` if given, else a line abreast suited to the scenario.

    Paper: the paper's offsets for 3 vessels, otherwise 100 m spacing, narrowed so that the
    outermost vessel starts well inside the corridor. Random (path frame):
    spacing up to 40 m, narrowed so the outermost vessel stays inside the tightest turn.
    """
    if cfg.formation is not None:
        return tuple((float(o[0]), float(o[1])) for o in cfg.formation)
    ranks = max(1, math.ceil((cfg.n_vessels - 1) / 2))  # vessels on each side of the leader
    if cfg.scenario == "paper":
        if cfg.n_vessels == 3:
            return PAPER_OFFSETS
        # Every vessel starts at the path's start: the outermost must start inside the corridor.
        corridor = math.inf if cfg.corridor is None else cfg.corridor
        return default_offsets(cfg.n_vessels, min(100.0, 0.8 * corridor / ranks))
    spacing = min(40.0, 0.6 * cfg.random_radius[0] / ranks)
    return default_offsets(cfg.n_vessels, spacing)


def sim_config(cfg: EnvConfig) -> SimConfig:
    """The simulated system of an env config."""
    calibration, enabled = SEA_STATES[cfg.sea_state]
    path = make_path(cfg.path) if cfg.scenario == "paper" else random_path_template()
    offsets = formation_offsets(cfg)
    if cfg.frame == "path":
        min_radius = cfg.random_radius[0] if cfg.scenario == "random" else _min_radius(path)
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


def _min_radius(path: Path) -> float:
    kappa = np.abs(path.segments[:, 5])
    return float(1.0 / kappa.max()) if kappa.max() > 0 else math.inf


def random_path_template() -> Path:
    """A placeholder path with room for the largest random path (replaced at each reset)."""
    return waypoint_path([[0.0, 0.0], [1.0, 0.0]], tail=RANDOM_TAIL)


def max_random_segments(cfg: EnvConfig) -> int:
    # each leg is a line, each corner an arc
    return 2 * int(cfg.random_legs[1]) + 1


def random_path(cfg: EnvConfig, rng: np.random.Generator) -> Path:
    """Waypoint path: random heading, leg lengths, corner turns (either side) and radii.

    Legs too short for their corner arcs are lengthened, so radii stay in range.
    """
    n_legs = int(rng.integers(cfg.random_legs[0], cfg.random_legs[1] + 1))
    heading = rng.uniform(-math.pi, math.pi)
    lengths = rng.uniform(*cfg.random_leg_length, size=n_legs)
    turns = np.radians(rng.uniform(*cfg.random_turn, size=n_legs - 1))
    turns *= rng.choice([-1.0, 1.0], size=n_legs - 1)
    radii = rng.uniform(*cfg.random_radius, size=n_legs - 1)
    tangent = radii * np.tan(np.abs(turns) / 2)
    need = np.concatenate([[0.0], tangent]) + np.concatenate([tangent, [0.0]]) + 20.0
    lengths = np.maximum(lengths, need)
    chi = heading + np.concatenate([[0.0], np.cumsum(turns)])
    steps = lengths[:, None] * np.stack([np.cos(chi), np.sin(chi)], -1)
    waypoints = np.vstack([[0.0, 0.0], np.cumsum(steps, axis=0)])
    return waypoint_path(waypoints, radii, tail=RANDOM_TAIL, name="random")


def initial_state(
    cfg: EnvConfig, sim_cfg: SimConfig, path: Path, rng: np.random.Generator | None
) -> tuple[np.ndarray, np.ndarray]:
    """(eta0, nu0), each (N, 3).

    Paper: every vessel at the path start with its heading and 10 m/s
    (docs/model.md#paper-scenario).
    Random: each vessel near its own structure point at s = 0, scattered in position,
    heading and surge speed.
    """
    n = cfg.n_vessels
    start = path.evaluate(0.0)
    if cfg.scenario == "paper":
        eta0 = np.tile([float(start["x"]), float(start["y"]), float(start["chi"])], (n, 1))
        return eta0, np.tile(PAPER_NU0, (n, 1))
    assert rng is not None
    eta0 = np.empty((n, 3))
    nu0 = np.zeros((n, 3))
    for i, offset in enumerate(sim_cfg.offsets):
        p = path.evaluate(0.0, offset, cfg.frame)
        eta0[i, 0] = float(p["x"]) + rng.uniform(-1.0, 1.0) * cfg.random_position_spread
        eta0[i, 1] = float(p["y"]) + rng.uniform(-1.0, 1.0) * cfg.random_position_spread
        spread = math.radians(cfg.random_heading_spread)
        eta0[i, 2] = float(p["chi"]) + rng.uniform(-spread, spread)
        nu0[i, 0] = rng.uniform(*cfg.random_speed)
    return eta0, nu0


def initial_path_parameters(
    cfg: EnvConfig, sim_cfg: SimConfig, path: Path, eta0: np.ndarray
) -> np.ndarray | None:
    """theta0 (N,) for a random start: each vessel's projection onto its own offset path,
    searched only near s = 0 where it was placed. A search over the whole path can pick a
    later leg that passes near the start (about 1 reset in 100 did: a vessel then chased a
    structure point kilometres away). None for the paper scenario (the default projection).
    """
    if cfg.scenario == "paper":
        return None
    window = 2.0 * cfg.random_position_spread + 50.0  # [m]
    return np.array(
        [
            path.project(eta0[i, :2], offset, cfg.frame, s_range=(-window, window))
            for i, offset in enumerate(sim_cfg.offsets)
        ]
    )

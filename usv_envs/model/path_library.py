"""The named paths and the path builders: the paper's path, a U-turn, a straight line,
smoothed waypoints (lines joined by circular arcs), and :func:`make_path`, which turns a name,
a :class:`~usv_envs.model.paths.Path` or a list of waypoints into a path
(docs/model.md#path-errors)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from usv_envs.model.paths import Path, wrap

PAPER_START = (-1000.0, 200.0)  # where the paper's paths start [m]


def paper_path(tail: float = 3500.0) -> Path:
    """The paper's path as rebuilt in docs/model.md#reference-paths: a line, an S of two
    R = 200 m arcs, a 30 deg kink.

    Starts at (-1000, 200) heading east; the kink is at (-300, 600), s = 300 + 200 pi m.
    ``tail`` is the nominal length of the final 30 deg leg [m].
    """
    quarter = 100.0 * math.pi  # a quarter circle of radius 200 m
    pieces = [(300.0, 0.0), (quarter, 1 / 200), (quarter, -1 / 200), (tail, 0.0, math.radians(30))]
    return Path.from_pieces(PAPER_START, 0.0, pieces, name="paper")


def uturn_path(tail: float = 3500.0) -> Path:
    """The second reading of the paper's path (docs/model.md#reference-paths): 700 m east, a
    CCW semicircle of R = 200 m, a -30 deg kink."""
    pieces = [(700.0, 0.0), (200.0 * math.pi, 1 / 200), (tail, 0.0, math.radians(-30))]
    return Path.from_pieces(PAPER_START, 0.0, pieces, name="uturn")


def line_path(
    start: Sequence[float] = PAPER_START, heading: float = 0.0, length: float = 5000.0
) -> Path:
    """A straight line from ``start`` [m] with ``heading`` [rad]."""
    return Path.from_pieces(start, heading, [(length, 0.0)], name="line")


def waypoint_path(
    waypoints: Sequence[Sequence[float]] | np.ndarray,
    radius: float | Sequence[float] = 200.0,
    tail: float = 0.0,
    name: str = "waypoints",
) -> Path:
    """Lines through waypoints [m] with circular arcs of ``radius`` [m] at the corners.

    ``radius`` is one value or one per interior waypoint. Each arc is tangent to both legs;
    a leg too short for the arcs at its ends raises ``ValueError``. ``tail`` [m] extends the
    last leg beyond the final waypoint.
    """
    wp = np.asarray(waypoints, dtype=np.float64)
    if wp.ndim != 2 or wp.shape[1] != 2 or wp.shape[0] < 2:
        raise ValueError(f"waypoints must have shape (n >= 2, 2), got {wp.shape}")
    if not np.all(np.isfinite(wp)):
        raise ValueError("waypoints must be finite")
    legs = np.diff(wp, axis=0)
    lengths = np.hypot(legs[:, 0], legs[:, 1])
    if np.any(lengths <= 0):
        raise ValueError("consecutive waypoints must differ")
    headings = np.arctan2(legs[:, 1], legs[:, 0])
    n_corners = wp.shape[0] - 2
    radii = np.broadcast_to(np.asarray(radius, dtype=np.float64), (n_corners,))
    if n_corners and not np.all(radii > 0):
        raise ValueError("corner radii must be positive")
    turns = np.array([wrap(headings[k + 1] - headings[k]) for k in range(n_corners)])
    if np.any(np.abs(turns) > math.radians(179.0)):
        raise ValueError("a corner turns back on itself (|turn| > 179 deg)")
    tangent = radii * np.tan(np.abs(turns) / 2)  # distance from corner to arc ends [m]
    before = np.concatenate([[0.0], tangent])
    after = np.concatenate([tangent, [0.0]])
    straight = lengths - before - after
    if np.any(straight < -1e-9):
        k = int(np.argmin(straight))
        raise ValueError(
            f"leg {k} ({lengths[k]:.1f} m) is too short for the corner arcs at its ends "
            f"({before[k] + after[k]:.1f} m); use a smaller radius or longer legs"
        )
    pieces: list[tuple[float, float]] = []
    for k in range(wp.shape[0] - 1):
        extra = tail if k == wp.shape[0] - 2 else 0.0
        if straight[k] + extra > 1e-9:
            pieces.append((float(straight[k] + extra), 0.0))
        if k < n_corners and abs(turns[k]) > 1e-12:
            pieces.append((float(radii[k] * abs(turns[k])), float(np.sign(turns[k]) / radii[k])))
    return Path.from_pieces(wp[0], float(headings[0]), pieces, name=name)


PATHS = {"paper": paper_path, "uturn": uturn_path, "line": line_path}


def make_path(spec: str | Path | Sequence[Sequence[float]]) -> Path:
    """A path from a name (``paper``, ``uturn``, ``line``), a :class:`Path`, or waypoints."""
    if isinstance(spec, Path):
        return spec
    if isinstance(spec, str):
        if spec not in PATHS:
            raise ValueError(
                f"path {spec!r} is not one of {sorted(PATHS)} (or a Path, or waypoints)"
            )
        return PATHS[spec]()
    return waypoint_path(spec)

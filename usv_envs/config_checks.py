"""The checks behind :meth:`usv_envs.envs.config.EnvConfig.validate`: one method per kind of
argument, each raising :class:`ConfigError` that names the argument, and the upper bounds
that keep every accepted configuration within memory, time and finite rewards."""

from __future__ import annotations

import math
import reprlib
from collections.abc import Sequence
from typing import Any

import numpy as np

from usv_envs.model.path_library import PATHS, make_path
from usv_envs.model.paths import Path


class ConfigError(ValueError, TypeError):
    """A bad constructor argument: an unknown key (TypeError) or a bad value (ValueError)."""


def short_repr(value: Any) -> str:
    """A repr for error messages, cut short: a huge value must not build a huge message."""
    return _REPR.repr(value)


_REPR = reprlib.Repr()
_REPR.maxstring = _REPR.maxother = 80


def plain(value: Any) -> Any:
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
    ("max_thrust", 1e8, "N"),
    ("max_torque", 1e9, "N m"),
    ("sync_gain", 1e3, "1/s"),
)
MAX_WEIGHT = 1e6  # every reward weight, built-in or custom: so that every reward stays finite


class Checker:
    """The checks of :meth:`EnvConfig.validate`, each raising ConfigError on ``config``."""

    def __init__(self, config: Any, label: str = "") -> None:  # an EnvConfig
        self.config = config
        self.label = label  # before the name in messages (e.g. "RandomScenario ")

    def fail(self, name: str, why: str) -> None:
        raise ConfigError(f"{self.label}{name}={short_repr(getattr(self.config, name))}: {why}")

    def value(self, name: str) -> Any:
        return getattr(self.config, name)

    # For checks declared outside this module (model/conditions.py::CONDITION_ARGUMENTS).
    short_repr = staticmethod(short_repr)
    plain = staticmethod(plain)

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

    def entry_range(
        self, name: str, label: str, bounds: Any, lo: float, hi: float, integer: bool = False
    ) -> None:
        """``bounds``, the entry ``label`` of the mapping argument ``name``: a range
        (low, high) of numbers (whole numbers with ``integer``), lo <= low <= high <= hi
        (:meth:`interval` checks an argument that is itself a range)."""
        bounds = plain(bounds)
        if not isinstance(bounds, tuple | list) or len(bounds) != 2:
            self.fail(name, f"{label} must be a range (low, high)")
        kinds = int if integer else int | float
        if any(isinstance(b, bool) or not isinstance(b, kinds) for b in bounds):
            self.fail(name, f"{label}: {'whole numbers' if integer else 'numbers'} only")
        if not lo <= bounds[0] <= bounds[1] <= hi:
            self.fail(name, f"{label} must be a range low <= high in [{lo:g}, {hi:g}]")

    def at_most(self, name: str, limit: float, what: str) -> None:
        value = self.value(name)
        if value is not None and value > limit:
            self.fail(name, f"must be <= {limit:g} ({what})")

    def limits(self, weights: Sequence[str] = ()) -> None:
        """The upper bounds of LIMITS, and MAX_WEIGHT on the reward weights ``weights``."""
        for name, limit, what in LIMITS:
            self.at_most(name, limit, what)
        for name in weights:
            self.at_most(name, MAX_WEIGHT, "so that every reward stays finite")
        if self.config.dt < 1e-4:
            self.fail("dt", "must be >= 0.0001 s (episodes would take billions of steps)")

    def numbers(self, name: str) -> list[float]:
        """The entries of a sequence argument as floats (a string is not a sequence here)."""
        value = self.value(name)
        if isinstance(value, str | bytes) or not isinstance(value, Sequence | np.ndarray):
            self.fail(name, "must be a sequence of numbers")
        try:
            numbers = [float(plain(v)) for v in value]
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

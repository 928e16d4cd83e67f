"""Slow weather processes per env: the ocean current's variation in speed and direction and
the wind's gusts, each a first-order Gauss-Markov process (docs/model.md#current-and-wind).

A process x with time constant T [s] and stationary std sigma, x' = -x / T + w, is sampled
exactly on the physics grid: x_{k+1} = a x_k + sigma sqrt(1 - a^2) e_k, a = exp(-dt / T), with
e_k unit normals from the env's generator, and it starts from its stationary distribution, so
its mean (0) and variance (sigma^2) do not depend on dt. The current and the wind act with
the value at the start of each physics step, held over its RK4 stages.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, NamedTuple

import numpy as np

from usv_envs.jit.boundary import inlined

MAX_CURRENT_SPEED = 5.0  # [m/s]: the strongest tidal races run at about 4.5 m/s
MAX_WIND_SPEED = 60.0  # [m/s]: beyond the strongest hurricane gusts measured at sea
MAX_TIME_CONSTANT = 1e6  # [s]

# The keys of the current_variation argument and of wind_gusts, with their bounds.
CURRENT_VARIATION_KEYS = {
    "speed_std": (0.0, MAX_CURRENT_SPEED),  # stationary std of the speed [m/s]
    "direction_std": (0.0, 180.0),  # stationary std of the direction [deg]
    "time_constant": (1e-3, MAX_TIME_CONSTANT),  # [s]
}
GUST_KEYS = {
    "intensity": (0.0, 1.0),  # gust std over the mean wind speed [-]
    "time_constant": (1e-3, MAX_TIME_CONSTANT),  # [s]
}


class WeatherKernelParams(NamedTuple):
    """The processes' constants of a kernel call (one physics step dt)."""

    enabled: bool  # a process runs (and draws its normals)
    step: float  # the physics step dt the record is for [s]
    current_decay: float  # a = exp(-dt / T) of the current's variation [-]
    speed_kick: float  # sigma_V sqrt(1 - a^2) [m/s]
    direction_kick: float  # sigma_beta sqrt(1 - a^2) [rad]
    speed_std: float  # sigma_V [m/s], for the initial draw
    direction_std: float  # sigma_beta [rad]
    gust_decay: float  # a of the gusts [-]
    gust_kick: float  # intensity sqrt(1 - a^2) [-], times the mean wind speed
    gust_intensity: float  # gust std over the mean speed [-]


def weather_params(
    dt: float,
    current_variation: Mapping[str, float] | None = None,
    wind_gusts: Mapping[str, float] | None = None,
) -> WeatherKernelParams:
    """The kernel's record for physics step ``dt`` [s] from the ``current_variation`` and
    ``wind_gusts`` arguments (None: off)."""
    cv = dict(current_variation or {})
    gusts = dict(wind_gusts or {})
    a = math.exp(-dt / cv["time_constant"]) if cv else 0.0
    speed_std = float(cv.get("speed_std", 0.0))
    direction_std = math.radians(float(cv.get("direction_std", 0.0)))
    g = math.exp(-dt / gusts["time_constant"]) if gusts else 0.0
    intensity = float(gusts.get("intensity", 0.0))
    return WeatherKernelParams(
        enabled=bool(speed_std > 0 or direction_std > 0 or intensity > 0),
        step=float(dt),
        current_decay=a,
        speed_kick=speed_std * math.sqrt(1.0 - a * a),
        direction_kick=direction_std * math.sqrt(1.0 - a * a),
        speed_std=speed_std,
        direction_std=direction_std,
        gust_decay=g,
        gust_kick=intensity * math.sqrt(1.0 - g * g),
        gust_intensity=intensity,
    )


def initial_weather(params: WeatherKernelParams, rng: np.random.Generator) -> np.ndarray:
    """(speed deviation [m/s], direction deviation [rad], gust factor [-]) drawn from the
    stationary distributions (three normals from ``rng``; nothing when no process runs)."""
    if not params.enabled:
        return np.zeros(3)
    e = rng.standard_normal(3)
    return np.array(
        [params.speed_std * e[0], params.direction_std * e[1], params.gust_intensity * e[2]]
    )


@inlined
def weather_step(params, drift, b, e0, e1, e2):  # pragma: no cover - compiled
    """Advance env b's processes drift[b] = (speed, direction, gust factor) by one physics
    step with the unit normals e0, e1, e2."""
    a, g = params.current_decay, params.gust_decay
    drift[b, 0] = a * drift[b, 0] + params.speed_kick * e0
    drift[b, 1] = a * drift[b, 1] + params.direction_kick * e1
    drift[b, 2] = g * drift[b, 2] + params.gust_kick * e2


@inlined
def varied_current(mean_x, mean_y, d_speed, d_direction):  # pragma: no cover - compiled
    """The current (x, y) [m/s] of mean (mean_x, mean_y) [m/s] with its speed deviation
    d_speed [m/s] and direction deviation d_direction [rad]; the speed is held in
    [0, MAX_CURRENT_SPEED] (the bound of the current condition)."""
    speed = math.hypot(mean_x, mean_y)
    direction = math.atan2(mean_y, mean_x) + d_direction
    speed = min(max(speed + d_speed, 0.0), MAX_CURRENT_SPEED)
    return speed * math.cos(direction), speed * math.sin(direction)


@inlined
def gusty_wind(mean_x, mean_y, gust):  # pragma: no cover - compiled
    """The wind (x, y) [m/s] of mean (mean_x, mean_y) with the gust factor ``gust`` [-]
    along it (the speed held >= 0)."""
    factor = max(1.0 + gust, 0.0)
    return factor * mean_x, factor * mean_y


def check_process(check: Any, name: str, keys: Mapping[str, tuple[float, float]]) -> None:
    """None, or a mapping of ``keys`` to numbers within their bounds (``time_constant``
    required)."""
    value = check.value(name)
    if value is None:
        return
    if not isinstance(value, Mapping):
        check.fail(name, f"must be None or a mapping of {list(keys)} to numbers")
    for key, number in value.items():
        if key not in keys:
            check.fail(name, f"unknown key {check.short_repr(key)}; keys: {list(keys)}")
        number = check.plain(number)
        if isinstance(number, bool) or not isinstance(number, int | float):
            check.fail(name, f"{key} must be a number")
        lo, hi = keys[key]
        if not lo <= number <= hi:
            check.fail(name, f"{key} must be in [{lo:g}, {hi:g}]")
    if "time_constant" not in value:
        check.fail(name, "needs a time_constant [s]")

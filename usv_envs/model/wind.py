"""The wind's force on the hull (docs/model.md#current-and-wind).

The air flows past the hull with the relative velocity (a_u, a_v) [m/s] in the body frame: the
wind over ground minus the hull's velocity over ground (its velocity through the water plus the
current). With the dynamic pressure q = rho_a |a|^2 / 2 and the angle gamma of the flow
(cos gamma = a_u / |a|, sin gamma = a_v / |a|), the loads are

    X = c_x q A_F cos(gamma),  Y = c_y q A_L sin(gamma),  N = -c_n q A_L L sin(2 gamma)

(Fossen's coefficient model for a general hull, written with the flow's own direction: the
drag follows the flow, and for c_n > 0 the side load's centre lies ahead of the centre of
gravity, so the bow falls off downwind).

The hull's damping (docs/model.md#vessel-model) was identified on a hull moving through still
air, so it holds the drag of that air already: the wind's force is what the wind adds, the
load in the wind minus the load in still air, and it is zero without wind.
"""

from __future__ import annotations

from typing import NamedTuple

from usv_envs.jit.boundary import inlined


class WindParams(NamedTuple):
    """Air and the hull's windage (defaults: a 5.2 m open boat with a console)."""

    air_density: float = 1.225  # rho_a at sea level, 15 deg C [kg/m^3]
    frontal_area: float = 2.0  # A_F: beam 2.0 m times 1.0 m of freeboard and console [m^2]
    lateral_area: float = 4.7  # A_L: length 5.2 m times 0.9 m mean height [m^2]
    length: float = 5.2  # L, the moment arm's scale [m]
    c_x: float = 0.6  # surge drag coefficient [-]
    c_y: float = 0.8  # sway drag coefficient [-]
    c_n: float = 0.08  # yaw moment coefficient [-]


@inlined
def air_load(wp, a_u, a_v):  # pragma: no cover - compiled
    """The air's load (surge [N], sway [N], yaw [N m]) for its velocity (a_u, a_v) [m/s]
    over the hull, body frame."""
    q_speed = 0.5 * wp.air_density * (a_u * a_u + a_v * a_v) ** 0.5  # q / |a| [kg/m^2]
    x = wp.c_x * wp.frontal_area * q_speed * a_u
    y = wp.c_y * wp.lateral_area * q_speed * a_v
    n = -wp.c_n * wp.lateral_area * wp.length * 2.0 * 0.5 * wp.air_density * a_u * a_v
    return x, y, n


@inlined
def wind_force(wp, wind_x, wind_y, current_x, current_y, cp, sp, u, v):  # pragma: no cover
    """What the wind (wind_x, wind_y) [m/s over ground, earth frame] adds to the air's load
    on a hull at heading (cos, sin) = (cp, sp) moving at (u, v) [m/s] through a current
    (current_x, current_y) [m/s]: the load in the wind minus that in still air
    (surge [N], sway [N], yaw [N m]; zero without wind)."""
    if wind_x == 0.0 and wind_y == 0.0:
        return 0.0, 0.0, 0.0
    # The hull's velocity over ground, body frame [m/s]; the air's over it is the wind's minus it.
    g_u = u + cp * current_x + sp * current_y
    g_v = v - sp * current_x + cp * current_y
    w_u, w_v = cp * wind_x + sp * wind_y, -sp * wind_x + cp * wind_y
    x1, y1, n1 = air_load(wp, w_u - g_u, w_v - g_v)
    x0, y0, n0 = air_load(wp, -g_u, -g_v)
    return x1 - x0, y1 - y0, n1 - n0

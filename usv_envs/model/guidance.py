"""Serret-Frenet path errors, the path-parameter law and LOS guidance (docs/model.md#path-errors,
#los-guidance, #heading-law).

Compiled scalar functions; the closed-loop kernel inlines them.
"""

from __future__ import annotations

import math

from usv_envs.jit.boundary import inlined
from usv_envs.model.paths import wrap


@inlined
def frenet_errors(x: float, y: float, x_d: float, y_d: float, chi_d: float) -> tuple[float, float]:
    """Along-track x_e and cross-track y_e [m] of eq. (4) (corrected, C3).

    y_e > 0 means the vessel is left of the path.
    """
    return frenet_errors_tangent(x, y, x_d, y_d, math.cos(chi_d), math.sin(chi_d))


@inlined
def frenet_errors_tangent(
    x: float, y: float, x_d: float, y_d: float, c: float, s: float
) -> tuple[float, float]:
    """:func:`frenet_errors` from the path tangent's cos/sin (c, s) instead of its angle [m]."""
    dx = x - x_d
    dy = y - y_d
    return c * dx + s * dy, -s * dx + c * dy


@inlined
def path_parameter_rate(
    speed: float, chi_e: float, x_e: float, k_x: float, speed_factor: float
) -> float:
    """theta_dot of eq. (6) [m/s of arc length]: (U cos chi_e + k_x x_e) / |p'(theta)|."""
    return (speed * math.cos(chi_e) + k_x * x_e) / speed_factor


@inlined
def path_parameter_rate_body(
    u: float, v: float, cos_rel: float, sin_rel: float, x_e: float, k_x: float, sf: float
) -> float:
    """theta_dot of eq. (6) from body velocities [m/s] and cos/sin(psi - chi_d).

    U cos(chi_e) = U cos(psi - chi_d + beta) = u cos(psi - chi_d) - v sin(psi - chi_d), so
    neither the sideslip angle nor a wrap is needed (the RK4 stages use this form).
    """
    return (u * cos_rel - v * sin_rel + k_x * x_e) / sf


@inlined
def los_heading(chi_d: float, y_e: float, beta: float, delta: float) -> float:
    """Desired heading psi_d of eq. (7) (C6: look-ahead Delta) [rad], wrapped."""
    return wrap(chi_d + math.atan(-y_e / delta) - beta)


@inlined
def analytic_rd(
    chi_d_dot: float, y_e: float, y_e_dot: float, beta_dot: float, delta: float
) -> float:
    """r_d = d/dt psi_d, analytic (docs/model.md#heading-law, analytic) [rad/s].

    chi_d_dot - Delta y_e_dot / (Delta^2 + y_e^2) - beta_dot; impulses at kinks are dropped.
    """
    return chi_d_dot - delta * y_e_dot / (delta * delta + y_e * y_e) - beta_dot

"""3-DOF vessel kinematics and kinetics (docs/model.md#vessel-model), and a plant-only RK4.

The env's right-hand side (:func:`usv_envs.core.closed_loop.derivative`) calls the same two laws,
:func:`earth_velocity` and :func:`body_acceleration`, that :func:`plant_rk4` integrates.

The scalar functions are compiled with numba and inlined into the batched closed-loop kernel
(:mod:`usv_envs.core.advance`); :func:`plant_rk4` integrates the bare plant on arrays with any
leading batch axes and is what the physics tests check.
"""

from __future__ import annotations

import math

import numpy as np

from usv_envs.jit.boundary import COUNTED, inlined, jit
from usv_envs.model.params import VesselParams


@inlined
def damping(p: VesselParams, u: float, v: float, r: float) -> tuple[float, float, float]:
    """Diagonal damping coefficients d11(u), d22(v), d33(r) [kg/s, kg/s, kg m^2/s]."""
    return p.d11 + p.d11q * abs(u), p.d22 + p.d22q * abs(v), p.d33 + p.d33q * abs(r)


@inlined
def body_acceleration(
    p: VesselParams,
    u: float,
    v: float,
    r: float,
    tau_u: float,
    tau_r: float,
    te_u: float,
    te_v: float,
    te_r: float,
) -> tuple[float, float, float]:
    """nu_dot of eq. (2): surge [m/s^2], sway [m/s^2], yaw [rad/s^2].

    tau_u [N], tau_r [N m] are the applied inputs, te_* the external disturbance [N, N, N m].
    """
    d1, d2, d3 = damping(p, u, v, r)
    du = (p.m22 * v * r - d1 * u + tau_u + te_u) / p.m11
    dv = (-p.m11 * u * r - d2 * v + te_v) / p.m22
    dr = ((p.m11 - p.m22) * u * v - d3 * r + tau_r + te_r) / p.m33
    return du, dv, dr


@inlined
def earth_velocity(
    cp: float, sp: float, u: float, v: float, r: float, cx: float, cy: float
) -> tuple[float, float, float]:
    """eta_dot of eq. (1) with the current's drift (docs/model.md#conditions): x_dot, y_dot
    [m/s], psi_dot [rad/s] from cos/sin(psi) (cp, sp), the velocities through the water
    u, v [m/s], r [rad/s] and the earth-frame current (cx, cy) [m/s] (x east, y north)."""
    return u * cp - v * sp + cx, u * sp + v * cp + cy, r


@inlined
def earth_velocity_under(
    conditions, cp: float, sp: float, u: float, v: float, r: float
) -> tuple[float, float, float]:
    """:func:`earth_velocity` under one vessel's ``conditions`` (core.state.Conditions),
    whose ocean current carries the vessel over ground."""
    cx, cy = conditions.current
    return earth_velocity(cp, sp, u, v, r, cx, cy)


@inlined
def kinematics(
    psi: float, u: float, v: float, r: float, cx: float, cy: float
) -> tuple[float, float, float]:
    """:func:`earth_velocity` at the heading psi [rad]."""
    return earth_velocity(math.cos(psi), math.sin(psi), u, v, r, cx, cy)


@jit(**COUNTED)
def _plant_rk4(eta, nu, tau, tau_e, dt, n_steps, p, cx, cy):  # pragma: no cover - compiled
    out_eta = eta.copy()
    out_nu = nu.copy()
    h2 = 0.5 * dt
    for b in range(eta.shape[0]):
        x, y, psi = out_eta[b, 0], out_eta[b, 1], out_eta[b, 2]
        u, v, r = out_nu[b, 0], out_nu[b, 1], out_nu[b, 2]
        tu, tr = tau[b, 0], tau[b, 1]
        eu, ev, er = tau_e[b, 0], tau_e[b, 1], tau_e[b, 2]
        for _ in range(n_steps):
            k1 = kinematics(psi, u, v, r, cx, cy)
            a1 = body_acceleration(p, u, v, r, tu, tr, eu, ev, er)
            k2 = kinematics(
                psi + h2 * k1[2], u + h2 * a1[0], v + h2 * a1[1], r + h2 * a1[2], cx, cy
            )
            a2 = body_acceleration(
                p, u + h2 * a1[0], v + h2 * a1[1], r + h2 * a1[2], tu, tr, eu, ev, er
            )
            k3 = kinematics(
                psi + h2 * k2[2], u + h2 * a2[0], v + h2 * a2[1], r + h2 * a2[2], cx, cy
            )
            a3 = body_acceleration(
                p, u + h2 * a2[0], v + h2 * a2[1], r + h2 * a2[2], tu, tr, eu, ev, er
            )
            k4 = kinematics(
                psi + dt * k3[2], u + dt * a3[0], v + dt * a3[1], r + dt * a3[2], cx, cy
            )
            a4 = body_acceleration(
                p, u + dt * a3[0], v + dt * a3[1], r + dt * a3[2], tu, tr, eu, ev, er
            )
            w = dt / 6.0
            x += w * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
            y += w * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
            psi += w * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2])
            u += w * (a1[0] + 2.0 * a2[0] + 2.0 * a3[0] + a4[0])
            v += w * (a1[1] + 2.0 * a2[1] + 2.0 * a3[1] + a4[1])
            r += w * (a1[2] + 2.0 * a2[2] + 2.0 * a3[2] + a4[2])
        out_eta[b, 0], out_eta[b, 1], out_eta[b, 2] = x, y, psi
        out_nu[b, 0], out_nu[b, 1], out_nu[b, 2] = u, v, r
    return out_eta, out_nu


def plant_rk4(
    eta: np.ndarray,
    nu: np.ndarray,
    tau: np.ndarray,
    dt: float,
    n_steps: int = 1,
    params: VesselParams | None = None,
    tau_e: np.ndarray | None = None,
    current: tuple[float, float] = (0.0, 0.0),
) -> tuple[np.ndarray, np.ndarray]:
    """Integrate the bare plant with RK4 under constant inputs.

    Args:
        eta: positions and headings [x m, y m, psi rad], shape (..., 3).
        nu: body velocities [u m/s, v m/s, r rad/s], shape (..., 3).
        tau: applied inputs [tau_u N, tau_r N m], shape (..., 2).
        dt: RK4 step [s].
        n_steps: number of steps.
        params: plant parameters (Table 1 by default).
        tau_e: constant disturbance [N, N, N m], shape (..., 3); zero by default.
        current: constant earth-frame ocean current (x, y) [m/s]; ``nu`` is then the
            velocity through the water (docs/model.md#conditions).

    Returns:
        (eta, nu) after ``n_steps`` steps, with the input shapes.
    """
    params = VesselParams() if params is None else params
    eta = np.asarray(eta, dtype=np.float64)
    batch = eta.shape[:-1]
    nu = np.broadcast_to(np.asarray(nu, dtype=np.float64), (*batch, 3))
    tau = np.broadcast_to(np.asarray(tau, dtype=np.float64), (*batch, 2))
    tau_e = np.zeros((*batch, 3)) if tau_e is None else np.asarray(tau_e, dtype=np.float64)
    tau_e = np.broadcast_to(tau_e, (*batch, 3))
    out_eta, out_nu = _plant_rk4(
        np.ascontiguousarray(eta.reshape(-1, 3)),
        np.ascontiguousarray(nu.reshape(-1, 3)),
        np.ascontiguousarray(tau.reshape(-1, 2)),
        np.ascontiguousarray(tau_e.reshape(-1, 3)),
        float(dt),
        int(n_steps),
        params,
        float(current[0]),
        float(current[1]),
    )
    return out_eta.reshape(*batch, 3), out_nu.reshape(*batch, 3)


def steady_surge_speed(tau_u: float, params: VesselParams | None = None) -> float:
    """The u > 0 root of d11(u) u = tau_u for tau_u >= 0 [m/s] (straight running, no sway)."""
    p = VesselParams() if params is None else params
    # d11q u^2 + d11 u - tau_u = 0
    return (-p.d11 + math.sqrt(p.d11 * p.d11 + 4.0 * p.d11q * tau_u)) / (2.0 * p.d11q)

"""Nonlinear disturbance observer (docs/model.md#observer) on the controller's nominal model.

tau_hat = mu + K_e M_hat nu,
mu_dot  = K_e (C_hat nu + D_hat nu - tau - K_e M_hat nu) - K_e mu,
so that tau_hat_dot = K_e (tau_lump - tau_hat) with the lumped disturbance
tau_lump = M_hat nu_dot + C_hat nu + D_hat nu - tau (docs/model.md#model-uncertainty).
Units: N, N, N m.
"""

from __future__ import annotations

from usv_envs.jit.boundary import inlined
from usv_envs.model.dynamics import damping
from usv_envs.model.params import ControllerParams, VesselParams


@inlined
def nominal_forces(m: VesselParams, u: float, v: float, r: float) -> tuple[float, float, float]:
    """C_hat(nu) nu + D_hat(nu) nu of the nominal model [N, N, N m]."""
    d1, d2, d3 = damping(m, u, v, r)
    return (
        -m.m22 * v * r + d1 * u,
        m.m11 * u * r + d2 * v,
        (m.m22 - m.m11) * u * v + d3 * r,
    )


@inlined
def observer_estimate(
    m: VesselParams, g: ControllerParams, mu0: float, mu1: float, mu2: float, u: float,
    v: float, r: float,
) -> tuple[float, float, float]:  # fmt: skip
    """tau_hat = mu + K_e M_hat nu [N, N, N m]."""
    return mu0 + g.k_eu * m.m11 * u, mu1 + g.k_ev * m.m22 * v, mu2 + g.k_er * m.m33 * r


@inlined
def observer_rate(
    m: VesselParams, g: ControllerParams, mu0: float, mu1: float, mu2: float, u: float,
    v: float, r: float, tau_u: float, tau_r: float,
) -> tuple[float, float, float]:  # fmt: skip
    """mu_dot of eq. (9) with the applied (saturated) inputs tau_u [N], tau_r [N m]."""
    f0, f1, f2 = nominal_forces(m, u, v, r)
    h0, h1, h2 = observer_estimate(m, g, mu0, mu1, mu2, u, v, r)
    return g.k_eu * (f0 - tau_u - h0), g.k_ev * (f1 - h1), g.k_er * (f2 - tau_r - h2)


@inlined
def lumped_disturbance(
    m: VesselParams,
    u: float,
    v: float,
    r: float,
    du: float,
    dv: float,
    dr: float,
    tau_u: float,
    tau_r: float,
) -> tuple[float, float, float]:
    """The observer's target M_hat nu_dot + C_hat nu + D_hat nu - tau [N, N, N m]."""
    f0, f1, f2 = nominal_forces(m, u, v, r)
    return m.m11 * du + f0 - tau_u, m.m22 * dv + f1, m.m33 * dr + f2 - tau_r

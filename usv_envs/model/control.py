"""The paper's reference controller for one vessel: LOS guidance, disturbance observer,
surge law (eq. 23) and the corrected heading law (eq. 18, C10), docs/model.md.

:func:`reference_control` is compiled and inlined into the closed-loop kernel; it is the only
implementation of the laws, used by the reproduction, by residual mode and by the baseline
policies alike.
"""

from __future__ import annotations

import math

from usv_envs.jit.boundary import inlined
from usv_envs.model.dynamics import damping
from usv_envs.model.guidance import (
    analytic_rd,
    frenet_errors_tangent,
    los_heading,
    path_parameter_rate_body,
)
from usv_envs.model.observer import observer_estimate
from usv_envs.model.params import ControllerParams, VesselParams
from usv_envs.model.paths import wrap

RD_ANALYTIC, RD_PREFILTER, RD_NUMERICAL = 0, 1, 2
HEADING_CORRECTED, HEADING_PRINTED = 0, 1

# Fields of the controller output vector written by :func:`reference_control`.
CTRL_FIELDS = (
    "tau_u",  # reference surge force, saturated [N]
    "tau_r",  # reference yaw moment, saturated [N m]
    "filt_dot0",  # held derivatives of the r_d filter states
    "filt_dot1",
    "x_e",  # along-track error [m]
    "y_e",  # cross-track error [m], > 0 left of the path
    "chi_e",  # course error chi - chi_d [rad]
    "psi_d",  # LOS desired heading [rad]
    "psi_t",  # heading error wrap(psi - psi_ref) [rad]
    "r_d",  # desired yaw rate [rad/s]
    "theta_dot",  # path-parameter rate [m/s]
    "tau_hat_u",  # observer estimate [N]
    "tau_hat_v",  # [N]
    "tau_hat_r",  # [N m]
    "u_d",  # surge set point [m/s]
    "chi_d",  # path tangent heading [rad]
    "kappa",  # path curvature at theta [1/m]
    # Filled by the simulator (they need the leader's state):
    "form_x",  # formation error vector against the leader's structure point, earth frame [m]
    "form_y",  # [m]
)
N_CTRL = len(CTRL_FIELDS)
C = {name: i for i, name in enumerate(CTRL_FIELDS)}
# Columns of the output vector, by name (numba reads these globals as constants).
_TAU_U, _TAU_R, _FILT_DOT0 = C["tau_u"], C["tau_r"], C["filt_dot0"]
_FILT_DOT1, _X_E, _Y_E = C["filt_dot1"], C["x_e"], C["y_e"]
_CHI_E, _PSI_D, _PSI_T = C["chi_e"], C["psi_d"], C["psi_t"]
_R_D, _THETA_DOT, _TAU_HAT_U = C["r_d"], C["theta_dot"], C["tau_hat_u"]
_TAU_HAT_V, _TAU_HAT_R, _U_D = C["tau_hat_v"], C["tau_hat_r"], C["u_d"]
_CHI_D, _KAPPA = C["chi_d"], C["kappa"]


@inlined
def _clip(value: float, limit: float) -> float:
    return min(max(value, -limit), limit)


@inlined
def _yaw_reference(g, psi_d, filt0, filt1, chi_d_dot, y_e, y_e_dot, beta_dot):
    """(psi_ref [rad], r_d [rad/s], r_d_dot [rad/s^2], and the r_d filter's derivatives)
    from the r_d source (docs/model.md#heading-law)."""
    psi_ref = psi_d
    if g.rd_source == RD_PREFILTER:
        r_d = filt1
        r_d_dot = g.w_f * g.w_f * wrap(psi_d - filt0) - 2.0 * g.w_f * filt1
        psi_ref = filt0
        fd0, fd1 = filt1, r_d_dot
    elif g.rd_source == RD_NUMERICAL:
        r_d = wrap(psi_d - filt0) / g.t_num
        r_d_dot = (r_d - filt1) / g.t_num
        fd0, fd1 = r_d, r_d_dot
    else:
        r_d = analytic_rd(chi_d_dot, y_e, y_e_dot, beta_dot, g.delta)
        r_d_dot = (r_d - filt0) / g.t_f
        fd0, fd1 = r_d_dot, 0.0
    return psi_ref, r_d, r_d_dot, fd0, fd1


@inlined
def _heading_torque(m, g, u, v, r, d3, h2, psi_t, r_d, r_d_dot):
    """The sliding-mode heading law's saturated yaw moment tau_r [N m] (eq. 18, C10)."""
    r_t = r - r_d
    if g.surface_bound > 0.0:
        s_surf = r_t + g.lam * g.surface_bound * math.tanh(psi_t / g.surface_bound)
    else:
        s_surf = r_t + g.lam * psi_t
    feedback = r_d_dot - g.lam * r_t - g.k_tr * s_surf  # desired r_dot [rad/s^2]
    if g.heading_law == HEADING_PRINTED:
        tau_r = -m.m33 * ((m.m11 - m.m22) / m.m33 * u * v - d3 / m.m33 * r + h2) + feedback
    else:
        tau_r = -(m.m11 - m.m22) * u * v + d3 * r - h2 + m.m33 * feedback
    return _clip(tau_r, g.max_torque)


@inlined
def reference_control(
    m: VesselParams, g: ControllerParams, x: float, y: float, psi: float, u: float, v: float,
    r: float, mu0: float, mu1: float, mu2: float, filt0: float, filt1: float, cos_psi: float,
    sin_psi: float, x_d: float, y_d: float, chi_d: float, cos_chi_d: float, sin_chi_d: float,
    kappa: float, speed_factor: float, u_d: float, surge_offset: float, out, b: int, i: int,
) -> None:  # fmt: skip
    """Evaluate the reference controller at one vessel state; write CTRL_FIELDS into ``out``.

    Args:
        m: the controller's nominal model (hats).
        g: gains and options.
        x, y, psi, u, v, r: vessel state [m, m, rad, m/s, m/s, rad/s].
        mu0..mu2: observer states [N, N, N m].
        filt0, filt1: r_d filter states (analytic: z [rad/s]; prefilter: psi_f [rad], psi_f_dot
            [rad/s]; numerical: filtered psi_d [rad], filtered r_d [rad/s]).
        cos_psi, sin_psi: cos/sin of psi (the caller shares them with the plant's RK4).
        x_d, y_d, chi_d, cos_chi_d, sin_chi_d, kappa, speed_factor: the vessel's path point,
            tangent angle and its cos/sin, curvature and |dp/ds| at its theta.
        u_d: surge set point [m/s].
        surge_offset: surge force added to this controller's output (residual mode) [N]; the
            applied force clip(tau_u + offset) is what the model predicts u_dot from.
        out, b, i: the outputs go to out[b, i, :N_CTRL] (indices rather than a view of row
            (b, i): no reference counting in the kernel's hot loop).
    """
    x_e, y_e = frenet_errors_tangent(x, y, x_d, y_d, cos_chi_d, sin_chi_d)
    speed2 = u * u + v * v
    speed = math.sqrt(speed2)
    beta = math.atan2(v, u) if speed > 1e-9 else 0.0
    chi_e = wrap(psi + beta - chi_d)
    # U cos(chi_e) and U sin(chi_e) from cos/sin(psi - chi_d) (chi_e = psi - chi_d + beta):
    # no trigonometry of chi_e, and theta_dot is the RK4 stages' own formula.
    cos_rel = cos_psi * cos_chi_d + sin_psi * sin_chi_d
    sin_rel = sin_psi * cos_chi_d - cos_psi * sin_chi_d
    theta_dot = path_parameter_rate_body(u, v, cos_rel, sin_rel, x_e, g.k_x, speed_factor)
    chi_d_dot = kappa * theta_dot
    psi_d = los_heading(chi_d, y_e, beta, g.delta)
    if g.observer:
        h0, h1, h2 = observer_estimate(m, g, mu0, mu1, mu2, u, v, r)
    else:
        h0, h1, h2 = 0.0, 0.0, 0.0
    d1, d2, d3 = damping(m, u, v, r)

    # Surge law, eq. (23) with u_d_dot = 0.
    tau_u = _clip(m.m11 * (-g.k_u * (u - u_d)) - m.m22 * v * r + d1 * u - h0, g.max_thrust)

    # beta_dot from the nominal model's accelerations (docs/model.md#heading-law).
    applied_u = _clip(tau_u + surge_offset, g.max_thrust)
    du = (m.m22 * v * r - d1 * u + applied_u + h0) / m.m11
    dv = (-m.m11 * u * r - d2 * v + h1) / m.m22
    beta_dot = (u * dv - v * du) / speed2 if speed2 > 1e-9 else 0.0
    y_e_dot = u * sin_rel + v * cos_rel - x_e * chi_d_dot  # U sin(chi_e) - x_e chi_d_dot

    psi_ref, r_d, r_d_dot, fd0, fd1 = _yaw_reference(
        g, psi_d, filt0, filt1, chi_d_dot, y_e, y_e_dot, beta_dot
    )
    psi_t = wrap(psi - psi_ref)
    tau_r = _heading_torque(m, g, u, v, r, d3, h2, psi_t, r_d, r_d_dot)

    out[b, i, _TAU_U] = tau_u
    out[b, i, _TAU_R] = tau_r
    out[b, i, _FILT_DOT0] = fd0
    out[b, i, _FILT_DOT1] = fd1
    out[b, i, _X_E] = x_e
    out[b, i, _Y_E] = y_e
    out[b, i, _CHI_E] = chi_e
    out[b, i, _PSI_D] = psi_d
    out[b, i, _PSI_T] = psi_t
    out[b, i, _R_D] = r_d
    out[b, i, _THETA_DOT] = theta_dot
    out[b, i, _TAU_HAT_U] = h0
    out[b, i, _TAU_HAT_V] = h1
    out[b, i, _TAU_HAT_R] = h2
    out[b, i, _U_D] = u_d
    out[b, i, _CHI_D] = chi_d
    out[b, i, _KAPPA] = kappa


def filter_start_field(g: ControllerParams) -> str:
    """The field of the first controller evaluation that starts the r_d filter at rest (its
    first state; the second starts at 0)."""
    if g.rd_source in (RD_PREFILTER, RD_NUMERICAL):
        return "psi_d"  # prefilter: psi_f = psi_d; numerical: filtered psi_d = psi_d
    return "r_d"  # analytic: z = r_d

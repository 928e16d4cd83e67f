"""The per-env laws of the closed-loop physics kernel (:mod:`usv_envs.core.advance`): the
controller evaluated over a formation, formation errors, the RK4 stage derivative with the
external force as a sum of named force laws, and the sea samples of a physics step. Each
works on env b of the batched state arrays.

Vessel 0 is the formation leader: formation errors are measured against its virtual structure
point P_d(theta_0) + L_i, and the coordination gain k_s
(docs/model.md#formation-and-coordination) couples the followers' surge set points to theta_0.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from usv_envs.core.state import CONDITION_AT, DYN, KIN, NOISE_AT
from usv_envs.jit.boundary import inlined
from usv_envs.model.control import C, reference_control
from usv_envs.model.dynamics import body_acceleration, earth_velocity_under
from usv_envs.model.guidance import path_parameter_rate_body
from usv_envs.model.observer import observer_rate
from usv_envs.model.params import ControllerParams
from usv_envs.model.paths import base_point, offset_path_frame, offset_point
from usv_envs.model.sea import sea_advance, wave_force
from usv_envs.model.weather import gusty_wind, varied_current, weather_step
from usv_envs.model.wind import wind_force

FORM_X, FORM_Y, THETA_DOT = C["form_x"], C["form_y"], C["theta_dot"]
_SEA_NOISE, _WEATHER_NOISE = NOISE_AT["sea"], NOISE_AT["weather"]
_CURRENT, _WIND = CONDITION_AT["current"], CONDITION_AT["wind"]  # in condition_views
_X, _Y, _PSI, _U, _V, _R = DYN["x"], DYN["y"], DYN["psi"], DYN["u"], DYN["v"], DYN["r"]
_MU0, _MU1, _MU2, _THETA = DYN["mu0"], DYN["mu1"], DYN["mu2"], DYN["theta"]
_COS_PSI, _SIN_PSI, _X_D, _Y_D = KIN["cos_psi"], KIN["sin_psi"], KIN["x_d"], KIN["y_d"]
_COS_CHI_D, _SIN_CHI_D, _SPEED_FACTOR = KIN["cos_chi_d"], KIN["sin_chi_d"], KIN["speed_factor"]


@inlined
def _surge_setpoint(
    g: ControllerParams,
    i: int,
    theta_i: float,
    theta_0: float,
    theta_dot_0: float,
    speed_factor: float,
) -> float:
    if i == 0 or g.k_s <= 0.0:
        return g.u0
    correction = g.k_s * (theta_0 - theta_i) * speed_factor
    correction = min(max(correction, -g.sync_limit), g.sync_limit)
    return speed_factor * theta_dot_0 + correction


@inlined
def evaluate_env(b, model, g, views, tau_offset, use_offset):  # pragma: no cover - compiled
    """Evaluate the controller of every vessel of env b (leader first) at the current state,
    and the geometry the next RK4 step starts from (``kin``).

    With ``use_offset`` (residual mode) the surge force added to the reference is part of the
    applied input the controller's model predicts u_dot from (for beta_dot in r_d).
    ``views`` = (eta, nu, mu, theta, filt, segments, n_segments, offsets, ctrl, kin): the
    state arrays of the batch.
    """
    st_eta, st_nu, st_mu, st_theta, st_filt, seg, nseg, offsets, ctrl, kin = views
    n = st_eta.shape[1]
    frame = g.offset_frame
    theta_0 = st_theta[b, 0]
    theta_dot_0 = 0.0
    seg_b = seg[b]  # one view per call, not one per use
    for i in range(n):
        ox, oy = offsets[b, i, 0], offsets[b, i, 1]
        x_d, y_d, chi_d, kappa, sf, cd, sd = offset_path_frame(
            seg_b, nseg[b], st_theta[b, i], ox, oy, frame
        )
        psi = st_eta[b, i, 2]
        cp = math.cos(psi)
        sp = math.sin(psi)
        kin[b, i, _COS_PSI], kin[b, i, _SIN_PSI] = cp, sp
        kin[b, i, _X_D], kin[b, i, _Y_D] = x_d, y_d
        kin[b, i, _COS_CHI_D], kin[b, i, _SIN_CHI_D] = cd, sd
        kin[b, i, _SPEED_FACTOR] = sf
        u_d = _surge_setpoint(g, i, st_theta[b, i], theta_0, theta_dot_0, sf)
        reference_control(
            model,
            g,
            st_eta[b, i, 0],
            st_eta[b, i, 1],
            psi,
            st_nu[b, i, 0],
            st_nu[b, i, 1],
            st_nu[b, i, 2],
            st_mu[b, i, 0],
            st_mu[b, i, 1],
            st_mu[b, i, 2],
            st_filt[b, i, 0],
            st_filt[b, i, 1],
            cp,
            sp,
            x_d,
            y_d,
            chi_d,
            cd,
            sd,
            kappa,
            sf,
            u_d,
            tau_offset[b, i, 0] if use_offset else 0.0,
            ctrl,
            b,
            i,
        )
        if i == 0:
            theta_dot_0 = ctrl[b, 0, THETA_DOT]


@inlined
def formation_errors(b, g, st_eta, st_theta, seg, nseg, offsets, ctrl):  # pragma: no cover
    """Formation errors of env b against the leader's virtual-structure point
    P_d(theta_0) + L_i (only read after a call, so computed once per call)."""
    bx, by, _, _, bc, bs = base_point(seg[b], nseg[b], st_theta[b, 0])
    for i in range(st_eta.shape[1]):
        px, py = offset_point(bx, by, bc, bs, offsets[b, i, 0], offsets[b, i, 1], g.offset_frame)
        ctrl[b, i, FORM_X] = st_eta[b, i, 0] - px
        ctrl[b, i, FORM_Y] = st_eta[b, i, 1] - py


SMALL_ANGLE = 0.1  # [rad] below this, rotated uses its series (error < 1e-17)


@inlined
def rotated(c0, s0, d, angle):  # pragma: no cover - compiled
    """(cos, sin) of angle = a0 + d from (c0, s0) = (cos, sin)(a0).

    An RK4 stage turns the heading by d = c dt r, a few hundredths of a radian: the angle
    addition with the series of cos d and sin d (to d^10) costs a tenth of a sincos call
    and equals it to rounding. Larger turns (coarse dt, spin-outs) call cos/sin(angle).
    """
    if abs(d) >= SMALL_ANGLE:
        return math.cos(angle), math.sin(angle)
    d2 = d * d
    sd = d * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0 * (1.0 - d2 / 42.0 * (1.0 - d2 / 72.0))))
    cd = 1.0 - d2 / 2.0 * (
        1.0 - d2 / 12.0 * (1.0 - d2 / 30.0 * (1.0 - d2 / 56.0 * (1.0 - d2 / 90.0)))
    )
    return c0 * cd - s0 * sd, s0 * cd + c0 * sd


class StageGeometry(NamedTuple):
    """What an RK4 stage needs of its heading and of the offset path at its theta."""

    cos_psi: float  # [-]
    sin_psi: float  # [-]
    x_d: float  # the vessel's offset-path point [m]
    y_d: float  # [m]
    cos_chi_d: float  # unit tangent of the offset path [-]
    sin_chi_d: float  # [-]
    speed_factor: float  # |dp_i/ds| [-]


class HullInputs(NamedTuple):
    """What acts on a vessel over a physics step, held over its RK4 stages."""

    commanded: tuple[float, float]  # (tau_u, tau_r) the controller or agent asked for [N, N m]
    applied: tuple[float, float]  # what the actuators deliver to the hull [N, N m]
    conditions: tuple  # the vessel's conditions (core.state.Conditions), read by name


@inlined
def external_force(y, geo, samples):  # pragma: no cover - compiled
    """The external force on the hull at an RK4 stage [N, N, N m]: the sum of the force laws
    of docs/model.md#external-forces, as the kernel sampled them for the stage's time
    (``samples``: the waves by :func:`sea_samples`, the wind by :func:`held_wind`). Each law
    is a function of the state ``y`` (DYN_FIELDS), the :class:`StageGeometry` ``geo``, the
    vessel's conditions and its own record; a law that must follow the stage's own state is
    a term added here."""
    return samples


@inlined
def derivative(plant, model, g, y, geo, inputs, forces, k, stage):  # pragma: no cover
    """Time derivative of the integrated vessel states y (core.state.DYN_FIELDS) into
    k[stage], at the stage's :class:`StageGeometry` ``geo``, under the :class:`HullInputs`
    ``inputs`` and the external force ``forces`` (u, v, r) [N, N, N m] sampled for the
    stage's time. Returns the stage's external force (:func:`external_force`) [N, N, N m].

    The observer integrates the commanded input, the hull feels the applied one. u, v are
    velocities through the water: the hull's damping and Coriolis forces act on them, and
    the current carries the vessel over ground (docs/model.md#conditions).

    Called four times per vessel and physics step, so it avoids every angle it does not
    need: theta_dot (eq. 6) comes from cos/sin(psi - chi_d) (no atan2 for beta or chi_d).
    """
    cp, sp, cd, sd = geo.cos_psi, geo.sin_psi, geo.cos_chi_d, geo.sin_chi_d
    tau, applied = inputs.commanded, inputs.applied
    u, v, r = y[_U], y[_V], y[_R]
    te = external_force(y, geo, forces)
    du, dv, dr = body_acceleration(plant, u, v, r, applied[0], applied[1], te[0], te[1], te[2])
    m0, m1, m2 = observer_rate(model, g, y[_MU0], y[_MU1], y[_MU2], u, v, r, tau[0], tau[1])
    x_e = cd * (y[_X] - geo.x_d) + sd * (y[_Y] - geo.y_d)  # eq. (4)
    k[stage, _X], k[stage, _Y], k[stage, _PSI] = earth_velocity_under(
        inputs.conditions, cp, sp, u, v, r
    )
    k[stage, _U] = du
    k[stage, _V] = dv
    k[stage, _R] = dr
    k[stage, _MU0] = m0
    k[stage, _MU1] = m1
    k[stage, _MU2] = m2
    k[stage, _THETA] = path_parameter_rate_body(
        u, v, cp * cd + sp * sd, sp * cd - cp * sd, x_e, g.k_x, geo.speed_factor
    )
    return te


@inlined
def sea_samples(sea_p, sea, noise, b, i, row, forces):  # pragma: no cover - compiled
    """The waves' force (model/sea.py::wave_force) at t, t + dt/2, t + dt into the rows of
    ``forces`` [N, N, N m]; advance the filters sea[b, i] by dt with the unit normals of
    noise row ``row`` of env b (its ``sea`` block, core.state.NOISE_BLOCKS). Nothing when
    the sea is off (the rows stay zero)."""
    if not sea_p.enabled:
        return
    forces[0, 0], forces[0, 1], forces[0, 2] = wave_force(
        sea_p, sea[b, i, 0, 1], sea[b, i, 1, 1], sea[b, i, 2, 1]
    )
    for half in range(2):
        for j in range(3):
            k = _SEA_NOISE + (half * 3 + j) * 2  # the sea block's (half, j, 0) entry
            e0 = noise[b, row, i, k]
            e1 = noise[b, row, i, k + 1]
            sea_advance(sea, b, i, j, sea_p.phi, sea_p.chol, sea_p.sqrt_q[j], e0, e1)
        forces[half + 1, 0], forces[half + 1, 1], forces[half + 1, 2] = wave_force(
            sea_p, sea[b, i, 0, 1], sea[b, i, 1, 1], sea[b, i, 2, 1]
        )


@inlined
def update_weather(
    weather, drift, current_mean, wind_mean, conditions, noise, b, row
):  # pragma: no cover - compiled
    """Advance env b's slow processes (model/weather.py) by one physics step with the unit
    normals of noise row ``row`` (its ``weather`` block, vessel 0's row), and write the
    current and the wind they give for the step into env b's conditions (``conditions``:
    core.state.condition_views), from the means the conditions set at reset."""
    e0 = noise[b, row, 0, _WEATHER_NOISE]
    e1 = noise[b, row, 0, _WEATHER_NOISE + 1]
    e2 = noise[b, row, 0, _WEATHER_NOISE + 2]
    set_weather(weather, drift, current_mean, wind_mean, conditions, b)
    weather_step(weather, drift, b, e0, e1, e2)


@inlined
def set_weather(weather, drift, current_mean, wind_mean, conditions, b):  # pragma: no cover
    """Env b's current and wind conditions from their means and its processes' state."""
    current, wind = conditions[_CURRENT], conditions[_WIND]
    current[b, 0], current[b, 1] = varied_current(
        current_mean[b, 0], current_mean[b, 1], drift[b, 0], drift[b, 1]
    )
    wind[b, 0], wind[b, 1] = gusty_wind(wind_mean[b, 0], wind_mean[b, 1], drift[b, 2])


@inlined
def held_wind(wp, conditions, y, cos_psi, sin_psi, samples):  # pragma: no cover - compiled
    """Add the wind's force (model/wind.py::wind_force) at the step's start state ``y`` and
    heading (cos_psi, sin_psi) to the three rows of the force ``samples`` (t, t + dt/2,
    t + dt), held over the step, and return it [N, N, N m]. The wind and the current are
    those of the step (its start); the load changes with the hull's velocity over seconds,
    so holding it over a 0.05 s step keeps the stage code free of it (the wind's code inside
    the four stages slowed a calm step by 3 %, taken or not)."""
    wx, wy = conditions.wind
    cx, cy = conditions.current
    force = wind_force(wp, wx, wy, cx, cy, cos_psi, sin_psi, y[_U], y[_V])
    for row in range(3):
        for j in range(3):
            samples[row, j] += force[j]
    return force

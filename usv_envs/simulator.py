"""The batched closed-loop simulation core (arrays of shape (envs, vessels, ...)).

One compiled kernel serves the single-vessel env, the PettingZoo env, the vector env and the
paper reproduction. Per physics step dt (docs/model.md#sampled-control):

1. the applied input is ``clip(use_reference * tau_ref + tau_offset)``, where tau_ref is the
   reference controller evaluated at the step start (cached from the previous step) and
   tau_offset the caller's input (full mode: the agent's thrust/torque; residual mode: the
   residual; reproduction: zero). Input and r_d-filter derivatives are held over the step;
2. plant, observer states mu and path parameters theta are integrated with RK4; the sea is
   sampled at t, t + dt/2 and t + dt on its exact half-step discretisation;
3. the controller is evaluated at the new state, for the next step and for observations;
   the same evaluation leaves cos/sin(psi) and the path point and tangent in ``kin``, which
   is all the next step's first RK4 stage needs (it computes no trigonometry).

Formation errors and the per-step records are only read after a call, so they are written
once per call (for its last physics step); the result does not depend on how many physics
steps one call takes (tested).

Vessel 0 is the formation leader: formation errors are measured against its virtual structure
point P_d(theta_0) + L_i, and the coordination gain k_s
(docs/model.md#formation-and-coordination) couples the followers' surge set points to theta_0.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit, prange
from numba.extending import register_jitable

from usv_envs.borrow import borrowed, borrowed_block
from usv_envs.control import N_CTRL, C, initial_filter_states, reference_control
from usv_envs.dynamics import body_acceleration
from usv_envs.guidance import path_parameter_rate_body
from usv_envs.observer import lumped_disturbance, observer_estimate, observer_rate
from usv_envs.params import ControllerParams, VesselParams
from usv_envs.paths import (
    TABLE_FIELDS,
    base_point,
    offset_path_frame,
    offset_path_tangent,
    offset_point,
)
from usv_envs.sea import sea_advance

# Per-physics-step records (written at the start of each step).
RECORD_FIELDS = (
    "tau_u",  # applied surge force [N]
    "tau_r",  # applied yaw moment [N m]
    "lumped_u",  # lumped disturbance the observer targets [N]
    "lumped_v",  # [N]
    "lumped_r",  # [N m]
    "hat_u",  # observer estimate at the step start [N]
    "hat_v",  # [N]
    "hat_r",  # [N m]
    "ext_u",  # external (sea) disturbance at the step start [N]
    "ext_v",  # [N]
    "ext_r",  # [N m]
)
N_RECORD = len(RECORD_FIELDS)
# Per-vessel geometry at the current state: written with the controller evaluation and read by
# the first RK4 stage of the next physics step, which needs exactly these numbers at exactly
# this state (so it computes no trigonometry).
KIN_FIELDS = (
    "cos_psi",  # cos(psi) [-]
    "sin_psi",  # sin(psi) [-]
    "x_d",  # the vessel's offset-path point at theta [m]
    "y_d",  # [m]
    "cos_chi_d",  # unit tangent of the offset path at theta [-]
    "sin_chi_d",  # [-]
    "speed_factor",  # |dp_i/ds| at theta [-]
)
N_KIN = len(KIN_FIELDS)
FORM_X, FORM_Y, THETA_DOT = C["form_x"], C["form_y"], C["theta_dot"]
N_DYN = 10  # integrated per-vessel states: x, y, psi, u, v, r, mu0, mu1, mu2, theta


class SeaKernelParams(NamedTuple):
    """Sea parameters in the form the kernel uses (see :mod:`usv_envs.sea`)."""

    enabled: bool
    phi: np.ndarray  # (2, 2)
    chol: np.ndarray  # (2, 2)
    sqrt_q: np.ndarray  # (3,)
    force_gain: np.ndarray  # (3,) scale * m_jj * g_j * K_w [N or N m per unit x2]
    force_bias: np.ndarray  # (3,) scale * m_jj * b_j [N, N, N m]


N_VESSEL_PARAMS = len(VesselParams._fields)
N_GAINS = len(ControllerParams._fields)
N_SEA_PARAMS = 1 + 4 + 4 + 3 + 3 + 3  # enabled, phi, chol, sqrt_q, force_gain, force_bias


def pack_params(
    plant: VesselParams, model: VesselParams, gains: ControllerParams, sea: SeaKernelParams
) -> np.ndarray:
    """Every constant of a kernel call in one float64 array: [plant, model, gains, sea].

    numba's dispatcher types a NamedTuple argument field by field (about 1 us each call for
    these records); one array argument costs a few tens of ns. The kernel rebuilds the
    records with :func:`_unpack_params`.
    """
    packed = np.concatenate(
        [
            np.asarray(plant, dtype=np.float64),
            np.asarray(model, dtype=np.float64),
            np.asarray(gains, dtype=np.float64),
            [1.0 if sea.enabled else 0.0],
            np.asarray(sea.phi, dtype=np.float64).ravel(),
            np.asarray(sea.chol, dtype=np.float64).ravel(),
            sea.sqrt_q,
            sea.force_gain,
            sea.force_bias,
        ]
    )
    assert packed.shape == (2 * N_VESSEL_PARAMS + N_GAINS + N_SEA_PARAMS,)
    return packed


@njit(cache=True, inline="always")
def _vessel_params(a, o):  # pragma: no cover - compiled
    return VesselParams(
        a[o], a[o + 1], a[o + 2], a[o + 3], a[o + 4], a[o + 5], a[o + 6], a[o + 7], a[o + 8],
        a[o + 9],
    )  # fmt: skip


@njit(cache=True)
def _unpack_params(a):  # pragma: no cover - compiled
    """(plant, model, gains, sea) records from a :func:`pack_params` array."""
    plant = _vessel_params(a, 0)
    model = _vessel_params(a, N_VESSEL_PARAMS)
    o = 2 * N_VESSEL_PARAMS
    gains = ControllerParams(
        a[o], a[o + 1], a[o + 2], a[o + 3], a[o + 4], a[o + 5], a[o + 6], a[o + 7], a[o + 8],
        a[o + 9], a[o + 10], a[o + 11], a[o + 12], a[o + 13], a[o + 14], a[o + 15], a[o + 16],
        a[o + 17] != 0.0, int(a[o + 18]), int(a[o + 19]), int(a[o + 20]),
    )  # fmt: skip
    o += N_GAINS
    # Views of the packed array, which the caller owns for the whole call: borrowed.
    phi = borrowed_block(a, o + 1, (2, 2))
    chol = borrowed_block(a, o + 5, (2, 2))
    sqrt_q = borrowed_block(a, o + 9, (3,))
    force_gain = borrowed_block(a, o + 12, (3,))
    force_bias = borrowed_block(a, o + 15, (3,))
    sea = SeaKernelParams(a[o] != 0.0, phi, chol, sqrt_q, force_gain, force_bias)
    return plant, model, gains, sea


@register_jitable(inline="always")
def state_views(buf, n_envs, n_vessels, max_segments):  # pragma: no cover - also compiled
    """The float fields of :class:`SimState` (in its order, eta .. offsets) as views of one
    flat float64 buffer of :func:`state_size` entries. Python and the kernels cut the same
    views with this one function."""
    b, n, s = n_envs, n_vessels, max_segments
    o = 0
    eta = borrowed_block(buf, o, (b, n, 3))
    o += b * n * 3
    nu = borrowed_block(buf, o, (b, n, 3))
    o += b * n * 3
    mu = borrowed_block(buf, o, (b, n, 3))
    o += b * n * 3
    theta = borrowed_block(buf, o, (b, n))
    o += b * n
    filt = borrowed_block(buf, o, (b, n, 2))
    o += b * n * 2
    sea = borrowed_block(buf, o, (b, n, 3, 2))
    o += b * n * 6
    time = borrowed_block(buf, o, (b,))
    o += b
    energy = borrowed_block(buf, o, (b, n))
    o += b * n
    ctrl = borrowed_block(buf, o, (b, n, N_CTRL))
    o += b * n * N_CTRL
    kin = borrowed_block(buf, o, (b, n, N_KIN))
    o += b * n * N_KIN
    record = borrowed_block(buf, o, (b, n, N_RECORD))
    o += b * n * N_RECORD
    segments = borrowed_block(buf, o, (b, s, TABLE_FIELDS))
    o += b * s * TABLE_FIELDS
    offsets = borrowed_block(buf, o, (b, n, 2))
    return eta, nu, mu, theta, filt, sea, time, energy, ctrl, kin, record, segments, offsets


def state_size(n_envs: int, n_vessels: int, max_segments: int) -> int:
    """Length of the buffer :func:`state_views` cuts."""
    per_vessel = 3 + 3 + 3 + 1 + 2 + 6 + 1 + N_CTRL + N_KIN + N_RECORD + 2
    return n_envs * (n_vessels * per_vessel + 1 + max_segments * TABLE_FIELDS)


class SimState(NamedTuple):
    """All mutable arrays of a batch of formation simulations (B envs x N vessels).

    The float fields are views of ``buf`` (:func:`state_views`), which is what the kernels
    receive: build states with :meth:`empty` or :meth:`copy`, and write into the fields.

    ``ctrl`` and ``kin`` always describe the current state: :func:`initialise` and every
    :func:`advance` leave them so, and the next advance starts from them. Change positions,
    velocities or theta only through those two functions.
    """

    eta: np.ndarray  # (B, N, 3) x [m], y [m], psi [rad]
    nu: np.ndarray  # (B, N, 3) u [m/s], v [m/s], r [rad/s]
    mu: np.ndarray  # (B, N, 3) observer states [N, N, N m]
    theta: np.ndarray  # (B, N) path parameters (arc length) [m]
    filt: np.ndarray  # (B, N, 2) r_d filter states
    sea: np.ndarray  # (B, N, 3, 2) wave-filter states
    time: np.ndarray  # (B,) [s]
    energy: np.ndarray  # (B, N) int (tau_u/max_thrust)^2 + (tau_r/max_torque)^2 dt [s]
    ctrl: np.ndarray  # (B, N, N_CTRL) controller output at the current state
    kin: np.ndarray  # (B, N, N_KIN) geometry at the current state (KIN_FIELDS)
    record: np.ndarray  # (B, N, N_RECORD) records of the last physics step
    segments: np.ndarray  # (B, S, TABLE_FIELDS) path segment tables (padded; paths.segment_table)
    offsets: np.ndarray  # (B, N, 2) formation offsets [m]
    n_segments: np.ndarray  # (B,) int64
    buf: np.ndarray  # every float field above, flat

    @classmethod
    def empty(cls, n_envs: int, n_vessels: int, max_segments: int) -> SimState:
        buf = np.zeros(state_size(n_envs, n_vessels, max_segments))
        views = state_views(buf, n_envs, n_vessels, max_segments)
        return cls(*views, n_segments=np.ones(n_envs, dtype=np.int64), buf=buf)

    @classmethod
    def from_buffer(cls, buf: np.ndarray, n_segments: np.ndarray, n_vessels: int) -> SimState:
        """The state whose float fields are views of ``buf`` (B envs, ``n_vessels`` each)."""
        n_envs = n_segments.shape[0]
        per_env = state_size(1, n_vessels, 0)
        max_segments = (buf.shape[0] // n_envs - per_env) // TABLE_FIELDS
        assert buf.shape == (state_size(n_envs, n_vessels, max_segments),)
        views = state_views(buf, n_envs, n_vessels, max_segments)
        return cls(*views, n_segments=n_segments, buf=buf)

    def __reduce__(self) -> tuple:
        # Pickled field by field, the views would come back as separate arrays: the kernels
        # (which read buf) and Python (which reads the fields) would no longer share a state.
        return SimState.from_buffer, (self.buf, self.n_segments, self.eta.shape[1])

    @property
    def max_segments(self) -> int:
        return self.segments.shape[1]

    def copy(self) -> SimState:
        b, n = self.eta.shape[:2]
        new = SimState.empty(b, n, self.max_segments)
        new.buf[:] = self.buf
        new.n_segments[:] = self.n_segments
        return new


@register_jitable(inline="always")
def work_views(work, n_envs):  # pragma: no cover - also compiled
    """Scratch space of the kernel per env: RK4 start and stage states (B, 2, N_DYN), stage
    derivatives (B, 4, N_DYN) and sea forces at t, t + dt/2, t + dt (B, 3, 3)."""
    b = n_envs
    y = borrowed_block(work, 0, (b, 2, N_DYN))
    k = borrowed_block(work, b * 2 * N_DYN, (b, 4, N_DYN))
    te = borrowed_block(work, b * 6 * N_DYN, (b, 3, 3))
    return y, k, te


@njit(cache=True, inline="always")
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


@njit(cache=True)
def _evaluate_env(
    b,
    model,
    g,
    st_eta,
    st_nu,
    st_mu,
    st_theta,
    st_filt,
    seg,
    nseg,
    offsets,
    ctrl,
    kin,
    tau_offset,
    use_offset,
):  # pragma: no cover - compiled
    """Evaluate the controller of every vessel of env b (leader first) at the current state,
    and the geometry the next RK4 step starts from (``kin``).

    With ``use_offset`` (residual mode) the surge force added to the reference is part of the
    applied input the controller's model predicts u_dot from (for beta_dot in r_d).
    """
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
        kin[b, i, 0], kin[b, i, 1] = cp, sp
        kin[b, i, 2], kin[b, i, 3] = x_d, y_d
        kin[b, i, 4], kin[b, i, 5], kin[b, i, 6] = cd, sd, sf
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


@njit(cache=True, inline="always")
def _formation_errors(b, g, st_eta, st_theta, seg, nseg, offsets, ctrl):  # pragma: no cover
    """Formation errors of env b against the leader's virtual-structure point
    P_d(theta_0) + L_i (only read after a call, so computed once per call)."""
    bx, by, _, _, bc, bs = base_point(seg[b], nseg[b], st_theta[b, 0])
    for i in range(st_eta.shape[1]):
        px, py = offset_point(bx, by, bc, bs, offsets[b, i, 0], offsets[b, i, 1], g.offset_frame)
        ctrl[b, i, FORM_X] = st_eta[b, i, 0] - px
        ctrl[b, i, FORM_Y] = st_eta[b, i, 1] - py


SMALL_ANGLE = 0.1  # [rad] below this, _rotated uses its series (error < 1e-17)


@njit(cache=True, inline="always")
def _rotated(c0, s0, d, angle):  # pragma: no cover - compiled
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


@njit(cache=True, inline="always")
def _derivative(
    plant, model, g, y, cp, sp, x_d, y_d, cd, sd, sf, tau_u, tau_r, te_u, te_v, te_r, k, stage
):  # pragma: no cover - compiled
    """Time derivative of the integrated vessel states y (length N_DYN) into k[stage], given
    cos/sin(psi) and the offset-path point and tangent at theta = y[9].

    Called four times per vessel and physics step, so it avoids every angle it does not
    need: theta_dot (eq. 6) comes from cos/sin(psi - chi_d) (no atan2 for beta or chi_d).
    """
    u, v, r = y[3], y[4], y[5]
    du, dv, dr = body_acceleration(plant, u, v, r, tau_u, tau_r, te_u, te_v, te_r)
    m0, m1, m2 = observer_rate(model, g, y[6], y[7], y[8], u, v, r, tau_u, tau_r)
    x_e = cd * (y[0] - x_d) + sd * (y[1] - y_d)  # eq. (4)
    k[stage, 0] = u * cp - v * sp  # eq. (1)
    k[stage, 1] = u * sp + v * cp
    k[stage, 2] = r
    k[stage, 3] = du
    k[stage, 4] = dv
    k[stage, 5] = dr
    k[stage, 6] = m0
    k[stage, 7] = m1
    k[stage, 8] = m2
    k[stage, 9] = path_parameter_rate_body(
        u, v, cp * cd + sp * sd, sp * cd - cp * sd, x_e, g.k_x, sf
    )


def _compiled_body(parallel: bool):
    """The body of :func:`advance` over envs, compiled threaded (``parallel``: ``prange``
    spreads the envs over numba's threads) or serially (``prange`` is a plain range).

    One source for both: ``parallel`` is a variable of the closure, and numba's disk cache
    keys a function by its qualified name, its code and its closure's contents, so the two
    compilations keep apart in the cache.
    """

    def body(
        n_steps,
        dt,
        plant,
        model,
        g,
        sea_p,
        use_reference,
        tau_offset,
        noise,
        noise_pos,
        nseg,
        active,
        st_eta,
        st_nu,
        st_mu,
        st_theta,
        st_filt,
        st_sea,
        st_time,
        st_energy,
        ctrl,
        kin,
        record,
        seg,
        offsets,
        work_y,
        work_k,
        work_te,
    ):  # pragma: no cover - compiled
        _ = parallel  # read here, so that it is part of the closure (see above)
        n_envs, n = st_eta.shape[0], st_eta.shape[1]
        frame = g.offset_frame
        for b in prange(n_envs):  # envs are independent: a parallel loop when compiled so
            if not active[b]:
                continue
            seg_b = seg[b]  # one view per env and call
            y0 = work_y[b, 0]  # RK4 start state (N_DYN)
            yt = work_y[b, 1]  # stage state
            k = work_k[b]  # (4, N_DYN) stage derivatives
            te = work_te[b]  # (3, 3) sea forces at t, t + dt/2, t + dt [N, N, N m]
            for r in range(3):
                for j in range(3):
                    te[r, j] = 0.0
            if use_reference:
                # The residual of this call is known: re-evaluate with it (u_dot prediction).
                _evaluate_env(
                    b,
                    model,
                    g,
                    st_eta,
                    st_nu,
                    st_mu,
                    st_theta,
                    st_filt,
                    seg,
                    nseg,
                    offsets,
                    ctrl,
                    kin,
                    tau_offset,
                    use_reference,  # True here; a literal would compile a second signature
                )
            for step in range(n_steps):
                last = step == n_steps - 1
                for i in range(n):
                    ox, oy = offsets[b, i, 0], offsets[b, i, 1]
                    tau_u = tau_offset[b, i, 0]
                    tau_r = tau_offset[b, i, 1]
                    if use_reference:
                        tau_u += ctrl[b, i, 0]
                        tau_r += ctrl[b, i, 1]
                    tau_u = min(max(tau_u, -g.max_thrust), g.max_thrust)
                    tau_r = min(max(tau_r, -g.max_torque), g.max_torque)
                    st_energy[b, i] += dt * (
                        (tau_u / g.max_thrust) ** 2 + (tau_r / g.max_torque) ** 2
                    )
                    # Sea at t, t + dt/2, t + dt.
                    _sea_samples(sea_p, st_sea, noise, b, i, noise_pos[b] + step, te)
                    y0[0], y0[1], y0[2] = st_eta[b, i, 0], st_eta[b, i, 1], st_eta[b, i, 2]
                    y0[3], y0[4], y0[5] = st_nu[b, i, 0], st_nu[b, i, 1], st_nu[b, i, 2]
                    y0[6], y0[7], y0[8] = st_mu[b, i, 0], st_mu[b, i, 1], st_mu[b, i, 2]
                    y0[9] = st_theta[b, i]
                    # Classical RK4; stage s starts from y0 + c_s dt k[s - 1] (c = 0, 1/2, 1/2,
                    # 1) and sees the sea sample at t, t + dt/2, t + dt/2, t + dt. Stage 0 is
                    # at the current state, whose geometry the last controller evaluation left
                    # in kin.
                    for stage in range(4):
                        if stage == 0:
                            for j in range(N_DYN):
                                yt[j] = y0[j]
                            cp, sp = kin[b, i, 0], kin[b, i, 1]
                            x_d, y_d = kin[b, i, 2], kin[b, i, 3]
                            cd, sd, sf = kin[b, i, 4], kin[b, i, 5], kin[b, i, 6]
                        else:
                            c = 0.5 * dt if stage < 3 else dt
                            for j in range(N_DYN):
                                yt[j] = y0[j] + c * k[stage - 1, j]
                            cp, sp = _rotated(
                                kin[b, i, 0], kin[b, i, 1], c * k[stage - 1, 2], yt[2]
                            )
                            x_d, y_d, cd, sd, sf = offset_path_tangent(
                                seg_b, nseg[b], yt[9], ox, oy, frame
                            )
                        row = (stage + 1) // 2
                        _derivative(
                            plant,
                            model,
                            g,
                            yt,
                            cp,
                            sp,
                            x_d,
                            y_d,
                            cd,
                            sd,
                            sf,
                            tau_u,
                            tau_r,
                            te[row, 0],
                            te[row, 1],
                            te[row, 2],
                            k,
                            stage,
                        )
                    if last:  # records of the call's last physics step, at its start
                        record[b, i, 0] = tau_u
                        record[b, i, 1] = tau_r
                        l0, l1, l2 = lumped_disturbance(
                            model, y0[3], y0[4], y0[5], k[0, 3], k[0, 4], k[0, 5], tau_u, tau_r
                        )
                        record[b, i, 2], record[b, i, 3], record[b, i, 4] = l0, l1, l2
                        e0, e1, e2 = observer_estimate(
                            model, g, y0[6], y0[7], y0[8], y0[3], y0[4], y0[5]
                        )
                        record[b, i, 5], record[b, i, 6], record[b, i, 7] = e0, e1, e2
                        for j in range(3):
                            record[b, i, 8 + j] = te[0, j]
                    for j in range(N_DYN):
                        y0[j] += dt / 6.0 * (k[0, j] + 2.0 * k[1, j] + 2.0 * k[2, j] + k[3, j])
                    st_eta[b, i, 0], st_eta[b, i, 1], st_eta[b, i, 2] = y0[0], y0[1], y0[2]
                    st_nu[b, i, 0], st_nu[b, i, 1], st_nu[b, i, 2] = y0[3], y0[4], y0[5]
                    st_mu[b, i, 0], st_mu[b, i, 1], st_mu[b, i, 2] = y0[6], y0[7], y0[8]
                    st_theta[b, i] = y0[9]
                    # The controller's own filter states use the derivative held over the step.
                    st_filt[b, i, 0] += dt * ctrl[b, i, 2]
                    st_filt[b, i, 1] += dt * ctrl[b, i, 3]
                st_time[b] += dt
                _evaluate_env(
                    b,
                    model,
                    g,
                    st_eta,
                    st_nu,
                    st_mu,
                    st_theta,
                    st_filt,
                    seg,
                    nseg,
                    offsets,
                    ctrl,
                    kin,
                    tau_offset,
                    use_reference,
                )
            _formation_errors(b, g, st_eta, st_theta, seg, nseg, offsets, ctrl)
            if sea_p.enabled:
                noise_pos[b] += n_steps

    return njit(cache=True, parallel=parallel)(body)


_advance_serial_body = _compiled_body(False)
_advance_parallel_body = _compiled_body(True)


# The entry points take the packed parameter array (cheap to dispatch) and unpack it before
# the body; unpacking inside a parallel body trips numba's parfor lowering (tuples of arrays).
# Likewise they take the state and scratch buffers whole (numba types and unboxes every array
# argument, about 60 ns apiece) and cut the views here. The views are borrowed
# (usv_envs.borrow): the inlined laws bind them thousands of times per call, and an atomic
# reference count per binding took a third of the time. Borrowing happens here and not in
# the body: inside a parallel body, numba's parfor pass drops writes to borrowed arrays
# that are not read again (noise_pos is one).
def _compiled_entry(parallel: bool):
    """The kernel of :func:`advance` that calls the threaded (``parallel``) or the serial
    body; the branch on the closure's constant is pruned before typing, so each compiles
    only its own body."""

    def entry(
        n_steps, dt, params, use_reference, tau_offset, noise, noise_pos, nseg, active, buf,
        work, n_vessels, max_segments,
    ):  # pragma: no cover - compiled  # fmt: skip
        plant, model, g, sea_p = _unpack_params(params)
        n_envs = nseg.shape[0]
        state = state_views(borrowed(buf), n_envs, n_vessels, max_segments)
        scratch = work_views(borrowed(work), n_envs)
        head = (
            n_steps, dt, plant, model, g, sea_p, use_reference, borrowed(tau_offset),
            borrowed(noise), borrowed(noise_pos), borrowed(nseg), borrowed(active),
        )  # fmt: skip
        args = head + state + scratch  # numba adds tuples; (*a, *b) would build a list
        if parallel:
            _advance_parallel_body(*args)
        else:
            _advance_serial_body(*args)

    return njit(cache=True)(entry)


_advance = _compiled_entry(False)
_advance_parallel = _compiled_entry(True)


@njit(cache=True, inline="always")
def _sea_samples(sea_p, sea, noise, b, i, row, te):  # pragma: no cover - compiled
    """Disturbance forces at t, t + dt/2, t + dt into the rows of te; advance the wave
    filters sea[b, i] by dt with the unit normals of noise row ``row`` of env b."""
    if not sea_p.enabled:
        return
    for j in range(3):
        te[0, j] = sea_p.force_gain[j] * sea[b, i, j, 1] + sea_p.force_bias[j]
    for half in range(2):
        for j in range(3):
            e0 = noise[b, row, i, half, j, 0]
            e1 = noise[b, row, i, half, j, 1]
            sea_advance(sea, b, i, j, sea_p.phi, sea_p.chol, sea_p.sqrt_q[j], e0, e1)
            te[half + 1, j] = sea_p.force_gain[j] * sea[b, i, j, 1] + sea_p.force_bias[j]


@njit(cache=True)
def _initialise(
    model, g, buf, nseg, n_vessels, max_segments, envs, use_offset
):  # pragma: no cover - compiled
    """Start observers (tau_hat = 0) and r_d filters at rest, then evaluate the controller
    (``use_offset`` is False: a run-time value, not a literal, so that the body's and this
    call of _evaluate_env share one compiled signature)."""
    st = state_views(buf, nseg.shape[0], n_vessels, max_segments)
    st_eta, st_nu, st_mu, st_theta, st_filt = st[0], st[1], st[2], st[3], st[4]
    ctrl, kin, record, seg, offsets = st[8], st[9], st[10], st[11], st[12]
    n = n_vessels
    no_offset = np.zeros((1, 1, 2))
    for b in envs:
        for i in range(n):
            u, v, r = st_nu[b, i, 0], st_nu[b, i, 1], st_nu[b, i, 2]
            st_mu[b, i, 0] = -g.k_eu * model.m11 * u
            st_mu[b, i, 1] = -g.k_ev * model.m22 * v
            st_mu[b, i, 2] = -g.k_er * model.m33 * r
            st_filt[b, i, 0] = 0.0
            st_filt[b, i, 1] = 0.0
        # Evaluate once for r_d(0) / psi_d(0), start the filters there, evaluate again.
        for attempt in range(2):
            _evaluate_env(
                b,
                model,
                g,
                st_eta,
                st_nu,
                st_mu,
                st_theta,
                st_filt,
                seg,
                nseg,
                offsets,
                ctrl,
                kin,
                no_offset,
                use_offset,
            )
            if attempt == 0:
                for i in range(n):
                    f0, f1 = initial_filter_states(g, ctrl[b, i])
                    st_filt[b, i, 0] = f0
                    st_filt[b, i, 1] = f1
        _formation_errors(b, g, st_eta, st_theta, seg, nseg, offsets, ctrl)
        for i in range(n):
            for j in range(N_RECORD):
                record[b, i, j] = 0.0


def initialise(
    state: SimState, model: VesselParams, gains: ControllerParams, envs: np.ndarray | None = None
) -> None:
    """Initialise observer and filter states of ``envs`` (all by default) and evaluate the
    controller there. Positions, velocities, theta, sea and paths must already be set."""
    envs = np.arange(state.eta.shape[0]) if envs is None else np.asarray(envs, dtype=np.int64)
    _initialise(
        model,
        gains,
        state.buf,
        state.n_segments,
        state.eta.shape[1],
        state.max_segments,
        envs,
        False,
    )


def work_arrays(n_envs: int) -> np.ndarray:
    """Scratch space of :func:`advance` for n_envs envs (flat; :func:`work_views`)."""
    return np.zeros(n_envs * (6 * N_DYN + 9))


def advance(
    state: SimState,
    n_steps: int,
    dt: float,
    params: np.ndarray,
    tau_offset: np.ndarray,
    use_reference: bool,
    noise: np.ndarray,
    noise_pos: np.ndarray,
    active: np.ndarray,
    work: np.ndarray,
    parallel: bool = False,
) -> None:
    """Advance every active env of ``state`` by ``n_steps`` physics steps, in place.

    Args:
        params: plant, model, gains and sea parameters packed by :func:`pack_params`.
        tau_offset: (B, N, 2) input added to the reference (or applied alone) [N, N m].
        use_reference: add the reference controller's output to ``tau_offset``.
        noise: (B, rows, N, 2, 3, 2) unit normals for the sea (ignored when calm); env b
            reads rows noise_pos[b] .. noise_pos[b] + n_steps - 1.
        noise_pos: (B,) int64 first unread row per env; advanced by n_steps for active envs
            when the sea is enabled.
        active: (B,) bool, envs to step.
        work: scratch buffer of :func:`work_arrays` for B envs (no allocation per call).
        parallel: step envs on numba's threads (``numba.set_num_threads`` sets how many).
    """
    kernel = _advance_parallel if parallel else _advance
    kernel(
        n_steps,
        dt,
        params,
        use_reference,
        tau_offset,
        noise,
        noise_pos,
        state.n_segments,
        active,
        state.buf,
        work,
        state.eta.shape[1],
        state.max_segments,
    )

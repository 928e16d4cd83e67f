"""The batched closed-loop simulation core (arrays of shape (envs, vessels, ...)).

One compiled kernel serves the single-vessel env, the PettingZoo env, the vector env and the
paper reproduction. Per physics step dt (docs/model.md#sampled-control):

1. the commanded input is ``clip(use_reference * tau_ref + tau_offset)``, where tau_ref is
   the reference controller evaluated at the step start (cached from the previous step) and
   tau_offset the caller's input (full mode: the agent's thrust/torque; residual mode: the
   residual; reproduction: zero); the actuators deliver ``effectiveness * commanded`` to
   the hull (the conditions, docs/model.md#conditions). Inputs and r_d-filter derivatives
   are held over the step;
2. plant, observer states mu and path parameters theta are integrated with RK4 (the plant
   under the applied input and the current, the observer with the commanded input); the
   sea is sampled at t, t + dt/2 and t + dt on its exact half-step discretisation;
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

import numpy as np
from numba import get_num_threads, prange

from usv_envs.core.closed_loop import (
    HullInputs,
    StageGeometry,
    derivative,
    evaluate_env,
    formation_errors,
    held_wind,
    rotated,
    sea_samples,
    update_weather,
)
from usv_envs.core.layout import chunk_bounds
from usv_envs.core.state import (
    CONDITION_AT,
    DYN,
    KIN,
    N_DYN,
    RECORD,
    SEA_SIZE,
    SEA_TABLE_AT,
    SimState,
    condition_views,
    conditions_at,
    sea_row,
    state_picker,
    state_views,
    unpack_params,
    work_views,
)
from usv_envs.jit.boundary import COUNTED, inlined, jit, kernel
from usv_envs.model.actuators import applied_input
from usv_envs.model.control import C, filter_start_field
from usv_envs.model.observer import lumped_disturbance, observer_estimate
from usv_envs.model.params import ControllerParams, VesselParams, plant_scaled
from usv_envs.model.paths import offset_path_tangent

# Columns of the kin and record rows (core.state.KIN_FIELDS, RECORD_FIELDS).
_COS_PSI, _SIN_PSI, _X_D, _Y_D = KIN["cos_psi"], KIN["sin_psi"], KIN["x_d"], KIN["y_d"]
_COS_CHI_D, _SIN_CHI_D, _SPEED_FACTOR = KIN["cos_chi_d"], KIN["sin_chi_d"], KIN["speed_factor"]
_TAU_U, _TAU_R, _CMD_U, _CMD_R = RECORD["tau_u"], RECORD["tau_r"], RECORD["cmd_u"], RECORD["cmd_r"]
_LUMPED, _HAT, _EXT = RECORD["lumped_u"], RECORD["hat_u"], RECORD["ext_u"]  # u, v, r follow
_WAVE, _WIND = RECORD["wave_u"], RECORD["wind_u"]
# Entries of the RK4 state vector (core.state.DYN_FIELDS) and of the controller's outputs.
_X, _Y, _PSI, _U, _V, _R = DYN["x"], DYN["y"], DYN["psi"], DYN["u"], DYN["v"], DYN["r"]
_MU0, _MU1, _MU2, _THETA = DYN["mu0"], DYN["mu1"], DYN["mu2"], DYN["theta"]
_C_SEA_STATE, _C_WIND = CONDITION_AT["sea_state"], CONDITION_AT["wind"]  # in condition_views
_C_PLANT_MASS, _C_PLANT_DAMPING = CONDITION_AT["plant_mass"], CONDITION_AT["plant_damping"]
_REF_U, _REF_R, _FILT_DOT0, _FILT_DOT1 = C["tau_u"], C["tau_r"], C["filt_dot0"], C["filt_dot1"]


# The state arrays the body reads, by name (core.state.STATE_BLOCKS).
_body_state = state_picker(
    "eta", "nu", "mu", "theta", "filt", "sea", "time", "energy", "ctrl", "kin", "record",
    "segments", "offsets", "current_mean", "wind_mean", "weather",
)  # fmt: skip


@inlined
def _rk4_stages(
    plant, model, g, dt, y0, yt, k, forces, kin, seg_b, nseg_b, ox, oy, b, i, inputs
):  # pragma: no cover - compiled
    """The stage derivatives k[0..3] of classical RK4 for vessel i of env b, from y0
    (N_DYN) under the held ``inputs`` (closed_loop.HullInputs); yt is scratch. Returns the
    external force at the step start (stage 0) [N, N, N m].

    Stage s starts from y0 + c_s dt k[s - 1] (c = 0, 1/2, 1/2, 1) and sees the external force
    sampled at t, t + dt/2, t + dt/2, t + dt (rows 0, 1, 1, 2 of forces). Stage 0 is at the
    current state,
    whose geometry the last controller evaluation left in kin (no trigonometry); the others
    turn cos/sin(psi) by their heading increment and evaluate the offset path
    (ox, oy [m]) at their theta.
    """
    start_force = (0.0, 0.0, 0.0)
    for stage in range(4):
        if stage == 0:
            for j in range(N_DYN):
                yt[j] = y0[j]
            geo = StageGeometry(
                kin[b, i, _COS_PSI], kin[b, i, _SIN_PSI], kin[b, i, _X_D], kin[b, i, _Y_D],
                kin[b, i, _COS_CHI_D], kin[b, i, _SIN_CHI_D], kin[b, i, _SPEED_FACTOR],
            )  # fmt: skip
        else:
            c = 0.5 * dt if stage < 3 else dt
            for j in range(N_DYN):
                yt[j] = y0[j] + c * k[stage - 1, j]
            cp, sp = rotated(
                kin[b, i, _COS_PSI], kin[b, i, _SIN_PSI], c * k[stage - 1, _PSI], yt[_PSI]
            )
            x_d, y_d, cd, sd, sf = offset_path_tangent(
                seg_b, nseg_b, yt[_THETA], ox, oy, g.offset_frame
            )
            geo = StageGeometry(cp, sp, x_d, y_d, cd, sd, sf)
        row = (stage + 1) // 2
        force = derivative(
            plant, model, g, yt, geo, inputs, (forces[row, 0], forces[row, 1],
            forces[row, 2]), k, stage,
        )  # fmt: skip
        if stage == 0:
            start_force = force
    return start_force


@inlined
def _record_step(
    model, g, record, b, i, y0, k, force, wave, wind, inputs
):  # pragma: no cover - compiled
    """The records of vessel i of env b for a physics step from y0 with stage derivatives k:
    the applied and the commanded input, the lumped disturbance the nominal model sees (for
    the commanded input, as the observer does), the observer's estimate of it and the
    external force at the step start, with its waves' and wind's parts
    (core.state.RECORD_FIELDS)."""
    tau = inputs.commanded
    record[b, i, _TAU_U], record[b, i, _TAU_R] = inputs.applied
    record[b, i, _CMD_U], record[b, i, _CMD_R] = tau
    u, v, r = y0[_U], y0[_V], y0[_R]
    l0, l1, l2 = lumped_disturbance(model, u, v, r, k[0, _U], k[0, _V], k[0, _R], tau[0], tau[1])
    e0, e1, e2 = observer_estimate(model, g, y0[_MU0], y0[_MU1], y0[_MU2], u, v, r)
    record[b, i, _LUMPED], record[b, i, _LUMPED + 1], record[b, i, _LUMPED + 2] = l0, l1, l2
    record[b, i, _HAT], record[b, i, _HAT + 1], record[b, i, _HAT + 2] = e0, e1, e2
    for j in range(3):
        record[b, i, _EXT + j] = force[j]
        record[b, i, _WAVE + j] = wave[j]
        record[b, i, _WIND + j] = wind[j]


@kernel
def _advance_range(
    n_steps, dt, params, use_reference, tau_offset, noise, noise_pos, nseg, active, buf, work,
    n_vessels, max_segments, lo, hi,
):  # pragma: no cover - compiled  # fmt: skip
    """:func:`advance` for envs lo .. hi - 1, with the arguments of :func:`advance`'s kernel
    call: the packed parameters, and the state and scratch buffers whole (numba types and
    unboxes every array argument, about 60 ns apiece; the views are cut here).

    Its helpers are laws (``boundary.inlined``): LLVM inlines them, so passing them the
    arrays costs nothing at run time.
    """
    plant, model, g, named_sea, weather, wp = unpack_params(params)
    n_envs = nseg.shape[0]
    state = state_views(buf, n_envs, n_vessels, max_segments)
    (st_eta, st_nu, st_mu, st_theta, st_filt, st_sea, st_time, st_energy, ctrl, kin, record,
     seg, offsets, current_mean, wind_mean, drift) = _body_state(state)  # fmt: skip
    conditions = condition_views(state)
    work_y, work_k, work_forces = work_views(work, n_envs)
    n = st_eta.shape[1]
    # The arrays the controller evaluation reads and writes (closed_loop.evaluate_env).
    views = (st_eta, st_nu, st_mu, st_theta, st_filt, seg, nseg, offsets, ctrl, kin)
    for b in range(lo, hi):
        if not active[b]:
            continue
        seg_b = seg[b]  # one view per env and call
        mass, damping = conditions[_C_PLANT_MASS][b, 0], conditions[_C_PLANT_DAMPING][b, 0]
        hull = plant if mass == 1.0 and damping == 1.0 else plant_scaled(plant, mass, damping)
        code = conditions[_C_SEA_STATE][b, 0]  # a WMO code, or -1 for the named sea
        sea_p = named_sea if code < 0.0 else sea_row(params, SEA_TABLE_AT + int(code) * SEA_SIZE)
        y0 = work_y[b, 0]  # RK4 start state (N_DYN)
        yt = work_y[b, 1]  # stage state
        k = work_k[b]  # (4, N_DYN) stage derivatives
        # (3, 3) the external force at t, t + dt/2, t + dt [N, N, N m]: the waves', plus the
        # wind's held over the step.
        forces = work_forces[b]
        for r in range(3):
            for j in range(3):
                forces[r, j] = 0.0
        if use_reference:
            # The residual of this call is known: re-evaluate with it (u_dot prediction).
            # use_reference is True here, but a run-time value: with literal flags the
            # inlined evaluations compiled into a step 8 % slower at 1024 envs.
            evaluate_env(b, model, g, views, tau_offset, use_reference)
        for step in range(n_steps):
            last = step == n_steps - 1
            if weather.enabled:  # the current and the wind of this step
                update_weather(
                    weather, drift, current_mean, wind_mean, conditions, noise, b,
                    noise_pos[b] + step,
                )  # fmt: skip
            windy = conditions[_C_WIND][b, 0] != 0.0 or conditions[_C_WIND][b, 1] != 0.0
            for i in range(n):
                ox, oy = offsets[b, i, 0], offsets[b, i, 1]
                tau_u = tau_offset[b, i, 0]
                tau_r = tau_offset[b, i, 1]
                if use_reference:
                    tau_u += ctrl[b, i, _REF_U]
                    tau_r += ctrl[b, i, _REF_R]
                tau_u = min(max(tau_u, -g.max_thrust), g.max_thrust)
                tau_r = min(max(tau_r, -g.max_torque), g.max_torque)
                st_energy[b, i] += dt * ((tau_u / g.max_thrust) ** 2 + (tau_r / g.max_torque) ** 2)
                cond = conditions_at(conditions, b, i)
                inputs = HullInputs(
                    (tau_u, tau_r), applied_input(cond, g, st_time[b], tau_u, tau_r), cond
                )
                # The external force at t, t + dt/2, t + dt: the waves', then the wind's.
                sea_samples(sea_p, st_sea, noise, b, i, noise_pos[b] + step, forces)
                y0[_X], y0[_Y], y0[_PSI] = st_eta[b, i, 0], st_eta[b, i, 1], st_eta[b, i, 2]
                y0[_U], y0[_V], y0[_R] = st_nu[b, i, 0], st_nu[b, i, 1], st_nu[b, i, 2]
                y0[_MU0], y0[_MU1], y0[_MU2] = st_mu[b, i, 0], st_mu[b, i, 1], st_mu[b, i, 2]
                y0[_THETA] = st_theta[b, i]
                wave = (forces[0, 0], forces[0, 1], forces[0, 2])
                wind = (0.0, 0.0, 0.0)
                if windy:
                    if not sea_p.enabled:  # no waves: the rows hold the last vessel's wind
                        for r in range(3):
                            for j in range(3):
                                forces[r, j] = 0.0
                    wind = held_wind(wp, cond, y0, kin[b, i, _COS_PSI], kin[b, i, _SIN_PSI], forces)
                force = _rk4_stages(
                    hull, model, g, dt, y0, yt, k, forces, kin, seg_b, nseg[b], ox, oy,
                    b, i, inputs,
                )  # fmt: skip
                if last:  # records of the call's last physics step, at its start
                    _record_step(model, g, record, b, i, y0, k, force, wave, wind, inputs)
                for j in range(N_DYN):
                    y0[j] += dt / 6.0 * (k[0, j] + 2.0 * k[1, j] + 2.0 * k[2, j] + k[3, j])
                st_eta[b, i, 0], st_eta[b, i, 1], st_eta[b, i, 2] = y0[_X], y0[_Y], y0[_PSI]
                st_nu[b, i, 0], st_nu[b, i, 1], st_nu[b, i, 2] = y0[_U], y0[_V], y0[_R]
                st_mu[b, i, 0], st_mu[b, i, 1], st_mu[b, i, 2] = y0[_MU0], y0[_MU1], y0[_MU2]
                st_theta[b, i] = y0[_THETA]
                # The controller's own filter states use the derivative held over the step.
                st_filt[b, i, 0] += dt * ctrl[b, i, _FILT_DOT0]
                st_filt[b, i, 1] += dt * ctrl[b, i, _FILT_DOT1]
            st_time[b] += dt
            evaluate_env(b, model, g, views, tau_offset, use_reference)
        formation_errors(b, g, st_eta, st_theta, seg, nseg, offsets, ctrl)
        if sea_p.enabled or weather.enabled:
            noise_pos[b] += n_steps


@jit(parallel=True, **COUNTED)
def _advance_parallel(n_chunks, n_envs, *args):  # pragma: no cover - compiled
    """:func:`_advance_range` of every env on numba's threads in ``n_chunks`` chunks of envs
    (usv_envs.core.layout); ``args`` are its arguments before lo and hi.

    Each chunk is a serial call: the threaded kernel reuses the serial compilation, where a
    parallel compilation of the body itself took twice as long for the vector env (the
    parfor passes analyse every inlined law); and no array is written inside the parallel
    loop itself (numba's parfor pass dropped writes to borrowed arrays there). One chunk per
    thread, not THREAD_CHUNKS: each call unpacks the parameters and cuts the views, and 64
    chunks ran 7 % slower at 1024 envs on 2 threads. The caller passes the thread count:
    read in here (numba.get_num_threads), it made the kernel uncacheable.
    """
    for c in prange(n_chunks):
        lo, hi = chunk_bounds(c, n_envs, n_chunks)
        _advance_range(*args, lo, hi)


def initialise(
    state: SimState,
    model: VesselParams,
    gains: ControllerParams,
    params: np.ndarray,
    noise: np.ndarray,
    noise_pos: np.ndarray,
    work: np.ndarray,
    envs: np.ndarray | None = None,
    parallel: bool = False,
) -> None:
    """Initialise observer and filter states of ``envs`` (all by default) and evaluate the
    controller there. Positions, velocities, theta, sea and paths must already be set.

    Observers start at tau_hat = 0 and r_d filters at rest. The evaluations are calls of
    :func:`advance` with no physics step (the controller evaluated with a zero residual,
    then the formation errors), so a reset compiles no kernel of its own; ``params``,
    ``noise``, ``noise_pos`` and ``work`` are those of the steps (nothing is drawn).
    """
    b, n = state.eta.shape[:2]
    envs = np.arange(b) if envs is None else np.asarray(envs, dtype=np.int64)
    active = np.zeros(b, dtype=bool)
    active[envs] = True
    nu = state.nu[envs]
    state.mu[envs, :, 0] = -gains.k_eu * model.m11 * nu[..., 0]
    state.mu[envs, :, 1] = -gains.k_ev * model.m22 * nu[..., 1]
    state.mu[envs, :, 2] = -gains.k_er * model.m33 * nu[..., 2]
    state.filt[envs] = 0.0
    zero = np.zeros((b, n, 2))
    evaluate = (state, 0, 0.0, params, zero, True, noise, noise_pos, active, work, parallel)
    advance(*evaluate)
    # Start the filters at the first evaluation's r_d (or psi_d), then evaluate again.
    state.filt[envs, :, 0] = state.ctrl[envs, :, C[filter_start_field(gains)]]
    advance(*evaluate)
    state.record[envs] = 0.0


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
        noise: (B, rows, N, NOISE_WIDTH) unit normals (core.state.NOISE_BLOCKS; ignored
            when calm); env b
            reads rows noise_pos[b] .. noise_pos[b] + n_steps - 1.
        noise_pos: (B,) int64 first unread row per env; advanced by n_steps for active envs
            when the sea is enabled.
        active: (B,) bool, envs to step.
        work: scratch buffer of :func:`work_arrays` for B envs (no allocation per call).
        parallel: step envs on numba's threads (``numba.set_num_threads`` sets how many).
    """
    args = (
        n_steps, dt, params, use_reference, tau_offset, noise, noise_pos, state.n_segments,
        active, state.buf, work, state.eta.shape[1], state.max_segments,
    )  # fmt: skip
    n_envs = state.eta.shape[0]
    if parallel:
        _advance_parallel(min(n_envs, get_num_threads()), n_envs, *args)
    else:
        _advance_range(*args, 0, n_envs)

"""One compiled call per env step: actions to applied input, physics, energy rate,
observations, rewards, terminations and (optionally) the info scalars.

Each compiled call from Python costs its dispatch: about 60 ns per array argument to type
and unbox, plus a fixed part. The five calls of a step (input, physics, energy, features,
info) unboxed the same arrays several times over; on a 3-vessel step that was half of the
compiled time. Here they are chained inside one call, which is what
:class:`usv_envs.envs.pipeline.StepPipeline` runs for the serial numba backend. The
functions chained are the same ones the separate calls use, so both paths compute the same
numbers (tested).
"""

from __future__ import annotations

from numba import njit

from usv_envs.envs.actions import energy_rate_since, record_actions
from usv_envs.envs.features_kernel import compute_features
from usv_envs.envs.info import gather_info
from usv_envs.simulator import _advance, state_views


@njit(cache=True)
def env_step(
    action,
    noise,
    noise_pos,
    info_terms,
    action_scale,
    last_action,
    tau,
    change,
    n_steps,
    dt,
    params,
    use_reference,
    nseg,
    active,
    buf,
    work,
    n_vessels,
    max_segments,
    energy_prev,
    inv_period,
    energy_rate,
    lookahead,
    limits,
    scales,
    weights,
    corridor,
    observe_dist,
    observe_coord,
    frame,
    residual,
    obs,
    terms,
    reason,
    vessel,
    info_out,
    info_vec,
):  # pragma: no cover - compiled
    """The env step of ``record_actions``, ``simulator._advance``, ``energy_rate_since``,
    ``compute_features`` and, when ``info_terms`` >= 0, ``gather_info`` (with that many
    reward terms), in that order, with their arguments (see each; ``buf`` is the state
    buffer of ``simulator.state_views``). The arguments that change from step to step come
    first; the rest are the same arrays every step (StepPipeline builds them once)."""
    record_actions(action, action_scale, last_action, tau, change)
    _advance(
        n_steps,
        dt,
        params,
        use_reference,
        tau,
        noise,
        noise_pos,
        nseg,
        active,
        buf,
        work,
        n_vessels,
        max_segments,
    )
    st = state_views(buf, nseg.shape[0], n_vessels, max_segments)
    eta, nu, mu, theta, time, energy = st[0], st[1], st[2], st[3], st[6], st[7]
    ctrl, record, seg, offsets = st[8], st[10], st[11], st[12]
    energy_rate_since(energy, energy_prev, inv_period, energy_rate)
    compute_features(
        eta,
        nu,
        mu,
        ctrl,
        theta,
        seg,
        nseg,
        lookahead,
        last_action,
        limits,
        energy_rate,
        change,
        scales,
        weights,
        corridor,
        observe_dist,
        observe_coord,
        offsets,
        frame,
        residual,
        obs,
        terms,
        reason,
        vessel,
    )
    if info_terms >= 0:
        gather_info(time, ctrl, nu, energy, record, terms, info_terms, info_out, info_vec)

"""Compiled backend of :mod:`usv_envs.envs.features`: observations, reward terms and
termination checks for all (env, vessel) pairs in one call, without temporaries.

:class:`usv_envs.envs.features.Features` is the reference implementation (numpy); tests check
that both agree. The layouts (observation order, reward-term order) are those of
``observation_names`` and ``REWARD_TERMS``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from usv_envs.control import C
from usv_envs.envs.features import SCALE_INDEX, TERM_INDEX
from usv_envs.numba_ext import borrowed
from usv_envs.paths import curvature_at, offset_speed_factor

_XE, _YE, _PSIT, _UD, _CHID = C["x_e"], C["y_e"], C["psi_t"], C["u_d"], C["chi_d"]
_FX, _FY, _HU, _TD = C["form_x"], C["form_y"], C["tau_hat_u"], C["theta_dot"]
# Entries of the scale and weight vectors, by name (numba reads these globals as constants).
_S_ERR, _S_NBR_POS, _S_NBR_VEL = (
    SCALE_INDEX["error"],
    SCALE_INDEX["nbr_pos"],
    SCALE_INDEX["nbr_vel"],
)
_S_U, _S_V, _S_R = SCALE_INDEX["u"], SCALE_INDEX["v"], SCALE_INDEX["r"]
_S_SURGE_ERR, _S_KAPPA, _S_DIST_U = (
    SCALE_INDEX["surge_err"],
    SCALE_INDEX["kappa"],
    SCALE_INDEX["dist_u"],
)
_S_OBS_LIMIT, _S_REWARD_ERR, _S_REWARD_SPEED, _S_REWARD_CLIP = (
    SCALE_INDEX["obs_limit"],
    SCALE_INDEX["reward_err"],
    SCALE_INDEX["reward_speed"],
    SCALE_INDEX["reward_clip"],
)
_S_SPIN_OUT, _S_OVERSPEED = SCALE_INDEX["spin_out"], SCALE_INDEX["overspeed"]
_S_PROGRESS_MIN, _S_PROGRESS_MAX = SCALE_INDEX["progress_min"], SCALE_INDEX["progress_max"]
_T_CROSS_TRACK, _T_ALONG_TRACK, _T_FORMATION = (
    TERM_INDEX["cross_track"],
    TERM_INDEX["along_track"],
    TERM_INDEX["formation"],
)
_T_SPEED, _T_EFFORT, _T_ACTION_RATE = (
    TERM_INDEX["speed"],
    TERM_INDEX["effort"],
    TERM_INDEX["action_rate"],
)
_T_TEAM, _T_PROGRESS = TERM_INDEX["team"], TERM_INDEX["progress"]
_T_ALIVE, _T_TERMINATION = TERM_INDEX["alive"], TERM_INDEX["termination"]


@njit(cache=True, inline="always")
def _clipped(x: float, limit: float) -> float:
    if x != x:  # NaN
        return 0.0
    return min(max(x, -limit), limit)


@njit(cache=True, inline="always")
def _cost(x: float, scale: float, clip: float) -> float:
    a = abs(x) / scale
    if a != a:
        return clip
    return min(a, clip)


@njit(cache=True)
def compute_features(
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
    action_change,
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
):  # pragma: no cover - compiled
    """Fill obs (B, N, D) float32, terms (B, N, T + 1) (last column: total), reason and vessel (B,).

    scales: the vector declared by ``features.SCALES`` (read by name); weights: one per
    reward term, in REWARD_TERMS order (``features.WEIGHT_KEYS``). corridor < 0 disables the
    corridor check.
    """
    # Borrow the arrays once (usv_envs.numba_ext): the views and inlined path functions below
    # bind them a few dozen times per vessel.
    eta, nu, mu, ctrl, theta = (
        borrowed(eta),
        borrowed(nu),
        borrowed(mu),
        borrowed(ctrl),
        borrowed(theta),
    )
    seg, nseg, lookahead, offsets = (
        borrowed(seg),
        borrowed(nseg),
        borrowed(lookahead),
        borrowed(offsets),
    )
    last_action, limits = borrowed(last_action), borrowed(limits)
    energy_rate, action_change = borrowed(energy_rate), borrowed(action_change)
    scales, weights = borrowed(scales), borrowed(weights)
    obs, terms, reason, vessel = borrowed(obs), borrowed(terms), borrowed(reason), borrowed(vessel)
    n_envs, n = eta.shape[0], eta.shape[1]
    lim = scales[_S_OBS_LIMIT]
    n_terms = terms.shape[2] - 1
    cos_psi = np.empty(n)  # each vessel's heading, once per env (neighbours reuse it)
    sin_psi = np.empty(n)
    for b in range(n_envs):
        seg_b = seg[b]  # one view per env
        nseg_b = nseg[b]
        for i in range(n):
            cos_psi[i] = math.cos(eta[b, i, 2])
            sin_psi[i] = math.sin(eta[b, i, 2])
        # Termination first: the termination and alive terms need it.
        code = 0
        who = -1
        for check in range(4):
            for i in range(n):
                if check == 0:
                    hit = corridor > 0.0 and abs(ctrl[b, i, _YE]) > corridor
                elif check == 1:
                    hit = abs(nu[b, i, 2]) > scales[_S_SPIN_OUT]
                elif check == 2:
                    hit = math.hypot(nu[b, i, 0], nu[b, i, 1]) > scales[_S_OVERSPEED]
                else:
                    hit = False
                    for j in range(3):
                        if not (
                            math.isfinite(eta[b, i, j])
                            and math.isfinite(nu[b, i, j])
                            and math.isfinite(mu[b, i, j])
                        ):
                            hit = True
                if hit:
                    code = check + 1
                    who = i
                    break
        reason[b] = code
        vessel[b] = who
        terminated = code > 0
        team = 0.0
        for i in range(n):
            team += _cost(
                math.hypot(ctrl[b, i, _FX], ctrl[b, i, _FY]),
                scales[_S_REWARD_ERR],
                scales[_S_REWARD_CLIP],
            )
        team /= n
        theta_mean = 0.0
        for i in range(n):
            theta_mean += theta[b, i]
        theta_mean /= n
        for i in range(n):
            psi = eta[b, i, 2]
            cp = cos_psi[i]
            sp = sin_psi[i]
            u, v, r = nu[b, i, 0], nu[b, i, 1], nu[b, i, 2]
            o = obs[b, i]
            k = 0
            o[k] = _clipped(ctrl[b, i, _YE] / scales[_S_ERR], lim)
            o[k + 1] = _clipped(ctrl[b, i, _XE] / scales[_S_ERR], lim)
            o[k + 2] = _clipped(math.sin(ctrl[b, i, _PSIT]), lim)
            o[k + 3] = _clipped(math.cos(ctrl[b, i, _PSIT]), lim)
            htp = psi - ctrl[b, i, _CHID]
            o[k + 4] = _clipped(math.sin(htp), lim)
            o[k + 5] = _clipped(math.cos(htp), lim)
            o[k + 6] = _clipped((u - ctrl[b, i, _UD]) / scales[_S_SURGE_ERR], lim)
            o[k + 7] = _clipped(u / scales[_S_U], lim)
            o[k + 8] = _clipped(v / scales[_S_V], lim)
            o[k + 9] = _clipped(r / scales[_S_R], lim)
            k = 10
            for m in range(lookahead.shape[0]):
                kappa = curvature_at(seg_b, nseg_b, theta[b, i] + lookahead[m])
                o[k] = _clipped(kappa * scales[_S_KAPPA], lim)
                k += 1
            fx, fy = ctrl[b, i, _FX], ctrl[b, i, _FY]
            o[k] = _clipped((cp * fx + sp * fy) / scales[_S_ERR], lim)
            o[k + 1] = _clipped((-sp * fx + cp * fy) / scales[_S_ERR], lim)
            k += 2
            if observe_coord:
                o[k] = _clipped((theta[b, 0] - theta[b, i]) / scales[_S_ERR], lim)
                o[k + 1] = _clipped((theta_mean - theta[b, i]) / scales[_S_ERR], lim)
                o[k + 2] = _clipped(ctrl[b, 0, _TD] / scales[_S_U], lim)
                k += 3
                ox, oy = offsets[b, i, 0], offsets[b, i, 1]
                for m in range(lookahead.shape[0]):
                    s = theta[b, i] + lookahead[m]
                    sf = offset_speed_factor(seg_b, nseg_b, s, ox, oy, frame)
                    o[k] = _clipped(sf - 1.0, lim)
                    k += 1
            vx_i = u * cp - v * sp
            vy_i = u * sp + v * cp
            for j in range(n):
                if j == i:
                    continue
                dx = eta[b, j, 0] - eta[b, i, 0]
                dy = eta[b, j, 1] - eta[b, i, 1]
                cj = cos_psi[j]
                sj = sin_psi[j]
                dvx = nu[b, j, 0] * cj - nu[b, j, 1] * sj - vx_i
                dvy = nu[b, j, 0] * sj + nu[b, j, 1] * cj - vy_i
                o[k] = _clipped((cp * dx + sp * dy) / scales[_S_NBR_POS], lim)
                o[k + 1] = _clipped((-sp * dx + cp * dy) / scales[_S_NBR_POS], lim)
                o[k + 2] = _clipped((cp * dvx + sp * dvy) / scales[_S_NBR_VEL], lim)
                o[k + 3] = _clipped((-sp * dvx + cp * dvy) / scales[_S_NBR_VEL], lim)
                k += 4
            o[k] = _clipped(last_action[b, i, 0], lim)
            o[k + 1] = _clipped(last_action[b, i, 1], lim)
            k += 2
            if observe_dist:
                for j in range(3):
                    o[k + j] = _clipped(ctrl[b, i, _HU + j] / scales[_S_DIST_U + j], lim)
                k += 3
            if residual:
                o[k] = _clipped(ctrl[b, i, 0] / limits[0], lim)
                o[k + 1] = _clipped(ctrl[b, i, 1] / limits[1], lim)
            # Reward terms, in REWARD_TERMS order.
            t = terms[b, i]
            formation = _cost(math.hypot(fx, fy), scales[_S_REWARD_ERR], scales[_S_REWARD_CLIP])
            t[_T_CROSS_TRACK] = -weights[_T_CROSS_TRACK] * _cost(
                ctrl[b, i, _YE], scales[_S_REWARD_ERR], scales[_S_REWARD_CLIP]
            )
            t[_T_ALONG_TRACK] = -weights[_T_ALONG_TRACK] * _cost(
                ctrl[b, i, _XE], scales[_S_REWARD_ERR], scales[_S_REWARD_CLIP]
            )
            t[_T_FORMATION] = -weights[_T_FORMATION] * formation
            t[_T_SPEED] = -weights[_T_SPEED] * _cost(
                u - ctrl[b, i, _UD], scales[_S_REWARD_SPEED], scales[_S_REWARD_CLIP]
            )
            e = energy_rate[b, i]
            t[_T_EFFORT] = -weights[_T_EFFORT] * (e if e == e else 2.0)
            da0, da1 = action_change[b, i, 0], action_change[b, i, 1]
            t[_T_ACTION_RATE] = -weights[_T_ACTION_RATE] * 0.5 * (da0 * da0 + da1 * da1)
            t[_T_TEAM] = -weights[_T_TEAM] * team
            rate = ctrl[b, i, _TD]
            rate = 0.0 if rate != rate else rate / scales[_S_U]
            t[_T_PROGRESS] = weights[_T_PROGRESS] * min(
                max(rate, scales[_S_PROGRESS_MIN]), scales[_S_PROGRESS_MAX]
            )
            t[_T_ALIVE] = 0.0 if terminated else weights[_T_ALIVE]
            t[_T_TERMINATION] = -weights[_T_TERMINATION] if terminated else 0.0
            total = 0.0
            for m in range(n_terms):
                total += t[m]
            t[n_terms] = total


# Envs in contiguous chunks, which numba deals out to its threads: enough chunks to balance
# dozens of threads, few enough that slicing them costs nothing next to their work.
_THREAD_CHUNKS = 64


@njit(cache=True, parallel=True)
def compute_features_parallel(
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
    action_change,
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
):  # pragma: no cover - compiled
    """:func:`compute_features` on numba's threads, over chunks of envs: the same numbers,
    for the threaded vector env (where the serial features took a seventh of a step).

    Each chunk is a serial call on the chunk's slices: the body stays one compiled function
    (a parallel compilation of it took 35 s more on a cold cache), and arrays borrowed inside
    a parallel loop are avoided (numba's parfor pass dropped writes to them; see
    usv_envs/simulator.py).
    """
    n_envs = eta.shape[0]
    n_chunks = min(n_envs, _THREAD_CHUNKS)
    for c in prange(n_chunks):
        lo = c * n_envs // n_chunks
        hi = (c + 1) * n_envs // n_chunks
        compute_features(
            eta[lo:hi],
            nu[lo:hi],
            mu[lo:hi],
            ctrl[lo:hi],
            theta[lo:hi],
            seg[lo:hi],
            nseg[lo:hi],
            lookahead,
            last_action[lo:hi],
            limits,
            energy_rate[lo:hi],
            action_change[lo:hi],
            scales,
            weights,
            corridor,
            observe_dist,
            observe_coord,
            offsets[lo:hi],
            frame,
            residual,
            obs[lo:hi],
            terms[lo:hi],
            reason[lo:hi],
            vessel[lo:hi],
        )

"""Compiled action checks shared by the envs (a numpy isfinite + clip pair costs several
microseconds on a 3-agent step; this is one call)."""

from __future__ import annotations

import math

from usv_envs.numba_ext import kernel


@kernel
def finite_then_clip(a, limit: float) -> bool:  # pragma: no cover - compiled
    """If every entry of the float64 array ``a`` is finite, clip it to [-limit, limit] in
    place and return True; otherwise leave it untouched and return False."""
    flat = a.reshape(-1)
    for k in range(flat.shape[0]):
        if not math.isfinite(flat[k]):
            return False
    for k in range(flat.shape[0]):
        flat[k] = min(max(flat[k], -limit), limit)
    return True


@kernel
def record_actions(action, scale, last_action, tau, change):  # pragma: no cover - compiled
    """For (B, N, 2) finite actions, clipped to [-1, 1]: tau = action * scale [N, N m],
    change = action - last_action, then last_action = action."""
    for b in range(action.shape[0]):
        for i in range(action.shape[1]):
            for j in range(2):
                a = min(max(action[b, i, j], -1.0), 1.0)
                tau[b, i, j] = a * scale[j]
                change[b, i, j] = a - last_action[b, i, j]
                last_action[b, i, j] = a


@kernel
def energy_rate_since(energy, energy_prev, inv_period, out):  # pragma: no cover - compiled
    """out = (energy - energy_prev) * inv_period [1], then energy_prev = energy; (B, N)."""
    for b in range(energy.shape[0]):
        for i in range(energy.shape[1]):
            out[b, i] = (energy[b, i] - energy_prev[b, i]) * inv_period
            energy_prev[b, i] = energy[b, i]

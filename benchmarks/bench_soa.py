"""Does a structure-of-arrays physics pay? The bare plant's RK4 in two memory layouts.

``python -m benchmarks.bench_soa [--vessels 3072] [--steps 50] [--reps 7]`` prints JSON: ns per
vessel and physics step (best of ``reps``, the variants taking turns) of

- ``shipped_plant_rk4``: :func:`usv_envs.model.dynamics.plant_rk4`'s kernel;
- ``aos_vessel_major``: the order of the shipped kernels, written with this file's stage
  code: vessel by vessel, one vessel's state (a row of an (L, 6) array) through all its
  steps and RK4 stages;
- ``soa_stage_major``: one array per state component (x, y, psi, u, v, r: a (6, L) array)
  and the loop order that lets the compiler run vessels side by side in SIMD lanes: per
  physics step and RK4 stage, a loop over all vessels;
- ``*_no_trig``: both with the heading's cos and sin left out (those of psi = 0), which is
  the part of a stage the compiler can vectorise: numba calls cos and sin one value at a
  time (without Intel's SVML library, which numba does not ship);
- ``closed_loop_vector``: for scale, a physics step of the closed loop per vessel, in a
  residual ``FormationVectorEnv`` of ``--envs`` envs (default 1024) with
  ``diagnostics=False``: env steps divided by their physics steps.

All but the last use the laws of :mod:`usv_envs.model.dynamics` with the input held, compiled
with ``error_model="numpy"`` (a division by a mass then carries no zero check, which would
block SIMD). Each
layout's states equal the shipped kernel's to 1e-9 (checked before timing). The
closed-loop kernel adds to this plant, per stage, the path geometry, the guidance and
controller and the sea, which branch per vessel.
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np
from numba import njit

from training.bench import best_time
from usv_envs.model.dynamics import _plant_rk4, body_acceleration, kinematics
from usv_envs.model.params import VesselParams


@njit(cache=True, error_model="numpy")
def plant_rk4_aos(state, tu, tr, dt, n_steps, p, trig):  # pragma: no cover - compiled
    """The bare plant's RK4 on state (L, 6) = (x, y, psi, u, v, r) columns, in place, vessel
    by vessel (the order of usv_envs.model.dynamics._plant_rk4; ``trig`` as in _stage_rates)."""
    h, w = 0.5 * dt, dt / 6.0
    ks = np.empty((4, 6))
    for lane in range(state.shape[0]):
        y = state[lane]
        for _ in range(n_steps):
            for s in range(4):
                c = 0.0 if s == 0 else (h if s < 3 else dt)
                psi = y[2] + (c * ks[s - 1, 2] if s else 0.0)
                u = y[3] + (c * ks[s - 1, 3] if s else 0.0)
                v = y[4] + (c * ks[s - 1, 4] if s else 0.0)
                r = y[5] + (c * ks[s - 1, 5] if s else 0.0)
                if trig:
                    dx, dy, dpsi = kinematics(psi, u, v, r, 0.0, 0.0)
                else:
                    dx, dy, dpsi = u, v, r
                du, dv, dr = body_acceleration(p, u, v, r, tu[lane], tr[lane], 0.0, 0.0, 0.0)
                ks[s, 0], ks[s, 1], ks[s, 2] = dx, dy, dpsi
                ks[s, 3], ks[s, 4], ks[s, 5] = du, dv, dr
            for j in range(6):
                y[j] += w * (ks[0, j] + 2.0 * ks[1, j] + 2.0 * ks[2, j] + ks[3, j])


@njit(cache=True, error_model="numpy")
def _stage_rates(y, out, prev, h, p, tu, tr, trig):  # pragma: no cover - compiled
    """out (6, L): the rates at y + h prev (prev: the last stage's rates, (6, L)), vessel by
    vessel. ``trig``: the heading's cos and sin are computed (False: those of psi = 0). The
    branch is outside the loops, which then carry none."""
    if trig:
        for lane in range(y.shape[1]):
            psi = y[2, lane] + h * prev[2, lane]
            c, sn = math.cos(psi), math.sin(psi)
            u = y[3, lane] + h * prev[3, lane]
            v = y[4, lane] + h * prev[4, lane]
            out[0, lane], out[1, lane] = u * c - v * sn, u * sn + v * c
    else:
        for lane in range(y.shape[1]):
            out[0, lane] = y[3, lane] + h * prev[3, lane]
            out[1, lane] = y[4, lane] + h * prev[4, lane]
    for lane in range(y.shape[1]):
        u = y[3, lane] + h * prev[3, lane]
        v = y[4, lane] + h * prev[4, lane]
        r = y[5, lane] + h * prev[5, lane]
        du, dv, dr = body_acceleration(p, u, v, r, tu[lane], tr[lane], 0.0, 0.0, 0.0)
        out[2, lane], out[3, lane], out[4, lane], out[5, lane] = r, du, dv, dr


@njit(cache=True, error_model="numpy")
def plant_rk4_soa(y, tu, tr, dt, n_steps, p, trig):  # pragma: no cover - compiled
    """The bare plant's RK4 on y (6, L) = (x, y, psi, u, v, r) rows, in place."""
    k = np.zeros((4, 6, y.shape[1]))  # finite: stage 0 scales k[0] by 0
    w = dt / 6.0
    for _ in range(n_steps):
        _stage_rates(y, k[0], k[0], 0.0, p, tu, tr, trig)  # k[0] finite, scaled by 0
        _stage_rates(y, k[1], k[0], 0.5 * dt, p, tu, tr, trig)
        _stage_rates(y, k[2], k[1], 0.5 * dt, p, tu, tr, trig)
        _stage_rates(y, k[3], k[2], dt, p, tu, tr, trig)
        for j in range(6):
            for lane in range(y.shape[1]):
                y[j, lane] += w * (
                    k[0, j, lane] + 2.0 * k[1, j, lane] + 2.0 * k[2, j, lane] + k[3, j, lane]
                )


def _closed_loop_ns(n_envs: int, reps: int) -> float:
    """ns per vessel and physics step of a residual vector env stepping zero actions."""
    import usv_envs

    env = usv_envs.FormationVectorEnv(n_envs, scenario="random", diagnostics=False)
    env.reset(seed=0)
    action = np.zeros((n_envs, env.cfg.n_vessels, 2))
    env.step(action)
    steps = 10
    seconds = best_time(lambda: [env.step(action) for _ in range(steps)], reps)
    physics_steps = steps * n_envs * env.cfg.n_vessels * env.cfg.steps_per_action
    return 1e9 * seconds / physics_steps


def main(argv: list[str] | None = None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vessels", type=int, default=3072)
    parser.add_argument("--steps", type=int, default=50, help="physics steps per call")
    parser.add_argument("--reps", type=int, default=7)
    parser.add_argument("--envs", type=int, default=1024, help="envs of closed_loop_vector")
    args = parser.parse_args(argv)
    n, steps, dt, p = args.vessels, args.steps, 0.05, VesselParams()
    rng = np.random.default_rng(0)
    eta = np.zeros((n, 3))
    eta[:, 2] = rng.uniform(-math.pi, math.pi, n)  # [rad]
    nu = np.column_stack([rng.uniform(6.0, 10.0, n), np.zeros(n), np.zeros(n)])  # [m/s, rad/s]
    tau = np.column_stack([np.full(n, 3400.0), rng.uniform(-500.0, 500.0, n)])  # [N, N m]
    zero = np.zeros((n, 3))
    soa = np.ascontiguousarray(np.hstack([eta, nu]).T)  # (6, L)
    tu, tr = tau[:, 0].copy(), tau[:, 1].copy()

    aos = np.ascontiguousarray(soa.T)  # (L, 6)
    shipped = np.hstack(_plant_rk4(eta, nu, tau, zero, dt, steps, p, 0.0, 0.0))
    for kernel, state in ((plant_rk4_aos, aos.copy()), (plant_rk4_soa, soa.copy())):
        kernel(state, tu, tr, dt, steps, p, True)
        rows = state if state.shape[0] == n else state.T
        np.testing.assert_allclose(rows, shipped, rtol=1e-9, atol=1e-9)
        kernel(state, tu, tr, dt, 1, p, False)  # compile the other variant

    per = 1e9 / (n * steps)  # ns per vessel and physics step
    runs = {
        "shipped_plant_rk4": lambda: _plant_rk4(eta, nu, tau, zero, dt, steps, p, 0.0, 0.0),
        "aos_vessel_major": lambda: plant_rk4_aos(aos.copy(), tu, tr, dt, steps, p, True),
        "soa_stage_major": lambda: plant_rk4_soa(soa.copy(), tu, tr, dt, steps, p, True),
        "aos_vessel_major_no_trig": lambda: plant_rk4_aos(aos.copy(), tu, tr, dt, steps, p, False),
        "soa_stage_major_no_trig": lambda: plant_rk4_soa(soa.copy(), tu, tr, dt, steps, p, False),
    }
    # Round-robin, best of reps each: the host's speed drifts between runs of one variant.
    best = dict.fromkeys(runs, math.inf)
    for _ in range(args.reps):
        for key, run in runs.items():
            best[key] = min(best[key], best_time(run, 1))
    result = {key: per * seconds for key, seconds in best.items()}
    result["closed_loop_vector"] = _closed_loop_ns(args.envs, args.reps)
    result = {key: round(value, 2) for key, value in result.items()}
    print(json.dumps(result, indent=1))
    return result


if __name__ == "__main__":
    main()

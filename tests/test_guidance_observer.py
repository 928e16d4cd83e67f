"""Guidance on known geometry and the observer's convergence (docs/model.md)."""

import math

import numpy as np
import pytest

from usv_envs.core.sim import FormationSim
from usv_envs.core.sim_config import build_config
from usv_envs.core.state import SeaKernelParams
from usv_envs.model.guidance import analytic_rd, frenet_errors, los_heading, path_parameter_rate


def test_frenet_errors_on_known_geometry():
    # path heading east through the origin: a point 3 m ahead and 4 m to the left
    assert frenet_errors(3.0, 4.0, 0.0, 0.0, 0.0) == pytest.approx((3.0, 4.0))
    # path heading north: left is west
    x_e, y_e = frenet_errors(-4.0, 3.0, 0.0, 0.0, math.pi / 2)
    assert (x_e, y_e) == pytest.approx((3.0, 4.0))


def test_los_heading():
    # on the path, no sideslip: steer along the path
    assert los_heading(0.3, 0.0, 0.0, 50.0) == pytest.approx(0.3)
    # 50 m left of an eastbound path: steer 45 deg to the right
    assert los_heading(0.0, 50.0, 0.0, 50.0) == pytest.approx(-math.pi / 4)
    # sideslip is compensated: heading = course - beta
    assert los_heading(0.0, 0.0, 0.1, 50.0) == pytest.approx(-0.1)
    # the result is wrapped to [-pi, pi)
    assert -math.pi <= los_heading(3.1, -40.0, -0.2, 50.0) < math.pi


def test_path_parameter_rate():
    assert path_parameter_rate(8.0, 0.0, 0.0, 0.5, 1.0) == pytest.approx(8.0)
    assert path_parameter_rate(8.0, 0.0, 2.0, 0.5, 1.0) == pytest.approx(9.0)
    assert path_parameter_rate(8.0, 0.0, 0.0, 0.5, 0.5) == pytest.approx(16.0)


def test_analytic_rd_matches_finite_difference_of_psi_d():
    # y_e(t) = 20 + 2 t on a straight path: psi_d = atan(-y_e/Delta), r_d = d/dt psi_d
    delta, y_e, y_e_dot = 50.0, 20.0, 2.0
    h = 1e-6
    fd = (math.atan(-(y_e + y_e_dot * h) / delta) - math.atan(-(y_e - y_e_dot * h) / delta)) / (
        2 * h
    )
    assert analytic_rd(0.0, y_e, y_e_dot, 0.0, delta) == pytest.approx(fd, rel=1e-6)


@pytest.mark.parametrize("k_e", [5.0, 10.0])
def test_observer_converges_to_constant_disturbance_at_rate_k_e(k_e):
    config = build_config(disturbance=False, model_error_side="none", k_eu=k_e, k_ev=k_e, k_er=k_e)
    force = np.array([300.0, 200.0, 500.0])  # [N, N, N m]
    constant = SeaKernelParams(
        enabled=True,
        phi=np.eye(2),
        chol=np.zeros((2, 2)),
        sqrt_q=np.zeros(3),
        force_gain=np.zeros(3),
        force_bias=force,
    )
    sim = FormationSim(config, disturbance=constant)
    rng = np.random.default_rng(0)
    eta0 = np.array([[[-1000.0, 200.0, 0.0]] * 3])
    nu0 = np.array([[[8.0, 0.0, 0.0]] * 3])
    sim.reset([rng], eta0, nu0)
    errors = []
    for _ in range(int(0.5 / config.dt)):
        sim.step(None, True, 1, [rng])
        rec = sim.state.record[0, 0]
        errors.append(rec[5:8] - rec[2:5])  # estimate - lumped at the step start
    errors = np.array(errors)
    t = np.arange(len(errors)) * config.dt
    # tau_hat(0) = 0 and tau_tilde_dot = -K_e tau_tilde: error = -force exp(-K_e t)
    np.testing.assert_allclose(errors, -force * np.exp(-k_e * t)[:, None], rtol=2e-3, atol=0.5)


def test_path_parameter_rate_from_body_velocities_matches_eq_6():
    from usv_envs.model.guidance import path_parameter_rate_body
    from usv_envs.model.paths import wrap

    rng = np.random.default_rng(3)
    for _ in range(500):
        u, v = rng.uniform(-3, 12), rng.uniform(-3, 3)
        psi, chi_d = rng.uniform(-4, 4, 2)
        x_e, sf = rng.uniform(-20, 20), rng.uniform(0.3, 2.0)
        speed = math.hypot(u, v)
        chi_e = wrap(psi + math.atan2(v, u) - chi_d)
        expected = path_parameter_rate(speed, chi_e, x_e, 0.5, sf)
        rel = psi - chi_d
        got = path_parameter_rate_body(u, v, math.cos(rel), math.sin(rel), x_e, 0.5, sf)
        assert got == pytest.approx(expected, abs=1e-9)


@pytest.mark.parametrize("scenario", ["paper", "random"])  # earth- and path-frame offsets
def test_controller_outputs_and_cached_geometry_describe_the_current_state(scenario):
    """After any step, ctrl and the kernel's geometry cache (what the next RK4 step starts
    from) equal a direct evaluation of the laws' definitions at the current state."""
    from usv_envs import FormationVectorEnv
    from usv_envs.model.control import C
    from usv_envs.model.paths import (
        base_point,
        offset_path_point,
        offset_path_tangent,
        offset_point,
    )

    venv = FormationVectorEnv(4, scenario=scenario, action_mode="residual")
    venv.reset(seed=11)
    actions = np.random.default_rng(0).uniform(-1, 1, (40, 4, 3, 2))
    for a in actions:
        venv.step(a)
    st, g = venv.sim.state, venv.sim.config.gains
    for b in range(4):
        seg, nseg = st.segments[b], int(st.n_segments[b])
        bx, by, _, _, bc, bs = base_point(seg, nseg, st.theta[b, 0])
        for i in range(3):
            (x, y, psi), (u, v, _) = st.eta[b, i], st.nu[b, i]
            point = (seg, nseg, st.theta[b, i], *st.offsets[b, i], g.offset_frame)
            xd, yd, cd, sd, sf = offset_path_tangent(*point)
            assert list(st.kin[b, i]) == [math.cos(psi), math.sin(psi), xd, yd, cd, sd, sf]
            _, _, chi_d, _, _ = offset_path_point(*point)
            ctrl = st.ctrl[b, i]
            assert ctrl[C["chi_d"]] == chi_d
            x_e, y_e = frenet_errors(x, y, xd, yd, chi_d)
            assert (ctrl[C["x_e"]], ctrl[C["y_e"]]) == pytest.approx((x_e, y_e), abs=1e-9)
            chi_e = ctrl[C["chi_e"]]
            rate = path_parameter_rate(math.hypot(u, v), chi_e, x_e, g.k_x, sf)
            assert ctrl[C["theta_dot"]] == pytest.approx(rate, abs=1e-9)
            px, py = offset_point(bx, by, bc, bs, *st.offsets[b, i], g.offset_frame)
            assert (ctrl[C["form_x"]], ctrl[C["form_y"]]) == (x - px, y - py)


@pytest.mark.parametrize("use_reference", [False, True])
def test_one_call_of_n_steps_equals_n_calls_of_one_step(use_reference):
    """Records and formation errors are written once per call (for its last step): the
    whole state, records included, does not depend on how the steps are split into calls."""
    config = build_config()
    sims = [FormationSim(config, n_envs=2) for _ in range(2)]
    rngs = [[np.random.default_rng(s) for s in (5, 6)] for _ in range(2)]
    eta0 = np.array([[[-1000.0, 20.0, 0.1], [-1000.0, 120.0, 0.0], [-1000.0, -80.0, 0.0]]] * 2)
    nu0 = np.full((2, 3, 3), [8.0, 0.0, 0.0])
    tau = np.random.default_rng(2).uniform(-500, 500, (2, 3, 2))
    for sim, r in zip(sims, rngs, strict=True):
        sim.reset(r, eta0, nu0)
    for _ in range(4):
        sims[0].step(tau, use_reference, 5, rngs[0])
        for _ in range(5):
            sims[1].step(tau, use_reference, 1, rngs[1])
        for a, b in zip(sims[0].state, sims[1].state, strict=True):
            assert np.array_equal(a, b)


def test_rk4_heading_rotation_equals_cos_and_sin_to_rounding():
    """The RK4 stages turn cos/sin(psi) by the stage's heading change with a series below
    SMALL_ANGLE and call cos/sin above it; both equal the direct functions to rounding."""
    from usv_envs.core.closed_loop import SMALL_ANGLE, rotated

    rng = np.random.default_rng(4)
    for a0, d in zip(rng.uniform(-8, 8, 2000), rng.uniform(-0.3, 0.3, 2000), strict=True):
        c, s = rotated(math.cos(a0), math.sin(a0), d, a0 + d)
        assert c == pytest.approx(math.cos(a0 + d), abs=2e-15)
        assert s == pytest.approx(math.sin(a0 + d), abs=2e-15)
    assert rotated(1.0, 0.0, SMALL_ANGLE, 0.7) == (math.cos(0.7), math.sin(0.7))

"""Guidance on known geometry and the observer's convergence (SPEC Sec. 4-6)."""

import math

import numpy as np
import pytest

from usv_envs.formation_sim import FormationSim
from usv_envs.guidance import analytic_rd, frenet_errors, los_heading, path_parameter_rate
from usv_envs.scenarios import build_config
from usv_envs.simulator import SeaKernelParams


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
    from usv_envs.guidance import path_parameter_rate_body
    from usv_envs.paths import wrap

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

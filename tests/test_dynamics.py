"""Physics of the bare plant, independent of any controller (docs/model.md#vessel-model)."""

import math

import numpy as np
import pytest

from usv_envs.model.dynamics import plant_rk4, steady_surge_speed
from usv_envs.model.params import VesselParams

P = VesselParams()


@pytest.mark.parametrize("tau_u", [500.0, 3400.0, 7000.0])
def test_steady_surge_is_root_of_damping_balance(tau_u):
    u_ss = steady_surge_speed(tau_u)
    assert (P.d11 + P.d11q * u_ss) * u_ss == pytest.approx(tau_u, rel=1e-12)
    _eta, nu = plant_rk4(np.zeros(3), [0.0, 0.0, 0.0], [tau_u, 0.0], dt=0.05, n_steps=12000)
    assert nu[0] == pytest.approx(u_ss, rel=1e-6)
    assert abs(nu[1]) < 1e-12 and abs(nu[2]) < 1e-12


def test_straight_running_at_8_mps_needs_3_4_kN():
    # docs/model.md#vessel-model: straight running at 8 m/s needs tau_u = 3.40 kN.
    assert steady_surge_speed(3396.0) == pytest.approx(8.0, abs=1e-3)


def test_kinetic_energy_never_increases_without_input():
    m = np.diag([P.m11, P.m22, P.m33])
    eta = np.zeros(3)
    nu = np.array([6.0, -1.0, 0.3])
    energies = []
    for _ in range(400):
        energies.append(0.5 * nu @ m @ nu)
        eta, nu = plant_rk4(eta, nu, [0.0, 0.0], dt=0.05)
    diffs = np.diff(energies)
    assert np.all(diffs <= 1e-9 * energies[0])
    assert energies[-1] < 0.5 * energies[0]


def test_rotating_the_earth_frame_rotates_the_trajectory():
    nu0 = np.array([5.0, 0.4, 0.05])
    tau = np.array([2500.0, 1500.0])
    eta0 = np.array([10.0, -20.0, 0.3])
    a = 1.1
    rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    eta0_rot = np.concatenate([rot @ eta0[:2], [eta0[2] + a]])
    eta, nu = plant_rk4(eta0, nu0, tau, dt=0.05, n_steps=600)
    eta_r, nu_r = plant_rk4(eta0_rot, nu0, tau, dt=0.05, n_steps=600)
    np.testing.assert_allclose(eta_r[:2], rot @ eta[:2], atol=1e-8)
    assert eta_r[2] == pytest.approx(eta[2] + a, abs=1e-10)
    np.testing.assert_allclose(nu_r, nu, atol=1e-12)


def test_rk4_error_falls_at_fourth_order():
    # A smooth case: u > 0, v < 0, r > 0 throughout, so |.| in D never switches.
    eta0 = np.zeros(3)
    nu0 = np.array([5.0, -0.3, 0.05])
    tau = np.array([3000.0, 2000.0])
    horizon = 20.0
    ref_eta, ref_nu = plant_rk4(eta0, nu0, tau, dt=horizon / 3200, n_steps=3200)
    errors = []
    for n in (25, 50, 100):
        eta, nu = plant_rk4(eta0, nu0, tau, dt=horizon / n, n_steps=n)
        errors.append(np.max(np.abs(np.concatenate([eta - ref_eta, nu - ref_nu]))))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(orders > 3.6), orders


def test_batch_axes_are_independent():
    eta = np.zeros((2, 3, 3))
    nu = np.tile([5.0, 0.0, 0.0], (2, 3, 1))
    tau = np.random.default_rng(0).uniform(-2000, 2000, size=(2, 3, 2))
    out_eta, out_nu = plant_rk4(eta, nu, tau, dt=0.05, n_steps=50)
    single_eta, single_nu = plant_rk4(eta[1, 2], nu[1, 2], tau[1, 2], dt=0.05, n_steps=50)
    np.testing.assert_array_equal(out_eta[1, 2], single_eta)
    np.testing.assert_array_equal(out_nu[1, 2], single_nu)

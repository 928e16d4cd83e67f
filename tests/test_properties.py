"""Property-based tests (hypothesis): paths, guidance invariance, dynamics, sea."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from usv_envs.model.dynamics import plant_rk4
from usv_envs.model.guidance import frenet_errors, los_heading
from usv_envs.model.params import VesselParams
from usv_envs.model.path_library import waypoint_path
from usv_envs.model.paths import wrap
from usv_envs.model.sea import sea_params, simulate_sea

FAST = settings(max_examples=40, deadline=None)


@st.composite
def waypoint_paths(draw):
    n_legs = draw(st.integers(2, 5))
    heading = draw(st.floats(-math.pi, math.pi))
    turns = [draw(st.floats(15, 150)) * draw(st.sampled_from([-1, 1])) for _ in range(n_legs - 1)]
    radius = draw(st.floats(20, 200))
    tangent = [radius * math.tan(math.radians(abs(t)) / 2) for t in turns]
    points = [np.zeros(2)]
    chi = heading
    for k in range(n_legs):
        if k:
            chi += math.radians(turns[k - 1])
        need = (tangent[k - 1] if k else 0) + (tangent[k] if k < n_legs - 1 else 0) + 1.0
        length = need + draw(st.floats(1, 500))
        points.append(points[-1] + length * np.array([math.cos(chi), math.sin(chi)]))
    return waypoint_path(points, radius), turns


@FAST
@given(waypoint_paths())
def test_waypoint_paths_are_continuous_with_unit_tangents_and_signed_curvature(data):
    path, turns = data
    s = np.linspace(0, path.length, 4001)
    ev = path.evaluate(s)
    steps = np.hypot(np.diff(ev["x"]), np.diff(ev["y"]))
    np.testing.assert_allclose(steps, np.diff(s), rtol=1e-3)  # |p'| = 1, no jumps
    # the tangent heading is the direction of travel
    direction = np.arctan2(np.diff(ev["y"]), np.diff(ev["x"]))
    err = np.angle(np.exp(1j * (direction - 0.5 * (ev["chi"][1:] + ev["chi"][:-1]))))
    assert np.max(np.abs(err)) < 1e-2
    # one arc per corner, its curvature sign is the turn's side
    arcs = path.segments[path.segments[:, 5] != 0, 5]
    assert np.array_equal(np.sign(arcs), np.sign(turns))
    assert path.kinks() == []


@FAST
@given(
    st.floats(-500, 500),
    st.floats(-500, 500),
    st.floats(-math.pi, math.pi),
    st.floats(-100, 100),
    st.floats(-100, 100),
    st.floats(-math.pi, math.pi),
    st.floats(-2000, 2000),
    st.floats(-2000, 2000),
    st.floats(-math.pi, math.pi),
)
def test_guidance_is_invariant_under_rigid_motions(x, y, psi, xd, yd, chi_d, tx, ty, rot):
    x_e, y_e = frenet_errors(x, y, xd, yd, chi_d)
    c, s = math.cos(rot), math.sin(rot)

    def move(px, py):
        return c * px - s * py + tx, s * px + c * py + ty

    x2, y2 = move(x, y)
    xd2, yd2 = move(xd, yd)
    x_e2, y_e2 = frenet_errors(x2, y2, xd2, yd2, chi_d + rot)
    assert math.isclose(x_e, x_e2, abs_tol=1e-6) and math.isclose(y_e, y_e2, abs_tol=1e-6)
    beta = 0.05
    psi_d = los_heading(chi_d, y_e, beta, 50.0)
    psi_d2 = los_heading(chi_d + rot, y_e2, beta, 50.0)
    assert abs(wrap(psi_d2 - psi_d - rot)) < 1e-9


@FAST
@given(st.floats(0.5, 10), st.floats(-2, 2), st.floats(-0.5, 0.5))
def test_kinetic_energy_never_increases_without_input(u, v, r):
    m = np.diag([VesselParams().m11, VesselParams().m22, VesselParams().m33])
    eta, nu = np.zeros(3), np.array([u, v, r])
    energy = [0.5 * nu @ m @ nu]
    for _ in range(60):
        eta, nu = plant_rk4(eta, nu, [0.0, 0.0], dt=0.05, n_steps=5)
        energy.append(0.5 * nu @ m @ nu)
    assert np.all(np.diff(energy) <= 1e-9 * energy[0])


@FAST
@given(
    st.floats(1, 9),
    st.floats(-1, 1),
    st.floats(-0.3, 0.3),
    st.floats(0, 7000),
    st.floats(-30000, 30000),
)
def test_mirrored_inputs_give_mirrored_motion(u, v, r, tau_u, tau_r):
    eta, nu = plant_rk4(np.zeros(3), [u, v, r], [tau_u, tau_r], dt=0.05, n_steps=100)
    eta_m, nu_m = plant_rk4(np.zeros(3), [u, -v, -r], [tau_u, -tau_r], dt=0.05, n_steps=100)
    np.testing.assert_allclose(eta_m, eta * [1, -1, -1], atol=1e-9)
    np.testing.assert_allclose(nu_m, nu * [1, -1, -1], atol=1e-9)


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([0.02, 0.05, 0.1]))
def test_sea_same_seed_same_realisation(seed, dt):
    p = sea_params(dt)
    a = simulate_sea(p, np.random.default_rng(seed), 50, shape=(2,))
    b = simulate_sea(p, np.random.default_rng(seed), 50, shape=(2,))
    np.testing.assert_array_equal(a, b)
    assert np.all(np.isfinite(a))

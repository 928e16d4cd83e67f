"""Path geometry (docs/model.md#reference-paths)."""

import math

import numpy as np
import pytest

from usv_envs.model.path_library import line_path, make_path, paper_path, uturn_path, waypoint_path
from usv_envs.model.paths import Path


def test_paper_path_reconstruction_a():
    p = paper_path()
    s_kink = 300 + 200 * math.pi
    ev = p.evaluate(np.array([0.0, 300.0, 300 + 100 * math.pi, s_kink + 1e-9]))
    np.testing.assert_allclose(ev["x"], [-1000, -700, -500, -300], atol=1e-9)
    np.testing.assert_allclose(ev["y"], [200, 200, 400, 600], atol=1e-9)
    np.testing.assert_allclose(ev["chi"], [0, 0, math.pi / 2, math.radians(30)], atol=1e-9)
    assert p.kinks() == [(pytest.approx(s_kink), pytest.approx(math.radians(30)))]
    # curvature: +1/200 on A1 (left turn), -1/200 on A2, 0 on the legs
    k = p.evaluate(np.array([100.0, 400.0, 800.0, 1500.0]))["kappa"]
    np.testing.assert_allclose(k, [0, 1 / 200, -1 / 200, 0])


@pytest.mark.parametrize(
    "path",
    [
        paper_path(),
        uturn_path(),
        line_path(),
        waypoint_path([[0, 0], [500, 0], [500, 400], [0, 900]], 120),
    ],
)
def test_continuity_and_unit_speed(path):
    s = np.linspace(-50, path.length + 200, 20001)
    ev = path.evaluate(s)
    step = np.hypot(np.diff(ev["x"]), np.diff(ev["y"]))
    assert np.all(step <= np.diff(s) * (1 + 1e-9))  # no jumps anywhere (a chord <= the arc)
    near = np.zeros_like(step, dtype=bool)
    for sk, _ in path.kinks():
        near |= np.abs(s[1:] - sk) < 1.0
    np.testing.assert_allclose(step[~near], np.diff(s)[~near], rtol=1e-6)  # |dp/ds| = 1
    # tangent heading matches the direction of motion away from kinks
    direction = np.arctan2(np.diff(ev["y"]), np.diff(ev["x"]))
    mid = 0.5 * (ev["chi"][1:] + ev["chi"][:-1])
    diff = np.angle(np.exp(1j * (direction - mid)))
    assert np.max(np.abs(diff[~near])) < 1e-3


def test_uturn_geometry():
    p = uturn_path()
    ev = p.evaluate(np.array([700.0, 700 + 200 * math.pi]))
    np.testing.assert_allclose(ev["x"], [-300, -300], atol=1e-9)
    np.testing.assert_allclose(ev["y"], [200, 600], atol=1e-9)
    ((_s_k, jump),) = p.kinks()
    assert jump == pytest.approx(math.radians(-30))


def test_waypoint_path_arcs_are_tangent_and_signed():
    wp = [[0, 0], [400, 0], [400, 400]]  # a left (CCW) 90 deg corner
    p = waypoint_path(wp, radius=100)
    assert p.kinks() == []
    kappas = p.segments[:, 5]
    assert kappas.tolist() == [0.0, 0.01, 0.0]
    end = p.evaluate(p.length)
    assert float(end["x"]) == pytest.approx(400) and float(end["y"]) == pytest.approx(400)
    right = waypoint_path([[0, 0], [400, 0], [400, -400]], radius=100)
    assert right.segments[1, 5] == pytest.approx(-0.01)


def test_waypoint_path_rejects_bad_input():
    with pytest.raises(ValueError, match="too short"):
        waypoint_path([[0, 0], [50, 0], [50, 50]], radius=200)
    with pytest.raises(ValueError, match="shape"):
        waypoint_path([[0, 0]])
    with pytest.raises(ValueError, match="differ"):
        waypoint_path([[0, 0], [0, 0]])
    with pytest.raises(ValueError, match="not one of"):
        make_path("zigzag")


def test_offset_paths():
    p = paper_path()
    # earth frame: a translated copy
    ev = p.evaluate(400.0, offset=(0, 100), frame="earth")
    base = p.evaluate(400.0)
    assert float(ev["x"]) == pytest.approx(float(base["x"]))
    assert float(ev["y"]) == pytest.approx(float(base["y"]) + 100)
    # path frame on the first arc (kappa = 1/200): the left vessel runs at half speed
    ev = p.evaluate(400.0, offset=(0, 100), frame="path")
    assert float(ev["speed_factor"]) == pytest.approx(0.5)
    ev = p.evaluate(400.0, offset=(0, -100), frame="path")
    assert float(ev["speed_factor"]) == pytest.approx(1.5)


def test_projection():
    p = paper_path()
    assert p.project((-1000, 200)) == pytest.approx(0.0, abs=1e-9)
    assert p.project((-800, 260)) == pytest.approx(200.0, abs=1e-6)
    assert p.project((-1000, 200), offset=(0, 100)) == pytest.approx(0.0, abs=1e-9)


def _project_numpy(path, point, offset, frame, s_range):
    """The projection as numpy computes it (the reference of the compiled one)."""
    lo, hi = (0.0, path.length) if s_range is None else s_range
    grid = np.arange(lo, hi + 1.0, 1.0)
    ev = path.evaluate(grid, offset, frame)
    d2 = (ev["x"] - point[0]) ** 2 + (ev["y"] - point[1]) ** 2
    s = float(grid[int(np.argmin(d2))])
    for _ in range(4):
        e = path.evaluate(s, offset, frame)
        chi = float(e["chi"])
        along = math.cos(chi) * (point[0] - e["x"]) + math.sin(chi) * (point[1] - e["y"])
        s = min(max(s + float(along) / max(float(e["speed_factor"]), 1e-6), lo), hi)
    return s


def test_compiled_projection_equals_the_numpy_search_bit_for_bit():
    from usv_envs import RandomScenario
    from usv_envs.scenarios.random import random_path

    rng = np.random.default_rng(0)
    scenario = RandomScenario()
    for trial in range(40):
        path = random_path(scenario, rng) if trial % 4 else paper_path()
        point = rng.uniform(-1500, 1500, 2)
        offset = tuple(rng.uniform(-100, 100, 2))
        frame = ("earth", "path")[trial % 2]
        s_range = None if trial % 3 else (-90.0, 90.0)
        ours = path.project(point, offset, frame, s_range=s_range)
        assert ours == _project_numpy(path, point, offset, frame, s_range)


def test_path_pickles_and_compares():
    import pickle

    p = paper_path()
    q = pickle.loads(pickle.dumps(p))
    assert q == p and hash(q) == hash(p)
    with pytest.raises(ValueError):
        Path(np.zeros((1, 5)))


@pytest.mark.parametrize("frame", [0, 1])
@pytest.mark.parametrize(
    "offset", [(0.0, 0.0), (0.0, 100.0), (0.0, 150.0), (0.0, -150.0), (40.0, -60.0)]
)
def test_offset_path_tangent_matches_offset_path_point(frame, offset):
    """The RK4 stages' atan2-free form gives the same point and unit tangent, including an
    offset beyond the turn radius (the offset path then runs backwards: chi + pi)."""
    from usv_envs.model.paths import offset_path_point, offset_path_tangent

    p = waypoint_path([[0, 0], [500, 0], [500, 400], [0, 900]], 120)
    ox, oy = offset
    for s in np.linspace(-50.0, p.length + 50.0, 157):
        x, y, chi, _, sf = offset_path_point(p.table, p.n_segments, s, ox, oy, frame)
        tx, ty, c, sn, tsf = offset_path_tangent(p.table, p.n_segments, s, ox, oy, frame)
        assert (tx, ty, tsf) == pytest.approx((x, y, sf), abs=1e-9)
        assert (c, sn) == pytest.approx((math.cos(chi), math.sin(chi)), abs=1e-12)


def test_segment_table_trig_columns_give_the_direct_formulas():
    """Lines and arcs read cos/sin(chi0) from the table; the points equal the direct forms."""
    from usv_envs.model.paths import COS0, SIN0, base_point, segment_table

    p = waypoint_path([[0, 0], [500, 0], [500, 400], [0, 900]], 120)
    table = segment_table(p.segments)
    assert np.array_equal(table[:, :6], p.segments)
    assert np.array_equal(p.table, table)
    assert table[:, COS0] == pytest.approx(np.cos(p.segments[:, 4]), abs=1e-15)
    assert table[:, SIN0] == pytest.approx(np.sin(p.segments[:, 4]), abs=1e-15)
    for s in np.linspace(-50.0, p.length + 50.0, 211):
        x, y, chi, kappa, c, sn = base_point(p.table, p.n_segments, s)
        j = max(0, int(np.searchsorted(p.segments[:, 0], s, side="right")) - 1)
        s0, _, x0, y0, chi0, k0 = p.segments[j]
        if k0 == 0.0:
            want = (x0 + (s - s0) * math.cos(chi0), y0 + (s - s0) * math.sin(chi0), chi0)
        else:
            ch = chi0 + k0 * (s - s0)
            want = (
                x0 + (math.sin(ch) - math.sin(chi0)) / k0,
                y0 - (math.cos(ch) - math.cos(chi0)) / k0,
                ch,
            )
        assert (x, y, chi) == pytest.approx(want, abs=1e-9)
        assert kappa == k0
        assert (c, sn) == pytest.approx((math.cos(chi), math.sin(chi)), abs=1e-12)


def test_wrap_fast_path_agrees_with_the_modulo_form():
    from usv_envs.model.paths import wrap

    for a in np.linspace(-20.0, 20.0, 4001):
        assert wrap(a) == pytest.approx((a + math.pi) % (2 * math.pi) - math.pi, abs=1e-12)
        assert -math.pi <= wrap(a) < math.pi


@pytest.mark.parametrize("frame", [0, 1])
@pytest.mark.parametrize("offset", [(0.0, 0.0), (0.0, 100.0), (0.0, -150.0), (40.0, -60.0)])
def test_trig_free_curvature_and_speed_factor_equal_the_full_evaluation(frame, offset):
    """The observation kernel reads only curvature and |dp/ds|: the same numbers, exactly."""
    from usv_envs.model.paths import (
        curvature_at,
        offset_path_point,
        offset_speed_factor,
        path_point,
    )

    p = waypoint_path([[0, 0], [500, 0], [500, 400], [0, 900]], 120)
    ox, oy = offset
    for s in np.linspace(-50.0, p.length + 50.0, 157):
        assert curvature_at(p.table, p.n_segments, s) == path_point(p.table, p.n_segments, s)[3]
        full = offset_path_point(p.table, p.n_segments, s, ox, oy, frame)[4]
        assert offset_speed_factor(p.table, p.n_segments, s, ox, oy, frame) == full

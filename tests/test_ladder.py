"""``usv-envs ladder``: the reference controller across sea states, currents and winds
(docs/reproduction.md#disturbance-ladder)."""

import json

import pytest

from training.cli import main


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    out = tmp_path_factory.mktemp("ladder")
    assert main(["ladder", "--out", str(out)]) == 0
    assert (out / "ladder.png").stat().st_size > 10_000
    assert (out / "ladder.md").read_text().startswith("| disturbance |")
    rows = json.loads((out / "ladder.json").read_text())
    return {(r["rung"], r["setting"] == "observer"): r for r in rows}


def test_the_observer_removes_the_wind_and_small_seas(results):
    for label in ("sea state 0", "sea state 1", "wind 15 m/s from 90 deg"):
        assert results[label, True]["cross_track_rms"] < 0.02
        assert results[label, False]["cross_track_rms"] > 0.5
    codes = [results[f"sea state {c}", True]["cross_track_rms"] for c in range(7)]
    assert codes == sorted(codes)


def test_a_cross_current_leaves_an_offset_the_observer_cannot_remove(results):
    for observer in (True, False):
        offsets = [results[f"current {v:g} m/s at 90 deg", observer]["cross_track_rms"]
                   for v in (0.25, 0.5, 0.75, 1.0)]  # fmt: skip
        assert offsets == sorted(offsets) and offsets[-1] == pytest.approx(13.1, abs=0.2)
    assert results["current 1 m/s at 0 deg", True]["cross_track_rms"] < 0.01


def test_no_rung_ends_early(results):
    assert all(r["ended"] == "" for r in results.values())


def test_the_fault_ladder_shows_what_coordination_buys(tmp_path):
    assert main(["ladder", "--faults", "--out", str(tmp_path)]) == 0
    rows = json.loads((tmp_path / "fault_ladder.json").read_text())
    by = {(r["rung"], r["setting"]): r for r in rows}
    lost = "usv_0 thrust lost from 100 s"
    assert by[lost, "reference"]["formation_error"] > 500.0
    assert by[lost, "reference-sync"]["formation_error"] < 1.0
    stuck = "usv_1 torque stuck at 0 from 100 s"
    assert by[stuck, "reference"]["ended"] == by[stuck, "reference-sync"]["ended"] == "spin_out"
    assert not (tmp_path / "ladder.png").exists()

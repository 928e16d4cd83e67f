"""The reference controller solves the paper scenario near the sampled-control
figures of docs/model.md#sampled-control (H = dt = 0.05 s)."""

import argparse
import json
import subprocess
import sys

import numpy as np
import pytest

from baselines.reproduce import add_arguments, run


def _args(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    return parser.parse_args(list(argv))


@pytest.fixture(scope="module")
def nominal():
    return run(_args("--seed", "1"))[1]["vessels"]


def test_nominal_lands_on_the_sampled_control_row(nominal):
    # docs/model.md#sampled-control, H = 0.05: SS y_e 0.10-0.11 m (+/- 0.05 abs), kink max
    # 10.4 m (+/- 15 %),
    # formation 0.1 / 24.0 / 23.8 m (+/- 10 %), NDO ratios 0.04 / 0.15 / 0.09 (+/- 0.05 abs).
    for v, formation in zip(nominal, (None, 24.0, 23.8), strict=True):
        assert 0.05 <= v["cross_track_rms_ss"] <= 0.16, v
        assert v["cross_track_max_kink"] == pytest.approx(10.4, rel=0.15), v
        if formation is None:
            assert v["formation_error_rms_ss"] < 0.2
        else:
            assert v["formation_error_rms_ss"] == pytest.approx(formation, rel=0.10), v
        np.testing.assert_allclose(v["observer_error_ratio"], [0.04, 0.15, 0.09], atol=0.05)
        assert 5.0e3 < v["peak_thrust"] <= 7.0e3
        assert 20e3 < v["peak_torque"] <= 30e3
        assert v["surge_error_rms_ss"] < 0.01


def test_no_observer_limit_cycle():
    vessels = run(_args("--no-observer"))[1]["vessels"]
    for v in vessels:
        assert v["cross_track_rms_ss"] == pytest.approx(1.4, abs=0.15)  # reference: 1.35-1.48 m
        assert v["surge_error_rms_ss"] == pytest.approx(0.069, abs=0.01)  # the 1.1 d11 bias


def test_coordination_closes_the_formation():
    vessels = run(_args("--sync", "0.05"))[1]["vessels"]
    assert max(v["formation_error_rms_ss"] for v in vessels) < 1.0


def test_no_disturbance_exact_model_has_no_steady_error():
    vessels = run(_args("--no-disturbance", "--model-error", "none"))[1]["vessels"]
    for v in vessels:
        assert v["cross_track_rms_ss"] < 0.01
        assert v["cross_track_max_kink"] == pytest.approx(11.1, rel=0.15)


def test_printed_heading_law_fails_as_documented():
    # docs/model.md#corrections, C10: with the exact model the printed law has no heading control.
    traj, _ = run(_args("--heading-law", "printed", "--model-error", "none", "--horizon", "150"))
    assert np.max(np.abs(traj.c("y_e"))) > 100.0
    corrected, _ = run(_args("--model-error", "none", "--horizon", "150"))
    assert np.max(np.abs(corrected.c("y_e"))) < 150.0  # only the followers' initial 100 m


def test_sea_state_current_and_wind_flags_set_the_conditions():
    calm, _ = run(_args("--sea-state", "0", "--model-error", "none", "--horizon", "60"))
    assert not np.any(calm.record[:, :, 8:11])  # ext_u, ext_v, ext_r: no force at all
    windy, metrics = run(
        _args("--sea-state", "0", "--wind-speed", "12", "--wind-direction", "90", "--horizon", "60")
    )
    assert np.all(windy.record[10:, :, 17] < 0.0)  # wind_v: a wind from +y pushes to -y
    drift, _ = run(_args("--no-disturbance", "--current-speed", "1", "--current-direction",
                         "90", "--horizon", "150"))  # fmt: skip
    still, _ = run(_args("--no-disturbance", "--horizon", "150"))
    offset, without = (np.mean(np.abs(t.c("y_e")[-200:])) for t in (drift, still))
    assert offset > 5.0 > 2.5 * without
    assert metrics["config"]["wind_speed"] == 12.0 and metrics["config"]["sea_state"] == 0


@pytest.mark.slow
def test_reproduce_cli_writes_metrics_and_figures(tmp_path):
    out = tmp_path / "res"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "training.cli",
            "reproduce",
            "--seed",
            "1",
            "--out",
            str(out),
            "--horizon",
            "250",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    assert "usv_0" in proc.stdout and "y_e RMS SS" in proc.stdout
    metrics = json.loads((out / "metrics.json").read_text())
    keys = {
        "name",
        "cross_track_rms_ss",
        "cross_track_max_kink",
        "formation_error_rms_ss",
        "surge_error_rms_ss",
        "observer_error_ratio",
        "peak_thrust",
        "peak_torque",
    }
    assert [v["name"] for v in metrics["vessels"]] == ["usv_0", "usv_1", "usv_2"]
    assert keys <= set(metrics["vessels"][0])
    assert metrics["config"]["seed"] == 1
    for n in range(2, 8):
        assert len(list(out.glob(f"fig{n}_*.png"))) == 1


@pytest.mark.parametrize(
    "argv",
    [
        ["--dt", "-1"],
        ["--dt", "nan"],
        ["--path", "zigzag"],
        ["--offsets", "body"],
        ["--sync", "-0.1"],
        ["--seed", "x"],
        ["--horizon", "0"],
        ["--sea-state", "7"],
        ["--current-speed", "-1"],
        ["--wind-speed", "61"],
        ["--wind-direction", "nan"],
    ],
)
def test_reproduce_cli_rejects_bad_flags(cli, argv):
    proc = cli("reproduce", *argv, "--no-figures")
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert "error" in proc.stderr

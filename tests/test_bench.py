"""The benchmark functions run (numbers are not asserted: tests do not time anything)."""

import os

import pytest

from training import bench


def test_bench_functions_run_and_report_positive_rates():
    assert bench.bench_parallel("residual", 20) > 0
    assert bench.bench_parallel("full", 20, diagnostics=False) > 0
    assert bench.bench_vector(4, 3, 200) > 0
    pendulum = bench.bench_pendulum(20)
    assert pendulum is None or pendulum > 0
    mpe = bench.bench_mpe(20)
    assert mpe is None or mpe > 0
    assert bench.bench_render(frames=2, warm_steps=3) > 0
    floor = bench.bench_floor(reps=1)
    assert floor["sea_normals"] > 0 and floor["plant_rk4"] > 0
    # 10 M vessel-steps/s of 5 physics steps each, on the host's cores
    assert floor["budget_for_target"] == pytest.approx(20.0 * (os.cpu_count() or 1))


def test_bench_table_lists_every_measurement():
    result = {
        "parallel_env_steps_per_s": {"full": 1.0, "residual": 2.0},
        "parallel_env_steps_per_s_no_diagnostics": {"full": 9.0, "residual": 10.0},
        "vector_vessel_steps_per_s": {"1": 3.0},
        "vector_threads": 2,
        "vector_vessel_steps_per_s_threaded": {"1024": 4.0},
        "vector_scaling_vessel_steps_per_s": {"3": 5.0},
        "vector_floor_ns_per_vessel_physics_step": {
            "sea_normals": 41.3,
            "plant_rk4": 30.0,
            "budget_for_target": 40.0,
        },
        "render_rgb_array_ms_per_frame": 4.25,
        "mpe2_env": "simple_spread_v3",
        "mpe2_simple_spread_steps_per_s": None,
        "pendulum_v1_steps_per_s": 6.0,
        "ratio_parallel_full_to_mpe2": None,
        "ratio_parallel_full_to_pendulum": 0.5,
        "ratio_parallel_full_no_diagnostics_to_mpe2": None,
        "ppo": {"env_share": 0.25, "ppo_steps_per_s": 7.0},
        "ppo_threaded": {"env_share": 0.125, "ppo_steps_per_s": 8.0, "num_threads": 2},
    }
    table = bench.format_table(result)
    assert "| ParallelEnv, 3 vessels, residual mode | 2 env steps/s |" in table
    assert "| ParallelEnv, 3 vessels, full mode, diagnostics=False | 9 env steps/s |" in table
    assert "| ParallelEnv full / MPE2 (diagnostics=False) | n/a |" in table
    assert "| MPE2 simple_spread_v3 (parallel) | n/a steps/s |" in table
    assert "2 numba threads" in table and "25.0 %" in table and "0.50x" in table
    assert "envs on 2 numba threads: env share | 12.5 % (8 vessel-steps/s)" in table
    assert "| floor: the sea's 12 unit normals, per vessel and physics step | 41.3 ns |" in table
    assert "| budget at 10 M vessel-steps/s, per vessel and physics step | 40.0 ns |" in table
    assert "| rgb_array frame, 600 x 600 px, 3 vessels (median) | 4.2 ms |" in table


@pytest.mark.train
@pytest.mark.slow
def test_ppo_share_runs_the_shipped_residual_config():
    result = bench.bench_ppo_share(100)  # one rollout and one update
    assert result is not None
    assert 0.0 < result["env_share"] < 1.0
    assert result["ppo_steps_per_s"] > 0
    assert result["config"] == "training/configs/ppo.yaml [residual]"


def test_bench_compile_times_a_fresh_process():
    from benchmarks import bench_compile

    # The default cache (warm after the rest of the suite, or compiled here once).
    times = bench_compile._run(bench_compile._SINGLE, "", plain=False)
    assert set(times) == {"import", "reset", "first_step", "total"}
    assert all(value >= 0 for value in times.values())
    assert times["total"] >= times["reset"]


def test_bench_soa_layouts_integrate_the_same_plant():
    from benchmarks import bench_soa

    # main() first checks both layouts against usv_envs.model.dynamics.plant_rk4 (to 1e-9)
    result = bench_soa.main(["--vessels", "7", "--steps", "3", "--reps", "1", "--envs", "2"])
    assert set(result) == {
        "shipped_plant_rk4",
        "aos_vessel_major",
        "soa_stage_major",
        "aos_vessel_major_no_trig",
        "soa_stage_major_no_trig",
        "closed_loop_vector",
    }
    assert all(value > 0 for value in result.values())

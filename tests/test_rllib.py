"""``usv-envs train --framework rllib``: MAPPO on a local Ray, its run directory, and
``usv-envs evaluate`` on it."""

import importlib.util
import json

import numpy as np
import pytest

yaml = pytest.importorskip("yaml", reason='needs the train extra: pip install -e ".[train]"')

from training import train as train_module  # noqa: E402

HAS_RLLIB = importlib.util.find_spec("ray") is not None and (
    importlib.util.find_spec("ray.rllib") is not None
)

TINY = {
    "residual": {
        "n_envs": 2,
        "env": {"scenario": "random", "max_cycles": 400},
        "policy_kwargs": {"net_arch": [16, 16], "log_std_init": -0.5},
        "normalize": {"norm_reward": True},
        "hyperparams": {
            "n_steps": 32,
            "batch_size": 96,
            "n_epochs": 2,
            "learning_rate": 3.0e-4,
            "gamma": 0.99,
            "gae_lambda": 0.95,
            "clip_range": 0.2,
            "ent_coef": 0.0,
            "max_grad_norm": 0.5,
        },
    }
}


@pytest.mark.skipif(not HAS_RLLIB, reason='needs the rllib extra: pip install -e ".[rllib]"')
def test_the_rllib_env_takes_the_sea_current_and_wind():
    from training.rllib_env import FormationMultiAgentEnv

    config = {"sea_state": 5, "wind_speed": 12.0, "current_speed": 0.5,
              "randomize": {"sea_state": (2, 4)}, "observe_weather": True}  # fmt: skip
    env = FormationMultiAgentEnv(config)
    obs, _ = env.reset(seed=0)
    assert env.env.sim.state.sea_state[0, 0] in (2.0, 3.0, 4.0)
    for _ in range(3):
        obs, rewards, *_ = env.step({a: np.zeros(2, np.float32) for a in env.agents})
    assert all(np.all(np.isfinite(o)) for o in obs.values()) and len(rewards) == 3


@pytest.mark.slow
@pytest.mark.skipif(not HAS_RLLIB, reason='needs the rllib extra: pip install -e ".[rllib]"')
def test_two_iterations_on_one_env_runner_then_evaluate(cli, tmp_path):
    config = tmp_path / "tiny.yaml"
    config.write_text(yaml.safe_dump(TINY))
    out = tmp_path / "run"
    # one iteration: 32 env steps x 2 envs x 3 vessels = 192 vessel-steps
    result = cli(
        "train", "--framework", "rllib", "--config", str(config), "--total-timesteps", "384",
        "--num-env-runners", "1", "--checkpoint-freq", "192", "--out", str(out),
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    log = yaml.safe_load((out / "train_log.yaml").read_text())
    assert [entry["timesteps"] for entry in log] == [192, 384]
    saved = yaml.safe_load((out / "config.yaml").read_text())
    assert saved["framework"] == "rllib" and saved["num_env_runners"] == 1
    assert (out / "checkpoint").is_dir() and (out / "checkpoints" / "iter_2").is_dir()
    result = cli(
        "evaluate", "--policy", str(out), "--episodes", "1", "--no-plots",
        "--out", str(tmp_path / "eval"),
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    metrics = json.loads((tmp_path / "eval" / "results.json").read_text())
    assert np.isfinite(metrics["summary"]["cross_track_rms"])
    checkpoint = out / "checkpoints" / "iter_1"
    result = cli(
        "evaluate", "--policy", str(checkpoint), "--episodes", "1", "--no-plots",
        "--out", str(tmp_path / "eval1"),
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert json.loads((tmp_path / "eval1" / "results.json").read_text())["policy"] == (
        "run/checkpoints/iter_1/policy"
    )


def test_policy_file_is_the_trained_actor(tmp_path):
    torch = pytest.importorskip("torch")
    from training.policy_net import load_actor, mlp, save_actor

    actor = mlp([5, 8, 2])
    save_actor(tmp_path / "policy.pt", actor, 5, [8])
    loaded, sizes = load_actor(tmp_path / "policy.pt")
    x = torch.randn(4, 5)
    assert torch.equal(loaded(x), actor(x)) and sizes["obs_dim"] == 5


@pytest.mark.skipif(HAS_RLLIB, reason="Ray is installed here")
def test_rllib_missing_is_one_line_naming_the_extra(cli, tmp_path):
    result = cli("train", "--framework", "rllib", "--out", str(tmp_path / "run"))
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and '".[rllib]"' in result.stderr
    assert not (tmp_path / "run").exists()


def test_a_missing_framework_package_is_named(monkeypatch):
    monkeypatch.setitem(train_module.FRAMEWORKS, "sb3", (("no_such_package_here",), "train"))
    message = train_module.missing_framework("sb3")
    assert message.startswith("--framework sb3 needs no_such_package_here")
    assert '".[train]"' in message


@pytest.mark.parametrize(
    ("flags", "error"),
    [
        (["--algo", "sac"], "ppo (MAPPO) only"),
        (["--resume", "runs/x"], "starts anew"),
        (["--num-env-runners", "-1"], ">= 0"),
    ],
)
def test_rllib_flags_are_checked(cli, flags, error):
    result = cli("train", "--framework", "rllib", *flags)
    assert result.returncode == 2 and error in result.stderr


def test_rllib_flags_need_the_rllib_framework(cli):
    result = cli("train", "--num-env-runners", "2")
    assert result.returncode == 2 and "for --framework rllib" in result.stderr


@pytest.mark.skipif(not HAS_RLLIB, reason='needs the rllib extra: pip install -e ".[rllib]"')
def test_more_env_runners_than_the_cluster_has_cpus_is_one_line(cli, tmp_path):
    """RLlib would start the runners it can place and wait for the rest forever; the run
    is refused in one line instead, and leaves no run directory behind."""
    config = tmp_path / "tiny.yaml"
    config.write_text(yaml.safe_dump(TINY))
    out = tmp_path / "run"
    result = cli(
        "train", "--framework", "rllib", "--config", str(config), "--total-timesteps", "192",
        "--num-env-runners", "100000", "--out", str(out),
    )  # fmt: skip
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "needs 100000 CPUs" in lines[0], result.stderr
    assert not out.exists()  # nothing trained: a retry is accepted


def test_an_unreachable_cluster_address_is_one_line_within_seconds():
    import time

    from training.configs_io import ConfigFileError
    from training.rllib_train import _check_reachable

    start = time.perf_counter()
    with pytest.raises(ConfigFileError, match="no Ray cluster answers there"):
        _check_reachable("127.0.0.1:1", timeout=2.0)
    assert time.perf_counter() - start < 5.0
    _check_reachable("auto")  # left to Ray

"""Training and evaluation CLI, the SB3 bridge, SuperSuit, and model round trips."""

import warnings

import numpy as np
import pytest

pytestmark = pytest.mark.train

COMMON = (
    "  n_envs: 1\n  env: {scenario: random, max_cycles: 40}\n  policy_kwargs: {net_arch: [16]}\n"
)
SMALL = {
    "ppo": COMMON + "  hyperparams: {n_steps: 32, batch_size: 48, n_epochs: 1}\n",
    "sac": COMMON + "  hyperparams: {learning_starts: 60, batch_size: 32, buffer_size: 2000}\n",
}


def _small_config(tmp_path, algo):
    path = tmp_path / f"{algo}.yaml"
    path.write_text("".join(f"{mode}:\n" + SMALL[algo] for mode in ("residual", "full")))
    return path


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["ppo", "sac"])
@pytest.mark.parametrize("mode", ["residual", "full"])
def test_cli_smoke_trains(tmp_path, cli, algo, mode):
    out = tmp_path / "run"
    proc = cli(
        "train",
        "--algo",
        algo,
        "--action-mode",
        mode,
        "--config",
        str(_small_config(tmp_path, algo)),
        "--total-timesteps",
        "300",
        "--out",
        str(out),
        "--eval-freq",
        "150",
        "--eval-episodes",
        "1",
        "--no-progress",
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    for name in ("model.zip", "vecnormalize.pkl", "config.yaml", "command.txt", "train_log.yaml"):
        assert (out / name).is_file(), name
    assert (out / "tb").is_dir()
    if algo == "ppo" and mode == "residual":
        # --resume continues the step count; --learning-rate fine-tunes at another rate
        proc = cli(
            "train",
            "--resume",
            str(out),
            "--total-timesteps",
            "200",
            "--learning-rate",
            "2e-5",
            "--no-progress",
            "--eval-freq",
            "1000",
        )
        assert proc.returncode == 0, proc.stderr[-2000:]
        import yaml

        log = yaml.safe_load((out / "train_log.yaml").read_text())
        assert len(log) == 2 and log[1]["timesteps"] > log[0]["timesteps"] >= 300
        assert log[1]["learning_rate"] == 2e-5
        from stable_baselines3 import PPO

        model = PPO.load(out / "model.zip", device="cpu")
        assert model.policy.optimizer.param_groups[0]["lr"] == pytest.approx(2e-5)
        # evaluate runs on the saved run
        evaluate = ("evaluate", "--policy", str(out), "--episodes", "1", "--no-plots")
        proc = cli(*evaluate, "--out", str(tmp_path / "ev"))
        assert proc.returncode == 0, proc.stderr[-2000:]
        assert (tmp_path / "ev" / "results.json").is_file()
        # a checkpoint trained for another observation layout: a message naming the mismatch
        cfg = (out / "config.yaml").read_text()
        (out / "config.yaml").write_text(
            cfg.replace("max_cycles: 40", "max_cycles: 40\n  n_vessels: 1")
        )
        proc = cli(*evaluate, "--out", str(tmp_path / "ev2"))
        assert proc.returncode == 2
        assert "model expects observations of shape" in proc.stderr
        assert "Traceback" not in proc.stderr


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["train", "--algo", "dqn"], "invalid choice"),
        (["train", "--resume", "/nonexistent/run"], "no model.zip"),
        (["evaluate", "--policy", "/nonexistent/model.zip"], "model.zip does not exist"),
        (["evaluate", "--policy", "pretrained:nope"], "no pretrained model 'nope'"),
        (["evaluate", "--seeds", "1,x"], "comma-separated integers"),
        (["evaluate", "--episodes", "1000000000"], "--episodes must be in [1, 100000]"),
        (["evaluate", "--seeds", ",".join(["1"] * 100_001)], "at most 100000 episodes"),
        (["train", "--learning-rate", "fast"], "'lin_<positive number>'"),
        (["train", "--learning-rate", "-1"], "--learning-rate must be positive"),
    ],
)
def test_bad_cli_input_is_a_clear_error(cli, argv, message):
    proc = cli(*argv)
    assert proc.returncode != 0
    assert message in proc.stderr
    assert "Traceback" not in proc.stderr


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("residual: [1, 2", "not valid YAML"),
        ("- 1\n- 2\n", "must be a mapping"),
        ("full: {env: {}, hyperparams: {}}\n", "no section 'residual'"),
        ("residual: {env: {n_vesels: 3}, hyperparams: {}}\n", "unknown argument"),
        ("residual: {env: {}, hyperparams: {}, learning: 1}\n", "unknown key"),
        ("residual: {env: {}, hyperparams: {n_stepz: 3}}\n", "bad ppo hyperparameters"),
        ("residual: {env: {}, hyperparams: {}, n_envs: 0}\n", "n_envs must be"),
        ("!!python/object/apply:os.system ['echo hi']\n", "not valid YAML"),
        ("residual: {env: {}, hyperparams: {learning_rate: lin_x}}\n", "'lin_<positive number>'"),
        ("residual: {env: {}, hyperparams: {clip_range: fast}}\n", "'lin_<positive number>'"),
    ],
)
def test_bad_yaml_config_is_a_clear_error(tmp_path, cli, text, message):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    proc = cli(
        "train",
        "--config",
        str(path),
        "--total-timesteps",
        "10",
        "--out",
        str(tmp_path / "r"),
    )
    assert proc.returncode == 2, proc.stderr
    assert message in proc.stderr
    assert "Traceback" not in proc.stderr


def test_linear_schedules_decay_over_the_learn_call(tmp_path):
    from stable_baselines3 import PPO

    from training.configs_io import load_run_config, resolve_schedules
    from training.train import make_vec_envs

    path = tmp_path / "ppo.yaml"
    path.write_text(
        SMALL["ppo"]
        .join(["residual:\n", ""])
        .replace("n_epochs: 1}", "n_epochs: 1, learning_rate: lin_1e-3, clip_range: lin_0.2}")
    )
    cfg = load_run_config(path, "residual")
    assert cfg["hyperparams"]["learning_rate"] == "lin_1e-3"  # the saved config keeps the text
    hyper = resolve_schedules(cfg["hyperparams"])
    assert hyper["learning_rate"](1.0) == pytest.approx(1e-3)
    assert hyper["clip_range"](0.25) == pytest.approx(0.05)
    train_env, eval_env = make_vec_envs(cfg, seed=0)
    from stable_baselines3.common.callbacks import BaseCallback

    rates = []

    class RecordRate(BaseCallback):
        def _on_rollout_start(self) -> None:
            rates.append(self.model.policy.optimizer.param_groups[0]["lr"])

        def _on_step(self) -> bool:
            return True

    model = PPO("MlpPolicy", train_env, device="cpu", seed=0, **hyper)
    model.learn(total_timesteps=4 * 32 * train_env.num_envs, callback=RecordRate())
    # SB3 sets the rate at each update from the progress left after that rollout.
    assert rates == pytest.approx([1e-3, 0.75e-3, 0.5e-3, 0.25e-3])
    train_env.close()
    eval_env.close()


def test_shared_policy_vec_env_accounting():
    from stable_baselines3.common.vec_env import VecMonitor

    from training.vec_bridge import SharedPolicyVecEnv

    venv = VecMonitor(SharedPolicyVecEnv(2, seed=3, scenario="random", max_cycles=5))
    obs = venv.reset()
    assert obs.shape == (6, venv.observation_space.shape[0])
    episodes = []
    for _ in range(10):
        obs, _, dones, infos = venv.step(np.zeros((6, 2), np.float32))
        for i, info in enumerate(infos):
            if dones[i]:
                assert info["terminal_observation"].shape == obs.shape[1:]
                assert info["TimeLimit.truncated"]
                episodes.append(info["episode"])
    assert len(episodes) == 12  # 2 episodes x 2 envs x 3 vessels, each counted per vessel
    assert all(e["l"] == 5 for e in episodes)


def test_supersuit_runs_sb3_ppo_on_our_env():
    supersuit = pytest.importorskip("supersuit")
    from stable_baselines3 import PPO

    from usv_envs import formation_v0

    env = formation_v0.parallel_env(scenario="random", max_cycles=50)
    vec = supersuit.pettingzoo_env_to_vec_env_v1(env)
    vec = supersuit.concat_vec_envs_v1(vec, 2, num_cpus=0, base_class="stable_baselines3")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = PPO("MlpPolicy", vec, n_steps=64, batch_size=64, n_epochs=1, device="cpu")
        model.learn(300)
    assert model.num_timesteps >= 300


def test_save_load_round_trip_gives_identical_deterministic_actions(tmp_path):
    from stable_baselines3 import PPO

    from training.vec_bridge import SharedPolicyVecEnv

    venv = SharedPolicyVecEnv(1, seed=0, scenario="random")
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=32, n_epochs=1, device="cpu", seed=0)
    model.learn(64)
    model.save(tmp_path / "m.zip")
    loaded = PPO.load(tmp_path / "m.zip", device="cpu")
    obs = venv.reset()
    a1, _ = model.predict(obs, deterministic=True)
    a2, _ = loaded.predict(obs, deterministic=True)
    np.testing.assert_array_equal(a1, a2)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["ppo_residual", "ppo_full"])
def test_evaluate_runs_on_the_pretrained_checkpoints(tmp_path, cli, name):
    import json

    proc = cli(
        "evaluate",
        "--policy",
        f"pretrained:{name}",
        "--seeds",
        "101",
        "--out",
        str(tmp_path),
        "--no-plots",
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    summary = json.loads((tmp_path / "results.json").read_text())["summary"]
    assert summary["terminations"] == 0
    assert summary["formation_error_rms"] < 10.0  # the reference controller's is about 50 m

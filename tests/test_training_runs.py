"""Run directories: never overwritten, written atomically, resumable or refused in one line;
configs and hyperparameters validated; a diverging update stops training."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

pytestmark = pytest.mark.train

SMALL = (
    "{mode}:\n  n_envs: 1\n  env: {{scenario: random, max_cycles: 40}}\n"
    "  policy_kwargs: {{net_arch: [16]}}\n"
    "  hyperparams: {{n_steps: 32, batch_size: 48, n_epochs: 1{extra}}}\n"
)


def _config(tmp_path, extra="", name="ppo.yaml"):
    path = tmp_path / name
    path.write_text("".join(SMALL.format(mode=m, extra=extra) for m in ("residual", "full")))
    return path


def _train(cli, tmp_path, out, *more, steps="100"):
    return cli(
        "train", "--config", str(_config(tmp_path)), "--total-timesteps", steps, "--out",
        str(out), "--eval-freq", "10000", "--no-progress", *more,
    )  # fmt: skip


def _one_line_error(proc, code=2):
    assert proc.returncode == code, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    return lines[0]


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory):
    """A complete small run, copied by the tests that break it."""
    from training.cli import main

    tmp = tmp_path_factory.mktemp("run")
    out = tmp / "run"
    argv = ["train", "--config", str(_config(tmp)), "--total-timesteps", "100"]
    code = main([*argv, "--out", str(out), "--eval-freq", "10000", "--no-progress"])
    assert code == 0
    return out


def _copy(run, tmp_path):
    import shutil

    target = tmp_path / "copy"
    shutil.copytree(run, target)
    return target


def test_a_run_is_never_overwritten(cli, tmp_path, finished_run):
    out = _copy(finished_run, tmp_path)
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    line = _one_line_error(_train(cli, tmp_path, out, "--seed", "3", "--action-mode", "full"))
    assert "is not empty" in line and "--overwrite" in line
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before
    proc = _train(cli, tmp_path, out, "--seed", "3", "--overwrite")
    assert proc.returncode == 0, proc.stderr
    import yaml

    assert yaml.safe_load((out / "config.yaml").read_text())["seed"] == 3
    assert len(yaml.safe_load((out / "train_log.yaml").read_text())) == 1  # a fresh log


def test_out_naming_a_file_or_a_foreign_directory_is_refused(cli, tmp_path):
    (tmp_path / "file").write_text("x")
    assert "is a file" in _one_line_error(_train(cli, tmp_path, tmp_path / "file"))
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "a.txt").write_text("keep me")
    line = _one_line_error(_train(cli, tmp_path, tmp_path / "notes", "--overwrite"))
    assert "no run" in line and (tmp_path / "notes" / "a.txt").is_file()


@pytest.mark.parametrize(
    "flags", [["--algo", "sac"], ["--action-mode", "full"], ["--n-envs", "2"], ["--seed", "1"]]
)
def test_resume_refuses_flags_it_would_ignore(cli, finished_run, flags):
    line = _one_line_error(cli("train", "--resume", str(finished_run), *flags))
    assert "--resume continues a run" in line and flags[0] in line


def _break_no_stats(run):
    (run / "vecnormalize.pkl").unlink()


def _break_truncated_model(run):
    data = (run / "model.zip").read_bytes()
    (run / "model.zip").write_bytes(data[: len(data) // 3])


def _break_vessels(run):
    text = (run / "config.yaml").read_text()
    (run / "config.yaml").write_text(
        text.replace("max_cycles: 40", "max_cycles: 40\n  n_vessels: 2")
    )


def _break_algo(run):
    text = (run / "config.yaml").read_text()
    (run / "config.yaml").write_text(text.replace("algo: ppo", "algo: sac"))


@pytest.mark.parametrize(
    ("breakage", "message"),
    [
        (_break_no_stats, "no vecnormalize.pkl"),
        (_break_truncated_model, "model.zip is not a ppo model"),
        (_break_vessels, "does not fit the run's env"),
        (_break_algo, "model.zip is not a sac model"),
    ],
)
def test_resume_on_a_broken_run_is_one_line(cli, tmp_path, finished_run, breakage, message):
    run = _copy(finished_run, tmp_path)
    breakage(run)
    line = _one_line_error(
        cli("train", "--resume", str(run), "--total-timesteps", "50", "--no-progress")
    )
    assert message in line
    if breakage is _break_truncated_model:
        proc = cli("evaluate", "--policy", str(run), "--seeds", "1", "--out", str(tmp_path / "e"))
        assert "model.zip" in _one_line_error(proc)


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (", learning_rate: .inf", "learning_rate must be in (0, inf]"),
        (", gamma: 5.0", "gamma must be in (0, 1]"),
        (", n_steps: 0", "n_steps must be in [1,"),
        (", batch_size: x", "batch_size must be an integer"),
        (", learning_rate: lin_inf", "lin_<positive number>"),
    ],
)
def test_bad_hyperparameters_are_one_line(cli, tmp_path, extra, message):
    config = _config(tmp_path, extra)
    proc = cli("train", "--config", str(config), "--out", str(tmp_path / "r"))
    assert message in _one_line_error(proc)
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("residual: {n_envs: 100000000, env: {}, hyperparams: {}}\n", "n_envs must be"),
        ("residual: {env: {}, hyperparams: {}, normalize: {clip_obs: x}}\n", "clip_obs must be"),
        (
            "a: &a [x, x, x, x, x, x, x, x, x]\nb: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a]\n"
            "c: &c [*b, *b, *b, *b, *b, *b, *b, *b, *b]\nresidual: {env: {}, hyperparams: {},"
            " n_envs: [*c, *c, *c, *c, *c, *c, *c, *c, *c]}\n",
            "YAML aliases",
        ),
        ("residual: {env: {lookahead: " + "[1, 2] " * 10 + "}}\n", "not valid YAML"),
    ],
)
def test_bad_config_files_are_one_line_and_fast(cli, tmp_path, text, message):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    start = time.perf_counter()
    proc = cli("train", "--config", str(path), "--out", str(tmp_path / "r"))
    assert message in _one_line_error(proc)
    assert time.perf_counter() - start < 5.0


def test_bad_cli_values_are_one_line(cli, tmp_path):
    assert "--learning-rate must be positive and finite" in _one_line_error(
        cli("train", "--learning-rate", "inf")
    )
    assert "--seeds must be >= 0" in _one_line_error(cli("evaluate", "--seeds", "-5"))
    (tmp_path / "f").write_text("x")
    proc = cli("evaluate", "--policy", "zero", "--seeds", "1", "--out", str(tmp_path / "f"))
    assert "is a file" in _one_line_error(proc)


def test_atomic_write_keeps_the_old_file_when_the_writer_fails(tmp_path):
    from training.run_files import write_atomically

    target = tmp_path / "model.zip"
    target.write_bytes(b"old")

    def broken(tmp):
        tmp.write_bytes(b"half")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        write_atomically(target, broken)
    assert target.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["model.zip"]  # no temporary left


def test_signals_are_held_while_a_run_saves():
    from training.run_files import signals_held

    with signals_held() as arrived:
        os.kill(os.getpid(), signal.SIGINT)
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.05)
    assert arrived == [signal.SIGINT, signal.SIGTERM]


def test_a_signal_whose_interrupt_python_drops_still_stops_training():
    """A KeyboardInterrupt raised inside a finaliser is printed and dropped by Python (numba
    runs finalisers all through a compilation); the stop request still ends learning."""
    from stable_baselines3 import PPO

    from training.callbacks import StopOnRequest
    from training.run_files import interruptible
    from training.vec_bridge import SharedPolicyVecEnv

    class SignalledInFinaliser:
        def __del__(self):
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(1000):  # the handler runs here, between these bytecodes
                pass

    env = SharedPolicyVecEnv(1, seed=0, scenario="random", max_cycles=40)
    model = PPO("MlpPolicy", env, n_steps=32, batch_size=48, n_epochs=1, seed=0)
    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    with interruptible() as stop:
        SignalledInFinaliser()  # dropped at once: its finaliser runs now
        assert stop.requested
        os.kill(os.getpid(), signal.SIGTERM)  # a later signal only keeps the request
        time.sleep(0.05)
        model.learn(total_timesteps=10_000, callback=[StopOnRequest(stop)])
    assert model.num_timesteps <= env.num_envs  # stopped at its first step
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before


def test_a_diverging_update_stops_training_with_the_last_finite_policy():
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback

    from training.callbacks import FiniteGuard, learn_guarded
    from training.vec_bridge import SharedPolicyVecEnv

    class Poison(BaseCallback):  # what a NaN loss does to the weights
        def _on_rollout_end(self) -> None:
            if self.num_timesteps >= 192:
                with torch.no_grad():
                    next(self.model.policy.parameters()).fill_(float("nan"))

        def _on_step(self) -> bool:
            return True

    env = SharedPolicyVecEnv(1, seed=0, scenario="random", max_cycles=40)
    model = PPO("MlpPolicy", env, n_steps=32, batch_size=48, n_epochs=1, seed=0)
    guard = FiniteGuard(every=1)
    learn_guarded(model, guard, total_timesteps=2000, callback=[Poison()])
    assert guard.failed and model.num_timesteps < 2000
    assert all(torch.isfinite(p).all() for p in model.policy.parameters())


@pytest.mark.slow
@pytest.mark.parametrize("signals", [[signal.SIGINT, signal.SIGINT], [signal.SIGTERM]])
def test_an_interrupted_run_leaves_a_resumable_directory(tmp_path, signals):
    out = tmp_path / "run"
    command = [sys.executable, "-m", "training.cli", "train", "--no-progress"]
    proc = subprocess.Popen(
        [
            *command,
            "--config",
            str(_config(tmp_path)),
            "--total-timesteps",
            "9999999",
            "--out",
            out,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 300  # a cold numba cache compiles the env first
    while not (out / "tb").exists() and time.monotonic() < deadline:  # learning has begun
        time.sleep(0.2)
    time.sleep(1.0)
    for sig in signals:
        proc.send_signal(sig)
        time.sleep(0.005)
    proc.communicate(timeout=300)
    from stable_baselines3 import PPO

    PPO.load(out / "model.zip", device="cpu")  # complete, not truncated
    resumed = subprocess.run(
        [*command, "--resume", str(out), "--total-timesteps", "64", "--eval-freq", "10000"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert resumed.returncode == 0, resumed.stderr
    assert np.isfinite(PPO.load(out / "model.zip", device="cpu").num_timesteps)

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


def test_two_runs_started_at_once_on_one_out_never_share_it(tmp_path):
    """Two ``usv-envs train`` on one empty --out started together: one trains, the other
    exits 2 in one line, and the run's files are the winner's alone."""
    out = tmp_path / "run"
    config = _config(tmp_path)
    argv = [sys.executable, "-m", "training.cli", "train", "--config", str(config),
            "--total-timesteps", "200", "--out", str(out), "--eval-freq", "10000",
            "--no-progress"]  # fmt: skip
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    procs = [
        subprocess.Popen(
            [*argv, "--seed", str(seed)],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for seed in (1, 2)
    ]
    results = [(p.wait(timeout=600), *p.communicate()) for p in procs]
    codes = sorted(code for code, _, _ in results)
    assert codes == [0, 2], results
    winner = next(k for k, (code, _, _) in enumerate(results) if code == 0)
    loser_err = results[1 - winner][2].strip().splitlines()
    assert len(loser_err) == 1 and "another run" in loser_err[0], loser_err
    import yaml

    assert yaml.safe_load((out / "config.yaml").read_text())["seed"] == winner + 1
    assert (out / "command.txt").read_text().count("usv-envs train") == 1
    assert not (out / ".claim").exists()  # released at the end


def test_a_live_claim_refuses_a_run_and_a_stale_one_is_taken(cli, tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / ".claim").write_text(f"{os.getpid()} {__import__('socket').gethostname()}\n")
    line = _one_line_error(_train(cli, tmp_path, out))
    assert "being written by another run (pid" in line
    assert sorted(p.name for p in out.iterdir()) == [".claim"]
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (out / ".claim").write_text(f"{dead.pid} {__import__('socket').gethostname()}\n")
    proc = _train(cli, tmp_path, out)
    assert proc.returncode == 0, proc.stderr
    assert (out / "model.zip").is_file() and not (out / ".claim").exists()


def test_a_run_that_fails_before_training_leaves_nothing(tmp_path):
    """What a new run wrote before it failed is removed (the directory too, if the run made
    it), so that the same command is accepted again; a run that trained is kept."""
    from training.run_files import run_dir

    out = tmp_path / "runs" / "new"
    with pytest.raises(RuntimeError), run_dir(out):
        (out / "config.yaml").write_text("seed: 1\n")
        (out / "command.txt").write_text("usv-envs train\n")
        raise RuntimeError("the framework refused the settings")
    assert not out.exists()
    with run_dir(out):  # the retry is accepted
        (out / "config.yaml").write_text("seed: 1\n")
    out2 = tmp_path / "kept"
    with pytest.raises(KeyboardInterrupt), run_dir(out2):
        (out2 / "model.zip").write_bytes(b"trained")
        raise KeyboardInterrupt
    assert (out2 / "model.zip").is_file() and not (out2 / ".claim").exists()

"""rl-zoo3 trains on the namespaced Gymnasium id with the shipped hyperparameter file."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.slow, pytest.mark.train]

CONF = Path(__file__).resolve().parents[1] / "training" / "configs" / "rl_zoo3_ppo.yml"


def test_rl_zoo3_trains_on_the_namespaced_id(tmp_path):
    pytest.importorskip("rl_zoo3")
    command = [sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo"]
    command += ["--env", "usv_envs/USVPathFollowing-v0", "--gym-packages", "usv_envs"]
    command += ["--conf-file", str(CONF), "-n", "1024", "--log-folder", str(tmp_path)]
    command += ["--eval-freq", "-1", "-params", "n_envs:1", "n_steps:64", "batch_size:64"]
    proc = subprocess.run(command, capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    run = tmp_path / "ppo" / "usv_envs-USVPathFollowing-v0_1"
    assert (run / "usv_envs-USVPathFollowing-v0.zip").is_file()
    assert (run / "usv_envs-USVPathFollowing-v0" / "vecnormalize.pkl").is_file()

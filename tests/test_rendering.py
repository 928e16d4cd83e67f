"""Rendering is headless-safe and produces frames Gymnasium's RecordVideo can write."""

import gymnasium
import numpy as np
import pytest

from usv_envs import formation_v0


def test_rgb_array_frames():
    env = formation_v0.parallel_env(render_mode="rgb_array", scenario="random")
    env.reset(seed=0)
    for _ in range(3):
        env.step({a: np.zeros(2) for a in env.agents})
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.shape[0] > 100 and frame.shape[1] > 100
    assert frame.std() > 5  # something is drawn
    env.close()


def test_no_render_mode_renders_nothing():
    env = formation_v0.parallel_env()
    env.reset(seed=0)
    assert env.render() is None


def test_human_mode_is_headless_safe():
    env = formation_v0.parallel_env(render_mode="human", n_vessels=2)
    env.reset(seed=0)
    env.step({a: np.zeros(2) for a in env.agents})
    assert env.render() is None
    env.close()


def test_record_video(tmp_path):
    pytest.importorskip("moviepy")
    from gymnasium.wrappers import RecordVideo

    env = gymnasium.make("USVFormation-v0", render_mode="rgb_array", max_cycles=12)
    env = RecordVideo(env, str(tmp_path), episode_trigger=lambda e: True, disable_logger=True)
    env.reset(seed=0)
    done = False
    while not done:
        _, _, term, trunc, _ = env.step(env.action_space.sample() * 0)
        done = term or trunc
    env.close()
    videos = list(tmp_path.glob("*.mp4"))
    assert videos and videos[0].stat().st_size > 1000

"""The batched TorchRL env: specs, equivalence with the parallel env, partial resets."""

import importlib
import sys

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("torchrl", reason='needs the torchrl extra: pip install -e ".[torchrl]"')

from torchrl.envs.utils import check_env_specs  # noqa: E402

from usv_envs import formation_v0  # noqa: E402
from usv_envs.envs.torchrl_env import FormationTorchRLEnv  # noqa: E402


def test_specs_pass_torchrl_checker():
    env = FormationTorchRLEnv(3, n_vessels=2, max_cycles=4)
    check_env_specs(env, seed=0)
    td = env.reset()
    assert td["agents", "observation"].shape == (3, 2, env.vector_env.obs_dim)
    assert td["state"].shape == (3, 2 * env.vector_env.obs_dim + 1)
    assert env.full_action_spec["agents", "action"].shape == (3, 2, 2)


def test_rollout_follows_the_parallel_env_across_episode_ends():
    kwargs = {"scenario": "random", "max_cycles": 5, "corridor": 15.0}
    env = FormationTorchRLEnv(2, **kwargs)
    env.set_seed(11)
    steps = env.rollout(13, break_when_any_done=False)
    for i in range(2):
        par = formation_v0.parallel_env(**kwargs)
        obs, _ = par.reset(seed=11 + i)
        for t in range(13):
            np.testing.assert_array_equal(
                steps["agents", "observation"][i, t].numpy(), np.stack(list(obs.values()))
            )
            state = steps["state"][i, t].numpy()
            np.testing.assert_allclose(state, par.state(), rtol=0, atol=1e-7)
            action = steps["agents", "action"][i, t].numpy()
            obs, rewards, terms, truncs, _ = par.step(
                {a: action[k] for k, a in enumerate(par.possible_agents)}
            )
            nxt = steps["next"][i, t]
            np.testing.assert_array_equal(
                nxt["agents", "observation"].numpy(), np.stack(list(obs.values()))
            )
            np.testing.assert_allclose(
                nxt["agents", "reward"].numpy()[:, 0], list(rewards.values()), rtol=1e-6
            )
            assert bool(nxt["terminated"]) == any(terms.values())
            assert bool(nxt["truncated"]) == any(truncs.values())
            if not par.agents:
                obs, _ = par.reset()


def test_the_weather_reaches_the_torchrl_env():
    weather = {"sea_state": 4, "wind_speed": 10.0, "randomize": {"current_speed": (0.0, 1.0)},
               "observe_weather": True}  # fmt: skip
    env = FormationTorchRLEnv(2, max_cycles=4, **weather)
    check_env_specs(env, seed=0)
    env.set_seed(3)
    steps = env.rollout(3, break_when_any_done=False)
    par = formation_v0.parallel_env(max_cycles=4, **weather)
    obs, _ = par.reset(seed=4)  # sub-env 1
    np.testing.assert_array_equal(
        steps["agents", "observation"][1, 0].numpy(), np.stack(list(obs.values()))
    )


def test_partial_reset_of_a_running_sub_env():
    env = FormationTorchRLEnv(2, scenario="random", max_cycles=100)
    env.set_seed(0)
    td = env.reset()
    td["agents", "action"] = torch.zeros(2, 3, 2)
    td = env.step(td)
    moved = td["next", "agents", "observation"].clone()
    reset = env.reset(td["next"].clone().set("_reset", torch.tensor([[True], [False]])))
    first = FormationTorchRLEnv(2, scenario="random", max_cycles=100)
    first.set_seed(0)
    start = first.reset()["agents", "observation"]
    # sub-env 0 restarted (its generator carried on: not the first start), 1 kept moving
    assert not torch.equal(reset["agents", "observation"][0], moved[0])
    assert not torch.equal(reset["agents", "observation"][0], start[0])
    assert torch.equal(reset["agents", "observation"][1], moved[1])
    assert reset["state"][0, -1] == 0.0 and reset["state"][1, -1] > 0.0


def test_a_reset_restarts_a_sub_env_stepped_past_its_autoreset():
    """A sub-env that ended (and restarted, in the vector env) and was then stepped on
    without a reset is mid-episode: a reset() restarts it, and its next episode lasts
    max_cycles steps, as a fresh env's does."""
    env = FormationTorchRLEnv(1, scenario="random", max_cycles=3)
    env.set_seed(0)
    td = env.reset()
    action = td.clone().set(("agents", "action"), torch.zeros(1, 3, 2))
    for _ in range(3):  # the third step truncates; the vector env restarts the sub-env
        td = env.step(action)
    assert td["next", "truncated"].all()
    td = env.step(action)  # stepped on without a reset: one step into the next episode
    assert not td["next", "done"].any()
    env.reset()
    assert env.vector_env._cycles[0] == 0
    for step in range(3):
        td = env.step(action)
        assert td["next", "truncated"].all() == (step == 2), step


def test_missing_torchrl_is_one_clear_import_error(monkeypatch):
    for name in ("torchrl", "torchrl.data", "torchrl.envs"):
        monkeypatch.setitem(sys.modules, name, None)  # as if not installed
    monkeypatch.delitem(sys.modules, "usv_envs.envs.torchrl_env")
    with pytest.raises(ImportError, match=r"usv-envs\[torchrl\]"):
        importlib.import_module("usv_envs.envs.torchrl_env")


def test_throughput_benchmark_runs():
    from benchmarks.bench_frameworks import bench_torchrl

    result = bench_torchrl(4, blocks=1, calls=2)
    assert result["torchrl_env_vessel_steps_per_s"] > 0 and result["ratio"] > 0


def test_torchrl_wrappers_read_the_envs_and_their_infos():
    from torchrl.envs import GymEnv, PettingZooWrapper
    from torchrl.envs.libs.gym import default_info_dict_reader

    gym_env = GymEnv("usv_envs/USVPathFollowing-v0")
    gym_env = gym_env.set_info_dict_reader(default_info_dict_reader())  # every key, its dtype
    check_env_specs(gym_env, seed=0)
    rollout = gym_env.rollout(3)
    assert rollout["next", "tau"].shape == (3, 2)
    assert rollout["next", "termination_reason"].dtype == torch.int64
    wrapped = PettingZooWrapper(env=formation_v0.parallel_env(), use_mask=False, return_state=True)
    check_env_specs(wrapped, seed=0)

"""FormationVectorEnv as a gymnasium.vector.VectorEnv, and the one-vessel-per-sub-env
adapter that Gymnasium's per-sub-env wrappers need."""

import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from gymnasium.wrappers.vector import ClipAction, NormalizeReward, RecordEpisodeStatistics

from usv_envs import AgentVectorEnv, FormationVectorEnv


def test_formation_vector_env_is_a_gymnasium_vector_env():
    env = FormationVectorEnv(3, n_vessels=2)
    assert isinstance(env, VectorEnv)
    assert env.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
    assert env.single_observation_space.shape == (2, env.obs_dim)
    assert env.single_action_space.shape == (2, 2)
    assert env.observation_space == batch_space(env.single_observation_space, 3)
    assert env.action_space == batch_space(env.single_action_space, 3)
    obs, _ = env.reset(seed=4)
    assert env.np_random_seed == 4
    assert obs in env.observation_space
    clipped = ClipAction(env)
    obs, *_ = clipped.step(np.full((3, 2, 2), 5.0))  # clipped to 1 before the env sees it
    assert obs.shape == (3, 2, env.obs_dim)


def test_agent_vector_env_is_the_formation_env_one_row_per_vessel():
    kwargs = {"scenario": "random", "max_cycles": 7, "corridor": 15.0}
    agents, formations = AgentVectorEnv(2, **kwargs), FormationVectorEnv(2, **kwargs)
    assert agents.num_envs == 6 and agents.single_action_space.shape == (2,)
    obs_a, info_a = agents.reset(seed=9)
    obs_f, info_f = formations.reset(seed=9)
    np.testing.assert_array_equal(obs_a, obs_f.reshape(6, -1))
    np.testing.assert_array_equal(info_a["time"], np.repeat(info_f["time"], 3))
    actions = np.random.default_rng(0).uniform(-1, 1, (20, 2, 3, 2))
    ended = 0
    for a in actions:
        out_a = agents.step(a.reshape(6, 2))
        out_f = formations.step(a)
        np.testing.assert_array_equal(out_a[0], out_f[0].reshape(6, -1))
        np.testing.assert_array_equal(out_a[1], out_f[1].reshape(6))
        np.testing.assert_array_equal(out_a[2], np.repeat(out_f[2], 3))
        np.testing.assert_array_equal(out_a[3], np.repeat(out_f[3], 3))
        info = out_a[4]
        assert info["_time"].shape == (6,)
        if "final_obs" in info:
            ended += 1
            np.testing.assert_array_equal(info["_final_obs"], np.repeat(out_f[4]["_final_obs"], 3))
            for k, row in enumerate(info["final_obs"]):
                formation = out_f[4]["final_obs"][k // 3]
                assert (row is None) == (formation is None)
                if row is not None:
                    np.testing.assert_array_equal(row, formation[k % 3])
            assert info["final_info"]["termination_reason"].shape == (6,)
    assert ended >= 2  # truncation at 7 steps, twice in 20


def test_gymnasium_vector_wrappers_run_on_the_adapter():
    env = RecordEpisodeStatistics(NormalizeReward(AgentVectorEnv(2, max_cycles=5)))
    env.reset(seed=0)
    returns = np.zeros(6)
    for _ in range(5):
        _, rewards, _, _, info = env.step(env.action_space.sample())
        returns += rewards
    assert info["_episode"].all()
    np.testing.assert_array_equal(info["episode"]["l"], 5)
    np.testing.assert_allclose(info["episode"]["r"], returns, rtol=1e-5)


def test_agent_vector_env_refuses_a_formation_shaped_action():
    env = AgentVectorEnv(2)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(6, 2\)"):
        env.step(np.zeros((2, 3, 2)))


def _same_infos(ours: dict, theirs: dict, where: str = "infos") -> None:
    assert ours.keys() == theirs.keys(), (where, sorted(ours.keys() ^ theirs.keys()))
    for key, value in theirs.items():
        mine = ours[key]
        if isinstance(value, dict):
            _same_infos(mine, value, f"{where}[{key!r}]")
        elif value.dtype == np.dtype(object):  # final_obs: arrays and None
            for u, v in zip(mine, value, strict=True):
                assert (u is None) == (v is None), (where, key)
                if v is not None:
                    np.testing.assert_array_equal(u, v, err_msg=f"{where}[{key!r}]")
        else:
            assert mine.dtype == value.dtype, (where, key, mine.dtype, value.dtype)
            np.testing.assert_array_equal(mine, value, err_msg=f"{where}[{key!r}]")


@pytest.mark.parametrize("diagnostics", [True, False])
def test_same_step_autoreset_is_gymnasiums(diagnostics):
    """The vector envs autoreset as Gymnasium's own SyncVectorEnv does in same-step mode over
    the single-vessel Gymnasium env: the same observations, rewards, flags and infos (reset
    infos at the top level on the reset step, final_obs and final_info with their masks)."""
    from gymnasium.vector import AutoresetMode, SyncVectorEnv

    from usv_envs import USVPathFollowingEnv

    kwargs = {"scenario": "random", "max_cycles": 6, "corridor": 12.0, "diagnostics": diagnostics}
    ours = AgentVectorEnv(3, n_vessels=1, **kwargs)
    theirs = SyncVectorEnv(
        [lambda: USVPathFollowingEnv(**kwargs)] * 3, autoreset_mode=AutoresetMode.SAME_STEP
    )
    obs_a, info_a = ours.reset(seed=11)
    obs_b, info_b = theirs.reset(seed=11)
    np.testing.assert_array_equal(obs_a, obs_b)
    _same_infos(info_a, info_b)
    actions = np.random.default_rng(2).uniform(-1, 1, (20, 3, 2))
    ended = 0
    for a in actions:
        out_a, out_b = ours.step(a), theirs.step(a)
        for x, y in zip(out_a[:4], out_b[:4], strict=True):
            np.testing.assert_array_equal(x, y)
        _same_infos(out_a[4], out_b[4])
        ended += int("final_obs" in out_b[4])
    assert ended >= 3  # truncations every 6 steps, and early terminations

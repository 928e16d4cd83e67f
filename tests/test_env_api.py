"""Upstream API checkers over the formation env and the registered Gymnasium ids."""

import warnings

import gymnasium
import numpy as np
import pytest
from pettingzoo.test import api_test, max_cycles_test, parallel_api_test, parallel_seed_test

import usv_envs
from usv_envs import formation_v0

COMBOS = [
    (mode, scenario, n)
    for mode in ("full", "residual")
    for scenario in ("paper", "random")
    for n in (1, 3, 6)
]


def _kwargs(mode, scenario, n):
    return {"action_mode": mode, "scenario": scenario, "n_vessels": n}


@pytest.mark.parametrize(("mode", "scenario", "n"), COMBOS)
def test_parallel_api(mode, scenario, n):
    parallel_api_test(formation_v0.parallel_env(**_kwargs(mode, scenario, n)), num_cycles=300)


@pytest.mark.parametrize(("mode", "scenario", "n"), COMBOS)
def test_parallel_seed(mode, scenario, n):
    parallel_seed_test(
        lambda: formation_v0.parallel_env(**_kwargs(mode, scenario, n)), num_cycles=100
    )


@pytest.mark.parametrize(("mode", "scenario", "n"), COMBOS)
def test_aec_api(mode, scenario, n):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        api_test(formation_v0.env(**_kwargs(mode, scenario, n)), num_cycles=100)


def test_max_cycles():
    max_cycles_test(formation_v0)


def test_module_surface():
    assert formation_v0.raw_env is usv_envs.FormationParallelEnv
    env = formation_v0.parallel_env()
    assert env.metadata["name"] == "usv_formation_v0"
    assert env.possible_agents == ["usv_0", "usv_1", "usv_2"]
    assert env.observation_space("usv_1") is env.observation_space("usv_1")
    assert env.action_space("usv_0").dtype == np.float32
    obs, _ = env.reset(seed=0)
    assert env.state().shape == env.state_space.shape
    assert env.state_space.contains(env.state())
    assert len(env.observation_names) == env.observation_space("usv_0").shape[0]
    assert all(env.observation_space(a).contains(o) for a, o in obs.items())


@pytest.mark.parametrize("env_id", sorted(usv_envs.ENV_IDS))
@pytest.mark.parametrize("mode", ["full", "residual"])
@pytest.mark.parametrize("scenario", ["paper", "random"])
def test_gymnasium_check_env(env_id, mode, scenario):
    from gymnasium.utils.env_checker import check_env

    env = gymnasium.make(f"usv_envs:{env_id}", action_mode=mode, scenario=scenario)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(env.unwrapped, skip_render_check=True)


@pytest.mark.parametrize(
    ("env_id", "n"),
    [
        ("USVPathFollowing-v0", None),
        ("USVFormation-v0", 1),
        ("USVFormation-v0", 3),
        ("USVFormation-v0", 6),
    ],
)
@pytest.mark.parametrize("mode", ["full", "residual"])
@pytest.mark.train
def test_sb3_check_env(env_id, n, mode):
    from stable_baselines3.common.env_checker import check_env

    kwargs = {"action_mode": mode, "scenario": "random"}
    if n is not None:
        kwargs["n_vessels"] = n
    env = gymnasium.make(env_id, **kwargs)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(env.unwrapped, warn=False)


def test_registration_is_idempotent():
    from usv_envs.registration import register_envs

    register_envs()
    register_envs()
    env = gymnasium.make("USVPathFollowing-v0", scenario="random")
    obs, info = env.reset(seed=3)
    assert env.observation_space.contains(obs)
    assert "cross_track_error" in info


def test_path_following_fixes_n_vessels():
    with pytest.raises(ValueError, match="n_vessels is fixed"):
        gymnasium.make("USVPathFollowing-v0", n_vessels=3)


@pytest.mark.parametrize("mode", ["full", "residual"])
def test_diagnostics_off_passes_the_checkers(mode):
    from gymnasium.utils.env_checker import check_env

    kwargs = {"action_mode": mode, "scenario": "random", "diagnostics": False}
    parallel_api_test(formation_v0.parallel_env(**kwargs), num_cycles=100)
    for env_id in sorted(usv_envs.ENV_IDS):
        env = gymnasium.make(f"usv_envs:{env_id}", **kwargs)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            check_env(env.unwrapped, skip_render_check=True)
        _, info = env.reset(seed=0)
        assert "termination_reason" in info

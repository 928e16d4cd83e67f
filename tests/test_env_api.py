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


@pytest.mark.parametrize("name", sorted(usv_envs.ENV_IDS))
def test_namespaced_ids_declare_their_episode_limit(name):
    for env_id in (f"usv_envs/{name}", name):
        spec = gymnasium.spec(env_id)
        assert spec.max_episode_steps == usv_envs.registration.MAX_EPISODE_STEPS
    env = gymnasium.make(f"usv_envs/{name}", scenario="random", max_cycles=7)
    env.reset(seed=0)
    steps, truncated = 0, False
    while not truncated:
        *_, truncated, _ = env.step(env.action_space.sample())
        steps += 1
    assert steps == 7  # the env's own limit comes first
    module_form = gymnasium.make(f"usv_envs:{name}")
    assert module_form.spec.max_episode_steps == usv_envs.registration.MAX_EPISODE_STEPS


def test_every_agent_has_its_own_space_objects():
    env = formation_v0.parallel_env()
    a0, a1 = env.action_space("usv_0"), env.action_space("usv_1")
    assert a0 is env.action_space("usv_0") and a0 is not a1
    assert env.observation_space("usv_0") is not env.observation_space("usv_1")
    a1.seed(5)
    before = a1.sample()
    a0.seed(1)  # reseeding usv_0's space leaves usv_1's stream alone
    a1.seed(5)
    np.testing.assert_array_equal(a1.sample(), before)


@pytest.mark.parametrize(("mode", "fps"), [("residual", 4), ("full", 10)])
def test_render_fps_is_the_agent_rate(mode, fps):
    assert formation_v0.parallel_env(action_mode=mode).metadata["render_fps"] == fps
    env = gymnasium.make("usv_envs/USVFormation-v0", action_mode=mode)
    assert env.metadata["render_fps"] == fps
    assert formation_v0.parallel_env(action_mode=mode, decimation=1).metadata["render_fps"] == 20


@pytest.mark.parametrize("diagnostics", [True, False])
def test_infos_have_the_same_keys_after_reset_and_step(diagnostics):
    env = formation_v0.parallel_env(scenario="random", diagnostics=diagnostics)
    _, reset_infos = env.reset(seed=0)
    _, _, _, _, step_infos = env.step({a: np.zeros(2) for a in env.agents})
    for agent in env.possible_agents:
        assert reset_infos[agent].keys() == step_infos[agent].keys()
    if diagnostics:
        assert all(reset_infos["usv_0"][f"reward_{t}"] == 0.0 for t in ("formation", "team"))
    venv = usv_envs.FormationVectorEnv(2, scenario="random", diagnostics=diagnostics)
    _, reset_vinfos = venv.reset(seed=0)
    *_, step_vinfos = venv.step(np.zeros((2, 3, 2)))
    assert reset_vinfos.keys() == step_vinfos.keys()
    for env_id in sorted(usv_envs.ENV_IDS):
        genv = gymnasium.make(f"usv_envs/{env_id}", diagnostics=diagnostics)
        _, reset_info = genv.reset(seed=0)
        *_, step_info = genv.step(genv.action_space.sample())
        assert reset_info.keys() == step_info.keys(), env_id

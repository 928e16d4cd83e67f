"""Constructor arguments are validated at construction."""

import numpy as np
import pytest

from usv_envs import formation_v0
from usv_envs.envs import ConfigError, EnvConfig


def test_unknown_key_lists_the_valid_ones():
    with pytest.raises(TypeError, match="unknown argument") as err:
        formation_v0.parallel_env(n_vesels=3)
    assert "n_vessels" in str(err.value) and "action_mode" in str(err.value)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"n_vessels": 0}, "n_vessels=0: must be >= 1"),
        ({"n_vessels": 2.5}, "must be an integer"),
        ({"scenario": "storm"}, "scenario='storm': must be one of"),
        ({"action_mode": "torque"}, "action_mode"),
        ({"sea_state": "rough"}, "sea_state"),
        ({"dt": 0.0}, "dt=0.0: must be > 0"),
        ({"dt": float("nan")}, "must be finite"),
        ({"dt": 2.0}, "too coarse"),
        ({"max_thrust": -1.0}, "max_thrust"),
        ({"corridor": 0.0}, "corridor"),
        ({"decimation": 0}, "decimation"),
        ({"max_cycles": 0}, "max_cycles"),
        ({"residual_scale": -0.1}, "residual_scale"),
        ({"formation": [(0, 0), (0, 50)]}, "needs 3 offsets"),
        ({"formation": [(0, 0), (0, 50), "x"]}, "formation"),
        ({"path": "zigzag"}, "path='zigzag'"),
        ({"path": 5}, "path=5"),
        ({"random_radius": (400, 100)}, "random_radius"),
        ({"render_mode": "ascii"}, "render_mode"),
        ({"observer": "yes"}, "observer"),
        ({"diagnostics": 0}, "diagnostics=0: must be a bool"),
        ({"lookahead": ()}, "lookahead"),
        ({"sea_scale": -1}, "sea_scale"),
        ({"w_formation": "high"}, "w_formation"),
    ],
)
def test_bad_values_say_which_and_why(kwargs, message):
    with pytest.raises(ValueError, match=message):
        formation_v0.parallel_env(**kwargs)


def test_path_frame_formation_wider_than_the_turns_is_rejected():
    with pytest.raises(ValueError, match="wider than the tightest turn"):
        formation_v0.parallel_env(offset_frame="path", formation=[(0, 0), (0, 250), (0, -250)])


def test_config_error_is_both_value_and_type_error():
    assert issubclass(ConfigError, ValueError) and issubclass(ConfigError, TypeError)


def test_defaults_follow_the_spec():
    cfg = EnvConfig.from_kwargs({})
    assert cfg.steps_per_action == 5 and cfg.agent_period == pytest.approx(0.25)
    assert EnvConfig.from_kwargs({"action_mode": "full"}).steps_per_action == 2
    assert cfg.cycles == 2000  # 500 s
    assert cfg.frame == "earth"
    assert EnvConfig.from_kwargs({"scenario": "random"}).frame == "path"


@pytest.mark.parametrize("n", [1, 2, 3, 6, 12])
def test_every_n_has_a_working_default_formation(n):
    for scenario in ("paper", "random"):
        env = formation_v0.parallel_env(n_vessels=n, scenario=scenario)
        obs, _ = env.reset(seed=0)
        assert len(obs) == n
        offsets = env.sim.state.offsets[0]
        assert len({tuple(o) for o in offsets}) == n  # distinct structure points


def test_each_reward_term_has_its_weight_argument():
    from usv_envs import EnvConfig
    from usv_envs.terms.features import REWARD_TERMS, WEIGHT_KEYS

    expected = ["termination_penalty" if t == "termination" else f"w_{t}" for t in REWARD_TERMS]
    assert list(WEIGHT_KEYS) == expected
    assert set(WEIGHT_KEYS) <= set(EnvConfig.keys())


def test_random_scenario_options_are_the_random_arguments():
    """RandomScenario(legs=...) and the flat random_* arguments are one declaration: the same
    option gives the same episodes, and a bad option is refused either way."""
    from usv_envs import ConfigError, RandomScenario, formation_v0
    from usv_envs.scenarios.random import RANDOM_OPTIONS

    flat = formation_v0.parallel_env(scenario="random", random_legs=(2, 2), random_speed=(5, 6))
    task = formation_v0.parallel_env(scenario=RandomScenario(legs=(2, 2), speed=(5, 6)))
    o1, _ = flat.reset(seed=3)
    o2, _ = task.reset(seed=3)
    for agent in flat.agents:
        np.testing.assert_array_equal(o1[agent], o2[agent])
    assert flat.sim.paths[0].n_segments == task.sim.paths[0].n_segments == 3
    names = [f"random_{name}" for name, _, _ in RANDOM_OPTIONS]
    assert [k for k in EnvConfig.keys() if k.startswith("random_")] == names
    with pytest.raises(ConfigError, match=r"RandomScenario turn=\(0, 180\)"):
        RandomScenario(turn=(0, 180))
    with pytest.raises(ConfigError, match="random_turn="):
        formation_v0.parallel_env(scenario="random", random_turn=(0, 180))
    with pytest.raises(ConfigError, match=r"pass RandomScenario\(radius=...\)"):
        formation_v0.parallel_env(scenario=RandomScenario(), random_radius=(200, 300))

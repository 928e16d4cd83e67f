"""Bad input is refused with one error type and changes nothing; outputs belong to the caller."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from usv_envs import ConfigError, FormationVectorEnv, formation_v0

BAD_CONFIGS = [
    ({"path": [(0, 0), (0, 0), (500, 0)]}, "path", "consecutive waypoints must differ"),
    ({"path": [(0, 0), (500, 0), (0, 1)]}, "path", "turns back on itself"),
    ({"path": [(0, 0), (np.nan, 0)]}, "path", "finite"),
    ({"path": [(0, 0, 0), (500, 0, 0)]}, "path", "shape"),
    ({"path": None}, "path", "must be one of"),
    ({"path": [(0, 0), (1e8, 0)]}, "path", "path length must be <="),
    ({"path": "zigzag"}, "path", "must be one of"),
    ({"formation": [(0, 0), (0, 300), (0, -300)], "offset_frame": "path"}, "formation", "wider"),
    ({"formation": "abc"}, "formation", "offsets"),
    ({"lookahead": "123"}, "lookahead", "sequence of numbers"),
    ({"lookahead": [0.0, np.inf]}, "lookahead", "finite"),
    ({"dt": 1e-200}, "dt", ">= 0.0001"),
    ({"dt": "0.05"}, "dt", "must be a number"),
    ({"decimation": 10**8}, "decimation", "<= 10000"),
    ({"decimation": 2.0}, "decimation", "integer"),
    ({"w_formation": 1e308}, "w_formation", "reward stays finite"),
    ({"termination_penalty": np.inf}, "termination_penalty", "finite"),
    ({"random_position_spread": 1e9}, "random_position_spread", "<= 10000"),
    ({"random_leg_length": (300.0, 1e9)}, "random_leg_length", "<="),
    ({"random_legs": "35"}, "random_legs", "sequence of numbers"),
    ({"random_legs": (3, 10**6)}, "random_legs", "<= 100"),
    ({"residual_scale": np.array([0.2, 0.1, 0.3])}, "residual_scale", "pair"),
    ({"n_vessels": 10**6}, "n_vessels", "<= 256"),
    ({"n_vessels": True}, "n_vessels", "integer"),
    ({"residual_scale": "0.2"}, "residual_scale", "sequence of numbers"),
    ({"observer": 1}, "observer", "bool"),
    ({"scenario": ["paper"]}, "scenario", "must be one of"),
]


@pytest.mark.parametrize(("kwargs", "name", "message"), BAD_CONFIGS)
def test_bad_constructor_values_are_config_errors_naming_the_argument(kwargs, name, message):
    for make in (formation_v0.parallel_env, lambda **kw: FormationVectorEnv(2, **kw)):
        with pytest.raises(ConfigError, match=message) as err:
            make(**kwargs)
        assert str(err.value).startswith(name), str(err.value)


def test_unknown_keyword_reads_like_pythons():
    with pytest.raises(ConfigError, match="got an unexpected keyword argument 'frameskip'"):
        formation_v0.parallel_env(frameskip=4)
    with pytest.raises(TypeError):  # what callers such as TorchRL's GymEnv catch
        formation_v0.parallel_env(frameskip=4)


def test_error_messages_never_repr_a_huge_value():
    with pytest.raises(ConfigError) as err:
        formation_v0.parallel_env(lookahead="x" * 10**6)
    assert len(str(err.value)) < 300


def test_numpy_scalars_are_accepted_like_python_numbers():
    plain = formation_v0.parallel_env(n_vessels=3, dt=0.05, observer=True, corridor=250.0)
    numpy = formation_v0.parallel_env(
        n_vessels=np.int64(3), dt=np.float64(0.05), observer=np.bool_(True),
        corridor=np.float32(250.0),
    )  # fmt: skip
    assert numpy.cfg == plain.cfg
    pair = formation_v0.parallel_env(residual_scale=np.array([0.5, 0.25]))
    assert pair.cfg.residual_scales == (0.5, 0.25) and pair.cfg.residual_scale == (0.5, 0.25)
    offsets = np.array([[0.0, 0.0], [0.0, 30.0], [0.0, -30.0]])
    assert formation_v0.parallel_env(formation=offsets).cfg.formation == tuple(map(tuple, offsets))
    vector = FormationVectorEnv(np.int64(2), n_vessels=np.int32(2), max_cycles=np.int64(5))
    assert vector.cfg.n_vessels == 2 and vector.max_cycles == 5


@pytest.mark.parametrize("scenario", ["paper", "random"])
def test_default_formation_runs_for_every_n(scenario):
    for n in range(1, 25):
        env = formation_v0.parallel_env(n_vessels=n, scenario=scenario)
        env.reset(seed=n)
        zero = {a: np.zeros(2) for a in env.agents}
        for _ in range(100):
            _, _, terminations, _, infos = env.step(zero)
            assert not any(terminations.values()), (n, infos["usv_0"]["termination_reason"])


def test_rewards_stay_finite_at_the_largest_accepted_weights():
    weights = {f"w_{t}": 1e6 for t in ("cross_track", "along_track", "formation", "speed")}
    env = formation_v0.parallel_env(scenario="random", **weights, termination_penalty=1e6)
    env.reset(seed=0)
    for _ in range(20):
        _, rewards, *_ = env.step({a: np.ones(2) for a in env.agents})
        assert all(np.isfinite(r) for r in rewards.values())


def test_returned_observations_and_state_do_not_alias():
    env = formation_v0.parallel_env(scenario="random")
    obs, _ = env.reset(seed=0)
    state = env.state()
    obs["usv_0"][:] = 9.0
    np.testing.assert_array_equal(env.state(), state)
    obs, *_ = env.step({a: np.zeros(2) for a in env.agents})
    kept = {a: o.copy() for a, o in obs.items()}
    state = env.state()
    for o in obs.values():
        o[:] = -9.0
    np.testing.assert_array_equal(env.state(), state)
    env.step({a: np.zeros(2) for a in env.agents})
    for a in obs:  # a later step does not write into what an earlier one returned
        assert not np.array_equal(kept[a], np.full_like(kept[a], -9.0))
    venv = FormationVectorEnv(2, scenario="random")
    vobs, vinfo = venv.reset(seed=0)
    vobs2, _, _, _, vinfo2 = venv.step(np.zeros((2, 3, 2)))
    assert not np.shares_memory(vobs, vobs2)
    assert not np.shares_memory(vinfo["cross_track_error"], vinfo2["cross_track_error"])


# ---------------------------------------------------------------------------- refused calls
def _parallel():
    env = formation_v0.parallel_env(scenario="random")
    env.reset(seed=3)
    return env


def _vector():
    venv = FormationVectorEnv(3, scenario="random")
    venv.reset(seed=3)
    return venv


GOOD = {
    "parallel": lambda env: env.step({a: np.full(2, 0.3) for a in env.possible_agents}),
    "vector": lambda env: env.step(np.full((3, 3, 2), 0.3)),
}
REFUSED = {
    "parallel": [
        lambda env: env.step({"usv_0": np.zeros(2)}),
        lambda env: env.step({a: "0.1" for a in env.possible_agents}),
        lambda env: env.step({a: np.full(2, np.nan) for a in env.possible_agents}),
        lambda env: env.reset(seed=-1),
        lambda env: env.reset(seed="123"),
        lambda env: env.reset(seed=1.5),
    ],
    "vector": [
        lambda env: env.step(np.zeros((3, 3, 3))),
        lambda env: env.step(np.zeros((3, 3, 2), complex)),
        lambda env: env.step(np.full((3, 3, 2), np.inf)),
        lambda env: env.reset(seed=[123, 5, -1]),
        lambda env: env.reset(seed="123"),
        lambda env: env.reset(seed=[1, 2]),
        lambda env: env.reset(seed=True),
    ],
}


def _outputs(result):
    """Everything a step returns, as comparable arrays."""
    obs, rewards, terminations, truncations, infos = result
    if isinstance(obs, dict):
        return [np.stack(list(obs.values())), np.array(list(rewards.values()))]
    return [obs, rewards, terminations, truncations, infos["cross_track_error"]]


@pytest.mark.parametrize("kind", ["parallel", "vector"])
def test_a_refused_call_then_valid_calls_equals_the_valid_calls_alone(kind):
    make = _parallel if kind == "parallel" else _vector
    for refused in REFUSED[kind]:
        env = make()
        twin = pickle.loads(pickle.dumps(env))
        with pytest.raises(ValueError):
            refused(env)
        for _ in range(3):
            for x, y in zip(_outputs(GOOD[kind](env)), _outputs(GOOD[kind](twin)), strict=True):
                np.testing.assert_array_equal(x, y)

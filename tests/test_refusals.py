"""A call that user code makes fail changes nothing: a custom term that raises (or returns
what the env refuses) in a step or a reset, and a scenario hook that raises at a vector
env's autoreset, leave the simulation, the counters and the generators as they were, so the
next calls give the numbers of an env that never saw the failed one."""

from __future__ import annotations

import numpy as np
import pytest

import usv_envs
from usv_envs import RandomScenario, RewardTerm, formation_v0

FAIL = {"now": False, "value": None}
N_VESSELS = 3


def _flaky(ctx):
    """Yaw rate cost; raises, or returns FAIL["value"], while FAIL["now"] is set."""
    if FAIL["now"]:
        if FAIL["value"] is None:
            raise RuntimeError("the term failed")
        return np.full(ctx.sim.state.nu.shape[:2], FAIL["value"])
    return -np.abs(ctx.sim.state.nu[..., 2])


@pytest.fixture(autouse=True)
def _reset_flag():
    FAIL.update(now=False, value=None)
    yield
    FAIL.update(now=False, value=None)


TERMS = {"reward_terms": [RewardTerm("flaky", _flaky)]}
ACTION = {f"usv_{i}": np.full(2, 0.1) for i in range(3)}


def _steps(env, n):
    return [env.step(ACTION) for _ in range(n)]


def _same(a, b):
    for x, y in zip(a, b, strict=True):
        if isinstance(x, dict):
            assert x.keys() == y.keys()
            for k in x:
                _same([x[k]], [y[k]])
        else:
            np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("value", [None, np.nan, np.inf])
def test_a_custom_term_that_fails_in_a_step_changes_nothing(value):
    env = formation_v0.parallel_env(max_cycles=4, **TERMS)
    twin = formation_v0.parallel_env(max_cycles=4, **TERMS)
    env.reset(seed=3)
    twin.reset(seed=3)
    _steps(env, 2)
    _steps(twin, 2)
    time_before = env.sim.state.time.copy()
    FAIL.update(now=True, value=value)
    with pytest.raises((RuntimeError, ValueError), match=r"failed|must be finite"):
        env.step(ACTION)
    FAIL["now"] = False
    np.testing.assert_array_equal(env.sim.state.time, time_before)
    np.testing.assert_array_equal(env.sim.state.buf, twin.sim.state.buf)
    _same(env.state(), twin.state())
    a, b = _steps(env, 2), _steps(twin, 2)
    for x, y in zip(a, b, strict=True):
        _same(x, y)
    assert not env.agents and not twin.agents  # the episode still lasts max_cycles steps


def test_a_custom_term_that_fails_at_reset_changes_nothing():
    env = formation_v0.parallel_env(**TERMS)
    env.reset(seed=1)
    _steps(env, 3)
    buf, rng, agents = env.sim.state.buf.copy(), env.np_random, list(env.agents)
    rng_state = rng.bit_generator.state
    FAIL["now"] = True
    with pytest.raises(RuntimeError, match="failed"):
        env.reset(seed=9)
    np.testing.assert_array_equal(env.sim.state.buf, buf)
    assert env.np_random is rng and rng.bit_generator.state == rng_state
    assert env.agents == agents
    FAIL["now"] = False
    env.step(ACTION)  # the episode goes on
    rng_state = rng.bit_generator.state
    FAIL["now"] = True
    with pytest.raises(RuntimeError, match="failed"):
        env.reset()  # no seed: the scenario draws from the env's generator, then the term fails
    assert env.np_random is rng and rng.bit_generator.state == rng_state
    FAIL["now"] = False


def test_a_failing_reset_of_a_vector_env_leaves_its_generators_as_they_were():
    venv = usv_envs.FormationVectorEnv(3, **TERMS)
    venv.reset(seed=2)
    states = [r.bit_generator.state for r in venv._rngs]
    FAIL["now"] = True
    with pytest.raises(RuntimeError, match="failed"):
        venv.reset()  # every sub-env draws its episode, then the custom term fails
    FAIL["now"] = False
    assert [r.bit_generator.state for r in venv._rngs] == states


class _Hook(RandomScenario):
    def conditions(self, cfg, env_index, rng):
        if FAIL["now"] and env_index == 1:
            raise RuntimeError("the hook failed")
        return super().conditions(cfg, env_index, rng)


def test_a_scenario_hook_that_fails_at_an_autoreset_changes_nothing():
    kwargs = {"scenario": _Hook(), "max_cycles": 3}
    venv = usv_envs.FormationVectorEnv(3, **kwargs)
    twin = usv_envs.FormationVectorEnv(3, **kwargs)
    venv.reset(seed=5)
    twin.reset(seed=5)
    action = np.full((3, 3, 2), 0.1)
    for env in (venv, twin):
        env.step(action)
        env.step(action)
    rng_states = [r.bit_generator.state for r in venv._rngs]
    FAIL["now"] = True
    with pytest.raises(RuntimeError, match="hook failed"):
        venv.step(action)  # the third step ends every episode: the autoreset calls the hook
    FAIL["now"] = False
    assert [r.bit_generator.state for r in venv._rngs] == rng_states
    np.testing.assert_array_equal(venv.sim.state.buf, twin.sim.state.buf)
    np.testing.assert_array_equal(venv._cycles, twin._cycles)
    for _ in range(4):
        a, b = venv.step(action), twin.step(action)
        for x, y in zip(a[:4], b[:4], strict=True):
            np.testing.assert_array_equal(x, y)
        np.testing.assert_array_equal(a[4]["time"], b[4]["time"])


def test_a_failing_custom_term_in_a_vector_step_changes_nothing():
    venv = usv_envs.FormationVectorEnv(4, **TERMS)
    twin = usv_envs.FormationVectorEnv(4, **TERMS)
    venv.reset(seed=2)
    twin.reset(seed=2)
    action = np.full((4, 3, 2), 0.1)
    FAIL.update(now=True, value=np.nan)
    with pytest.raises(ValueError, match="reward term 'flaky' returned nan for sub-env 0"):
        venv.step(action)
    FAIL["now"] = False
    a, b = venv.step(action), twin.step(action)
    for x, y in zip(a[:4], b[:4], strict=True):
        np.testing.assert_array_equal(x, y)


class _Returns(usv_envs.Scenario):
    """The default scenario, but ``method`` returns ``value``."""

    def __init__(self, method: str, value) -> None:
        self.method, self.value = method, value

    def __getattribute__(self, name):
        if name != "method" and name == object.__getattribute__(self, "method"):
            value = object.__getattribute__(self, "value")
            return lambda *args: value
        return object.__getattribute__(self, name)


BAD_AT_CONSTRUCTION = [
    ("path", "paper", "must return a Path"),
    ("max_segments", 10**9, "integer in \\[1, 10000\\]"),
    ("max_segments", 0, "integer in"),
    ("max_segments", 2.5, "integer in"),
    ("offset_frame", "sky", "must return one of"),
    ("episode_time", 0.0, "number of seconds"),
    ("episode_time", -5.0, "number of seconds"),
    ("episode_time", float("nan"), "number of seconds"),
    ("episode_time", float("inf"), "number of seconds"),
    ("episode_time", "long", "number of seconds"),
    ("tightest_radius", float("nan"), "radius > 0"),
    ("formation", [(0.0, 0.0)], "must return 3 offsets"),
    ("formation", [(0.0, float("nan"))] * 3, "finite offsets"),
    ("formation", "abreast", "must return 3 offsets"),
]


@pytest.mark.parametrize(("method", "value", "match"), BAD_AT_CONSTRUCTION)
def test_bad_scenario_outputs_at_construction_are_named(method, value, match):
    with pytest.raises(usv_envs.ConfigError, match=f"_Returns.{method} .*{match}"):
        formation_v0.parallel_env(scenario=_Returns(method, value))
    with pytest.raises(usv_envs.ConfigError, match=f"_Returns.{method} .*{match}"):
        usv_envs.FormationVectorEnv(2, scenario=_Returns(method, value))


BAD_AT_RESET = [
    ("reset_path", [(0.0, 0.0), (500.0, 0.0)], "must return a Path or None"),
    ("initial_path_parameters", np.zeros(2), "has shape \\(2,\\)"),
    ("initial_path_parameters", np.full(3, np.nan), "must be finite"),
    ("initial_path_parameters", "start", "must be None or numbers"),
]


@pytest.mark.parametrize(("method", "value", "match"), BAD_AT_RESET)
def test_bad_scenario_outputs_at_reset_are_named_and_change_nothing(method, value, match):
    venv = usv_envs.FormationVectorEnv(2, scenario=_Returns(method, value))
    buf = venv.sim.state.buf.copy()
    with pytest.raises(usv_envs.ConfigError, match=f"_Returns.{method} for sub-env 0 .*{match}"):
        venv.reset(seed=0)
    np.testing.assert_array_equal(venv.sim.state.buf, buf)


def test_a_batch_of_paths_that_cannot_fit_is_refused():
    scenario = _Returns("max_segments", 10_000)
    with pytest.raises(usv_envs.ConfigError, match="num_envs x the scenario's max_segments"):
        usv_envs.FormationVectorEnv(4096, scenario=scenario)


def test_the_vector_envs_refuse_a_render_mode_before_they_build():
    for make in (usv_envs.FormationVectorEnv, usv_envs.AgentVectorEnv):
        with pytest.raises(usv_envs.ConfigError, match="do not render"):
            make(2, render_mode="rgb_array")


class _LongPathLater(RandomScenario):
    """The random scenario, whose reset_path gives sub-env 1 a path longer than max_segments
    while FAIL["now"] is set."""

    def reset_path(self, cfg, rng):
        path = super().reset_path(cfg, rng)
        if FAIL["now"]:
            waypoints = [(100.0 * k, 50.0 * (k % 2)) for k in range(40)]
            return usv_envs.waypoint_path(waypoints, radius=10.0)
        return path


def test_a_too_long_path_at_an_autoreset_changes_nothing():
    """reset_path's path over max_segments, at the autoreset of a step: ConfigError naming
    the method and sub-env, and the step is undone (no episode runs past max_cycles)."""
    kwargs = {"scenario": _LongPathLater(), "max_cycles": 2}
    venv = usv_envs.FormationVectorEnv(2, **kwargs)
    twin = usv_envs.FormationVectorEnv(2, **kwargs)
    for env in (venv, twin):
        env.reset(seed=1)
        env.step(np.zeros((2, N_VESSELS, 2)))
    FAIL["now"] = True
    with pytest.raises(usv_envs.ConfigError, match="reset_path for sub-env 0: the path has"):
        venv.step(np.zeros((2, N_VESSELS, 2)))
    FAIL["now"] = False
    np.testing.assert_array_equal(venv.sim.state.buf, twin.sim.state.buf)
    np.testing.assert_array_equal(venv._cycles, [1, 1])
    for _ in range(3):
        a, b = venv.step(np.zeros((2, N_VESSELS, 2))), twin.step(np.zeros((2, N_VESSELS, 2)))
        for x, y in zip(a[:4], b[:4], strict=True):
            np.testing.assert_array_equal(x, y)

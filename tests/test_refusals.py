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

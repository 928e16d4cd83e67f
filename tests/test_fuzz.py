"""Fuzzing the constructor and the step: every input is either refused with ConfigError /
ValueError, changing nothing, or gives a finite step."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from usv_envs import ConfigError, formation_v0

ANY = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**12), 10**12),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=6),
    st.binary(max_size=4),
    st.lists(st.floats(-1e4, 1e4), max_size=4),
    st.tuples(st.integers(-5, 2000), st.integers(-5, 2000)),
)
PLAUSIBLE = {
    "n_vessels": st.integers(-1, 6),
    "scenario": st.sampled_from(["paper", "random", "storm"]),
    "action_mode": st.sampled_from(["full", "residual", "half"]),
    "dt": st.floats(-0.1, 2.0),
    "decimation": st.one_of(st.none(), st.integers(-1, 12)),
    "sea_scale": st.floats(-1.0, 20.0),
    "corridor": st.one_of(st.none(), st.floats(-10.0, 1e4)),
    "w_formation": st.floats(-1.0, 1e7),
    "residual_scale": st.one_of(st.floats(-1.0, 5.0), st.tuples(st.floats(0, 2), st.floats(0, 2))),
    "lookahead": st.lists(st.floats(-10.0, 500.0), max_size=4),
    "error_obs_scale": st.floats(-1.0, 100.0),
    "random_position_spread": st.floats(-1.0, 500.0),
    "random_speed": st.tuples(st.floats(-1.0, 25.0), st.floats(-1.0, 25.0)),
    "max_cycles": st.one_of(st.none(), st.integers(-1, 50)),
}
# Up to five arguments from plausible ranges (which include bad values), and sometimes one
# argument of any type at all.
KWARGS = st.builds(
    lambda plausible, odd: {**plausible, **odd},
    st.dictionaries(st.sampled_from(sorted(PLAUSIBLE)), st.none(), max_size=5).flatmap(
        lambda keys: st.fixed_dictionaries({k: PLAUSIBLE[k] for k in keys})
    ),
    st.dictionaries(st.sampled_from(sorted(PLAUSIBLE)), ANY, max_size=1),
)
ACTION = st.one_of(
    st.lists(st.floats(allow_nan=True, allow_infinity=True, width=32), min_size=0, max_size=3),
    st.text(max_size=3),
    st.none(),
    st.complex_numbers(max_magnitude=2),
    st.tuples(st.floats(-3, 3), st.floats(-3, 3)),
)


def _snapshot(env):
    state = {k: np.array(v) for k, v in env.sim.state._asdict().items()}
    return state, env._cycle, env.np_random.bit_generator.state


def _same(a, b):
    for key in a[0]:
        np.testing.assert_array_equal(a[0][key], b[0][key])
    assert a[1:] == b[1:]


@pytest.mark.parametrize("seed", [0])
@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(kwargs=KWARGS, actions=st.lists(ACTION, min_size=1, max_size=3))
def test_fuzzed_kwargs_and_actions_are_refused_cleanly_or_step_finitely(seed, kwargs, actions):
    kwargs.setdefault("max_cycles", 20)
    try:
        env = formation_v0.parallel_env(**kwargs)
    except ConfigError:
        return
    obs, _ = env.reset(seed=seed)
    assert all(np.all(np.isfinite(o)) for o in obs.values())
    for action in actions:
        if not env.agents:
            break
        step = dict.fromkeys(env.agents, np.zeros(2))
        step[env.agents[-1]] = action
        before = _snapshot(env)
        try:
            obs, rewards, *_ = env.step(step)
        except ValueError:
            _same(before, _snapshot(env))
            continue
        assert all(np.all(np.isfinite(o)) for o in obs.values())
        assert all(np.isfinite(r) for r in rewards.values())

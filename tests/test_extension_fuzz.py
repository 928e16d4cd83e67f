"""Fuzzing the extension points: whatever a scenario's reset hooks or a custom term return,
well-formed or not, a reset or step either raises a clear ConfigError / ValueError and
changes nothing, or gives finite observations and rewards."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import usv_envs
from usv_envs import ConfigError, ObservationTerm, RewardTerm

N = 3  # vessels
BIG = st.floats(allow_nan=True, allow_infinity=True)


def _arrays(shape):
    return st.lists(BIG, min_size=int(np.prod(shape)), max_size=int(np.prod(shape))).map(
        lambda v: np.array(v).reshape(shape)
    )


def _near(shape, scale):
    return st.lists(
        st.floats(-scale, scale), min_size=int(np.prod(shape)), max_size=int(np.prod(shape))
    ).map(lambda v: np.array(v).reshape(shape))


def _value(shape, scale):
    """Well-formed values (finite, plausible) and malformed ones (any float, other shapes,
    other types)."""
    return st.one_of(
        _near(shape, scale),
        _near(shape, scale),
        _arrays(shape),
        _near((2, *shape), scale),
        _near(shape[:-1] or (1,), scale),
        st.none(),
        st.text(max_size=3),
        st.floats(allow_nan=True),
    )


STARTS = st.tuples(_value((N, 3), 200.0), _value((N, 3), 10.0))
CONDITIONS = st.fixed_dictionaries(
    {}, optional={"current": _value((2,), 3.0), "effectiveness": _value((N, 2), 1.0),
                  "wind": st.just(1.0)},
)  # fmt: skip


class _Fuzzed(usv_envs.RandomScenario):
    """The random scenario, whose starts and conditions are whatever the test sets."""

    start = None
    conditions_value: dict = {}

    def initial_state(self, cfg, sim_cfg, path, rng):
        if self.start is None:
            return super().initial_state(cfg, sim_cfg, path, rng)
        return self.start

    def conditions(self, cfg, env_index, rng):
        return self.conditions_value


OUTPUT = {"observation": None, "reward": None}


def _observation(ctx):
    return OUTPUT["observation"]


def _reward(ctx):
    return OUTPUT["reward"]


SCENARIO = _Fuzzed()
VENV = usv_envs.FormationVectorEnv(
    2,
    scenario=SCENARIO,
    max_cycles=3,
    observation_terms=[ObservationTerm("fuzz", _observation, size=2)],
    reward_terms=[RewardTerm("fuzz", _reward)],
)


def _ok_terms():
    OUTPUT.update(observation=np.zeros((2, N, 2)), reward=np.zeros((2, N)))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(STARTS, CONDITIONS, _value((2, N, 2), 50.0), _value((2, N), 1e3))
def test_scenario_and_term_outputs_are_refused_unchanged_or_step_finitely(
    start, conditions, observation, reward
):
    _ok_terms()
    SCENARIO.start, SCENARIO.conditions_value = None, {}
    VENV.reset(seed=0)
    for call in ("reset", "step"):
        SCENARIO.start, SCENARIO.conditions_value = start, conditions
        OUTPUT.update(observation=observation, reward=reward)
        before = VENV.sim.state.buf.copy()
        try:
            if call == "reset":
                obs, _ = VENV.reset()
                rewards = np.zeros(1)
            else:
                obs, rewards, *_ = VENV.step(np.full((2, N, 2), 0.1))
        except (ConfigError, ValueError) as exc:
            assert str(exc)  # a message
            np.testing.assert_array_equal(VENV.sim.state.buf, before)  # nothing changed
            continue
        assert np.all(np.isfinite(obs)) and np.all(np.isfinite(rewards))

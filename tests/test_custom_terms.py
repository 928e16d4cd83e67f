"""The user's own observation entries, reward terms and termination conditions
(usv_envs.terms.custom)."""

from __future__ import annotations

import pickle

import gymnasium as gym
import numpy as np
import pytest

import usv_envs
from usv_envs import (
    TERMINATION_REASONS,
    ConfigError,
    FormationVectorEnv,
    ObservationTerm,
    RewardTerm,
    TerminationTerm,
    formation_v0,
    termination_reason,
)
from usv_envs.terms.features import REWARD_TERMS


def surge_and_sway(ctx):
    return ctx.sim.state.nu[..., :2] / 8.0  # (B, N, 2)


def huge_then_nan(ctx):
    value = np.full(ctx.sim.state.theta.shape, 100.0)
    value[:, 0] = np.nan
    return value


def yaw_cost(ctx):
    return -np.abs(ctx.sim.state.nu[..., 2])


def effort_again(ctx):
    return ctx.energy_rate + 0.0 * ctx.last_action[..., 0] + 0.0 * ctx.action_change[..., 1]


OBS = [ObservationTerm("velocity", surge_and_sway, size=2), ObservationTerm("big", huge_then_nan)]
REW = [RewardTerm("yaw", yaw_cost, weight=3.0), RewardTerm("effort_copy", effort_again, -0.5)]


def test_custom_terms_add_to_the_builtin_ones_and_change_nothing_else():
    plain = formation_v0.parallel_env(scenario="random")
    custom = formation_v0.parallel_env(scenario="random", observation_terms=OBS, reward_terms=REW)
    extra = ["velocity_0", "velocity_1", "big"]
    assert custom.observation_names == [*plain.observation_names, *extra]
    d = len(plain.observation_names)
    o1, _ = plain.reset(seed=2)
    o2, i2 = custom.reset(seed=2)
    np.testing.assert_array_equal(o2["usv_1"][:d], o1["usv_1"])
    assert i2["usv_0"]["reward_yaw"] == 0.0 and i2["usv_0"]["reward_effort_copy"] == 0.0
    for step in range(6):
        actions = {a: np.full(2, 0.3 * ((step % 3) - 1)) for a in plain.possible_agents}
        p_obs, p_rew, *_, p_info = plain.step(actions)
        c_obs, c_rew, *_, c_info = custom.step(actions)
        for agent in plain.possible_agents:
            np.testing.assert_array_equal(c_obs[agent][:d], p_obs[agent])
            k = int(agent[-1])
            nu = custom.sim.state.nu[0, k]
            np.testing.assert_allclose(c_obs[agent][d : d + 2], nu[:2] / 8.0, rtol=1e-6)
            assert c_obs[agent][d + 2] == (0.0 if k == 0 else 10.0)  # NaN -> 0, clipped
            assert c_info[agent]["reward_yaw"] == -3.0 * abs(nu[2])
            assert c_info[agent]["reward_effort_copy"] == pytest.approx(
                0.5 / 0.05 * p_info[agent]["reward_effort"]
            )
            extra = c_info[agent]["reward_yaw"] + c_info[agent]["reward_effort_copy"]
            assert c_rew[agent] == pytest.approx(p_rew[agent] + extra, abs=1e-12)
            assert c_info[agent]["reward_speed"] == p_info[agent]["reward_speed"]


@pytest.mark.parametrize("diagnostics", [True, False])
def test_both_backends_give_the_custom_terms(diagnostics):
    kwargs = {"scenario": "random", "observation_terms": OBS, "reward_terms": REW}
    kwargs["diagnostics"] = diagnostics
    fast = FormationVectorEnv(3, backend="numba", **kwargs)
    ref = FormationVectorEnv(3, backend="numpy", **kwargs)
    o1, _ = fast.reset(seed=4)
    o2, _ = ref.reset(seed=4)
    np.testing.assert_allclose(o1, o2, atol=1e-6)
    for a in np.random.default_rng(0).uniform(-1, 1, size=(8, 3, 3, 2)):
        o1, r1, *_, i1 = fast.step(a)
        o2, r2, *_, i2 = ref.step(a)
        np.testing.assert_allclose(o1, o2, atol=1e-6)
        np.testing.assert_allclose(r1, r2, rtol=1e-12, atol=1e-12)
        if diagnostics:
            np.testing.assert_allclose(i1["reward_yaw"], i2["reward_yaw"], rtol=1e-12)
            assert i1["reward_yaw"].shape == (3, 3)
    assert fast.single_observation_space.shape == (3, len(fast.observation_names))


def test_gymnasium_envs_take_custom_terms():
    env = gym.make("usv_envs/USVPathFollowing-v0", observation_terms=OBS[:1], reward_terms=REW)
    obs, info = env.reset(seed=0)
    assert obs.shape == env.observation_space.shape and obs.shape[0] == 2 + len(
        env.unwrapped.par.observation_names[:-2]
    )
    *_, info = env.step(np.zeros(2, np.float32))
    assert "reward_yaw" in info


def test_an_env_with_custom_terms_pickles():
    env = formation_v0.parallel_env(observation_terms=OBS, reward_terms=REW)
    env.reset(seed=0)
    copy = pickle.loads(pickle.dumps(env))
    a = {agent: np.zeros(2) for agent in env.agents}
    np.testing.assert_array_equal(env.step(a)[0]["usv_1"], copy.step(a)[0]["usv_1"])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"observation_terms": [yaw_cost]}, "not ObservationTerm"),
        ({"reward_terms": [ObservationTerm("x", yaw_cost)]}, "not RewardTerm"),
        ({"observation_terms": [ObservationTerm("surge", yaw_cost)]}, "'surge' is already"),
        ({"observation_terms": OBS[:1] * 2}, "'velocity_0' is already"),
        ({"reward_terms": [RewardTerm("speed", yaw_cost)]}, "'speed' is already"),
        ({"reward_terms": [RewardTerm("a b", yaw_cost)]}, "not an identifier"),
        ({"observation_terms": [ObservationTerm("x", yaw_cost, size=0)]}, "positive int"),
        ({"reward_terms": [RewardTerm("x", yaw_cost, weight=float("nan"))]}, "finite"),
        ({"reward_terms": [RewardTerm("x", "not a function")]}, "not callable"),
        ({"reward_terms": RewardTerm("x", yaw_cost)}, "list or tuple"),
        ({"reward_terms": [RewardTerm(7, yaw_cost)]}, r"name 7 is not an identifier \(a str\)"),
        ({"observation_terms": [ObservationTerm("x", yaw_cost, size=10**9)]}, "<= 4096"),
        ({"reward_terms": [RewardTerm("x", yaw_cost, weight=1e308)]}, r"within \+-1e\+06"),
        ({"reward_terms": [RewardTerm("x", yaw_cost, weight=-2e6)]}, r"within \+-1e\+06"),
    ],
)
def test_bad_custom_terms_are_refused_at_construction(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        formation_v0.parallel_env(**kwargs)


def test_numpy_numbers_are_accepted_as_a_size_and_a_weight():
    """A numpy int or float is a number like a Python one, as for the built-in arguments."""
    terms = {
        "observation_terms": [ObservationTerm("v", surge_and_sway, size=np.int64(2))],
        "reward_terms": [RewardTerm("yaw", yaw_cost, weight=np.float64(3.0))],
    }
    env = formation_v0.parallel_env(**terms)
    _, infos = env.reset(seed=0)
    assert env.observation_names[-2:] == ["v_0", "v_1"]
    _, rewards, *_ = env.step({a: np.zeros(2) for a in env.agents})
    assert "reward_yaw" in infos["usv_0"] and all(np.isfinite(list(rewards.values())))


def test_a_term_of_the_wrong_shape_is_named():
    bad = ObservationTerm("wrong", lambda ctx: np.zeros(3))
    env = formation_v0.parallel_env(observation_terms=[bad])
    with pytest.raises(ValueError, match="'wrong' returned shape"):
        env.reset(seed=0)


# ---------------------------------------------------------------- termination terms
END_TIME = 6.0  # [s]


def vessel_2_late(ctx):
    """Vessel 2 "fails" once END_TIME has passed (an inspection deadline, say)."""
    hit = np.zeros(ctx.sim.state.theta.shape, dtype=bool)
    hit[:, 2] = ctx.sim.state.time >= END_TIME
    return hit


def always(ctx):
    return np.ones(ctx.sim.state.theta.shape, dtype=bool)


def ended_flag(ctx):
    return np.broadcast_to(ctx.terminated[:, None], ctx.sim.state.theta.shape).astype(float)


LATE = TerminationTerm("late", vessel_2_late, "vessel 2 after 6 s")


def test_a_termination_term_ends_the_episode_with_its_own_code():
    plain = formation_v0.parallel_env(scenario="random")
    env = formation_v0.parallel_env(
        scenario="random", termination_terms=[LATE], reward_terms=[RewardTerm("ended", ended_flag)]
    )
    assert env.termination_reasons == (*TERMINATION_REASONS, "late")
    assert termination_reason(1) == env.termination_reasons[1]
    plain.reset(seed=3)
    env.reset(seed=3)
    actions = {a: np.zeros(2) for a in env.possible_agents}
    for _ in range(100):
        p_obs, p_rew, p_term, _, p_info = plain.step(actions)
        obs, rew, term, trunc, info = env.step(actions)
        for agent in env.possible_agents:  # the physics is the same: only the end differs
            np.testing.assert_array_equal(obs[agent], p_obs[agent])
        if env.sim.state.time[0] < END_TIME:
            assert not any(term.values()) and rew == p_rew
            assert info["usv_0"]["termination_reason"] == 0
            continue
        assert all(term.values()) and not any(trunc.values()) and not any(p_term.values())
        cfg = env.cfg
        for agent in env.possible_agents:
            i = info[agent]
            assert i["termination_reason"] == len(TERMINATION_REASONS)
            assert i["terminated_by"] == 2
            assert i["reward_alive"] == 0.0 and p_info[agent]["reward_alive"] == cfg.w_alive
            assert i["reward_termination"] == -cfg.termination_penalty
            assert i["reward_ended"] == 1.0  # custom rewards see the custom termination
            change = -cfg.w_alive - cfg.termination_penalty + 1.0
            assert rew[agent] == pytest.approx(p_rew[agent] + change, abs=1e-9)
            assert rew[agent] == pytest.approx(
                sum(i[f"reward_{name}"] for name in REWARD_TERMS) + 1.0, abs=1e-9
            )
        break
    else:
        raise AssertionError("the termination term never ended the episode")
    assert env.sim.state.time[0] == pytest.approx(END_TIME, abs=env.cfg.agent_period)


def test_a_builtin_termination_takes_precedence():
    env = formation_v0.parallel_env(
        scenario="random", corridor=0.01, termination_terms=[TerminationTerm("any", always)]
    )
    env.reset(seed=0)
    *_, term, _, info = env.step({a: np.zeros(2) for a in env.possible_agents})
    assert all(term.values()) and info["usv_0"]["termination_reason"] == 1  # corridor


@pytest.mark.parametrize("diagnostics", [True, False])
def test_both_backends_end_episodes_on_termination_terms(diagnostics):
    kwargs = {"scenario": "random", "termination_terms": [LATE], "reward_terms": REW}
    kwargs["diagnostics"] = diagnostics
    fast = FormationVectorEnv(3, backend="numba", **kwargs)
    ref = FormationVectorEnv(3, backend="numpy", **kwargs)
    assert fast.termination_reasons[-1] == "late"
    fast.reset(seed=5)
    ref.reset(seed=5)
    ended = 0
    steps = round(END_TIME / fast.cfg.agent_period) + 1
    for _ in range(steps):  # past END_TIME: every env ends once, then restarts (same step)
        a = np.zeros((3, 3, 2))
        o1, r1, t1, _, i1 = fast.step(a)
        o2, r2, t2, _, i2 = ref.step(a)
        np.testing.assert_allclose(o1, o2, atol=1e-6)
        np.testing.assert_allclose(r1, r2, rtol=1e-12, atol=1e-12)
        np.testing.assert_array_equal(t1, t2)
        np.testing.assert_array_equal(i1["termination_reason"], i2["termination_reason"])
        if t1.any():  # the ended episodes' last infos (the top level has the new episodes')
            final = i1["final_info"]
            np.testing.assert_array_equal(
                final["termination_reason"], i2["final_info"]["termination_reason"]
            )
            assert (final["termination_reason"][t1] == len(TERMINATION_REASONS)).all()
            assert (final["terminated_by"][t1] == 2).all()
            if diagnostics:
                np.testing.assert_array_equal(final["reward_alive"][t1], 0.0)
        ended += int(t1.sum())
    assert ended == 3


@pytest.mark.parametrize(
    ("term", "match"),
    [
        (TerminationTerm("odd", lambda ctx: np.zeros(ctx.sim.state.theta.shape)), "expected bool"),
        (TerminationTerm("short", lambda ctx: np.zeros(3, bool)), "of shape"),
    ],
)
def test_a_termination_term_of_the_wrong_kind_is_named(term, match):
    env = formation_v0.parallel_env(termination_terms=[term])
    with pytest.raises(ValueError, match=match):
        env.reset(seed=0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"termination_terms": [TerminationTerm("corridor", always)]}, "'corridor' is already"),
        ({"termination_terms": [RewardTerm("x", always)]}, "not TerminationTerm"),
        ({"termination_terms": TerminationTerm("x", always)}, "list or tuple"),
        ({"termination_terms": [TerminationTerm("x", 3)]}, "not callable"),
    ],
)
def test_bad_termination_terms_are_refused_at_construction(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        formation_v0.parallel_env(**kwargs)


def _speed_over_ten(ctx):
    return np.hypot(ctx.sim.state.nu[..., 0], ctx.sim.state.nu[..., 1]) / 10.0


def _slow(ctx):
    return -np.abs(ctx.sim.state.nu[..., 0] - 8.0)


def _far(ctx):
    return np.abs(ctx.sim.ctrl("y_e")) > 1.0


class _TaskScenario(usv_envs.RandomScenario):
    """A task in one file: the random draws plus terms of its own."""

    def observation_terms(self, cfg):
        return [usv_envs.ObservationTerm("speed_over_ten", _speed_over_ten)]

    def reward_terms(self, cfg):
        return [usv_envs.RewardTerm("slow", _slow, weight=0.5)]

    def termination_terms(self, cfg):
        return [usv_envs.TerminationTerm("off_track", _far)]


def test_a_scenario_brings_its_own_terms_to_every_env_kind():
    env = formation_v0.parallel_env(scenario=_TaskScenario(), reward_terms=[])
    obs, infos = env.reset(seed=0)
    assert env.observation_names[-1] == "speed_over_ten"
    assert env.termination_reasons[-1] == "off_track"
    assert "reward_slow" in infos["usv_0"]
    np.testing.assert_allclose(obs["usv_0"][-1], _speed_over_ten_of(env)[0], rtol=1e-6)
    venv = usv_envs.FormationVectorEnv(2, scenario=_TaskScenario())
    vobs, _ = venv.reset(seed=0)
    assert vobs.shape[-1] == env.observation_space("usv_0").shape[0]
    # The starts scatter by up to 30 m: the 1 m off-track condition ends the first step.
    *_, terminations, _, infos = venv.step(np.zeros((2, 3, 2)))
    assert terminations.all()
    codes = infos["final_info"]["termination_reason"]
    assert [venv.termination_reasons[c] for c in codes] == ["off_track"] * 2


def _speed_over_ten_of(env):
    nu = env.sim.state.nu[0]
    return np.hypot(nu[:, 0], nu[:, 1]) / 10.0


class _BadTerms(usv_envs.RandomScenario):
    def reward_terms(self, cfg):
        return usv_envs.RewardTerm("slow", _slow)  # one term, not a list


def test_a_scenario_whose_terms_are_not_a_list_is_refused():
    with pytest.raises(usv_envs.ConfigError, match=r"_BadTerms\.reward_terms must return a list"):
        formation_v0.parallel_env(scenario=_BadTerms())

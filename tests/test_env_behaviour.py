"""Behaviour of the formation env: determinism, pickling, bad input, physics, rewards."""

import argparse
import collections
import pickle
import types

import numpy as np
import pytest

from baselines.policies import EnvReferencePolicy
from baselines.reproduce import add_arguments, run
from usv_envs import TERMINATION_REASONS, formation_v0, termination_reason
from usv_envs.model.dynamics import steady_surge_speed
from usv_envs.terms.features import REWARD_TERMS


def _rollout(env, n_steps, seed, action_seed=0):
    rng = np.random.default_rng(action_seed)
    actions = rng.uniform(-1, 1, size=(n_steps, len(env.possible_agents), 2)).astype(np.float32)
    obs, _ = env.reset(seed=seed)
    out_obs, out_rew = [np.stack(list(obs.values()))], []
    for k in range(n_steps):
        if not env.agents:
            env.reset()
        obs, rew, *_ = env.step({a: actions[k, i] * 0.3 for i, a in enumerate(env.agents)})
        out_obs.append(np.stack(list(obs.values())))
        out_rew.append(np.array(list(rew.values())))
    return np.array(out_obs), np.array(out_rew)


@pytest.mark.parametrize("mode", ["full", "residual"])
def test_same_seed_same_1000_steps(mode):
    kwargs = {"scenario": "random", "action_mode": mode, "max_cycles": 400}
    a = _rollout(formation_v0.parallel_env(**kwargs), 1000, seed=7)
    b = _rollout(formation_v0.parallel_env(**kwargs), 1000, seed=7)
    c = _rollout(formation_v0.parallel_env(**kwargs), 1000, seed=8)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert not np.array_equal(a[0], c[0])


def test_pickle_round_trip_mid_episode_continues_identically():
    env = formation_v0.parallel_env(scenario="random")
    env.reset(seed=11)
    actions = np.random.default_rng(0).uniform(-0.3, 0.3, size=(60, 3, 2))
    for k in range(30):
        env.step({a: actions[k, i] for i, a in enumerate(env.agents)})
    clone = pickle.loads(pickle.dumps(env))
    for k in range(30, 60):
        o1, r1, *_ = env.step({a: actions[k, i] for i, a in enumerate(env.agents)})
        o2, r2, *_ = clone.step({a: actions[k, i] for i, a in enumerate(clone.agents)})
        for agent in o1:
            np.testing.assert_array_equal(o1[agent], o2[agent])
            assert r1[agent] == r2[agent]


def test_unpickled_env_resets_like_a_fresh_one():
    """The state's fields stay views of the buffer the kernels step (a pickle that copied
    them apart once left reset writing into arrays the kernels never read)."""
    env = formation_v0.parallel_env(scenario="random")
    env.reset(seed=3)
    env.step({a: np.array([0.2, -0.1]) for a in env.agents})
    clone = pickle.loads(pickle.dumps(env))
    assert clone.sim.state.eta.base is clone.sim.state.buf
    fresh = formation_v0.parallel_env(scenario="random")
    for env_ in (clone, fresh):
        env_.reset(seed=5)
    for _ in range(5):
        action = {a: np.array([0.3, 0.1]) for a in fresh.agents}
        o1, r1, _, _, i1 = clone.step(action)
        o2, r2, _, _, i2 = fresh.step(action)
        for agent in o1:
            np.testing.assert_array_equal(o1[agent], o2[agent])
            assert r1[agent] == r2[agent]
            assert i1[agent]["cross_track_error"] == i2[agent]["cross_track_error"]


def _state(env):
    return {k: np.array(v) for k, v in env.sim.state._asdict().items()}, env._cycle


@pytest.mark.parametrize(
    ("bad", "message"),
    [
        ({"usv_0": [np.nan, 0.0]}, "usv_0 must be finite"),
        ({"usv_1": [np.inf, 0.0]}, "usv_1 must be finite"),
        ({"usv_2": [0.0, 0.0, 0.0]}, r"usv_2 must have shape \(2,\)"),
        ({"usv_0": [[0.0, 0.0]]}, r"usv_0 must have shape \(2,\)"),
        ({"usv_0": "fast"}, "usv_0 must be numeric"),
        ({"usv_1": None}, "usv_1 must be numeric with shape \\(2,\\), got None"),
        ({"usv_1": np.array([0.1 + 1j, 0.0])}, "usv_1 must be numeric.*complex128"),
        ({"usv_1": ["0.1", "0.2"]}, "usv_1 must be numeric.*real numbers only"),
        ({"usv_2": np.array(["0.1", "0.2"])}, "usv_2 must be numeric.*real numbers only"),
        ({"usv_2": b"12"}, "usv_2 must be numeric.*real numbers only"),
        ({"usv_0": np.ma.array([0.1, 0.2], mask=[0, 1])}, "usv_0 must be numeric.*masked"),
        ({"usv_0": [0.1, object()]}, "usv_0 must be numeric.*real numbers only"),
    ],
)
def test_bad_actions_raise_and_change_nothing(bad, message):
    env = formation_v0.parallel_env(scenario="random")
    env.reset(seed=5)
    good = {a: np.array([0.1, -0.2]) for a in env.agents}
    env.step(good)
    twin = pickle.loads(pickle.dumps(env))
    before, cycle = _state(env)
    with pytest.raises(ValueError, match=message):
        env.step({**good, **bad})
    after, cycle_after = _state(env)
    assert cycle == cycle_after
    for key in before:
        np.testing.assert_array_equal(before[key], after[key])
    # a rejected step followed by a valid one equals the valid one alone
    o1, r1, *_ = env.step(good)
    o2, r2, *_ = twin.step(good)
    for a in o1:
        np.testing.assert_array_equal(o1[a], o2[a])
        assert r1[a] == r2[a]


def test_tensor_actions_needing_grad_are_refused_and_plain_ones_accepted():
    torch = pytest.importorskip("torch")
    env = formation_v0.parallel_env(scenario="random")
    env.reset(seed=5)
    good = {a: torch.tensor([0.1, -0.2]) for a in env.agents}
    grad = {**good, "usv_1": torch.tensor([0.1, -0.2], requires_grad=True)}
    with pytest.raises(ValueError, match=r"usv_1 is a tensor that requires grad"):
        env.step(grad)
    env.step(good)


@pytest.mark.parametrize("action_mode", ["full", "residual"])
def test_rejected_steps_draw_no_sea_noise(action_mode):
    """A non-finite action is refused before the step's sea noise is drawn: after each
    rejected step (across noise refills) the generator is where its twin's is, and the
    valid steps that follow match the twin's."""
    env = formation_v0.parallel_env(scenario="random", action_mode=action_mode)
    twin = formation_v0.parallel_env(scenario="random", action_mode=action_mode)
    env.reset(seed=2)
    twin.reset(seed=2)
    good = {a: np.array([0.2, -0.1]) for a in env.agents}
    bad = {**good, "usv_1": np.array([0.0, np.nan])}
    for _ in range(60):  # a noise chunk lasts about 56 physics steps
        with pytest.raises(ValueError, match="usv_1 must be finite"):
            env.step(bad)
        assert env.np_random.bit_generator.state == twin.np_random.bit_generator.state
        o1, r1, *_ = env.step(good)
        o2, r2, *_ = twin.step(good)
        assert r1 == r2
        np.testing.assert_array_equal(o1["usv_2"], o2["usv_2"])


def test_missing_and_unknown_agents_are_rejected():
    env = formation_v0.parallel_env()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"missing \['usv_2'\]"):
        env.step({"usv_0": [0, 0], "usv_1": [0, 0]})
    with pytest.raises(ValueError, match=r"unknown \['usv_9'\]"):
        env.step({"usv_0": [0, 0], "usv_1": [0, 0], "usv_2": [0, 0], "usv_9": [0, 0]})
    with pytest.raises(ValueError, match="must be a dict"):
        env.step([[0, 0]] * 3)
    # A defaultdict would invent a missing agent's action when read: it is rejected, and
    # left as it was; any other Mapping with the right keys is accepted.
    partial = collections.defaultdict(lambda: [0, 0], {"usv_0": [0, 0], "usv_9": [0, 0]})
    with pytest.raises(ValueError, match=r"missing \['usv_1', 'usv_2'\]"):
        env.step(partial)
    assert sorted(partial) == ["usv_0", "usv_9"]
    obs, *_ = env.step(types.MappingProxyType({a: [0.1, 0.0] for a in env.agents}))
    assert set(obs) == set(env.possible_agents)


def test_constant_full_thrust_reaches_the_predicted_steady_speed():
    tau_u = 3000.0
    env = formation_v0.parallel_env(
        sea_state="calm", path="line", n_vessels=1, action_mode="full", max_cycles=2000
    )
    env.reset(seed=0)
    for _ in range(600):  # 120 s
        _, _, _, _, infos = env.step({"usv_0": np.array([tau_u / 7000.0, 0.0])})
    assert infos["usv_0"]["speed"] == pytest.approx(steady_surge_speed(tau_u), rel=1e-6)
    assert abs(infos["usv_0"]["cross_track_error"]) < 1e-9


def test_reward_terms_add_up_and_are_reported():
    env = formation_v0.parallel_env(scenario="random", w_team=0.5)
    env.reset(seed=2)
    for _ in range(20):
        _, rewards, _, _, infos = env.step({a: np.array([0.2, -0.1]) for a in env.agents})
    for agent, reward in rewards.items():
        terms = [infos[agent][f"reward_{t}"] for t in REWARD_TERMS]
        assert reward == pytest.approx(sum(terms), abs=1e-12)
        assert infos[agent]["reward_effort"] < 0
        assert infos[agent]["reward_team"] < 0


def test_step_info_contents():
    env = formation_v0.parallel_env()
    env.reset(seed=1)
    _, _, _, _, infos = env.step({a: np.zeros(2) for a in env.agents})
    info = infos["usv_1"]
    for key in (
        "time",
        "cross_track_error",
        "along_track_error",
        "formation_error",
        "heading_error",
        "speed",
    ):
        assert isinstance(info[key], float)
    assert info["time"] == pytest.approx(0.25)
    assert info["tau"].shape == (2,) and info["disturbance"].shape == (3,)
    assert info["disturbance_estimate"].shape == (3,)
    assert info["cross_track_error"] == pytest.approx(-100, abs=5)  # starts 100 m right of its path


@pytest.mark.parametrize("mode", ["full", "residual"])
def test_diagnostics_off_changes_only_the_infos(mode):
    # corridor=15 m: the random starts (30 m scatter) leave it in some episodes
    kwargs = {"action_mode": mode, "scenario": "random", "corridor": 15.0, "max_cycles": 60}
    full = formation_v0.parallel_env(**kwargs)
    lean = formation_v0.parallel_env(**kwargs, diagnostics=False)
    actions = np.random.default_rng(5).uniform(-1, 1, (400, 3, 2))
    _, info = lean.reset(seed=3)
    full.reset(seed=3)
    assert info == {a: {"termination_reason": 0, "terminated_by": -1} for a in lean.agents}
    reasons = set()
    for a in actions:
        step = {agent: a[i] for i, agent in enumerate(full.agents)}
        out_full, out_lean = full.step(step), lean.step(step)
        for x, y in zip(out_full[:4], out_lean[:4], strict=True):
            assert x.keys() == y.keys()
            for agent in x:
                np.testing.assert_array_equal(x[agent], y[agent])
        last = {"formation_error"} if not lean.agents else set()  # an episode's last step
        for agent, info in out_lean[4].items():
            assert info.keys() == {"termination_reason", "terminated_by", *last}
            for key, value in info.items():
                assert value == out_full[4][agent][key]
            reasons.add(info["termination_reason"])
        if not full.agents:
            full.reset()
            lean.reset()
    assert {0, TERMINATION_REASONS.index("corridor")} <= reasons  # went on, and terminated


def _reproduction(horizon):
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    return run(parser.parse_args(["--seed", "1", "--horizon", str(horizon)]))[0]


def test_zero_residual_reproduces_the_paper_run_exactly():
    traj = _reproduction(50.05)  # logs the state at t = 0, 0.05, ..., 50.0
    env = formation_v0.parallel_env(action_mode="residual")
    env.reset(seed=1)
    for k in range(200):  # 200 env steps of 5 x 0.05 s
        env.step({a: np.zeros(2) for a in env.agents})
        np.testing.assert_array_equal(env.sim.state.eta[0], traj.eta[5 * (k + 1)])
        np.testing.assert_array_equal(env.sim.state.nu[0], traj.nu[5 * (k + 1)])


def test_reference_policy_in_full_mode_reproduces_the_paper_run():
    traj = _reproduction(50.05)
    env = formation_v0.parallel_env(action_mode="full", decimation=1)
    policy = EnvReferencePolicy(env)
    env.reset(seed=1)
    for k in range(1000):
        env.step(policy.actions())
        # tau -> a = tau / limit -> a * limit differs from tau in the last bit at most
        np.testing.assert_allclose(env.sim.state.eta[0], traj.eta[k + 1], rtol=0, atol=1e-9)


def test_corridor_termination_reports_the_reason_and_vessel():
    env = formation_v0.parallel_env(action_mode="full", corridor=20.0, sea_state="calm")
    env.reset(seed=0)
    # followers start 100 m off their paths: the first step ends the episode
    _, _, terms, truncs, infos = env.step({a: np.zeros(2) for a in env.agents})
    assert all(terms.values()) and not any(truncs.values())
    assert termination_reason(infos["usv_0"]["termination_reason"]) == "corridor"
    assert infos["usv_0"]["terminated_by"] == 1
    assert infos["usv_0"]["reward_termination"] == -50.0
    assert env.agents == []
    with pytest.raises(RuntimeError, match="reset"):
        env.step({})


def test_spin_out_is_a_termination():
    env = formation_v0.parallel_env(action_mode="full", n_vessels=1, corridor=None)
    env.reset(seed=0)
    for _ in range(400):
        _, _, terms, truncs, infos = env.step({"usv_0": np.array([1.0, 1.0])})
        if terms["usv_0"] or truncs["usv_0"]:
            break
    assert terms["usv_0"]
    assert termination_reason(infos["usv_0"]["termination_reason"]) == "spin_out"


def test_truncation_at_max_cycles():
    env = formation_v0.parallel_env(max_cycles=3)
    env.reset(seed=0)
    for k in range(3):
        _, _, terms, truncs, _ = env.step({a: np.zeros(2) for a in env.agents})
        assert not any(terms.values())
        assert all(truncs.values()) == (k == 2)


def test_constant_residual_thrust_does_not_spoil_path_following():
    # The reference predicts u_dot (for beta_dot in r_d) from the applied surge force, residual
    # included; predicting it from its own output alone biased r_d and cost ~3 m of y_e RMS.
    from usv_envs import FormationVectorEnv

    errors = {}
    for thrust in (0.0, -0.8):
        venv = FormationVectorEnv(4, scenario="random", residual_scale=(0.5, 0.0))
        venv.reset(seed=101)
        y_e = []
        for k in range(600):
            _, _, _, _, info = venv.step(np.tile([thrust, 0.0], (4, 3, 1)))
            if k >= 200:
                y_e.append(info["cross_track_error"])
        errors[thrust] = float(np.sqrt(np.mean(np.square(y_e))))
    assert errors[-0.8] < 2 * errors[0.0] + 0.05


@pytest.mark.parametrize("error_scale", [None, 5.0])
def test_coordination_observations_match_the_path_parameters_and_offset_paths(error_scale):
    extra = {} if error_scale is None else {"error_obs_scale": error_scale}
    scale = error_scale or 50.0
    env = formation_v0.parallel_env(scenario="random", observe_coordination=True, **extra)
    names = env.unwrapped.observation_names
    obs, _ = env.reset(seed=5)
    for _ in range(100):  # into the first corner
        obs, *_ = env.step({a: np.zeros(2, np.float32) for a in env.agents})
    st = env.unwrapped.sim.state
    theta = st.theta[0]
    path = env.unwrapped.sim.paths[0]
    lookahead = env.unwrapped.cfg.lookahead
    for i, agent in enumerate(env.possible_agents):
        o = dict(zip(names, obs[agent].tolist(), strict=True))
        lag_leader = np.clip((theta[0] - theta[i]) / scale, -10, 10)
        lag_team = np.clip((theta.mean() - theta[i]) / scale, -10, 10)
        assert o["path_lag_to_leader"] == pytest.approx(lag_leader, abs=1e-6)
        assert o["path_lag_to_team"] == pytest.approx(lag_team, abs=1e-6)
        y_e = env.unwrapped.sim.ctrl("y_e")[0, i]
        assert o["cross_track"] == pytest.approx(np.clip(y_e / scale, -10, 10), abs=1e-6)
        rate = env.unwrapped.sim.ctrl("theta_dot")[0, 0] / 8.0
        assert o["leader_path_rate"] == pytest.approx(rate, abs=1e-6)
        ev = path.evaluate(theta[i] + np.asarray(lookahead), st.offsets[0, i], "path")
        for d, sf in zip(lookahead, ev["speed_factor"], strict=True):
            assert o[f"speed_factor_{d:g}m"] == pytest.approx(sf - 1.0, abs=1e-6)
    # The leader follows the base path: no lag, no speed factor.
    lead = dict(zip(names, obs["usv_0"].tolist(), strict=True))
    assert lead["path_lag_to_leader"] == 0.0
    assert all(lead[f"speed_factor_{d:g}m"] == pytest.approx(0.0, abs=1e-9) for d in lookahead)
    # Some follower is somewhere in a turn in this look-ahead window.
    followers = np.stack([obs[a] for a in env.possible_agents[1:]])
    sf_cols = [names.index(f"speed_factor_{d:g}m") for d in lookahead]
    assert np.abs(followers[:, sf_cols]).max() > 0.05

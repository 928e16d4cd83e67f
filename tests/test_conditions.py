"""The conditions (usv_envs.model.conditions, docs/model.md#conditions): the ocean current and the
actuators' effectiveness, as physics, as arguments and as what a Scenario sets per sub-env."""

from __future__ import annotations

import math

import numpy as np
import pytest

import usv_envs
from usv_envs import ConfigError, FormationVectorEnv, Scenario, formation_v0
from usv_envs.model.conditions import CONDITIONS, current_velocity
from usv_envs.model.dynamics import steady_surge_speed


class StartAtRest(Scenario):
    """Every vessel on its structure point at s = 0, heading along the path, at ``speed``."""

    def __init__(self, speed: float = 0.0) -> None:
        self.speed = speed  # [m/s]

    def initial_state(self, cfg, sim_cfg, path, rng):
        eta0, nu0 = super().initial_state(cfg, sim_cfg, path, rng)
        nu0[:, 0] = self.speed
        return eta0, nu0


CALM_FULL = {"sea_state": "calm", "action_mode": "full", "corridor": None, "path": "line"}


def _run(actions: np.ndarray, steps: int, **kwargs) -> tuple[np.ndarray, np.ndarray, dict]:
    """(positions (T, N, 2), body velocities (T, N, 3), last infos) of a rollout."""
    env = formation_v0.parallel_env(max_cycles=steps, **kwargs)
    env.reset(seed=0)
    eta, nu, infos = [], [], None
    for _ in range(steps):
        if not env.agents:  # terminated early (a spin-out under a steady torque)
            break
        _, _, _, _, infos = env.step(dict(zip(env.agents, actions, strict=True)))
        eta.append(env.sim.state.eta[0, :, :2].copy())
        nu.append(env.sim.state.nu[0].copy())
    return np.array(eta), np.array(nu), infos


def test_a_vessel_without_thrust_drifts_with_the_current():
    """At rest in the water with no input, a vessel moves over ground exactly as the water."""
    current = current_velocity(0.9, 30.0)
    zero = np.zeros((3, 2))
    kwargs = {**CALM_FULL, "scenario": StartAtRest(0.0), "current_speed": 0.9}
    eta, nu, infos = _run(zero, 200, current_direction=30.0, **kwargs)
    period = 0.1  # [s]: dt 0.05 x 2 physics steps per env step (full mode)
    np.testing.assert_array_equal(nu, 0.0)  # no force through the water
    np.testing.assert_allclose(np.diff(eta, axis=0) / period, np.broadcast_to(current, (199, 3, 2)))
    for info in infos.values():
        assert info["speed"] == 0.0
        assert info["speed_over_ground"] == pytest.approx(0.9, rel=1e-12)
        np.testing.assert_allclose(info["current"], current, rtol=1e-12)


def test_a_moving_vessel_without_thrust_comes_to_rest_in_the_water_and_drifts():
    kwargs = {**CALM_FULL, "scenario": StartAtRest(3.0), "current_speed": 0.5}
    eta, nu, infos = _run(np.zeros((3, 2)), 6000, current_direction=-90.0, **kwargs)
    assert np.abs(nu[-1]).max() < 0.01  # [m/s]: damping has stopped it in the water
    ground = np.diff(eta[-100:], axis=0).mean(axis=0) / 0.1  # [m/s] over ground
    np.testing.assert_allclose(ground, np.broadcast_to([0.0, -0.5], (3, 2)), atol=0.01)
    assert infos["usv_0"]["speed_over_ground"] == pytest.approx(0.5, abs=0.01)


def test_a_steady_thrust_gives_the_calm_water_speed_through_the_water():
    """The hull's kinetics do not see the current: the same thrust gives the same velocities
    through the water, bit for bit, and the current adds to the motion over ground."""
    thrust = np.array([[0.5, 0.0]] * 3)  # 3.5 kN, no torque
    kwargs = {**CALM_FULL, "scenario": StartAtRest(2.0)}
    calm_eta, calm_nu, _ = _run(thrust, 3000, **kwargs)
    eta, nu, infos = _run(thrust, 3000, current_speed=1.2, current_direction=45.0, **kwargs)
    np.testing.assert_array_equal(nu, calm_nu)
    assert nu[-1, 0, 0] == pytest.approx(steady_surge_speed(3500.0), rel=1e-6)
    drift = current_velocity(1.2, 45.0) * 0.1 * np.arange(1, 3001)[:, None, None]
    np.testing.assert_allclose(eta - calm_eta, np.broadcast_to(drift, eta.shape), atol=1e-6)
    over_ground = math.hypot(*(nu[-1, 0, 0] * np.array([1.0, 0.0]) + current_velocity(1.2, 45.0)))
    assert infos["usv_0"]["speed_over_ground"] == pytest.approx(over_ground, rel=1e-9)


def test_an_effectiveness_of_one_half_halves_the_applied_force_exactly():
    faults = {"usv_1": {"thrust_effectiveness": 0.5, "torque_effectiveness": 0.5}}
    env = formation_v0.parallel_env(scenario="random", actuator_faults=faults)
    env.reset(seed=4)
    for _ in range(30):
        _, _, _, _, infos = env.step({a: np.full(2, 0.1) for a in env.agents})
        np.testing.assert_array_equal(infos["usv_1"]["tau"], 0.5 * infos["usv_1"]["tau_commanded"])
        np.testing.assert_array_equal(infos["usv_0"]["tau"], infos["usv_0"]["tau_commanded"])
    np.testing.assert_array_equal(infos["usv_1"]["actuator_effectiveness"], [0.5, 0.5])


def test_an_actuator_bias_adds_to_the_applied_force_within_the_limits():
    """A thrust bias of 500 N and a torque bias of -2 kN m on usv_2: its applied input is the
    command plus the bias, held within the actuator limits; the others are untouched, and
    the infos report the bias."""
    faults = {"usv_2": {"thrust_bias": 500.0, "torque_bias": -2000.0}}
    env = formation_v0.parallel_env(scenario="random", actuator_faults=faults)
    env.reset(seed=4)
    limits = np.array([env.cfg.max_thrust, env.cfg.max_torque])
    bias = np.array([500.0, -2000.0])
    for _ in range(40):
        _, _, _, _, infos = env.step({a: np.full(2, 0.3) for a in env.agents})
        cmd = infos["usv_2"]["tau_commanded"]
        np.testing.assert_array_equal(infos["usv_2"]["tau"], np.clip(cmd + bias, -limits, limits))
        np.testing.assert_array_equal(infos["usv_0"]["tau"], infos["usv_0"]["tau_commanded"])
    np.testing.assert_array_equal(infos["usv_2"]["actuator_bias"], [500.0, -2000.0])
    np.testing.assert_array_equal(infos["usv_0"]["actuator_bias"], [0.0, 0.0])


def test_a_bias_beyond_the_limit_delivers_the_limit():
    faults = {"usv_0": {"thrust_bias": 1e6}}
    kwargs = {"scenario": "random", "action_mode": "full", "n_vessels": 1}
    env = formation_v0.parallel_env(actuator_faults=faults, **kwargs)
    env.reset(seed=1)
    _, _, _, _, infos = env.step({"usv_0": np.array([-1.0, 0.0])})
    assert infos["usv_0"]["tau"][0] == env.cfg.max_thrust  # the command was -max_thrust


def _applied_and_commanded(faults, steps=40, **kwargs):
    env = formation_v0.parallel_env(scenario="random", actuator_faults=faults, **kwargs)
    env.reset(seed=4)
    out = []
    for _ in range(steps):
        _, _, _, _, infos = env.step({a: np.full(2, 0.3) for a in env.agents})
        info = infos["usv_1"]
        out.append((info["time"], info["tau"].copy(), info["tau_commanded"].copy()))
        if not env.agents:  # a stuck rudder may end the episode early
            break
    return env, out


def test_a_reduced_saturation_holds_the_applied_force_within_its_share():
    env, steps = _applied_and_commanded({"usv_1": {"thrust_saturation": 0.25}})
    limit = 0.25 * env.cfg.max_thrust
    held = 0
    for _, tau, cmd in steps:
        assert tau[0] == min(max(cmd[0], -limit), limit) and tau[1] == cmd[1]
        held += abs(cmd[0]) > limit
    assert held > 0  # the reference asks for more than a quarter of the thrust


def test_a_stuck_actuator_delivers_its_stuck_value_whatever_the_command():
    env, steps = _applied_and_commanded({"usv_1": {"torque_stuck_at": -1500.0}})
    assert env.sim.state.stuck[0, 1].tolist() == [0.0, 1.0]
    for _, tau, cmd in steps:
        assert tau[1] == -1500.0 and tau[0] == cmd[0]
    assert len(steps) > 3 and len({cmd[1] for _, _, cmd in steps}) > 1  # the rudder did not


def test_faults_start_at_their_onset():
    faults = {"usv_1": {"thrust_effectiveness": 0.0, "onset": 2.0}}
    _, steps = _applied_and_commanded(faults, steps=20)
    # the records belong to the start of each env step's last physics step
    for time, tau, cmd in steps:
        start = time - 0.05
        if start < 2.0 - 1e-9:
            np.testing.assert_array_equal(tau, cmd)
        else:
            assert tau[0] == 0.0 and tau[1] == cmd[1]
    assert steps[0][0] < 2.0 < steps[-1][0]


def test_a_fault_acts_in_its_window_and_an_intermittent_one_in_its_duty():
    faults = {"usv_1": {"thrust_effectiveness": 0.0, "onset": 1.0, "end": 3.0}}
    _, steps = _applied_and_commanded(faults, steps=20)
    for time, tau, cmd in steps:
        start = time - 0.05  # the record's physics step
        if 1.0 - 1e-9 <= start < 3.0 - 1e-9:
            assert tau[0] == 0.0
        else:
            np.testing.assert_array_equal(tau, cmd)
    # On for the first 40 % of every 1 s from the onset: 0.25 s env steps sample it.
    intermittent = {"usv_1": {"thrust_effectiveness": 0.0, "period": 1.0, "duty": 0.4}}
    _, steps = _applied_and_commanded(intermittent, steps=40)
    for time, tau, cmd in steps:
        phase = (time - 0.05) % 1.0
        if min(abs(phase - 0.4), phase, 1.0 - phase) < 1e-6:
            continue  # on an edge, the sum of the steps decides
        assert (tau[0] == 0.0) == (phase < 0.4) and tau[1] == cmd[1]
    assert 0 < sum(tau[0] == 0.0 for _, tau, _ in steps) < len(steps)


@pytest.mark.parametrize("sync", [0.0, 0.05])
def test_the_leader_losing_its_thrust_coasts_down_and_spins_out(sync):
    """docs/model.md#conditions: the reference under a total loss of the leader's thrust."""
    faults = {"usv_0": {"thrust_effectiveness": 0.0, "onset": 100.0}}
    env = formation_v0.parallel_env(actuator_faults=faults, sync_gain=sync)
    env.reset(seed=1)
    formation = []
    while env.agents:
        *_, infos = env.step({a: np.zeros(2, np.float32) for a in env.agents})
        formation.append(infos["usv_1"]["formation_error"])
    leader = infos["usv_0"]
    assert leader["time"] == pytest.approx(195.25, abs=0.5) and leader["speed"] < 0.5
    assert leader["termination_reason"] == 2 and leader["terminated_by"] == 0  # spin_out
    if sync:
        assert max(formation[480:]) < 2.0  # from 120 s on: the followers slow down with it
    else:
        assert formation[-1] > 500.0


def test_a_halved_actuator_moves_the_hull_as_half_the_command():
    """Full mode: the plant under effectiveness 0.5 and action a is the plant under action a/2
    (the observer, which sees the command, differs; the hull does not)."""
    faults = {"usv_0": {"thrust_effectiveness": 0.5, "torque_effectiveness": 0.5}}
    action = np.array([[0.5, 0.25]])
    kwargs = {"scenario": "random", "action_mode": "full", "n_vessels": 1}
    eta, nu, _ = _run(action, 40, actuator_faults=faults, **kwargs)
    half_eta, half_nu, _ = _run(action / 2, 40, **kwargs)
    assert len(eta) == len(half_eta) > 10
    np.testing.assert_array_equal(eta[:, 0], half_eta[:, 0])
    np.testing.assert_array_equal(nu[:, 0], half_nu[:, 0])


def test_the_observer_sees_a_lost_thrust_as_lumped_disturbance():
    """With half the thrust lost on usv_1, the lumped surge disturbance is dominated by half
    the commanded thrust (the 10 % model error adds about +330 N here), and the observer's
    estimate tracks it."""
    faults = {"usv_1": {"thrust_effectiveness": 0.5}}
    env = formation_v0.parallel_env(sea_state="calm", actuator_faults=faults, max_cycles=400)
    env.reset(seed=0)
    for _ in range(400):
        _, _, _, _, infos = env.step({a: np.zeros(2) for a in env.agents})
    info = infos["usv_1"]
    lost = -0.5 * info["tau_commanded"][0]  # [N]
    assert lost == -3500.0  # the reference saturates its thrust to make up for the loss
    assert lost < info["disturbance"][0] < lost + 500.0
    assert info["disturbance_estimate"][0] == pytest.approx(info["disturbance"][0], rel=0.01)


class DrawnConditions(usv_envs.RandomScenario):
    """The random scenario's paths and starts; a current drawn per episode, and on sub-env 1
    a thrust fault on usv_2."""

    def conditions(self, cfg, env_index, rng):
        values = super().conditions(cfg, env_index, rng)
        values["current"] = current_velocity(rng.uniform(0.0, 1.0), rng.uniform(-180.0, 180.0))
        if env_index == 1:
            values["effectiveness"][2, 0] = 0.3
        return values


def test_a_scenario_sets_conditions_per_sub_env_and_episode():
    venv = FormationVectorEnv(3, scenario=DrawnConditions(), max_cycles=5)
    venv.reset(seed=11)
    state = venv.sim.state
    first = state.current.copy()
    assert len({tuple(c) for c in first}) == 3  # a current of its own per sub-env
    assert np.all(np.hypot(*first.T) <= 1.0)
    expected = np.ones((3, 3, 2))
    expected[1, 2, 0] = 0.3
    np.testing.assert_array_equal(state.effectiveness, expected)
    for _ in range(5):  # to the auto-reset: a new episode draws a new current
        _, _, _, _, infos = venv.step(np.zeros((3, 3, 2)))
    assert not np.array_equal(state.current, first)
    np.testing.assert_array_equal(infos["final_info"]["current"][:, 0], first)


def test_a_vector_sub_env_with_drawn_conditions_equals_the_single_env():
    venv = FormationVectorEnv(2, scenario=DrawnConditions(), max_cycles=20)
    obs, _ = venv.reset(seed=[7, 8])
    single = formation_v0.parallel_env(scenario=DrawnConditions(), max_cycles=20)
    s_obs, _ = single.reset(seed=7)
    np.testing.assert_array_equal(np.stack(list(s_obs.values())), obs[0])
    actions = np.random.default_rng(0).uniform(-1, 1, (20, 2, 3, 2))
    for a in actions:
        obs, rewards, _, _, infos = venv.step(a)
        s_obs, s_rewards, *_ = single.step(dict(zip(single.agents, a[0], strict=True)))
        ended = infos.get("final_obs", obs)  # the last step's observation is the new episode's
        np.testing.assert_array_equal(np.stack(list(s_obs.values())), ended[0])
        np.testing.assert_array_equal(np.array(list(s_rewards.values())), rewards[0])
    assert not single.agents and infos["_final_obs"].all()


class BadConditions(Scenario):
    def __init__(self, values) -> None:
        self.values = values

    def conditions(self, cfg, env_index, rng):
        rng.standard_normal(5)  # a draw the refusal must undo
        return self.values if env_index == 2 else {}


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ([1.0, 2.0], "must return a mapping"),
        ({"gusts": [1.0, 0.0]}, "unknown condition 'gusts'"),
        ({"current": [1.0, 0.0, 0.0]}, r"current has shape \(3,\), expected \(2,\)"),
        ({"current": [np.nan, 0.0]}, "current must be finite"),
        ({"current": [6.0, 0.0]}, "its speed must be in"),
        ({"effectiveness": np.full((3, 2), 1.5)}, r"each entry must be in \[0, 1\]"),
        ({"effectiveness": "half"}, "must be numbers"),
    ],
)
def test_bad_scenario_conditions_are_refused_and_change_nothing(values, message):
    venv = FormationVectorEnv(3, scenario=BadConditions({}), max_cycles=5)
    venv.reset(seed=1)
    before = venv.sim.state.buf.copy()
    generators = [rng.bit_generator.state for rng in venv._rngs]
    venv.cfg.scenario.values = values
    with pytest.raises(ConfigError, match=rf"BadConditions\.conditions for sub-env 2.*{message}"):
        venv.reset()
    np.testing.assert_array_equal(venv.sim.state.buf, before)
    assert [rng.bit_generator.state for rng in venv._rngs] == generators


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"current_speed": -1.0}, "current_speed=-1.0: must be >= 0"),
        ({"current_speed": 5.5}, "current_speed=5.5: must be <= 5"),
        ({"current_speed": "fast"}, "current_speed='fast': must be a number"),
        ({"current_direction": math.inf}, "current_direction=inf: must be finite"),
        ({"actuator_faults": [0.5]}, "must be a mapping of agent names"),
        ({"actuator_faults": {"usv_3": {}}}, "'usv_3' is not an agent"),
        ({"actuator_faults": {"usv_1": 0.5}}, "the spec of usv_1 must be a mapping"),
        ({"actuator_faults": {"usv_1": {"thrust": 0.5}}}, "unknown key 'thrust'"),
        ({"actuator_faults": {"usv_1": {"thrust_effectiveness": 1.5}}}, r"must be in \[0, 1\]"),
        ({"actuator_faults": {"usv_1": {"torque_effectiveness": True}}}, "must be a number"),
    ],
)
def test_bad_condition_arguments_raise_config_errors(kwargs, message):
    with pytest.raises(ConfigError, match=message):
        formation_v0.parallel_env(**kwargs)


def test_condition_arguments_reach_every_env_kind():
    import gymnasium as gym

    faults = {"usv_0": {"thrust_effectiveness": np.float64(0.25)}}
    single = gym.make("usv_envs/USVPathFollowing-v0", actuator_faults=faults, current_speed=0.4)
    _, info = single.reset(seed=0)
    np.testing.assert_array_equal(info["actuator_effectiveness"], [0.25, 1.0])
    np.testing.assert_allclose(info["current"], [0.4, 0.0])
    venv = FormationVectorEnv(2, current_speed=0.4, current_direction=180.0)
    _, infos = venv.reset(seed=0)
    np.testing.assert_allclose(
        infos["current"], np.broadcast_to([-0.4, 0.0], (2, 3, 2)), atol=1e-15
    )


WEATHER = {
    "sea_state": 3,
    "wind_speed": 8.0,
    "wind_gusts": {"intensity": 0.1, "time_constant": 5.0},
    "current_variation": {"speed_std": 0.1, "time_constant": 60.0},
    "randomize": {"mass_factor": (0.9, 1.1)},
    "observe_weather": True,
}


@pytest.mark.parametrize("env_id", ["usv_envs/USVPathFollowing-v0", "usv_envs/USVFormation-v0"])
def test_the_sea_current_and_wind_reach_the_gymnasium_ids(env_id):
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    env = gym.make(env_id, **WEATHER)
    check_env(env.unwrapped, skip_render_check=True)
    _, info = env.reset(seed=0)
    info = info["agents"]["usv_0"] if "agents" in info else info  # the formation's per agent
    assert info["sea_state"].tolist() == [3.0] and 0.9 <= info["plant_mass"][0] <= 1.1
    for _ in range(5):
        *_, info = env.step(env.action_space.sample())
    info = info["agents"]["usv_0"] if "agents" in info else info
    assert np.all(np.isfinite(info["wind_force"])) and np.any(info["wave_force"])


class SetsConditions(Scenario):
    """A scenario with a conditions method of its own (the defaults, as it happens)."""

    def conditions(self, cfg, env_index, rng):
        return {}


def test_infos_report_the_conditions_an_env_can_move_and_their_record_entries():
    def keys(**kw):
        env = formation_v0.parallel_env(**kw)
        _, infos = env.reset(seed=0)
        *_, step_infos = env.step({a: np.zeros(2, np.float32) for a in env.agents})
        assert step_infos["usv_0"].keys() == infos["usv_0"].keys()
        return set(infos["usv_0"])

    plain = keys()
    windy = keys(wind_speed=6.0)
    assert windy - plain == {"wind", "wave_force", "wind_force"}
    faulty = keys(actuator_faults={"usv_1": {"torque_saturation": 0.5}})
    assert faulty - plain == {"tau_commanded", "actuator_saturation"}
    every = keys(scenario=SetsConditions())
    assert every - plain == {
        "tau_commanded", "wave_force", "wind_force",
        *(c.info for c in CONDITIONS),
    }  # fmt: skip


def test_a_fresh_state_holds_every_condition_at_its_default():
    sim = usv_envs.FormationSim(usv_envs.SimConfig(), n_envs=2)
    for condition in CONDITIONS:
        np.testing.assert_array_equal(getattr(sim.state, condition.name), condition.default)


def test_the_callers_fault_mapping_is_copied():
    faults = {"usv_1": {"thrust_effectiveness": 0.5}}
    env = formation_v0.parallel_env(actuator_faults=faults)
    faults["usv_1"]["thrust_effectiveness"] = 0.0
    env.reset(seed=0)
    assert env.sim.state.effectiveness[0, 1, 0] == 0.5


@pytest.mark.parametrize("current", [(0.0, 0.0), (0.6, -0.3)])
def test_the_env_integrates_the_plant_the_property_tests_test(current):
    """One physics step of the closed-loop kernel under a held input moves the hull as the
    plant-only RK4 (dynamics.plant_rk4, which the property tests check) does: the same laws,
    to rounding (the kernel turns cos/sin(psi) by series between RK4 stages)."""
    from usv_envs.model.dynamics import plant_rk4

    config = usv_envs.core.sim_config.build_config(disturbance=False, path="line")
    sim = usv_envs.FormationSim(config, n_envs=1)
    eta0 = np.array([[[0.0, 5.0, 0.3], [10.0, -3.0, -0.2], [5.0, 1.0, 1.0]]])
    nu0 = np.array([[[6.0, 0.4, 0.05], [8.0, -0.2, -0.02], [3.0, 0.1, 0.2]]])
    condition = {"current": np.array(current), "effectiveness": np.ones((3, 2))}
    sim.reset([np.random.default_rng(0)], eta0, nu0, conditions=[condition])
    tau = np.array([[[3000.0, 2000.0], [-1000.0, 500.0], [6000.0, -8000.0]]])
    sim.step(tau, False, 1, [np.random.default_rng(0)])
    eta, nu = plant_rk4(eta0[0], nu0[0], tau[0], config.dt, 1, config.plant, current=current)
    np.testing.assert_allclose(sim.state.eta[0], eta, rtol=0, atol=1e-12)
    np.testing.assert_allclose(sim.state.nu[0], nu, rtol=0, atol=1e-12)


def test_conditions_survive_pickling_with_the_state():
    """The conditions are blocks of the state buffer: a pickled env (as an asynchronous
    vector env or Ray ships it) keeps them and steps on with the same numbers."""
    import pickle

    kwargs = {"current_speed": 0.7, "current_direction": 45.0, "actuator_faults": _FAULT}
    venv = FormationVectorEnv(2, **kwargs)
    venv.reset(seed=0)
    twin = pickle.loads(pickle.dumps(venv))
    np.testing.assert_array_equal(twin.sim.state.effectiveness, venv.sim.state.effectiveness)
    for a in np.random.default_rng(0).uniform(-1, 1, (5, 2, 3, 2)):
        np.testing.assert_array_equal(venv.step(a)[0], twin.step(a)[0])


_FAULT = {"usv_1": {"thrust_effectiveness": 0.4}}


class BadStarts(Scenario):
    """Once ``bad`` is set: its ``start`` as every initial state, or a path with more
    segments than the env holds."""

    bad: dict | None = None

    def reset_path(self, cfg, rng):
        rng.standard_normal(3)  # a draw the refusal must undo
        if self.bad and self.bad.get("long_path"):
            return usv_envs.waypoint_path([(300.0 * k, 100.0 * (k % 2)) for k in range(30)], 50.0)
        return None

    def initial_state(self, cfg, sim_cfg, path, rng):
        start = super().initial_state(cfg, sim_cfg, path, rng)
        return self.bad["start"] if self.bad and "start" in self.bad else start


@pytest.mark.parametrize(
    ("bad", "message"),
    [
        ({"start": (np.zeros(3), np.zeros(3))}, r"initial_state for sub-env 0: eta0 has shape"),
        ({"start": (np.full((3, 3), np.nan), np.zeros((3, 3)))}, "eta0 must be finite"),
        ({"start": np.zeros((3, 3))}, r"must return \(eta0, nu0\)"),
        ({"long_path": True}, r"reset_path for sub-env 0: the path has \d+ segments"),
    ],
)
def test_bad_scenario_starts_and_paths_are_refused_and_change_nothing(bad, message):
    scenario = BadStarts()
    venv = FormationVectorEnv(3, scenario=scenario, max_cycles=5)
    venv.reset(seed=1)
    before = venv.sim.state.buf.copy()
    generators = [rng.bit_generator.state for rng in venv._rngs]
    scenario.bad = bad
    with pytest.raises(ConfigError, match=message):
        venv.reset()
    np.testing.assert_array_equal(venv.sim.state.buf, before)
    assert [rng.bit_generator.state for rng in venv._rngs] == generators


def test_condition_arguments_are_declared_once():
    """Each row of CONDITION_ARGUMENTS is an EnvConfig argument with its default and meaning,
    and an env has conditions in its infos exactly when the arguments set one away from its
    default (a direction without a speed, or a fault of effectiveness 1, sets none)."""
    import dataclasses

    from usv_envs.envs.config import EnvConfig
    from usv_envs.model.conditions import CONDITION_ARGUMENTS

    fields = {f.name: f for f in dataclasses.fields(EnvConfig)}
    for arg in CONDITION_ARGUMENTS:
        assert fields[arg.name].default == arg.default
        assert fields[arg.name].metadata["doc"] == arg.doc

    def has(**kw):
        return EnvConfig.from_kwargs(kw, fixed={}).has_conditions

    def reported(**kw):
        return EnvConfig.from_kwargs(kw, fixed={}).reported_conditions

    assert reported(wind_speed=5.0, sea_state=2) == ("sea_state", "wind")
    assert reported(current_variation={"speed_std": 0.1, "time_constant": 9.0}) == ("current",)
    assert reported(randomize={"mass_factor": (0.9, 1.0), "wind_direction": (0, 9)}) == (
        "wind",
        "plant_mass",
    )
    assert reported(actuator_faults={"usv_1": {"thrust_bias": 9.0}}) == ("bias",)
    assert reported(scenario=SetsConditions()) == usv_envs.model.conditions.CONDITION_NAMES
    assert not has() and not has(current_direction=45.0)
    assert not has(actuator_faults={"usv_1": {"thrust_effectiveness": 1.0}})
    assert has(current_speed=0.5) and has(actuator_faults={"usv_1": {"torque_effectiveness": 0.0}})

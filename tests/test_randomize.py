"""Per-episode domain randomisation (docs/environment.md#domain-randomisation)."""

import numpy as np
import pytest

from usv_envs import ConfigError, FormationVectorEnv, formation_v0
from usv_envs.model.conditions import current_velocity, wind_velocity

RANGES = {
    "sea_state": (1, 5),
    "current_speed": (0.2, 0.8),
    "current_direction": (0.0, 360.0),
    "wind_speed": (3.0, 12.0),
    "wind_direction": (-90.0, 90.0),
    "mass_factor": (0.8, 1.25),
    "damping_factor": (0.7, 1.3),
    "faults": {"probability": 0.5, "onset": (0.0, 2.0), "torque_bias": (-300.0, 300.0)},
}


def _draws(infos):
    return {
        "sea_state": infos["sea_state"][:, 0, 0],
        "current": infos["current"][:, 0],
        "wind": infos["wind"][:, 0],
        "plant_mass": infos["plant_mass"][:, 0, 0],
        "plant_damping": infos["plant_damping"][:, 0, 0],
    }


def test_each_episode_draws_its_conditions_within_the_ranges():
    env = FormationVectorEnv(64, randomize=RANGES)
    _, infos = env.reset(seed=3)
    d = _draws(infos)
    codes = d["sea_state"]
    assert set(codes.tolist()) <= {1.0, 2.0, 3.0, 4.0, 5.0} and len(set(codes.tolist())) == 5
    speed = np.hypot(*d["current"].T)
    assert np.all((speed >= 0.2) & (speed <= 0.8)) and speed.std() > 0.1
    wind = np.hypot(*d["wind"].T)
    assert np.all((wind >= 3.0) & (wind <= 12.0))
    # From -90 to 90 deg: the wind blows toward -x (x component <= 0).
    assert np.all(d["wind"][:, 0] <= 1e-12)
    assert np.all((d["plant_mass"] >= 0.8) & (d["plant_mass"] <= 1.25))
    assert np.all((d["plant_damping"] >= 0.7) & (d["plant_damping"] <= 1.3))
    _, again = env.reset(seed=3)
    for key, value in _draws(again).items():
        np.testing.assert_array_equal(value, d[key])
    _, other = env.reset()
    assert not np.array_equal(_draws(other)["plant_mass"], d["plant_mass"])


def test_a_key_left_out_keeps_the_arguments_value():
    env = formation_v0.parallel_env(
        randomize={"current_speed": (0.5, 0.5)}, current_direction=90.0, wind_speed=4.0
    )
    _, infos = env.reset(seed=0)
    np.testing.assert_allclose(infos["usv_0"]["current"], current_velocity(0.5, 90.0))
    np.testing.assert_allclose(infos["usv_0"]["wind"], wind_velocity(4.0, 0.0))
    assert "sea_state" not in infos["usv_0"]  # the named paper sea, in every episode


def test_sub_envs_draw_what_single_envs_seeded_seed_plus_b_draw():
    venv = FormationVectorEnv(4, randomize=RANGES, max_cycles=20)
    _, infos = venv.reset(seed=7)
    actions = np.random.default_rng(1).uniform(-1, 1, (10, 4, 3, 2))
    batched = [venv.step(a)[0].copy() for a in actions]
    for b in range(4):
        env = formation_v0.parallel_env(randomize=RANGES, max_cycles=20)
        single, info = env.reset(seed=7 + b)
        assert info["usv_0"]["plant_mass"] == pytest.approx(infos["plant_mass"][b, 0])
        for k, a in enumerate(actions):
            single, *_ = env.step({ag: a[b, i] for i, ag in enumerate(env.agents)})
            np.testing.assert_array_equal(batched[k][b], np.stack(list(single.values())))


def test_faults_are_drawn_per_vessel_with_their_probability_and_ranges():
    spec = {"probability": 0.3, "onset": (10.0, 50.0), "thrust_effectiveness": (0.2, 0.8),
            "torque_stuck_at": (-100.0, 100.0)}  # fmt: skip
    argument = {"usv_2": {"thrust_bias": 250.0}}
    env = FormationVectorEnv(400, randomize={"faults": spec}, actuator_faults=argument)
    env.reset(seed=5)
    st = env.sim.state
    faulted = st.stuck[:, :, 1] == 1.0
    n = faulted.size
    assert abs(faulted.mean() - 0.3) < 4 * np.sqrt(0.3 * 0.7 / n)
    eff, onset, at = st.effectiveness[:, :, 0], st.fault_onset[:, :, 0], st.stuck_at[:, :, 1]
    assert np.all((eff[faulted] >= 0.2) & (eff[faulted] <= 0.8)) and np.all(eff[~faulted] == 1)
    assert np.all((onset[faulted] >= 10.0) & (onset[faulted] <= 50.0))
    assert np.all(np.abs(at[faulted]) <= 100.0)
    # A vessel without a drawn fault keeps the argument's; a drawn one replaces it.
    np.testing.assert_array_equal(st.bias[:, 2, 0], np.where(faulted[:, 2], 0.0, 250.0))
    _, infos = env.reset(seed=5)
    assert {"tau_commanded", "actuator_effectiveness", "actuator_stuck_at"} <= set(infos)


def test_a_heavier_hull_accelerates_slower():
    def surge_after(mass):
        env = formation_v0.parallel_env(
            sea_state="calm", action_mode="full", randomize={"mass_factor": (mass, mass)}
        )
        env.reset(seed=0)
        for _ in range(10):
            *_, infos = env.step({a: np.array([1.0, 0.0], np.float32) for a in env.agents})
        return infos["usv_0"]["speed"]

    assert surge_after(1.5) < surge_after(1.0) < surge_after(0.6)


@pytest.mark.parametrize(
    "value, match",
    [
        ([("sea_state", 1)], "must be None or a mapping"),
        ({"sea": (0, 1)}, "unknown key 'sea'"),
        ({"sea_state": (0, 7)}, r"range low <= high in \[0, 6\]"),
        ({"sea_state": (0.5, 3)}, "whole numbers only"),
        ({"current_speed": (1.0, 0.5)}, "range low <= high"),
        ({"current_speed": 0.5}, r"must be a range \(low, high\)"),
        ({"mass_factor": (0.1, 1.0)}, r"in \[0.5, 2\]"),
        ({"wind_speed": ("a", 3.0)}, "numbers only"),
        ({"faults": 0.3}, "faults must be a mapping"),
        ({"faults": {"onset": (0, 1)}}, "faults needs a probability"),
        ({"faults": {"probability": 1.5}}, r"probability must be in \[0, 1\]"),
        ({"faults": {"probability": 0.1, "thrust": (0, 1)}}, "unknown key 'thrust'"),
        ({"faults": {"probability": 0.1, "duty": (0.5, 2.0)}}, r"duty must be a range"),
    ],
)
def test_bad_ranges_are_refused(value, match):
    with pytest.raises(ConfigError, match=match):
        formation_v0.parallel_env(randomize=value)

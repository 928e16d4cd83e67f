"""The current's variation, the wind's gusts and the wind's force
(docs/model.md#current-and-wind)."""

import math

import numpy as np
import pytest

from usv_envs import ConfigError, FormationSim, formation_v0
from usv_envs.core.sim_config import build_config
from usv_envs.model.conditions import current_velocity, wind_velocity
from usv_envs.model.wind import WindParams

VARIATION = {"speed_std": 0.15, "direction_std": 12.0, "time_constant": 4.0}
GUSTS = {"intensity": 0.2, "time_constant": 2.0}


def _weather_samples(dt, n_envs=256, horizon=60.0, every=2.0):
    """(speed deviation [m/s], direction deviation [deg], gust factor) of n_envs envs every
    ``every`` seconds, from a calm simulation with a 0.6 m/s current and a 10 m/s wind."""
    config = build_config(
        dt=dt, disturbance=False, path="line", current_variation=VARIATION, wind_gusts=GUSTS
    )
    sim = FormationSim(config, n_envs=n_envs)
    rngs = [np.random.default_rng(100 + b) for b in range(n_envs)]
    eta0 = np.zeros((n_envs, 3, 3))
    eta0[:, :, 1] = [0.0, 100.0, -100.0]
    nu0 = np.zeros((n_envs, 3, 3))
    nu0[:, :, 0] = 8.0
    mean = {"current": current_velocity(0.6, 30.0), "wind": wind_velocity(10.0, 0.0)}
    sim.reset(rngs, eta0, nu0, conditions=[mean] * n_envs)
    samples = []
    steps = round(every / dt)
    for _ in range(round(horizon / every)):
        speed = np.hypot(*sim.state.current.T) - 0.6
        direction = np.degrees(np.arctan2(sim.state.current[:, 1], sim.state.current[:, 0]))
        gust = np.hypot(*sim.state.wind.T) / 10.0 - 1.0
        samples.append(np.stack([speed, direction - 30.0, gust], axis=1))
        sim.step(None, True, steps, rngs)
    return np.concatenate(samples)


@pytest.mark.parametrize("dt", [0.05, 0.2])
def test_variation_and_gusts_have_their_mean_and_std_at_any_step(dt):
    samples = _weather_samples(dt)
    std = np.array([VARIATION["speed_std"], VARIATION["direction_std"], GUSTS["intensity"]])
    # 256 envs x 30 samples, two time constants apart or less: about 4000 independent ones.
    assert np.all(np.abs(samples.mean(axis=0)) < 4 * std / math.sqrt(2000))
    np.testing.assert_allclose(samples.std(axis=0), std, rtol=0.05)


def test_the_correlation_time_is_the_time_constant():
    samples = _weather_samples(0.1, horizon=40.0, every=2.0).reshape(20, 256, 3)
    lag1 = np.mean(samples[1:] * samples[:-1], axis=(0, 1)) / np.mean(samples**2, axis=(0, 1))
    expected = np.exp(-2.0 / np.array([VARIATION["time_constant"]] * 2 + [GUSTS["time_constant"]]))
    np.testing.assert_allclose(lag1, expected, atol=0.04)


def _force_at_rest(wind_speed, wind_from, heading=0.0):
    """The wind's force on a vessel at rest in calm water, at heading ``heading`` [rad]."""
    config = build_config(disturbance=False, path="line")
    sim = FormationSim(config)
    eta0 = np.array([[[0.0, 0.0, heading], [0.0, 100.0, heading], [0.0, -100.0, heading]]])
    condition = {"wind": wind_velocity(wind_speed, wind_from)}
    sim.reset([np.random.default_rng(0)], eta0, np.zeros((1, 3, 3)), conditions=[condition])
    sim.step(np.zeros((1, 3, 2)), False, 1, [np.random.default_rng(0)])
    wind = np.stack([sim.record(f"wind_{c}")[0, 0] for c in "uvr"])
    ext = np.stack([sim.record(f"ext_{c}")[0, 0] for c in "uvr"])
    np.testing.assert_array_equal(wind, ext)  # calm water: the wind is the whole force
    return wind


def test_a_vessel_at_rest_feels_the_coefficients_mean_force():
    p = WindParams()
    q = 0.5 * p.air_density * 12.0**2  # [Pa]
    # Head wind (from +x, the bow's side): drag toward the stern.
    np.testing.assert_allclose(
        _force_at_rest(12.0, 0.0), [-p.c_x * q * p.frontal_area, 0.0, 0.0], atol=1e-9
    )
    # Beam wind from +y (port): pushed to starboard, -y.
    np.testing.assert_allclose(
        _force_at_rest(12.0, 90.0), [0.0, -p.c_y * q * p.lateral_area, 0.0], atol=1e-9
    )
    # From 45 deg off the port bow: the flow (a_u, a_v) = -12 (cos 45, sin 45) turns the bow
    # to starboard (negative yaw moment), downwind.
    x, y, n = _force_at_rest(12.0, 45.0)
    s = math.sqrt(0.5)
    assert x == pytest.approx(-p.c_x * q * p.frontal_area * s)
    assert y == pytest.approx(-p.c_y * q * p.lateral_area * s)
    assert n == pytest.approx(-p.c_n * q * p.lateral_area * p.length * 1.0) and n < 0
    # The force turns with the hull: heading into the wind is a head wind again.
    np.testing.assert_allclose(
        _force_at_rest(12.0, 45.0, heading=math.pi / 4), _force_at_rest(12.0, 0.0), atol=1e-9
    )


def test_no_wind_no_wind_force_and_external_force_is_the_sum():
    env = formation_v0.parallel_env(sea_state=3, wind_speed=8.0, wind_direction=120.0)
    env.reset(seed=0)
    for _ in range(30):
        *_, infos = env.step({a: np.zeros(2, np.float32) for a in env.agents})
    for info in infos.values():
        np.testing.assert_allclose(
            info["external_disturbance"], info["wave_force"] + info["wind_force"], rtol=1e-12
        )
        assert np.all(info["wind_force"] != 0.0)
        np.testing.assert_allclose(info["wind"], wind_velocity(8.0, 120.0), rtol=1e-15)
    calm = formation_v0.parallel_env(sea_state=3, current_speed=0.5)
    calm.reset(seed=0)
    *_, infos = calm.step({a: np.zeros(2, np.float32) for a in calm.agents})
    assert not np.any(infos["usv_0"]["wind_force"])


def test_a_head_wind_slows_the_formation_and_a_following_wind_speeds_it_up():
    def speed(**kwargs):
        env = formation_v0.parallel_env(sea_state="calm", action_mode="full", **kwargs)
        env.reset(seed=0)
        for _ in range(100):
            *_, infos = env.step({a: np.array([0.5, 0.0], np.float32) for a in env.agents})
        return infos["usv_0"]["speed"]

    still = speed()
    assert (
        speed(wind_speed=15.0, wind_direction=0.0)
        < still
        < speed(wind_speed=15.0, wind_direction=180.0)
    )


def test_the_weather_sensors_read_speed_course_and_apparent_wind():
    from usv_envs.terms.tables import observation_names

    kwargs = {"observe_weather": True, "sea_state": "calm", "action_mode": "full"}
    env = formation_v0.parallel_env(wind_speed=10.0, wind_direction=90.0, **kwargs)
    obs, _ = env.reset(seed=0)
    names = observation_names(env.cfg)
    plain = formation_v0.parallel_env(sea_state="calm", action_mode="full")
    assert len(names) == len(observation_names(plain.cfg)) + 6
    at = {n: obs["usv_0"][k] for k, n in enumerate(names)}
    # 10 m/s east along the path (the paper's start) with a 10 m/s wind from the north
    # (port): apparent wind (-10, -10) over the hull, coming from 45 deg off the bow, to port.
    assert at["speed_over_ground"] == pytest.approx(10 / 8)
    assert at["sin_course_to_path"] == pytest.approx(0.0, abs=1e-6)
    assert at["apparent_wind_speed"] == pytest.approx(math.hypot(10, 10) / 20, rel=1e-6)
    assert at["sin_apparent_wind_angle"] == pytest.approx(math.sqrt(0.5), rel=1e-6)
    assert at["cos_apparent_wind_angle"] == pytest.approx(math.sqrt(0.5), rel=1e-6)
    drift = formation_v0.parallel_env(current_speed=1.0, current_direction=90.0, **kwargs)
    obs, _ = drift.reset(seed=0)
    at = {n: obs["usv_0"][k] for k, n in enumerate(names)}
    assert at["speed_over_ground"] == pytest.approx(math.hypot(10, 1) / 8, rel=1e-6)
    assert at["sin_course_to_path"] == pytest.approx(1 / math.hypot(10, 1), rel=1e-6)
    # In still air the hull feels its own speed over ground, drift included.
    assert at["cos_apparent_wind_angle"] == pytest.approx(10 / math.hypot(10, 1), rel=1e-6)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"wind_speed": -1.0}, "wind_speed"),
        ({"wind_speed": 61.0}, "must be <= 60"),
        ({"current_variation": 0.1}, "must be None or a mapping"),
        ({"current_variation": {"speed_std": 0.1}}, "needs a time_constant"),
        ({"current_variation": {"speed": 0.1, "time_constant": 9.0}}, "unknown key 'speed'"),
        ({"current_variation": {"speed_std": -0.1, "time_constant": 9.0}}, "speed_std must be"),
        ({"wind_gusts": {"intensity": 2.0, "time_constant": 9.0}}, r"intensity must be in \[0, 1"),
        ({"wind_gusts": {"intensity": 0.1, "time_constant": 0.0}}, "time_constant must be"),
        ({"wind_gusts": {"intensity": "x", "time_constant": 1.0}}, "intensity must be a number"),
    ],
)
def test_bad_weather_arguments_are_refused(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        formation_v0.parallel_env(**kwargs)

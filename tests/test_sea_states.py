"""WMO sea-state codes (docs/model.md#sea-states): the filters' statistics and spectra, their
growth with the code, and the codes as per-env conditions of a batch."""

import numpy as np
import pytest

from usv_envs import ConfigError, FormationVectorEnv, PaperScenario, Scenario, formation_v0
from usv_envs.model.sea import simulate_sea
from usv_envs.model.sea_states import _W as FREQUENCIES
from usv_envs.model.sea_states import (
    MAX_SEA_STATE,
    WMO_SEA_STATES,
    force_spectra,
    sea_state_params,
    wave_fit,
)


@pytest.mark.parametrize("dt", [0.02, 0.1])
@pytest.mark.parametrize("code", [1, 3, 6])
def test_simulated_std_matches_the_force_spectrum_at_any_step(code, dt):
    params = sea_state_params(code, dt)
    horizon = 40.0 * 2 * np.pi / params.w0  # forty periods of the peak
    samples = simulate_sea(params, np.random.default_rng(code), round(horizon / (dt / 2)), (300,))
    measured = samples.reshape(-1, 3).std(axis=0)
    np.testing.assert_allclose(measured, wave_fit(code).std, rtol=0.04)
    np.testing.assert_allclose(params.stationary_std(), wave_fit(code).std, rtol=1e-12)


@pytest.mark.parametrize("code", [2, 5])
def test_simulated_spectral_peak_is_the_force_spectrums(code):
    dt = 0.1
    params = sea_state_params(code, dt)
    n = 8192
    x = simulate_sea(params, np.random.default_rng(3), n, shape=(64,))[1:, :, 0]
    spectrum = np.mean(np.abs(np.fft.rfft(x - x.mean(0), axis=0)) ** 2, axis=1)
    freqs = 2 * np.pi * np.fft.rfftfreq(n, d=dt / 2)  # [rad/s]
    smooth = np.convolve(spectrum, np.ones(9) / 9, mode="same")
    peak = freqs[1 + np.argmax(smooth[1:])]
    target = FREQUENCIES[np.argmax(force_spectra(WMO_SEA_STATES[code])[0])]
    assert peak == pytest.approx(target, rel=0.15)
    assert params.w0 == pytest.approx(target, rel=1e-12)


def test_the_fitted_filter_has_the_spectrums_bandwidth_and_variance():
    """The filter's PSD |K_w j w / (w0^2 - w^2 + 2 j zeta w0 w)|^2 q: its integral is the
    configured variance, its half-power points those of the surge force spectrum."""
    for code in range(1, MAX_SEA_STATE + 1):
        p, fit = sea_state_params(code, 0.05), wave_fit(code)
        w = np.geomspace(1e-3, 1e5, 400_000)  # the filter's PSD falls as w^-2 only
        psd = p.q[0] * w**2 / ((p.w0**2 - w**2) ** 2 + (2 * p.zeta * p.w0 * w) ** 2) / np.pi
        variance = np.sum(0.5 * (psd[1:] + psd[:-1]) * np.diff(w))
        assert variance == pytest.approx(fit.std[0] ** 2, rel=0.01)
        w = FREQUENCIES
        psd = w**2 / ((p.w0**2 - w**2) ** 2 + (2 * p.zeta * p.w0 * w) ** 2)
        half = w[psd >= 0.5 * psd.max()]
        target = force_spectra(WMO_SEA_STATES[code])[0]
        target_half = w[target >= 0.5 * target.max()]
        assert half[-1] - half[0] == pytest.approx(target_half[-1] - target_half[0], rel=0.02)


def test_code_0_is_calm_and_the_horizontal_force_grows_with_the_code():
    stds = np.array([wave_fit(c).std for c in range(MAX_SEA_STATE + 1)])
    assert not stds[0].any() and not sea_state_params(0, 0.05).enabled
    horizontal = stds[:, 0] ** 2 + stds[:, 1] ** 2
    assert np.all(np.diff(horizontal) > 0), horizontal
    heights = [s.height for s in WMO_SEA_STATES]
    assert heights == sorted(heights)
    # The yaw moment follows the wave slope, which the long modal period of code 6 lowers.
    assert np.all(np.diff(stds[:6, 2]) > 0) and stds[6, 2] < stds[5, 2]


def _external(sea_state, steps=200, **kwargs):
    env = formation_v0.parallel_env(sea_state=sea_state, **kwargs)
    env.reset(seed=4)
    out = []
    for _ in range(steps):
        *_, infos = env.step({a: np.zeros(2, np.float32) for a in env.agents})
        out.append([infos[a]["external_disturbance"] for a in env.agents])
    return np.array(out), infos


def test_a_code_acts_as_the_tables_force_and_is_reported():
    forces, infos = _external(4, steps=1500)
    assert infos["usv_0"]["sea_state"].tolist() == [4.0]
    masses = np.array([2403.0, 3350.0, 24896.0])
    np.testing.assert_allclose(
        forces.reshape(-1, 3).std(axis=0), masses * wave_fit(4).std, rtol=0.12
    )
    calm, infos = _external(0)
    assert not calm.any() and infos["usv_0"]["sea_state"].tolist() == [0.0]


def test_sea_scale_scales_a_code():
    full, _ = _external(3, steps=50)
    half, _ = _external(3, steps=50, sea_scale=0.5)
    np.testing.assert_allclose(half, 0.5 * full, rtol=1e-9, atol=1e-9)


class CodePerEnv(PaperScenario):
    """The paper's scenario, with sub-env b in sea state ``codes[b]``."""

    codes = (0, 3, 6, 1)

    def conditions(self, cfg, env_index, rng):
        return {**super().conditions(cfg, env_index, rng), "sea_state": [self.codes[env_index]]}


def test_a_batch_sails_different_seas_in_one_step_as_single_envs_do():
    codes = CodePerEnv.codes
    venv = FormationVectorEnv(len(codes), scenario=CodePerEnv(), sea_state="calm", max_cycles=30)
    venv.reset(seed=10)
    actions = np.random.default_rng(0).uniform(-1, 1, (40, len(codes), 3, 2))
    batched = [venv.step(a)[0].copy() for a in actions]
    for b, code in enumerate(codes):
        env = formation_v0.parallel_env(sea_state=code, max_cycles=30)
        obs, _ = env.reset(seed=10 + b)
        for k, a in enumerate(actions):
            if not env.agents:
                obs, _ = env.reset()
            obs, *_ = env.step({ag: a[b, i] for i, ag in enumerate(env.agents)})
            if k != 29:  # the autoreset step returns the new episode's first observation
                np.testing.assert_array_equal(batched[k][b], np.stack(list(obs.values())))


@pytest.mark.parametrize(
    "value, match",
    [(7, "must be <= 6"), (-1, "must be >= 0"), (2.0, "must be one of"), (True, "must be one")],
)
def test_bad_sea_state_codes_are_refused(value, match):
    with pytest.raises(ConfigError, match=match):
        formation_v0.parallel_env(sea_state=value)


def test_a_scenario_code_outside_the_table_is_refused():
    class Bad(Scenario):
        def conditions(self, cfg, env_index, rng):
            return {"sea_state": [2.5]}

    with pytest.raises(ConfigError, match="whole numbers"):
        formation_v0.parallel_env(scenario=Bad()).reset(seed=0)

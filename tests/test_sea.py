"""Sea disturbance statistics (docs/model.md#sea-disturbance)."""

import numpy as np
import pytest

from usv_envs.model.sea import sea_params, simulate_sea, stationary_covariance, van_loan


@pytest.mark.parametrize("dt", [0.02, 0.05, 0.2])
def test_stationary_std_is_step_independent(dt):
    params = sea_params(dt)
    rng = np.random.default_rng(123)
    horizon = 60.0
    samples = simulate_sea(params, rng, round(horizon / (dt / 2)), shape=(400,))
    measured = samples.reshape(-1, 3).std(axis=0)
    expected = params._replace(scale=1.0).stationary_std()
    np.testing.assert_allclose(measured, expected, rtol=0.03)


def test_stationary_std_formula():
    # sigma = K_w sqrt(q / (4 zeta w0)) = 0.2552 sqrt(q) for the paper's filter.
    p = sea_params(0.05, "literal_rad")
    assert p.stationary_std()[0] == pytest.approx(0.2552 * np.sqrt(0.01), rel=1e-3)


def test_van_loan_preserves_the_stationary_covariance():
    for h in (0.01, 0.1, 0.5):
        phi, qd = van_loan(0.3, 0.8, h)
        p_inf = stationary_covariance(0.3, 0.8)
        np.testing.assert_allclose(phi @ p_inf @ phi.T + qd, p_inf, rtol=1e-10, atol=1e-12)


def test_spectral_peak_near_w0():
    dt = 0.1
    params = sea_params(dt)
    rng = np.random.default_rng(7)
    n = 8192
    x = simulate_sea(params, rng, n, shape=(64,))[1:, :, 0]  # surge channel
    spectrum = np.mean(np.abs(np.fft.rfft(x - x.mean(0), axis=0)) ** 2, axis=1)
    freqs = 2 * np.pi * np.fft.rfftfreq(n, d=dt / 2)  # [rad/s]
    # Smooth over neighbouring bins before locating the peak.
    smooth = np.convolve(spectrum, np.ones(9) / 9, mode="same")
    peak = freqs[1 + np.argmax(smooth[1:])]
    assert peak == pytest.approx(params.w0, rel=0.15)


def test_same_seed_same_realisation():
    p = sea_params(0.05)
    a = simulate_sea(p, np.random.default_rng(5), 500, shape=(3,))
    b = simulate_sea(p, np.random.default_rng(5), 500, shape=(3,))
    c = simulate_sea(p, np.random.default_rng(6), 500, shape=(3,))
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)


def test_channels_and_vessels_are_independent():
    p = sea_params(0.05)
    x = simulate_sea(p, np.random.default_rng(11), 4000, shape=(200,))
    flat = x.reshape(-1, 3)
    corr = np.corrcoef(flat.T)
    assert np.all(np.abs(corr[np.triu_indices(3, 1)]) < 0.05)
    # Vessel k against vessel k + 1, averaged over many pairs (one pair has few samples).
    across = [np.corrcoef(x[:, k, 0], x[:, k + 1, 0])[0, 1] for k in range(199)]
    assert abs(np.mean(across)) < 0.03


def test_calibrated_expected_maxima_match_the_paper():
    # E[max |tau/m|] over 500 s ~ 3.6 sigma + b (docs/model.md#sea-disturbance):
    # 0.1, 0.1 m/s^2, 0.5 deg/s^2.
    p = sea_params(0.05)
    expected_max = 3.6 * p.stationary_std() + np.asarray(p.bias)
    np.testing.assert_allclose(expected_max, [0.1, 0.1, np.radians(0.5)], rtol=0.05)


def test_bad_sea_arguments():
    with pytest.raises(ValueError, match="calibration"):
        sea_params(0.05, "bogus")
    with pytest.raises(ValueError, match="dt"):
        sea_params(-1.0)
    with pytest.raises(ValueError, match="scale"):
        sea_params(0.05, scale=float("nan"))


def test_compiled_normals_are_numpys_normals_bit_for_bit():
    """The sea noise is drawn in compiled code: the same numbers as rng.standard_normal, and
    the generator is left in the same state (over enough draws to reach the ziggurat's
    wedge and tail branches many times)."""
    from usv_envs.model.sea import fill_standard_normal

    for seed in (0, 7):
        ours, theirs = np.random.default_rng(seed), np.random.default_rng(seed)
        out = np.empty((2000, 3, 2, 3, 2))
        fill_standard_normal(ours, out)
        assert np.array_equal(out, theirs.standard_normal(out.shape))
        assert np.abs(out).max() > 3.7  # past the ziggurat's last layer: the tail branch ran
        assert ours.bit_generator.state == theirs.bit_generator.state


@pytest.mark.parametrize("kernel", ["refill_noise", "refill_noise_parallel"])
def test_batched_refill_draws_numpys_normals_from_each_envs_generator(kernel):
    """refill_noise rebuilds each env's Generator from its address row: the rows it appends
    are that generator's rng.standard_normal draws, unread rows move to the front, and each
    generator ends in numpy's state. The threaded variant (envs on numba's threads) too."""
    import copy
    import pickle

    from usv_envs.jit.boundary import GeneratorTable
    from usv_envs.model import sea

    refill_noise = getattr(sea, kernel)

    chunk, width = 50, 4
    noise = np.zeros((3, 2 * chunk, width))
    noise[1, 40:50] = np.arange(40.0).reshape(10, 4)  # env 1: rows 40..49 unread
    pos, end = np.array([0, 40, 0]), np.array([0, 50, 0])
    ours = [np.random.default_rng(s) for s in (1, 2, 3)]
    theirs = [np.random.default_rng(s) for s in (1, 2, 3)]
    table = GeneratorTable(3)
    for b in (0, 1):
        table.update(b, ours[b])
    refill_noise(table.rows, np.array([0, 1]), noise, pos, end, chunk, 60)
    np.testing.assert_array_equal(end, [100, 60, 0])  # env 0: two chunks; env 1: 10 + one
    np.testing.assert_array_equal(pos, [0, 0, 0])
    np.testing.assert_array_equal(noise[0], theirs[0].standard_normal((100, width)))
    np.testing.assert_array_equal(noise[1, :10], np.arange(40.0).reshape(10, 4))
    np.testing.assert_array_equal(noise[1, 10:60], theirs[1].standard_normal((50, width)))
    assert not noise[2].any()  # env 2 was not asked for
    for b in range(3):
        assert ours[b].bit_generator.state == theirs[b].bit_generator.state
    # A copy reads the addresses again instead of drawing from the original's generator.
    for clone in (copy.deepcopy(table), pickle.loads(pickle.dumps(table))):
        assert not clone.rows.any()

"""The Monte Carlo harness (`sim.montecarlo`): records of many seeds from one program."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from binscal_jax import units
from binscal_jax.nav import imu
from binscal_jax.sim import montecarlo, simulate

D = units.DEG_PER_H
# One configuration for every test below, so that one compiled program serves them (each
# configuration, and each sensor function, compiles anew; the number of seeds does not).
# 10 Hz and 30 s: what is checked (the bench's increments, the draws' spreads, the noise
# density, the vibration) does not depend on the rate or the length. 300 seeds: a sample
# std is then known to 1/sqrt(600) = 4.1 %, so a 13 % bar on it is > 3 of its sigmas.
CFG = montecarlo.Config(
    align_s=20.0, control_s=10.0, rate_hz=10.0, heading_deg=10.0, heading_std_deg=30.0,
    tilt_std_deg=1.0, vibration_m_s=2e-3,
)  # fmt: skip
N = 300
ARW = 0.01 * units.DEG_PER_SQRT_H
NOISY = imu.errors(gyro_bias_deg_h=[1.0, -2.0, 3.0], arw_deg_sqrt_h=0.01)


@pytest.fixture(scope="module")
def noisy():
    return montecarlo.records(CFG, NOISY, N, jax.random.key(6))


def _clean(bench, n, dt):
    return jax.vmap(lambda b: simulate.bench_increments(b, n, dt))(bench)


def test_a_noiseless_seed_is_the_bench_record_of_its_drawn_bench_plus_the_vibration():
    # No noise: each seed's gyro increments are `simulate.bench_record` of its own (drawn)
    # bench to float64 rounding; its accelerometers add the vibration's differences
    # w_k - w_{k-1}, horizontal only, per sample of std sqrt(2) x 2 mm/s (N x 300 samples
    # per axis: 0.2 % sampling error, 3 % bar), telescoping over the record to w_n - w_0
    # (std sqrt(2) x 2 mm/s per seed: 13 % bar).
    errs = imu.errors(gyro_bias_deg_h=[-9.0, 11.0, -10.0], accel_bias_mg=[0.1, -0.2, 0.3])
    recs = montecarlo.records(CFG, errs, N, jax.random.key(0))
    assert recs.dtheta.shape == recs.dv.shape == (N, CFG.n_samples, 3)
    for i in (0, 1, N - 1):
        b, e, th, dv = recs.seed(i)
        _, th0, dv0 = simulate.bench_record(b, CFG.duration_s, CFG.rate_hz, e)
        np.testing.assert_allclose(th, th0, rtol=1e-13, atol=1e-20)
        np.testing.assert_allclose(dv[:, 2], dv0[:, 2], rtol=1e-13, atol=1e-20)
    _, dv0 = _clean(recs.bench, CFG.n_samples, CFG.dt)
    dv0 = dv0 @ errs.accel_matrix.T + errs.accel_bias[None, None, :] * CFG.dt
    w = np.asarray(recs.dv - dv0)
    np.testing.assert_allclose(w[..., :2].std(axis=(0, 1)), np.sqrt(2) * 2e-3, rtol=0.03)
    np.testing.assert_allclose(w[..., 2], 0.0, atol=1e-15)
    assert np.std(w[..., :2].sum(axis=1)) == pytest.approx(np.sqrt(2) * 2e-3, rel=0.13)


def test_the_draws_have_the_stated_spreads_and_the_noise_its_density(noisy):
    # heading 30 deg and tilt 1 deg, normal about the stated attitude (13 % bars, above); the
    # gyro noise of a sample is ARW / sqrt(dt) in rate (N x 300 samples per axis: 0.2 %
    # sampling error, 1 % bar).
    heading = np.degrees(np.asarray(noisy.bench.heading))
    assert abs(heading.mean() - 10.0) < 3 * 30.0 / np.sqrt(N)
    assert heading.std() == pytest.approx(30.0, rel=0.13)
    for tilt in (noisy.bench.roll, noisy.bench.pitch):
        assert np.degrees(np.asarray(tilt)).std() == pytest.approx(1.0, rel=0.13)
    th0, _ = _clean(noisy.bench, CFG.n_samples, CFG.dt)
    gyro = (noisy.dtheta - th0) / CFG.dt - NOISY.gyro_bias[None, None, :]
    np.testing.assert_allclose(np.std(gyro, axis=(0, 1)), ARW / np.sqrt(CFG.dt), rtol=0.01)


def test_readout_errors_of_the_gyro_mean_sit_at_arw_over_sqrt_t(noisy):
    # The plain mean of the gyro over the whole record against the true body rate plus bias:
    # white noise N averages to N / sqrt(T) (T = 30 s: 0.183 deg/h). N seeds x 3 axes know
    # the RMS to 1/sqrt(1800) = 2.4 %: 8 % is > 3 of its sigmas. The read-out's own results
    # come back per seed, and a read-out without a 1-sigma gives none.
    out = montecarlo.readout_errors(
        noisy,
        lambda b, th, dv, dt: jnp.mean(th, axis=0) / dt,
        lambda b, e: simulate.bench_rates(b)[0] + e.gyro_bias,
    )
    assert out.error.shape == (N, 3) and out.std is None and len(out.results) == N
    limit = 0.01 / np.sqrt(CFG.duration_s / 3600.0)
    assert np.sqrt(np.mean((out.error / D) ** 2)) == pytest.approx(limit, rel=0.08)


def test_a_sensor_drawn_per_seed_and_a_seed_independent_of_the_seed_count():
    # BINS-TEK errors drawn per seed (biases 10 deg/h +-20 %, random signs: |b| in [8, 12]);
    # seed i's record is the same drawn among 2 or among N.
    recs = montecarlo.records(CFG, simulate.bins_tek_errors, N, jax.random.key(3))
    bias = np.abs(np.asarray(recs.errs.gyro_bias)) / D
    assert np.all((bias >= 8.0) & (bias <= 12.0)) and bias.std() > 0.5
    two = montecarlo.records(CFG, simulate.bins_tek_errors, 2, jax.random.key(3))
    np.testing.assert_array_equal(two.dtheta, recs.dtheta[:2])
    np.testing.assert_array_equal(two.errs.gyro_bias, recs.errs.gyro_bias[:2])


def test_bad_seed_counts_and_empty_records_are_refused():
    with pytest.raises(ValueError, match="n_seeds"):
        montecarlo.records(CFG, imu.no_errors(), 0, jax.random.key(0))
    with pytest.raises(ValueError, match="no sample"):
        montecarlo.records(
            CFG._replace(align_s=0.0, control_s=0.01), imu.no_errors(), 1, jax.random.key(0)
        )


def test_a_wandering_base_turns_each_axis_by_its_gauss_markov_spread():
    # A base wandering as a Gauss-Markov process (tilt 20", yaw 40", tau 30 s, started in
    # its stationary state) against the same seeds on a quiet base, no sensor errors: the
    # gyros' summed increments differ by the base's rotation over the record, to first
    # order C_bn (theta_T - theta_0) (the Earth rate on the turned axes adds ~sigma W T ~
    # 2e-7 rad against sigma ~ 1e-4), of RMS sigma sqrt(2 (1 - e^(-T/tau))) per axis: the
    # tilt on x, y (the heading mixes East and North, of equal spread), the yaw on z (a
    # 1 deg tilt mixes 2 % of a horizontal axis in). 300 seeds know an RMS to 4.1 %; the
    # 13 % bar is > 3 of its sigmas, and tells the yaw (2x the tilt) from the tilt.
    quiet_cfg = CFG._replace(vibration_m_s=0.0)
    wander = montecarlo.Wander(tilt_arcsec=20.0, yaw_arcsec=40.0, tau_s=30.0)
    quiet = montecarlo.records(quiet_cfg, imu.no_errors(), N, jax.random.key(8))
    moved = montecarlo.records(
        quiet_cfg._replace(wander=wander), imu.no_errors(), N, jax.random.key(8)
    )
    turn = np.asarray(moved.dtheta.sum(axis=1) - quiet.dtheta.sum(axis=1))  # (N, 3) [rad]
    rms = np.sqrt(np.mean(turn**2, axis=0)) / (np.pi / 180.0 / 3600.0)  # arcsec
    spread = np.sqrt(2.0 * (1.0 - np.exp(-quiet_cfg.duration_s / wander.tau_s)))
    expect = spread * np.array([20.0, 20.0, 40.0])
    np.testing.assert_allclose(rms, expect, rtol=0.13)

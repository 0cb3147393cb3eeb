"""Sensor error model (eq. 1): each term does what the datasheet says."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from binscal_jax import units
from binscal_jax.nav import imu
from binscal_jax.sim.simulate import bench, bench_increments, bench_record

DT = 0.01


def test_bias_scale_and_cross_coupling_follow_eq_1():
    errs = imu.errors(
        gyro_bias_deg_h=[1.0, -2.0, 3.0],
        gyro_scale_ppm=[100.0, 0.0, -50.0],
        gyro_cross_arcsec=[10.0, 0, 0, 0, 0, 0],  # xy only
        accel_bias_mg=[0.1, 0.2, -0.3],
    )
    w = jnp.array([[1e-3, 2e-3, -3e-3]]) * DT
    f = jnp.array([[0.0, 0.0, 9.8]]) * DT
    th, dv = imu.apply_errors(errs, w, f, DT)
    m = np.eye(3)
    m[0, 0] += 100e-6
    m[2, 2] -= 50e-6
    m[0, 1] = 10 * units.ARCSEC
    expected = m @ np.asarray(w[0]) + np.array([1.0, -2.0, 3.0]) * units.DEG_PER_H * DT
    np.testing.assert_allclose(th[0], expected, rtol=1e-13)
    np.testing.assert_allclose(dv[0] - f[0], np.array([0.1, 0.2, -0.3]) * units.MG * DT, rtol=1e-12)


def test_every_scale_and_cross_coupling_position_of_eq_1_for_gyros_and_accelerometers():
    # Eq. (1) written out component by component (not through the package's matrix): the
    # measured x increment is (1 + s_x) u_x + G_xy u_y + G_xz u_z + b_x dt, and so on, with
    # the six cross-couplings given in the order (xy, xz, yx, yz, zx, zy). Distinct values
    # everywhere, so a transposed or shifted position changes the result by >= 1e-6 of u.
    cross = [10.0, 20.0, 30.0, 40.0, 50.0, 60.0]  # arcsec
    scale = [100.0, -200.0, 300.0]  # ppm
    errs = imu.errors(
        gyro_scale_ppm=scale, gyro_cross_arcsec=cross, accel_scale_ppm=scale[::-1],
        accel_cross_arcsec=cross[::-1], gyro_bias_deg_h=[1.0, 2.0, 3.0],
        accel_bias_mg=[0.5, -0.5, 1.0],
    )  # fmt: skip
    u = np.array([1.0, -2.0, 3.0])

    def eq1(sc, gx, bias):
        (xy, xz, yx, yz, zx, zy), (sx, sy, sz) = np.array(gx) * units.ARCSEC, np.array(sc) * 1e-6
        ux, uy, uz = u * DT
        return np.array([
            (1 + sx) * ux + xy * uy + xz * uz,
            yx * ux + (1 + sy) * uy + yz * uz,
            zx * ux + zy * uy + (1 + sz) * uz,
        ]) + np.asarray(bias) * DT  # fmt: skip

    th, dv = imu.apply_errors(errs, jnp.asarray(u[None] * DT), jnp.asarray(u[None] * DT), DT)
    want_g = eq1(scale, cross, np.array([1.0, 2.0, 3.0]) * units.DEG_PER_H)
    want_a = eq1(scale[::-1], cross[::-1], np.array([0.5, -0.5, 1.0]) * units.MG)
    # the error terms are ~1e-4 of u dt; rtol 1e-13 of u dt resolves them to 1e-9
    np.testing.assert_allclose(th[0], want_g, rtol=0, atol=1e-13 * DT)
    np.testing.assert_allclose(dv[0], want_a, rtol=0, atol=1e-13 * DT)


def test_bias_instability_enters_apply_errors_as_gauss_markov_rates():
    # gyro_bi / accel_bi: a first-order Gauss-Markov rate of the given sigma and tau, added
    # to the increments as x dt. 2000 s at tau = 1 s: ~2000 correlation times per axis, so
    # the sample std errs by ~1/sqrt(2 * 2000 / 2) ~ 2 % per axis, ~1.3 % over three; 5 % bar.
    # The lag-tau correlation is exp(-1) +- ~0.03.
    errs = imu.errors(gyro_bi_deg_h=0.5, gyro_bi_tau_s=1.0, accel_bi_mg=0.2, accel_bi_tau_s=1.0)
    z = jnp.zeros((200_000, 3))
    th, dv = imu.apply_errors(errs, z, z, DT, jax.random.key(5))
    for inc, sigma in ((th, 0.5 * units.DEG_PER_H), (dv, 0.2 * units.MG)):
        x = np.asarray(inc) / DT
        assert x.std() == pytest.approx(sigma, rel=0.05)
        lag = int(round(1.0 / DT))
        r = np.mean(x[lag:] * x[:-lag]) / x.var()
        assert r == pytest.approx(np.exp(-1.0), abs=0.06)
        r1 = np.mean(x[1:] * x[:-1]) / x.var()  # one sample: exp(-0.01), not white
        assert r1 == pytest.approx(np.exp(-DT), abs=0.01)
    # the gyro and accelerometer processes are independent draws
    c = np.corrcoef(np.asarray(th)[:, 0], np.asarray(dv)[:, 0])[0, 1]
    assert abs(c) < 0.1


def test_white_noise_has_the_random_walk_coefficients():
    errs = imu.errors(arw_deg_sqrt_h=0.01, vrw_m_s_sqrt_h=0.02)
    z = jnp.zeros((200_000, 3))
    th, dv = imu.apply_errors(errs, z, z, DT, jax.random.key(1))
    # std of one increment = ARW sqrt(dt); 600 000 samples -> 0.2 % sampling error, 1 % bar
    assert float(jnp.std(th)) == pytest.approx(0.01 * units.DEG_PER_SQRT_H * np.sqrt(DT), rel=0.01)
    assert float(jnp.std(dv)) == pytest.approx(0.02 * units.M_S_PER_SQRT_H * np.sqrt(DT), rel=0.01)


def test_gauss_markov_is_stationary_with_the_given_sigma_and_correlation_time():
    x = imu.gauss_markov(jax.random.key(2), 400_000, 1.0, 2.0, 10.0)
    x = np.asarray(x)
    # 1.2 M samples with correlation time 10 s -> ~1e5 independent ones: sigma to ~0.5 %
    assert x.std() == pytest.approx(2.0, rel=0.02)
    lag = 10
    r = np.mean(x[lag:] * x[:-lag]) / x.var()
    assert r == pytest.approx(np.exp(-1.0), abs=0.02)


def test_noise_needs_an_explicit_key_and_is_reproducible():
    errs = imu.errors(arw_deg_sqrt_h=0.01)
    b = bench(55.0)
    _, a, _ = bench_record(b, 1.0, 100.0, errs, jax.random.key(3))
    _, c, _ = bench_record(b, 1.0, 100.0, errs, jax.random.key(3))
    np.testing.assert_array_equal(a, c)
    _, d, _ = bench_record(b, 1.0, 100.0, errs, jax.random.key(4))
    assert float(jnp.max(jnp.abs(d - a))) > 0  # another key, other noise
    # no key with noise asked for: an error, never a silently clean record
    for noisy in (errs, imu.errors(vrw_m_s_sqrt_h=0.01), imu.errors(gyro_bi_deg_h=0.1),
                  imu.errors(accel_bi_mg=0.01)):  # fmt: skip
        with pytest.raises(ValueError, match="key"):
            bench_record(b, 1.0, 100.0, noisy)
    # no key and no noise: the deterministic errors only, no error
    _, clean, _ = bench_record(b, 1.0, 100.0, imu.errors(gyro_bias_deg_h=1.0))
    want = bench_increments(b, 100, DT)[0] + 1.0 * units.DEG_PER_H * DT
    np.testing.assert_allclose(clean, want, rtol=1e-12)


def test_bad_shapes_are_rejected():
    fields = {k: getattr(imu.errors(), k) for k in imu.ImuErrors.__dataclass_fields__}
    with pytest.raises(ValueError, match="gyro_bias"):
        imu.ImuErrors(**{**fields, "gyro_bias": jnp.zeros(2)})
    with pytest.raises(ValueError, match="accel_cross"):
        imu.ImuErrors(**{**fields, "accel_cross": jnp.zeros(3)})


def test_allan_variance_of_white_rate_noise_is_n_squared_over_tau():
    # white rate noise of density N sampled at dt: AVAR(tau) = N^2 / tau; a constant rate
    # cancels. 200 000 samples, tau = 1 s: ~2000 independent clusters -> ~3 % scatter, 10 % bar.
    n_density, dt = 2e-5, 0.01
    w = np.asarray(jax.random.normal(jax.random.key(4), (200_000, 3))) * n_density / np.sqrt(dt)
    avar = imu.allan_variance(w + 7e-5, dt, 100)
    np.testing.assert_allclose(avar, n_density**2 / 1.0, rtol=0.1)
    with pytest.raises(ValueError, match="too few"):
        imu.allan_variance(w[:150], dt, 100)


def test_noise_may_be_given_per_axis():
    # ARW and VRW per axis (the tuner's Monte Carlo for a log's per-axis figures): each
    # column's white noise has its own sigma = N sqrt(dt). 100 000 samples know a std to
    # 1/sqrt(2n) = 0.2 %: 2 %.
    arw, vrw = np.array([0.01, 0.02, 0.04]), np.array([0.005, 0.01, 0.02])
    errs = imu.errors(arw_deg_sqrt_h=arw, vrw_m_s_sqrt_h=vrw)
    z = jnp.zeros((100_000, 3))
    th, dv = imu.apply_errors(errs, z, z, 0.01, jax.random.key(0))
    np.testing.assert_allclose(np.std(th, axis=0), arw * units.DEG_PER_SQRT_H * 0.1, rtol=0.02)
    np.testing.assert_allclose(np.std(dv, axis=0), vrw * units.M_S_PER_SQRT_H * 0.1, rtol=0.02)


def test_errors_in_a_logs_own_axes_act_on_those_axes():
    # an FRD sensor (x forward, y right, z down): its x gyro bias shows on RFU y, its z
    # bias with the sign flipped on RFU z; its x accelerometer scale error scales the
    # forward specific force (RFU y); in RFU axes the same errors act as apply_errors
    b = bench(45.0, pitch_deg=30.0)  # the nose up: f has a forward component g sin 30
    th, dv = bench_increments(b, 100, 0.01)
    errs = imu.errors(gyro_bias_deg_h=[1.0, 2.0, 3.0], accel_scale_ppm=[1000.0, 0.0, 0.0])
    th_e, dv_e = imu.apply_errors_in_frame(errs, th, dv, 0.01, frame="FRD")
    d_rate = np.asarray(th_e - th).mean(axis=0) / 0.01 / units.DEG_PER_H
    np.testing.assert_allclose(d_rate, [2.0, 1.0, -3.0], rtol=1e-9)
    d_f = np.asarray(dv_e - dv).mean(axis=0) / 0.01
    g_fwd = float(dv[0, 1]) / 0.01  # the forward specific force [m/s^2]
    np.testing.assert_allclose(d_f, [0.0, 1e-3 * g_fwd, 0.0], atol=1e-15)
    rfu = imu.apply_errors_in_frame(errs, th, dv, 0.01)
    direct = imu.apply_errors(errs, th, dv, 0.01)
    for a, c in zip(rfu, direct):
        np.testing.assert_allclose(a, c, rtol=1e-15, atol=1e-18)

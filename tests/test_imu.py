"""Sensor error model (eq. 1): each term does what the datasheet says."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from binscal_jax import imu, units
from binscal_jax.simulate import bench, bench_increments, bench_record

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
    _, clean, _ = bench_record(b, 1.0, 100.0, errs)  # no key: deterministic part only
    np.testing.assert_array_equal(clean, bench_increments(b, 100, DT)[0])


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

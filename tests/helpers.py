"""Shared test helpers."""

import numpy as np

from binscal_jax import units
from binscal_jax.nav import imu
from binscal_jax.sim import simulate

# The counts of the recorded RLG log's increments: 0.1 arcsec [rad] and 1.2225e-3 m/s.
RLG_ANGLE_COUNT = 0.1 * units.ARCSEC
RLG_VELOCITY_COUNT = 1.2225e-3


def central_difference(f, x, eps):
    """Central finite difference of a scalar function f at x (array), step eps."""
    x = np.asarray(x, dtype=float)
    g = np.zeros_like(x)
    for i in np.ndindex(x.shape):
        e = np.zeros_like(x)
        e[i] = eps
        g[i] = (float(f(x + e)) - float(f(x - e))) / (2 * eps)
    return g


def count_with_carry(x, q):
    """Increments (n, k) counted with carry at step q, as a logger writes them: each the
    difference of two running totals q round(integral / q), so the integral is rounded, not
    each sample (the total's float rounding stays in every increment)."""
    c = np.cumsum(np.asarray(x), axis=0)
    total = q * np.round(c / q)
    return np.diff(np.concatenate([np.zeros((1, c.shape[1])), total]), axis=0)


def random_bench(rng):
    """A bench at any latitude (+-60 deg), tilt (+-3 deg) and heading."""
    return simulate.bench(
        lat_deg=rng.uniform(-60, 60), lon_deg=10.0, alt_m=100.0, roll_deg=rng.uniform(-3, 3),
        pitch_deg=rng.uniform(-3, 3), heading_deg=rng.uniform(0, 360),
    )  # fmt: skip


def rlg_class_errors(rng):
    """An RLG-class sensor: biases ~0.01 deg/h and ~0.05 mg, ARW 0.001 deg/sqrt(h), VRW
    0.002 m/s/sqrt(h)."""
    return imu.errors(
        gyro_bias_deg_h=rng.normal(0, 0.01, 3), accel_bias_mg=rng.normal(0, 0.05, 3),
        arw_deg_sqrt_h=0.001, vrw_m_s_sqrt_h=0.002,
    )  # fmt: skip

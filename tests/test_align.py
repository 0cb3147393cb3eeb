"""Leveling recovers the bench tilt; an accelerometer bias tilts it by b/g."""

import numpy as np
import pytest

from binscal_jax.nav import align, imu, rotations
from binscal_jax.sim import simulate

DT = 0.01


@pytest.mark.parametrize("roll, pitch", [(0.0, 0.0), (1.0, -0.5), (-20.0, 30.0)])
def test_leveling_recovers_roll_and_pitch_of_a_clean_bench(roll, pitch):
    b = simulate.bench(55.75, roll_deg=roll, pitch_deg=pitch, heading_deg=123.0)
    _, dv = simulate.bench_increments(b, 1000, DT)
    r, p = align.level(dv)
    np.testing.assert_allclose(np.degrees([float(r), float(p)]), [roll, pitch], atol=1e-12)


def test_accelerometer_bias_tilts_the_leveling_by_bias_over_g():
    b = simulate.bench(55.75)
    th, dv = simulate.bench_increments(b, 1000, DT)
    _, dv = imu.apply_errors(imu.errors(accel_bias_mg=[0.1, 0.0, 0.0]), th, dv, DT)
    r, _ = align.level(dv)
    # f_x = -g sin(roll) + b_x  ->  roll ~ -b_x / g (first order; b/g = 1e-4 rad)
    assert float(r) == pytest.approx(-0.1e-3 * 9.80665 / 9.8156, rel=1e-3)


def test_align_returns_the_bench_attitude_at_rest():
    b = simulate.bench(40.0, 10.0, 5.0, roll_deg=0.3, pitch_deg=0.2, heading_deg=37.0)
    _, dv = simulate.bench_increments(b, 500, DT)
    s = align.align(dv, b.heading, b.llh)
    err = rotations.small_angle_error(rotations.dcm_from_quat(s.q_nb), b.c_nb)
    assert float(np.max(np.abs(err))) < 1e-12

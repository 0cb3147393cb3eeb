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


def test_force_level_sees_a_vertical_accelerometer_error_and_not_a_horizontal_one():
    # a tilted clean bench senses |f| = g (Somigliana at 40 deg: 9.80170 m/s^2, less
    # 2h/a of it at 150 m: 9.80124)
    b = simulate.bench(40.0, alt_m=150.0, roll_deg=3.0, pitch_deg=-2.0)
    dv = np.asarray(simulate.bench_increments(b, 1000, DT)[1])
    clean = align.force_level(dv, DT, b.lat, 150.0)
    assert clean.gravity_m_s2 == pytest.approx(9.80124, abs=1e-5)
    assert clean.force_m_s2 == pytest.approx(clean.gravity_m_s2, rel=1e-12)
    # an error of 3 mg along the local vertical shows in full, one along east only to
    # second order: sqrt(g^2 + a^2) - g = a^2 / 2g = 4.4e-5 m/s^2
    a = 3.0e-3 * 9.80665
    c_bn = np.asarray(b.c_nb).T
    up = dv + c_bn @ np.array([0.0, 0.0, a]) * DT
    east = dv + c_bn @ np.array([a, 0.0, 0.0]) * DT
    assert align.force_level(up, DT, b.lat, 150.0).error_m_s2 == pytest.approx(a, rel=1e-9)
    err_e = align.force_level(east, DT, b.lat, 150.0).error_m_s2
    assert err_e == pytest.approx(a**2 / (2.0 * clean.gravity_m_s2), rel=1e-3)

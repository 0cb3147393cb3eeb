"""WGS84 model: textbook values, and the fast step-form equals the plain form."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from binscal_jax.nav import earth


def test_normal_gravity_matches_wgs84_equator_and_pole():
    # WGS84 (NIMA TR8350.2): 9.7803253359 at the equator, 9.8321849378 at the poles
    assert float(earth.gravity(0.0, 0.0)) == pytest.approx(9.7803253359, abs=1e-10)
    assert float(earth.gravity(np.pi / 2, 0.0)) == pytest.approx(9.8321849378, abs=1e-9)
    # free-air gradient 2g/a ~ 3.07e-6 s^-2
    dg = float(earth.gravity(0.5, 0.0) - earth.gravity(0.5, 1000.0))
    assert dg == pytest.approx(2 * 9.79 / 6378137.0 * 1000, rel=2e-3)


def test_radii_at_equator_and_pole():
    r_m, r_n = earth.radii(0.0)
    assert float(r_n) == pytest.approx(earth.A)
    assert float(r_m) == pytest.approx(earth.A * (1 - earth.E2))
    r_m, r_n = earth.radii(np.pi / 2)
    assert float(r_m) == pytest.approx(float(r_n))  # both a / sqrt(1 - e^2) at the pole


@pytest.mark.parametrize("lat_deg, alt", [(0.0, 0.0), (55.75, 150.0), (-33.0, 4000.0)])
def test_step_terms_equal_the_plain_formulas(lat_deg, alt):
    lat = np.radians(lat_deg)
    t = earth.terms(np.sin(lat), np.cos(lat), alt)
    r_m, r_n = earth.radii(lat)
    # float64 rounding only: relative 1e-15
    assert float(t.inv_r_m) == pytest.approx(1 / float(r_m + alt), rel=1e-14)
    assert float(t.inv_r_n) == pytest.approx(1 / float(r_n + alt), rel=1e-14)
    assert float(t.g) == pytest.approx(float(earth.gravity(lat, alt)), rel=1e-14)
    v = np.array([12.0, -7.0, 0.5])
    np.testing.assert_allclose(earth.omega_en_from(t, v), earth.omega_en_n(lat, alt, v), rtol=1e-13)
    np.testing.assert_allclose(
        earth.llh_rate_from(t, v), earth.llh_rate(np.array([lat, 0.3, alt]), v), rtol=1e-13
    )


def test_schuler_period_is_about_84_minutes():
    period_min = 2 * np.pi / float(earth.schuler_frequency(np.radians(55.75))) / 60
    assert period_min == pytest.approx(84.4, abs=0.2)


def test_gravity_and_radii_agree_for_numpy_and_jax_inputs():
    # NumPy in -> NumPy out (a log check runs no JAX kernel); JAX in -> JAX out, traceable.
    # The same formula in both: equal to float64 rounding (relative 1e-15).
    import jax
    import jax.numpy as jnp

    lat, alt = np.radians(55.75), 150.0
    g_np, (rm_np, rn_np) = earth.gravity(lat, alt), earth.radii(lat)
    assert isinstance(g_np, np.floating) and isinstance(rm_np, np.floating)
    g_j = earth.gravity(jnp.asarray(lat), alt)
    assert isinstance(g_j, jax.Array)
    assert float(g_j) == pytest.approx(float(g_np), rel=1e-15)
    rm_j, rn_j = jax.jit(earth.radii)(lat)
    assert float(rm_j) == pytest.approx(float(rm_np), rel=1e-15)
    assert float(rn_j) == pytest.approx(float(rn_np), rel=1e-15)


def test_series_sin_cos_of_latitude_equal_the_library_to_a_few_ulp():
    # The scan's sin/cos (Taylor series, truncation < 1e-19 on [-pi/2, pi/2]) against
    # NumPy's libm: rounding alone, a few units in the last place of 1 (2.2e-16), and in
    # relative terms for cos up to 85 deg, where tan(lat) enters the transport rate.
    lat = np.linspace(-np.pi / 2, np.pi / 2, 200_001)
    s, c = (np.asarray(v) for v in jax.jit(earth.sin_cos_lat)(jnp.asarray(lat)))
    assert np.max(np.abs(s - np.sin(lat))) < 1e-15
    assert np.max(np.abs(c - np.cos(lat))) < 1e-15
    mid = np.abs(lat) < np.radians(85.0)
    assert np.max(np.abs(c[mid] / np.cos(lat[mid]) - 1.0)) < 1e-14

"""The traditional method (eqs. (3)-(8)): a free-inertial bench run fitted, linear and nonlinear.

The truth every estimate is compared with is the *effective* bias b + (M - I) omega_ie^b:
on a static bench the scale-factor and cross-coupling errors times the Earth rate are
indistinguishable from bias (for any static method), so that is what can be estimated.
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from binscal_jax import units
from binscal_jax.calib.traditional import calibrate_traditional
from binscal_jax.errors import InputError
from binscal_jax.nav import imu
from binscal_jax.sim import simulate

DT = 0.01
D = units.DEG_PER_H  # rad/s per deg/h
SITE = dict(lat_deg=55.75, lon_deg=37.62, alt_m=150.0)
DURATION_S = 4250.0  # the paper's record
ALIGN_S = 60.0


def _effective_bias(errs, bench):
    omega_b = simulate.bench_rates(bench)[0]
    return errs.gyro_bias + (errs.gyro_matrix - jnp.eye(3)) @ omega_b


def _calibrate(bench, errs, key, fit="nonlinear", duration_s=DURATION_S):
    _, dtheta, dv = simulate.bench_record(bench, duration_s, 1.0 / DT, errs, key)
    r = calibrate_traditional(
        dtheta,
        dv,
        DT,
        llh=bench.llh,
        heading_ref_rad=float(bench.heading),
        align_s=ALIGN_S,
        fit=fit,
    )
    return r, _effective_bias(errs, bench)


@functools.cache
def _bins_tek(seed):
    """A BINS-TEK-class record (biases ~10 deg/h, ARW 0.01 deg/sqrt(h), 0.1 mg, 100 ppm,
    20 arcsec) on a level bench pointing North, calibrated once per seed."""
    bench = simulate.bench(**SITE)
    errs = simulate.bins_tek_errors(jax.random.key(seed))
    return _calibrate(bench, errs, jax.random.key(1000 + seed))


@functools.cache
def _noise_free(scale):
    """Biases (10, -8, 12) deg/h times `scale` with the other BINS-TEK errors, no noise:
    whatever error is left is the model's, not the noise's."""
    bench = simulate.bench(**SITE)
    errs = imu.errors(
        gyro_bias_deg_h=scale * np.array([10.0, -8.0, 12.0]),
        gyro_scale_ppm=[100.0, -100.0, 100.0],
        gyro_cross_arcsec=20.0,
        accel_bias_mg=[0.1, -0.1, 0.1],
        accel_scale_ppm=100.0,
    )
    return _calibrate(bench, errs, None)


# Noise tolerance of a single estimate: 5 of its reported sigmas (the sigma was checked
# against a 12-seed Monte Carlo of the nonlinear fit: RMS of error/sigma 0.91 over 36
# axis-samples, see also the Monte Carlo test below; 5 sigma is a 6e-7 false alarm per axis)
# plus 0.005 deg/h for the one model error left: after levelling, the horizontal
# accelerometer bias is fitted as a constant initial tilt, but the two differ as the Earth
# turns under the bench (measured 0.001 deg/h with 0.1 mg; exactly zero with 0 mg).
def _within_noise(err, std):
    return np.all(np.abs(err) < 5.0 * std + 0.005 * D)


# Seed 2 repeats seed 1's hour-long record with other draws: `slow` (pytest -m slow), so
# that `make test` keeps one BINS-TEK record of the acceptance and stays in its budget.
# The hour-long record of seed 1 is computed once (`_bins_tek` is cached) for this test and
# the figure test: `xdist_group` keeps both on one pytest-xdist worker (make test runs
# --dist loadgroup), so the cache serves the second.
@pytest.mark.xdist_group("bins_tek_1")
@pytest.mark.parametrize("seed", [1, pytest.param(2, marks=pytest.mark.slow)])
def test_nonlinear_fit_is_within_half_a_degree_per_hour_on_bins_tek_records(seed):
    r, b_eff = _bins_tek(seed)
    err = np.asarray(r.bias_rad_s - b_eff)
    # the acceptance of issue 4: every axis within 0.5 deg/h of the effective bias
    assert np.all(np.abs(err) < 0.5 * D), err / D
    # and in fact within the noise the fit reports
    assert _within_noise(err, np.asarray(r.std_rad_s)), (err / D, r.std_rad_s / D)
    # The reported sigma is the right size: ARW N over the T = 4190 s free run, N/sqrt(T),
    # is the limit of any static estimator (0.0093 deg/h); our fit is not optimal (ordinary
    # least squares on strongly correlated residuals), but must not be far from it either.
    limit = 0.01 / np.sqrt((DURATION_S - ALIGN_S) / 3600.0)
    assert np.all((r.std_rad_s / D > limit) & (r.std_rad_s / D < 2.0 * limit))
    # the white noise measured from the record is the simulated one (Allan variance at
    # 10 s from 425 clusters: 3.5 % 1-sigma on the ARW; 12 % is over 3 sigma)
    np.testing.assert_allclose(r.arw_rad_sqrt_s / units.DEG_PER_SQRT_H, 0.01, rtol=0.12)
    # the nonlinear fit leaves noise only (velocity residuals below R nu N sqrt(T/2) ~ 1 m/s),
    # the linear model its own error on top (measured 8 to 100 m/s on these seeds)
    assert np.all(r.residual_rms[:2] < 2.0)
    assert np.max(r.residual_rms_linear[:2]) > 10.0 * np.max(r.residual_rms[:2])
    assert r.window_s == pytest.approx((ALIGN_S, DURATION_S))
    assert r.fit == "nonlinear"


def test_linear_fit_is_biased_at_10_deg_h_and_the_bias_is_second_order():
    # Noise-free records, so the differences below are model errors only.
    r10, b10 = _noise_free(1.0)  # |b| ~ 10 deg/h: heading error ~ tens of degrees
    r1, b1 = _noise_free(0.1)  # ~ 1 deg/h
    r01, b01 = _noise_free(0.01)  # ~ 0.1 deg/h
    lin10 = np.asarray(r10.bias_linear_rad_s - b10) / D
    lin1 = np.asarray(r1.bias_linear_rad_s - b1) / D
    nl10 = np.asarray(r10.bias_rad_s - b10) / D
    # at 10 deg/h the linearised fit misses the 0.5 deg/h acceptance (measured: 1.4 to
    # 2.7 deg/h; BINS-TEK seeds show up to 6 deg/h), the nonlinear one has only the
    # 0.001 deg/h accelerometer-bias model error left (10x margin)
    assert np.max(np.abs(lin10)) > 0.5
    assert np.max(np.abs(nl10)) < 0.01
    # at 1 deg/h the linear fit is fine: its error is ~(1/10)^2 of the 10 deg/h one
    assert np.max(np.abs(lin1)) < 0.05
    # the linearisation error is second order in the error size: the bias error relative
    # to the bias shrinks 10x per decade, the absolute error 100x. 50 to 150: pure second
    # order gives 100; at 10 deg/h the relative error is ~25 %, so the third order terms
    # shift the ratio by about that.
    ratio = np.linalg.norm(lin10) / np.linalg.norm(lin1)
    assert 50.0 < ratio < 150.0, ratio

    # The linear error model itself against the SINS: at 0.1 deg/h it reproduces the
    # response to 0.2 % RMS in every channel (measured 0.12 %, 0.03 %, 0.01 %: this checks
    # error_matrix, the dLat feedback included), and its misfit grows in proportion to the
    # error size (second order: x10 per decade; [8, 12] allows ~2 % of third order).
    def rel_misfit(r):
        return np.asarray(r.residual_rms_linear) / np.sqrt(np.mean(np.square(r.outputs), axis=0))

    assert np.all(rel_misfit(r01) < 2e-3), rel_misfit(r01)
    growth = rel_misfit(r1)[0] / rel_misfit(r01)[0]
    assert 8.0 < growth < 12.0, growth
    # and at 0.1 deg/h linear and nonlinear agree to 0.001 deg/h (second order: the 1 deg/h
    # error of ~0.03 deg/h times (0.1)^2 is 3e-4 deg/h)
    np.testing.assert_allclose(r01.bias_linear_rad_s / D, r01.bias_rad_s / D, atol=1e-3)
    np.testing.assert_allclose(r01.bias_rad_s / D, b01 / D, atol=5e-3)  # accel-bias term


def test_tilted_bench_at_heading_37_deg_uses_the_full_dcm():
    bench = simulate.bench(**SITE, roll_deg=1.5, pitch_deg=-2.0, heading_deg=37.0)
    errs = simulate.bins_tek_errors(jax.random.key(3))
    r, b_eff = _calibrate(bench, errs, jax.random.key(1003))
    err = np.asarray(r.bias_rad_s - b_eff)
    assert np.all(np.abs(err) < 0.5 * D), err / D
    assert _within_noise(err, np.asarray(r.std_rad_s)), (err / D, r.std_rad_s / D)
    # the attitude used in b = C_bn eps is the bench's, to the levelling error set by the
    # 0.1 mg accelerometer biases (1e-4 rad; 3e-4 allows the 100 ppm, 20 arcsec terms)
    np.testing.assert_allclose(r.c_nb, bench.c_nb, atol=3e-4)
    # ENU drifts and body biases are different vectors here (a 37 deg turn of ~17 deg/h):
    # the small-angle shortcut b = eps would be wrong by several deg/h
    assert np.max(np.abs(r.eps_n_rad_s - b_eff)) > 2.0 * D
    # (3e-4 rad of levelling error times ~17 deg/h: 0.005 deg/h)
    np.testing.assert_allclose(r.eps_n_rad_s, bench.c_nb @ r.bias_rad_s, atol=0.01 * D)


_SMALL = imu.errors(
    gyro_bias_deg_h=[0.1, -0.08, 0.12],
    gyro_scale_ppm=100.0,
    gyro_cross_arcsec=20.0,
    accel_bias_mg=0.1,
    arw_deg_sqrt_h=0.01,
    vrw_m_s_sqrt_h=0.005,
)


def test_reported_sigma_matches_the_scatter_of_a_monte_carlo():
    # Small biases (0.1 deg/h: the linear fit's own error is < 0.001 deg/h, a tenth of the
    # noise), 8 noise seeds x 3 axes. For an honest sigma the RMS of error/sigma is 1 with
    # a standard error of 1/sqrt(2*24) = 0.14; [0.6, 1.45] is +-3 standard errors.
    bench = simulate.bench(**SITE)
    z = []
    for seed in range(8):
        r, b_eff = _calibrate(bench, _SMALL, jax.random.key(2000 + seed), fit="linear")
        z.append(np.asarray((r.bias_rad_s - b_eff) / r.std_rad_s))
    z_rms = float(np.sqrt(np.mean(np.square(z))))
    assert 0.6 < z_rms < 1.45, z_rms


def test_shorter_records_are_accepted_on_request_and_their_sigma_grows_as_n_over_sqrt_t():
    # With white noise only, a 600 s record works (min_free_s lowers the bar) and the
    # sigma scales like the ARW limit N / sqrt(T): sqrt(4190 / 540) = 2.8. Between 2 and 4:
    # the nuisance tilt costs more over a short record, where t and t^2 are more alike.
    bench = simulate.bench(**SITE)
    key = jax.random.key(2000)
    r_long, _ = _calibrate(bench, _SMALL, key, fit="linear")
    _, dtheta, dv = simulate.bench_record(bench, 600.0, 1.0 / DT, _SMALL, key)
    kw = dict(llh=bench.llh, heading_ref_rad=0.0, align_s=ALIGN_S, fit="linear")
    with pytest.raises(InputError, match="too short"):
        calibrate_traditional(dtheta, dv, DT, **kw)
    r = calibrate_traditional(dtheta, dv, DT, min_free_s=500.0, **kw)
    ratio = np.asarray(r.std_rad_s / r_long.std_rad_s)
    assert np.all((ratio > 2.0) & (ratio < 4.0)), ratio
    err = np.asarray(r.bias_rad_s - _effective_bias(_SMALL, bench))
    assert _within_noise(err, np.asarray(r.std_rad_s)), (err / D, r.std_rad_s / D)


def test_too_short_record_is_rejected_with_one_clear_line():
    bench = simulate.bench(**SITE)
    dtheta, dv = simulate.bench_increments(bench, 200_000, DT)  # 2000 s
    with pytest.raises(InputError) as info:
        calibrate_traditional(dtheta, dv, DT, llh=bench.llh, heading_ref_rad=0.0, align_s=ALIGN_S)
    msg = str(info.value)
    assert "\n" not in msg
    # says how long it is, how long it must be, and why
    assert "2000 s" in msg and "1940 s of free-inertial" in msg
    assert "needs at least 253" in msg  # half of the 84.4 min Schuler period: 2532 s
    assert "Schuler period" in msg


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(align_s=5000.0), "alignment window"),
        (dict(align_s=0.0), "alignment window"),
        (dict(fit="quadratic"), "fit must be"),
    ],
)
def test_bad_arguments_are_rejected(kwargs, match):
    bench = simulate.bench(**SITE)
    dtheta, dv = simulate.bench_increments(bench, 300_000, DT)
    args = dict(llh=bench.llh, heading_ref_rad=0.0, align_s=ALIGN_S) | kwargs
    with pytest.raises(InputError, match=match):
        calibrate_traditional(dtheta, dv, DT, **args)


def test_nan_and_float32_are_rejected():
    bench = simulate.bench(**SITE)
    dtheta, dv = simulate.bench_increments(bench, 300_000, DT)
    kw = dict(llh=bench.llh, heading_ref_rad=0.0, align_s=ALIGN_S)
    with pytest.raises(InputError, match="NaN"):
        calibrate_traditional(dtheta.at[10, 1].set(jnp.nan), dv, DT, **kw)
    with pytest.raises(InputError, match="float64"):
        calibrate_traditional(dtheta.astype(jnp.float32), dv, DT, **kw)


@pytest.mark.xdist_group("bins_tek_1")
def test_figure_and_time_series_of_the_fit(tmp_path):
    import matplotlib.pyplot as plt

    from binscal_jax import plots

    r, _ = _bins_tek(1)
    # the fitted samples: every second of the free-inertial window
    assert float(r.t_s[0]) == pytest.approx(ALIGN_S + 1.0)
    assert float(r.t_s[-1]) == pytest.approx(DURATION_S)
    assert r.outputs.shape == r.model_linear.shape == r.residuals.shape == (r.t_s.size, 3)
    # the uncorrected run is hundreds of m/s off (10 deg/h over 0.84 Schuler period) and
    # degrees in heading; what the nonlinear fit leaves is noise (~1 m/s, ~1e-4 rad)
    assert float(jnp.max(jnp.abs(r.outputs[:, :2]))) > 100.0
    assert float(jnp.max(jnp.abs(r.outputs[:, 2]))) > 0.05
    assert float(jnp.max(jnp.abs(r.residuals[:, :2]))) < 5.0
    assert float(jnp.max(jnp.abs(r.residuals[:, 2]))) < 2e-3
    fig = plots.traditional_figure(r)
    assert len(fig.axes) == 6
    fig.savefig(tmp_path / "traditional.png")
    plt.close(fig)
    assert (tmp_path / "traditional.png").stat().st_size > 10_000


def _bench_increments_from_geometry(lat_deg, h, heading_deg, n, bias_deg_h):
    """Bench increments typed from the Earth's geometry, with none of the package's code: a
    level body, forward axis at `heading_deg` clockwise from North, fixed on the WGS84
    Earth. It turns with the Earth, W (0, cosL, sinL) in ENU, and feels the normal gravity
    (Somigliana, times 1 - 2h/a: DESIGN.md) along the ellipsoid normal. Both are constant
    in body axes, so the exact increments are rate x dt; the gyro biases are added as b dt."""
    w_earth, a, e2 = 7.292115e-5, 6378137.0, 6.69437999014e-3
    lat, psi = np.radians(lat_deg), np.radians(heading_deg)
    s2 = np.sin(lat) ** 2
    g = 9.7803253359 * (1 + 0.00193185265241 * s2) / np.sqrt(1 - e2 * s2) * (1 - 2 * h / a)
    # body axes (right, forward, up) in ENU
    right = np.array([np.cos(psi), -np.sin(psi), 0.0])
    fwd = np.array([np.sin(psi), np.cos(psi), 0.0])
    up = np.array([0.0, 0.0, 1.0])
    c_bn = np.stack([right, fwd, up])
    w_b = c_bn @ (w_earth * np.array([0.0, np.cos(lat), np.sin(lat)]))
    f_b = c_bn @ np.array([0.0, 0.0, g])
    b = np.asarray(bias_deg_h) * np.pi / 180.0 / 3600.0
    dtheta = np.tile((w_b + b) * DT, (n, 1))
    dv = np.tile(f_b * DT, (n, 1))
    return jnp.asarray(dtheta), jnp.asarray(dv), b


@pytest.mark.parametrize("scale, fit", [(1.0, "nonlinear"), (0.01, "linear")])
def test_fits_recover_the_biases_of_a_bench_built_from_earth_geometry(scale, fit):
    # Data from an independent source (above), not from simulate (which is built on the
    # same Earth model as the SINS, so that a shared error would cancel). Noise-free and
    # without accelerometer bias, so nothing but the method's own error is left:
    # - at 10 deg/h the nonlinear fit has no linearisation error: 0.005 deg/h (the
    #   _noise_free tests measure < 0.001 with 0.1 mg; here exactly none is expected);
    # - at 0.1 deg/h the *linear* fit is exact to second order, (0.1/10)^2 of its
    #   1.4-2.7 deg/h error at 10 deg/h, i.e. < 3e-4 deg/h; 1e-3 bounds it. A wrong
    #   coupling of the error dynamics (analytic.error_model: a sign, sin for cos, a
    #   missing dLat feedback) misfits the hour-long response by >= 1 % of the bias.
    bias = scale * np.array([10.0, -8.0, 12.0])
    n = int(round(DURATION_S / DT))
    dtheta, dv, b = _bench_increments_from_geometry(55.75, 150.0, 37.0, n, bias)
    llh = jnp.array([np.radians(55.75), np.radians(37.62), 150.0])
    r = calibrate_traditional(
        dtheta, dv, DT, llh=llh, heading_ref_rad=np.radians(37.0), align_s=ALIGN_S, fit=fit
    )
    err = np.asarray(r.bias_rad_s) - b
    tol = 0.005 if fit == "nonlinear" else 1e-3
    assert np.all(np.abs(err) / D < tol), err / D

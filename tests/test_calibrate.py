"""The control-rate method (eqs. (9)-(14)) against the nonlinear SINS."""

from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from binscal_jax import units
from binscal_jax.calib import calibrate
from binscal_jax.nav import align, control, imu, sins
from binscal_jax.sim import montecarlo, simulate

DT = 0.01
D = units.DEG_PER_H
SITE = dict(lat_deg=55.75, lon_deg=37.62, alt_m=150.0)
# The Monte Carlos below draw their benches with `sim.montecarlo` (every seed of a
# configuration from one compiled program) at BINS-TEK's 100 Hz. Not lower: at 25 Hz the
# stationarity check of `calibrate_control` refuses some quiet records (2 of 160 seen) and
# the sigma of the yaw-wander test misses its scatter by 60 %, so the rate is part of what
# these tests check. The two wander tests (a base that wanders; a stated wander prior) keep
# their own loops and seeds (benchmarks/RESULTS.md, "Test-suite wall time").
MC_RATE_HZ = 100.0
MC = montecarlo.Config(**SITE, rate_hz=MC_RATE_HZ)


def _calibrate(b, th, dv, **kw):
    return calibrate.calibrate_control(th, dv, DT, llh=b.llh, heading_ref_rad=b.heading, **kw)


def _control(**kw):
    """`calibrate_control` as a `montecarlo.readout_errors` read-out."""
    return lambda b, th, dv, dt: calibrate.calibrate_control(
        th, dv, dt, llh=b.llh, heading_ref_rad=b.heading, **kw
    )


def _effective_bias(b, e):
    return calibrate.effective_bias(e, b.c_nb, b.lat)


def test_control_rates_settle_to_the_effective_bias_of_a_clean_sensor():
    # No noise: what is left is the averaged tail of the transient, e^-5 of the initial
    # error decaying at K1/2 (~7e-4 of 10 deg/h averaged over 40 s) and the neglected
    # Earth-rate and transport terms (< 1e-3 deg/h): 0.02 deg/h is a generous bar.
    b = simulate.bench(**SITE)
    errs = imu.errors(gyro_bias_deg_h=[-9.0, 11.0, -10.0])
    _, th, dv = simulate.bench_record(b, 120.0, 100.0, errs)
    r = _calibrate(b, th, dv, align_s=60.0, control_s=60.0)
    expected = calibrate.effective_bias(errs, b.c_nb, b.lat)
    np.testing.assert_allclose(np.asarray(r.bias_rad_s) / D, np.asarray(expected) / D, atol=0.02)
    assert r.settle_s == pytest.approx(20.0)  # 5 / (K1/2) for the paper's gains


def test_drift_series_response_is_the_rise_of_the_rates_the_window_is_corrected_for():
    # The loops' response to a constant drift, sample by sample (`drift_series_response`,
    # what the 1-sigma takes out of the read-out series), against the nonlinear SINS: a
    # clean sensor's control run from rest on a level bench. Its rates differ from R_k eps
    # by what the linear model neglects, products of the errors: the rates (~eps, 5e-5
    # rad/s) times the attitude errors they hold (~eps / K, 5e-5 rad) are 5e-4 deg/h each,
    # so a handful of them stay below 5e-3 deg/h (5e-4 of the 10 deg/h drifts), which a
    # wrong sign misses by the whole rise and a transposed R by its Earth-rate couplings.
    # And its mean over the window is the I + M that `window_transient` computes by binary
    # powering (another construction), to rounding.
    b = simulate.bench(**SITE)
    errs = imu.errors(gyro_bias_deg_h=[-9.0, 11.0, -10.0])
    _, th, dv = simulate.bench_record(b, 60.0, 100.0, errs)
    g = control.paper_gains()
    site = calibrate.Site(b.lat, b.alt)
    state0, c_ref = align.align_reference(dv[:100], b.heading, b.llh)
    _, _, _, omega_c_n = calibrate.control_run_states(state0, th, dv, DT, g, c_ref)
    eps_n = np.asarray(c_ref) @ np.asarray(calibrate.effective_bias(errs, b.c_nb, b.lat))
    r = calibrate.drift_series_response(g, site, DT, omega_c_n.shape[0])
    np.testing.assert_allclose(np.asarray(omega_c_n) / D, (r @ eps_n) / D, atol=5e-3)
    assert np.max(np.abs(np.asarray(omega_c_n[:500]) - eps_n)) / D > 1.0  # the rise is there
    win = calibrate.Window(DT, 0.0, 60.0, 20.0)
    np.testing.assert_allclose(
        r[win.k0 :].mean(axis=0), calibrate.window_transient(g, site, win), rtol=1e-10, atol=1e-12
    )


def test_scale_factor_and_cross_coupling_times_earth_rate_look_like_bias():
    # 2 % scale factors and 300 arcsec cross-couplings times the Earth rate shift the
    # apparent bias by ~0.3 deg/h: far outside the 0.02 deg/h clean-sensor error above.
    b = simulate.bench(**SITE)
    errs = imu.errors(
        gyro_bias_deg_h=[5.0, -7.0, 3.0], gyro_scale_ppm=[2e4, -2e4, 2e4], gyro_cross_arcsec=300.0
    )
    _, th, dv = simulate.bench_record(b, 120.0, 100.0, errs)
    r = _calibrate(b, th, dv, align_s=60.0, control_s=60.0)
    b_eff = np.asarray(calibrate.effective_bias(errs, b.c_nb, b.lat)) / D
    est = np.asarray(r.bias_rad_s) / D
    np.testing.assert_allclose(est, b_eff, atol=0.02)
    assert np.max(np.abs(b_eff - np.asarray(errs.gyro_bias) / D)) > 0.2
    assert np.max(np.abs(est - np.asarray(errs.gyro_bias) / D)) > 0.2


@pytest.mark.parametrize(
    "attitude",
    [dict(), dict(roll_deg=0.8, pitch_deg=-0.6, heading_deg=37.0)],
    ids=["level-north", "tilted-heading-37"],
)
def test_bins_tek_bench_is_calibrated_within_0_35_deg_h(attitude):
    # ARW 0.01 deg/sqrt(h) over the 40 s averaging window: sigma ~0.095 deg/h, so
    # 0.35 deg/h is 3.7 sigma per axis (the bar); the reported sigma must cover
    # the actual error at 4 sigma.
    b = simulate.bench(**SITE, **attitude)
    for seed in (1, 2):
        errs = simulate.bins_tek_errors(jax.random.key(seed))
        _, th, dv = simulate.bench_record(b, 360.0, 100.0, errs, jax.random.key(10 + seed))
        r = _calibrate(b, th, dv)
        err = np.asarray(r.bias_rad_s - calibrate.effective_bias(errs, b.c_nb, b.lat)) / D
        assert np.all(np.abs(err) < 0.35), err
        assert np.all(np.abs(err) < 4 * np.asarray(r.std_rad_s) / D), err


def test_monte_carlo_scatter_is_near_the_statistical_limit_and_matches_the_reported_sigma():
    errs = simulate.bins_tek_errors(jax.random.key(0))
    # 60 s leveling + the default 60 s control: the window read-out uses the leveling only
    # for the levelled attitude (its error is part of the effective bias), so a shorter one
    # tests the same statistics at a third of the cost of the 300 s default
    recs = montecarlo.records(
        MC._replace(align_s=60.0, control_s=60.0), errs, 120, jax.random.key(5)
    )
    out = montecarlo.readout_errors(recs, _control(align_s=60.0), _effective_bias)
    est, sig = out.error / D, out.std / D
    r = out.results[-1]
    t_avg = r.control_s - r.settle_s
    limit = 0.01 / np.sqrt(t_avg / 3600.0)  # ARW / sqrt(T), deg/h
    rms = np.sqrt(np.mean(est**2, axis=0))
    # 1.3x the limit (the bar). With 120 seeds the RMS itself is known to
    # 1/sqrt(2*120) = 6.5 %, so a method at the limit passes with margin.
    assert np.all(rms < 1.3 * limit), (rms, limit)
    # The reported sigma matches the observed scatter within 20 % (issue's bar; the
    # sampling error of the scatter is 6.5 %).
    np.testing.assert_allclose(np.sqrt(np.mean(sig**2, axis=0)), est.std(axis=0), rtol=0.2)


def test_passport_cuts_the_navigation_errors_of_the_whole_record_by_far_more_than_10x():
    b = simulate.bench(**SITE)
    errs = simulate.bins_tek_errors(jax.random.key(7))
    _, th, dv = simulate.bench_record(b, 4250.0, 100.0, errs, jax.random.key(8))
    r = _calibrate(b, th[:36000], dv[:36000])  # the first 360 s only
    n_al = 30000  # navigate after a 300 s leveling
    s0 = align.align(dv[:n_al], b.heading, b.llh)
    raw = sins.run(s0, th[n_al:], dv[n_al:], DT, vertical="hold")
    fixed = sins.run(s0, th[n_al:] - r.bias_rad_s[None, :] * DT, dv[n_al:], DT, vertical="hold")
    v_raw = float(jnp.max(jnp.linalg.norm(raw.states.v_n[:, :2], axis=1)))
    v_fix = float(jnp.max(jnp.linalg.norm(fixed.states.v_n[:, :2], axis=1)))
    # The paper's claim is > 10x. Physics allows ~100x: the residual 0.1 deg/h against
    # 10 deg/h biases (the accelerometer terms are cancelled by the leveling).
    assert v_raw / v_fix > 10.0
    assert v_raw / v_fix > 30.0, (v_raw, v_fix)


def test_readout_is_differentiable_in_the_gains():
    # d(mean read-out)/d(K) through the controlled scan equals a central difference.
    b = simulate.bench(**SITE)
    errs = imu.errors(gyro_bias_deg_h=[-9.0, 11.0, -10.0], arw_deg_sqrt_h=0.01)
    _, th, dv = simulate.bench_record(b, 40.0, 100.0, errs, jax.random.key(3))
    s0 = b.true_state()

    def readout(k):
        g = control.gains(k[0], k[1], k[2])
        out = sins.run(s0, th, dv, DT, vertical="hold", feedback=control.ControlRates(g, b.c_nb))
        return jnp.sum(jnp.mean(out.omega_c_n[2000:], axis=0))

    k0 = jnp.array([0.5, 0.0127, 1.0])
    g = jax.grad(readout)(k0)
    eps = k0 * 1e-4  # relative steps: the read-out is smooth in K on this scale
    fd = [
        (readout(k0.at[i].add(eps[i])) - readout(k0.at[i].add(-eps[i]))) / (2 * eps[i])
        for i in range(3)
    ]
    np.testing.assert_allclose(np.asarray(g), np.asarray(fd), rtol=1e-4, atol=1e-12)


def test_vmap_over_gains_equals_a_loop():
    b = simulate.bench(**SITE)
    errs = imu.errors(gyro_bias_deg_h=[3.0, -4.0, 5.0])
    _, th, dv = simulate.bench_record(b, 30.0, 100.0, errs)
    ks = control.Gains(
        k1=jnp.array([0.3, 0.5, 0.8]), k2=jnp.array([0.01, 0.0127, 0.02]), k3=jnp.ones(3)
    )

    def run(g):
        fb = control.ControlRates(g, b.c_nb)
        return sins.run(b.true_state(), th, dv, DT, vertical="hold", feedback=fb).omega_c_n

    batched = jax.vmap(run)(ks)
    for i in range(3):
        single = run(jax.tree.map(lambda x: x[i], ks))
        np.testing.assert_allclose(batched[i], single, rtol=1e-12, atol=1e-18)


def test_windows_longer_than_the_record_are_rejected():
    b = simulate.bench(**SITE)
    _, th, dv = simulate.bench_record(b, 100.0, 100.0, imu.no_errors())
    with pytest.raises(calibrate.InputError, match="shorter than align 300 s"):
        _calibrate(b, th, dv)
    with pytest.raises(calibrate.InputError, match="settle time"):
        _calibrate(b, th, dv, align_s=30.0, control_s=20.0, settle_s=25.0)


def test_a_moving_record_is_not_taken_for_a_bench():
    b = simulate.bench(**SITE)
    _, th, dv = simulate.bench_record(b, 120.0, 100.0, imu.no_errors())
    th = th.at[5000:5100, 2].add(np.radians(1.0) * DT)  # a 1 deg/s turn for one second
    with pytest.raises(calibrate.InputError, match="not a stationary bench"):
        _calibrate(b, th, dv, align_s=30.0, control_s=60.0)


def test_reported_sigma_matches_the_scatter_on_a_base_that_wanders():
    # A base that tilts and yaws by 20 arcsec (Gauss-Markov, 30 s), sensed by gyros and
    # accelerometers alike. The horizontal loops do not see a tilt (the accelerometers sense
    # the same rotation the gyros do), so x, y keep the quiet-bench scatter ARW/sqrt(T)
    # (0.095 deg/h over 40 s); the azimuth loop follows the yaw wander, so z errs by
    # ~sqrt(2) 20" sqrt(1 - e^-T/tau) / T ~ 0.5 deg/h. The reported sigma must follow both:
    # within 20 % of the scatter (issue's bar), x and y pooled and z alone: 112 logs know the
    # z scatter to 1/sqrt(224) = 6.7 % (3 of those sigmas), the pooled one to 4.7 %.
    b = simulate.bench(**SITE, roll_deg=0.5, pitch_deg=-0.4, heading_deg=90.6)
    errs = simulate.bins_tek_errors(jax.random.key(0))
    b_eff = np.asarray(calibrate.effective_bias(errs, b.c_nb, b.lat))
    record = jax.jit(lambda k: simulate.disturbed_bench_record(b, 180.0, 100.0, errs, k)[1:])
    est, sig = [], []
    for seed in range(112):
        th, dv = record(jax.random.key(7000 + seed))
        r = _calibrate(b, th, dv, align_s=120.0, control_s=60.0)
        est.append(np.asarray(r.bias_rad_s) - b_eff)
        sig.append(np.asarray(r.std_rad_s))
    est, sig = np.array(est) / D, np.array(sig) / D
    scatter = np.sqrt(np.mean(est**2, axis=0))
    limit = 0.01 / np.sqrt(40.0 / 3600.0)
    assert np.all(scatter[:2] < 1.3 * limit), scatter  # the tilt is cancelled
    assert scatter[2] > 3 * limit, scatter  # the yaw wander is not: z must report it
    reported = np.sqrt(np.mean(sig**2, axis=0))
    pooled = np.sqrt(np.mean(scatter[:2] ** 2))
    assert np.sqrt(np.mean(reported[:2] ** 2)) == pytest.approx(pooled, rel=0.2)
    assert reported[2] == pytest.approx(scatter[2], rel=0.2)


@pytest.mark.slow
def test_optimal_sigma_is_honest_per_bench_on_a_base_that_tilts_and_yaws():
    # The same wandering base as above (20 arcsec tilt and yaw, Gauss-Markov 30 s; 120 s
    # leveling + 60 s control, 12 of its records), the optimal read-out: each bench's error
    # against its own 1-sigma, chi2 per axis (mean of e^2 / sigma^2 over the benches) in
    # [0.25, 4], the RLG test's bar (neither under- nor overstated 2x): with 12 benches the
    # mean of chi2 with 1 dof each has a sampling sd of sqrt(2 / 12) = 0.41, so an honest
    # 1-sigma passes with margin. Pooled figures would hide a bench whose 1-sigma is 20x too
    # small: the fit of bench 0 here kept such a maximum (gyro density at its floor, the
    # tilt taking its noise, x 0.091 deg/h against a 1-sigma of 0.004) while the likelihood's
    # maximum, 262 units above, was where the plain Riccati solution returns NaN (the
    # velocity noise at its 1 nm/s floor, correlated with the attitude channels), and the
    # fit kept that start's start point as converged: chi2 40 / 48 / 0.5 then
    # (`statespace.steady_covariance_robust` evaluates the result now).
    b = simulate.bench(**SITE, roll_deg=0.5, pitch_deg=-0.4, heading_deg=90.6)
    errs = simulate.bins_tek_errors(jax.random.key(0))
    b_eff = np.asarray(calibrate.effective_bias(errs, b.c_nb, b.lat))
    record = jax.jit(lambda k: simulate.disturbed_bench_record(b, 180.0, 100.0, errs, k)[1:])
    chi2 = []
    for seed in range(12):
        th, dv = record(jax.random.key(7000 + seed))
        r = _calibrate(b, th, dv, align_s=120.0, control_s=60.0, readout="optimal")
        chi2.append(((np.asarray(r.bias_rad_s) - b_eff) / np.asarray(r.std_rad_s)) ** 2)
    chi2 = np.mean(chi2, axis=0)
    assert np.all((chi2 >= 0.25) & (chi2 <= 4.0)), chi2


def test_reported_sigma_holds_the_start_of_the_control_run_on_a_vibrating_base():
    # A base vibrating at 2 mm/s (a velocity white from sample to sample, horizontal), 15 s
    # of control after 60 s leveling, paper gains from 7.5 s. The control run starts at zero
    # velocity while the base moves at w(t0): a step the loops take for a velocity error,
    # still ringing at 7.5 s (e^-1.9), one event per record that the read-out series'
    # long-run variance cannot hold (without the start term the reported sigma is ~0.24
    # deg/h against an observed 0.5-0.6, measured). Within 25 % of the scatter, x and y
    # pooled: 80 errors know it to 1/sqrt(160) = 7.9 % (3.2 sigmas).
    errs = simulate.bins_tek_errors(jax.random.key(0))
    cfg = MC._replace(align_s=60.0, control_s=15.0, vibration_m_s=2e-3)
    recs = montecarlo.records(cfg, errs, 40, jax.random.key(9))
    kw = dict(align_s=60.0, control_s=15.0, settle_s=7.5)
    out = montecarlo.readout_errors(recs, _control(**kw), _effective_bias)
    est, sig = out.error / D, out.std / D
    start = np.array([np.asarray(r.start_std_rad_s) for r in out.results]) / D
    scatter = np.sqrt(np.mean(est**2, axis=0))
    reported = np.sqrt(np.mean(sig**2, axis=0))
    pooled = np.sqrt(np.mean(scatter[:2] ** 2))
    assert np.sqrt(np.mean(reported[:2] ** 2)) == pytest.approx(pooled, rel=0.25)
    # the start term is needed: without it the sigma (x, y pooled) falls outside the same
    # 25 % bar (measured: 0.35 against a scatter of 0.55 deg/h; the white and bounded
    # parts, through the transient correction `corrected_window`, are the rest)
    rest = np.sqrt(np.mean(reported[:2] ** 2 - np.mean(start[:, :2] ** 2, axis=0)))
    assert np.sqrt(np.mean(scatter[:2] ** 2)) > 1.25 * rest, (scatter, rest)


def _short_leveling_benches(key, n=40):
    """n quiet benches of 75 s (60 s leveling + 15 s control) at `MC_RATE_HZ`, each with its
    own BINS-TEK errors (`montecarlo.Records`)."""
    cfg = MC._replace(align_s=60.0, control_s=15.0)
    return montecarlo.records(cfg, simulate.bins_tek_errors, n, jax.random.key(key))


# A fast set of the kind the tuner picked for the plain average of a 15 s window (K1 0.28,
# K2 0.0164, K3 2.3): a slow horizontal mode (five time constants: 35 s) that the window
# mean barely sees. And the set it picks for the corrected read-out (`tune.tune` at 100 Hz):
# the fastest loops the sampling allows (K1 = K3 = K_max = 0.2 / dt), from the first sample.
FAST_GAINS = control.Gains(0.2808, 0.01641, 2.304)
KMAX_GAINS = control.Gains(20.0, 0.7031, 20.0)


def _rocking_bench(rng, b, seconds, rate_hz, errs, key):
    """A record of a base that rocks and vibrates (the issue's rocking benches): per axis two
    rocking lines of 5-40 urad at 0.3-4 Hz, sensed alike by gyros and accelerometers; a
    translation of 1-2 mm/s at 0.3-4 Hz on each navigation axis, and a 0.5 m lever arm
    between the rocking centre and the IMU (v = w x r); then the sensor's errors."""
    n, dt = int(round(seconds * rate_hz)), 1.0 / rate_hz
    t = np.arange(n + 1) * dt
    theta = np.zeros((n + 1, 3))
    for ax in range(3):
        for _ in range(2):
            a, f, ph = rng.uniform(5e-6, 40e-6), rng.uniform(0.3, 4.0), rng.uniform(0, 2 * np.pi)
            theta[:, ax] += a * np.sin(2 * np.pi * f * t + ph)
    th, dv = (np.asarray(x) for x in simulate.base_motion_increments(b, jnp.asarray(theta), dt))
    amp, f = rng.uniform(1e-3, 2e-3), rng.uniform(0.3, 4.0)
    v_n = amp * np.sin(2 * np.pi * f * t[:, None] + rng.uniform(0, 2 * np.pi, 3))
    lever = rng.normal(0.0, 1.0, 3)
    v_n = v_n + np.cross(np.gradient(theta, dt, axis=0), 0.5 * lever / np.linalg.norm(lever))
    dv = dv + np.diff(v_n, axis=0) @ np.asarray(b.c_nb)
    return simulate.apply_errors(errs, jnp.asarray(th), jnp.asarray(dv), dt, key)


@pytest.mark.slow
@pytest.mark.parametrize("sensor", ["fog-100-hz", "tactical-200-hz-south"])
def test_window_sigma_is_honest_on_rocking_and_vibrating_bases(sensor):
    # The rocking benches (`_rocking_bench`), any heading, +-3 deg tilt, 60 s + 60 s,
    # paper gains: BINS-TEK class at 100 Hz, latitudes +-20-60 deg; a tactical IMU
    # (0.15 deg/sqrt(h), 0.05 m/s/sqrt(h)) at 200 Hz, 33.9 S. The stationarity gate lets
    # them through (the vibration is the log's noise), and the window read-out's 1-sigma
    # (the long-run variance of its series: every bench is "moving") holds the scatter:
    # the bars, RMS at most 1.3x ARW / sqrt(60 s) and 1-sigma 0.8-1.25x the RMS,
    # pooled over 40 benches x 3 axes (the RMS known to 6.5 %; measured 1.21 / 1.24 and
    # 1.05 / 0.94). With the Allan fit weighted by its own points and both terms held
    # non-negative the 1-sigma was 0.83 / 0.73 of the RMS.
    fog = sensor.startswith("fog")
    rng = np.random.default_rng(21 if fog else 22)
    rate = 100.0 if fog else 200.0
    arw = 0.01 if fog else 0.15
    err, sig = [], []
    for i in range(40):
        lat = rng.uniform(20, 60) * rng.choice([-1, 1]) if fog else -33.9
        b = simulate.bench(lat_deg=lat, roll_deg=rng.uniform(-3, 3), pitch_deg=rng.uniform(-3, 3),
                           heading_deg=rng.uniform(0, 360))  # fmt: skip
        errs = (
            simulate.bins_tek_errors(jax.random.key(i))
            if fog
            else imu.errors(
                gyro_bias_deg_h=rng.normal(0, 5, 3), accel_bias_mg=rng.normal(0, 1, 3),
                arw_deg_sqrt_h=0.15, vrw_m_s_sqrt_h=0.05,
            )
        )  # fmt: skip
        th, dv = _rocking_bench(rng, b, 120.0, rate, errs, jax.random.key(500 + i))
        r = calibrate.calibrate_control(th, dv, 1.0 / rate, llh=b.llh, heading_ref_rad=b.heading,
                                        align_s=60.0, control_s=60.0)  # fmt: skip
        err.append(np.asarray(r.bias_rad_s) - np.asarray(_effective_bias(b, errs)))
        sig.append(np.asarray(r.std_rad_s))
    rms = float(np.sqrt(np.mean(np.array(err) ** 2))) / D
    limit = arw / np.sqrt(60.0 / 3600.0)
    assert rms < 1.3 * limit, rms / limit
    ratio = float(np.sqrt(np.mean(np.array(sig) ** 2))) / D / rms
    assert 0.8 <= ratio <= 1.25, ratio


@pytest.mark.parametrize(
    "gains, settle_s",
    [(control.paper_gains(), 10.0), (FAST_GAINS, 1.5), (KMAX_GAINS, 0.0)],
    ids=["paper", "fast", "kmax"],
)
def test_window_corrected_for_the_transient_has_an_honest_sigma_after_a_short_leveling(
    gains, settle_s
):
    # 60 s leveling, 15 s control, 40 benches with drifts of ~10 deg/h. Paper gains from
    # 10 s: the window still holds the rise of the rates from 0 to the drift (e^-2.5 of it,
    # ~0.37 deg/h), a known linear function of the drift, (I + M) eps; corrected by
    # (I + M)^-1 it leaves the noise, amplified by the same map, and the 1-sigma must follow
    # it. Fast gains from 1.5 s: a slow mode the window barely sees. Both ways the bar is
    # 25 %: x and y pooled, 80 errors know the RMS to 1/sqrt(160) = 8 %, so 25 % is 3 of
    # its sigmas. The paper's plain average of the same records keeps the transient: with
    # paper gains its RMS is > 1.5x the corrected one (the transient is most of its error).
    recs = _short_leveling_benches(7300)
    kw = dict(align_s=60.0, control_s=15.0, gains=gains, settle_s=settle_s)
    out = montecarlo.readout_errors(recs, _control(**kw), _effective_bias)
    assert all(r.model["transient_correction"] and r.readout == "window" for r in out.results)
    p = montecarlo.readout_errors(recs, _control(correct_transient=False, **kw), _effective_bias)
    assert all(r.readout == "window-plain" for r in p.results)
    est, sig, plain = (x[:, :2] / D for x in (out.error, out.std, p.error))
    rms, reported = np.sqrt(np.mean(est**2)), np.sqrt(np.mean(sig**2))
    np.testing.assert_allclose(reported, rms, rtol=0.25)
    if settle_s == 10.0:
        assert np.sqrt(np.mean(plain**2)) > 1.5 * rms, (np.sqrt(np.mean(plain**2)), rms)


RLG = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "real"
RLG_LOG = RLG / "psins_lasergyro_static_1847s.csv.gz"
RLG_WINDOWS_S = (630.0, 780.0, 1050.0, 1200.0, 1320.0)


def _rlg_windows(method):
    """Estimates and reported sigmas [rad/s] (5, 3) of the five quiet RLG windows."""
    from binscal_jax import io

    log = io.read_imu_log(RLG_LOG)
    llh = jnp.array([np.radians(log.lat_deg), np.radians(log.lon_deg), log.alt_m])
    est, sig = [], []
    for w in RLG_WINDOWS_S:
        k0, n = int(round(w / log.dt)), int(round(180.0 / log.dt))
        r = method(
            jnp.asarray(log.dtheta[k0 : k0 + n]), jnp.asarray(log.dv[k0 : k0 + n]), log.dt,
            llh=llh, heading_ref_rad=np.radians(90.6), align_s=120.0, control_s=60.0,
        )  # fmt: skip
        est.append(np.asarray(r.bias_rad_s))
        sig.append(np.asarray(r.std_rad_s))
    return np.array(est), np.array(sig)


def _chi2_per_dof(est, sig):
    return np.sum((est - est.mean(axis=0)) ** 2 / sig**2, axis=0) / (len(est) - 1)


@pytest.mark.skipif(not RLG_LOG.exists(), reason="shared/data/real is not available")
def test_reported_sigma_is_honest_on_the_recorded_ring_laser_gyro_log():
    # Five windows of a parked vehicle (120 s leveling + 60 s control, heading 90.6 from the
    # file header): the window-to-window scatter against the reported sigma. chi2 per degree
    # of freedom in [0.25, 4] (issue's bar: neither under- nor overstated by more than 2x);
    # x, y pooled (8 dof), z alone (4 dof). The old estimate gave 1.5e-4 (x, y) and 0.09 (z).
    est, sig = _rlg_windows(calibrate.calibrate_control)
    chi2 = _chi2_per_dof(est, sig)
    assert 0.25 <= chi2[:2].mean() <= 4.0, chi2
    assert 0.25 <= chi2[2] <= 4.0, chi2


@pytest.mark.skipif(not RLG_LOG.exists(), reason="shared/data/real is not available")
def test_static_average_on_the_rlg_log_is_honest_and_15x_worse_than_the_control_read_out():
    # The average keeps the base's rocking the gyros sense (the horizontal loops cancel it
    # against the accelerometers): x, y scatter ~0.15 / 0.07 deg/h against the control
    # read-out's 0.003 / 0.009 (ratios ~50 and ~8, their RMS ~36). Its own sigma passes the
    # same chi2 bar; the ratio's RMS above the 15 the name claims.
    from binscal_jax.calib import average

    est, sig = _rlg_windows(average.calibrate_average)
    chi2 = _chi2_per_dof(est, sig)
    assert 0.25 <= chi2[:2].mean() <= 4.0, chi2
    assert 0.25 <= chi2[2] <= 4.0, chi2
    est_c, _ = _rlg_windows(calibrate.calibrate_control)
    ratio = est.std(axis=0, ddof=1)[:2] / est_c.std(axis=0, ddof=1)[:2]
    assert np.sqrt(np.mean(ratio**2)) > 15.0, ratio


def test_static_average_reaches_arw_over_sqrt_t_on_a_quiet_bench_and_reports_it():
    # Quiet bench: the 60 s mean of white gyro noise, ARW/sqrt(60 s) = 0.077 deg/h; the
    # Earth rate is projected with the levelled attitude (0.1 mg accelerometer biases tilt it
    # by 1e-4 rad: 1e-4 x 15 deg/h = 0.0015 deg/h, negligible). 40 logs know each axis's
    # RMS to 11 %: RMS within 1.3x the limit (2.7 of those sigmas); the sigma within 20 % of
    # the RMS pooled over the three axes (120 errors know it to 6.5 %: 3 sigmas).
    from binscal_jax.calib import average

    errs = simulate.bins_tek_errors(jax.random.key(0))
    recs = montecarlo.records(
        MC._replace(align_s=300.0, control_s=60.0), errs, 40, jax.random.key(50)
    )
    out = montecarlo.readout_errors(
        recs,
        lambda b, th, dv, dt: average.calibrate_average(
            th, dv, dt, llh=b.llh, heading_ref_rad=b.heading
        ),
        _effective_bias,
    )
    est, sig = out.error / D, out.std / D
    rms = np.sqrt(np.mean(est**2, axis=0))
    limit = 0.01 / np.sqrt(60.0 / 3600.0)
    assert np.all(rms < 1.3 * limit), (rms, limit)
    assert np.sqrt(np.mean(sig**2)) == pytest.approx(np.sqrt(np.mean(est**2)), rel=0.2)


@pytest.mark.parametrize("base", ["quiet", "tilting"])
def test_passport_names_the_window_sigmas_fit_whose_white_density_is_the_gyros_own(base):
    # The window read-out's 1-sigma is the read-out series' Allan fit N^2/tau + 3 Q^2/tau^2;
    # the passport carries it. On a bench that tilts and yaws 20 arcsec (Gauss-Markov 30 s,
    # sensed alike) the loops cancel the tilt, so N on x, y is the gyros' own white density
    # (0.01 deg/sqrt(h)) while the raw gyros' Allan fit reads the base's motion (measured
    # 0.086); z follows the yaw. 1200 s (300 s leveling): the fit leans on its shortest
    # taus (8 s of 1180 s), whose overlapping Allan points know one axis's N to ~10 %
    # (measured over 3 seeds x 3 axes), so the RMS over the pooled axes is known to ~7 %:
    # within 20 % (3 of those), and the raw fit's 8.6x is far outside it.
    b = simulate.bench(**SITE)
    errs = imu.errors(gyro_bias_deg_h=[3.0, -2.0, 5.0], arw_deg_sqrt_h=0.01, vrw_m_s_sqrt_h=0.005)
    record = simulate.bench_record if base == "quiet" else simulate.disturbed_bench_record
    _, th, dv = record(b, 1200.0, 100.0, errs, jax.random.key(0))
    r = _calibrate(b, th, dv, align_s=300.0, control_s=900.0)
    m = r.model
    assert m["sigma_from"] == calibrate.WINDOW_SIGMA
    assert m["readout_series_s"] == pytest.approx(1200.0 - r.settle_s)
    white = np.asarray(m["readout_white_deg_sqrt_h"])
    axes = slice(0, 3) if base == "quiet" else slice(0, 2)
    assert np.sqrt(np.mean(white[axes] ** 2)) == pytest.approx(0.01, rel=0.2), white
    raw, _ = calibrate.fit_noise(np.asarray(th) / DT, DT, 300.0)
    if base == "tilting":
        assert np.all(raw[:2] / units.DEG_PER_SQRT_H > 3 * 0.01), raw / units.DEG_PER_SQRT_H
    # the figures are the 1-sigma's parts: N / sqrt(T) and sqrt(2) Q / T before the
    # transient correction
    t = r.control_s - r.settle_s
    np.testing.assert_allclose(
        white * units.DEG_PER_SQRT_H / np.sqrt(t), np.asarray(r.noise_std_rad_s), rtol=1e-12
    )


def test_long_run_variance_of_a_short_series_is_not_read_low():
    # The window read-out's 1-sigma (`readout_std`) on a short series: 100 s of white noise at
    # 100 Hz (N = 1), Allan points from 5 s to a quarter of it, the variance of a 40 s mean
    # against N^2 / T over 300 series. Each estimate scatters ~0.6 of itself (a handful of
    # Allan degrees of freedom), so the mean is known to 3.5 %: within 12 % (3.4 of those).
    # The fit weighted by its own points with both terms held non-negative read 0.67 here,
    # the understatement of the 1-sigma on rocking benches (0.73x on a tactical IMU).
    rng = np.random.default_rng(0)
    dt, t_avg = 0.01, 40.0
    var = []
    for _ in range(300):
        rate = rng.normal(0.0, 1.0, (10000, 1)) / np.sqrt(dt)  # N = 1
        white, bounded = calibrate.readout_std(rate, dt, t_avg, 5.0)
        var.append(float(white[0] ** 2 + bounded[0] ** 2))
    assert np.mean(var) * t_avg == pytest.approx(1.0, abs=0.12)


def test_accelerometer_bias_floor_is_the_earth_rate_mis_projected_through_the_tilt():
    # 5, -4, 2 mg accelerometer biases tilt the levelled attitude by ~6 mrad horizontally;
    # the nonlinear run (control loop and static average) must show C_bn (w_ie x Phi_a) of
    # effective_bias: ~0.01 deg/h per mg (0.05-0.06 deg/h here). Without the term the
    # estimates miss by that; with it, they match to the clean-sensor residual (0.003 deg/h
    # averaged transient for the control loop, < 1e-3 for the average).
    from binscal_jax.calib import average

    b = simulate.bench(**SITE, roll_deg=0.8, pitch_deg=-0.6, heading_deg=37.0)
    errs = imu.errors(gyro_bias_deg_h=[-9.0, 11.0, -10.0], accel_bias_mg=[5.0, -4.0, 2.0])
    _, th, dv = simulate.bench_record(b, 160.0, 100.0, errs)
    kw = dict(llh=b.llh, heading_ref_rad=b.heading, align_s=60.0, control_s=100.0)
    ctrl = calibrate.calibrate_control(th, dv, DT, settle_s=40.0, **kw).bias_rad_s
    ctrl = np.asarray(ctrl) / D
    avg = np.asarray(average.calibrate_average(th, dv, DT, **kw).bias_rad_s) / D
    with_a = np.asarray(calibrate.effective_bias(errs, b.c_nb, b.lat, b.alt)) / D
    without = np.asarray(calibrate.effective_bias(errs, b.c_nb, b.lat, b.alt, accel=False)) / D
    term = with_a - without
    horizontal_mg = np.hypot(5.0, 4.0)  # roughly: the bench is tilted < 1 deg
    per_mg = np.linalg.norm(term[:2]) / np.sqrt(2) / horizontal_mg
    assert 0.006 < per_mg < 0.016, per_mg  # the 0.008-0.014 deg/h per mg
    np.testing.assert_allclose(ctrl, with_a, atol=0.005)
    np.testing.assert_allclose(avg, with_a, atol=0.001)
    assert np.all(np.abs(ctrl - without) > 0.03) and np.all(np.abs(avg - without) > 0.03)
    # the floor for an unknown direction bounds the term of this direction
    floor = calibrate.accel_tilt_floor(b.c_nb, b.lat, horizontal_mg * units.MG) / D
    assert np.all(np.abs(term) <= 1.05 * floor), (term, floor)


# --- the optimal read-out ------------------------------------------------------------------


def test_optimal_readout_of_a_clean_sensor_is_the_effective_bias_with_no_settle_time():
    # No noise: the filter's estimate is the drift of the sampled model; what is left is the
    # mismatch between that linear model and the nonlinear SINS (< 1e-3 deg/h).
    b = simulate.bench(**SITE, roll_deg=0.5, heading_deg=37.0)
    errs = imu.errors(gyro_bias_deg_h=[-9.0, 11.0, -10.0], accel_bias_mg=[0.1, -0.1, 0.1])
    _, th, dv = simulate.bench_record(b, 75.0, 100.0, errs)
    r = _calibrate(b, th, dv, align_s=60.0, control_s=15.0, readout="optimal")
    expected = np.asarray(calibrate.effective_bias(errs, b.c_nb, b.lat)) / D
    np.testing.assert_allclose(np.asarray(r.bias_rad_s) / D, expected, atol=0.005)
    assert r.readout == "optimal" and r.settle_s == 0.0


def test_optimal_readout_reaches_the_record_limit_at_60_s_plus_15_s_with_an_honest_sigma():
    # 60 s leveling + 15 s control: the optimal read-out is the fitted model's posterior
    # over every second the gyros sat still, so its limit is ARW / sqrt(75 s) (the issue's
    # bar: RMS within 1.2x of it), half the control window's own ARW / sqrt(15 s); its
    # 1-sigma within 25 % of the observed RMS. 20 benches x 3 axes pooled (each bench a
    # likelihood fit of a few seconds): the RMS is known to 1/sqrt(120) = 9 %, so the bar
    # here is 1.2x + 1 sigma = 1.3x; the reported 1-sigma hardly scatters (every fit's
    # density is known to ~1 %), so its ratio to the RMS carries the same 9 %: 25 % is 2.7
    # sigma. The window read-out of the same records (paper gains, from 7.5 s) is far worse.
    recs = _short_leveling_benches(9000, n=20)
    kw = dict(align_s=60.0, control_s=15.0)
    out = montecarlo.readout_errors(recs, _control(readout="optimal", **kw), _effective_bias)
    assert [r.settle_s for r in out.results] == [0.0] * recs.n_seeds
    est, sig = out.error, out.std
    win = montecarlo.readout_errors(recs, _control(settle_s=7.5, **kw), _effective_bias).error
    rms = lambda x: float(np.sqrt(np.mean((np.array(x) / D) ** 2)))
    limit = 0.01 / np.sqrt(75.0 / 3600.0)
    assert rms(est) < 1.3 * limit, (rms(est), limit)
    assert rms(sig) == pytest.approx(rms(est), rel=0.25)
    assert rms(win) > 2.0 * rms(est)


@pytest.mark.skipif(not RLG_LOG.exists(), reason="the shared RLG log is not here")
def test_optimal_readout_does_not_re_add_the_rocking_of_a_parked_vehicle():
    # The RLG log (shared/data/real/README.md), windows at 630 ... 1320 s, 120 s leveling +
    # 60 s control, heading 90.6: the filter must see the moving base (reference tilts
    # re-add 0.15 deg/h of rocking there), so its x, y scatter stays within 1.2x the window
    # read-out's; its 1-sigma must neither under- nor overstate the window-to-window
    # scatter by more than 2x (the bar, chi^2 per dof in [0.25, 4]; with 4 dof a
    # right sigma falls below 0.25 with 9 % probability and above 4 with 0.3 %).
    # z: the parked vehicle's heading creeps slower than a 180 s window (a converged fit of
    # one window puts its z gyro density at the floor: its heading is a line plus fast
    # noise; without a prior the z chi2/dof was 2.2-8.6 as the fit's path moved one
    # window's estimate), and no single record tells that creep from the z drift. The
    # issue makes it a stated prior; the one given here is what a user reads off `binscal
    # allan` of the whole log for the z gyro, on U alone (an upper figure: the deviation
    # has not turned, so z is checked for not understating). The creep is shared by windows
    # closer than its correlation time, so the scatter of the five windows sees only its
    # part that differs between them: chi^2 (`consistency.chi2_per_dof`) takes each
    # window's z variance as the fit's own part plus the prior's window mean, the latter
    # correlated between windows as the Gauss-Markov process is (`wander_window_cov`; the
    # own part is what the reported variance holds beyond it, `record_cov`).
    from binscal_jax import io
    from binscal_jax.calib import consistency
    from binscal_jax.noise import allan

    log = io.read_imu_log(RLG_LOG, {"heading_deg": 90.6})
    llh = jnp.array([np.radians(log.lat_deg), np.radians(log.lon_deg), log.alt_m])
    # z: no Gauss-Markov hump (its deviation falls to the longest tau, 616 s), so the prior
    # is the wander that peaks there, from the unresolved bias instability
    # (`allan.gauss_markov_prior`: 0.056 deg/h, 325 s): a bound at that correlation time
    rep = allan.noise_report(log.dtheta, log.dv, log.dt)
    creep_deg_h, tau_s = allan.gauss_markov_prior(
        rep["gyro_bias_instability_deg_h"][2], rep["gyro_bias_instability_tau_s"][2]
    )
    assert creep_deg_h > 0.0 and tau_s > 180.0, rep  # a creep slower than a window
    windows = np.array([630.0, 780.0, 1050.0, 1200.0, 1320.0])
    out = {}
    runs = {
        "window": {},
        "optimal": dict(
            readout="optimal",
            corr_time_s=float(tau_s),
            bias_instability=(0.0, 0.0, float(creep_deg_h) * D),
        ),
    }
    for name, kw in runs.items():
        est, sig = [], []
        for w in windows:
            k0 = int(round(w / log.dt))
            r = calibrate.calibrate_control(
                jnp.asarray(log.dtheta[k0:]), jnp.asarray(log.dv[k0:]), log.dt, llh=llh,
                heading_ref_rad=np.radians(90.6), align_s=120.0, control_s=60.0, **kw,
            )  # fmt: skip
            est.append(np.asarray(r.bias_rad_s) / D)
            sig.append(np.asarray(r.std_rad_s) / D)
        out[name] = np.array(est), np.array(sig)
    scatter = {ro: e.std(axis=0, ddof=1) for ro, (e, _) in out.items()}
    assert np.all(scatter["optimal"][:2] <= 1.2 * scatter["window"][:2]), scatter
    e, s = out["optimal"]
    # x, y: no prior there, independent between windows (pooled: 8 dof)
    creep = consistency.wander_window_cov(windows, 180.0, float(creep_deg_h), float(tau_s))
    chi2 = consistency.chi2_per_dof(e, consistency.record_cov(s, [None, None, creep]))
    # z against an upper figure of the creep can be judged one way only: not understated.
    # (Measured 0.63 under this test run's XLA flags and 0.11 in notebook 06 without them:
    # the fit's path, and each window's own z part, move with the rounding.)
    assert 0.25 <= chi2[:2].mean() <= 4.0 and chi2[2] <= 4.0, (chi2, e, s)


# optimal: 80 likelihood fits of the model with its wander states (~10 s each on 2 cores)
@pytest.mark.parametrize("readout", ["window", pytest.param("optimal", marks=pytest.mark.slow)])
def test_sigma_with_a_stated_wander_prior_is_honest_against_the_constant_bias(readout):
    # A FOG-class quiet bench whose gyro biases wander (first-order Gauss-Markov, 0.1 deg/h,
    # tau 100 s) around the constant bias; 60 s leveling + 60 s control. No record can tell
    # a wander slower than itself from the bias, so the error against the constant bias
    # holds the wander's mean over the averaging time; with the prior given
    # (`bias_instability`, `corr_time_s`) the 1-sigma must hold it too: within 25 % of the
    # RMS (x, y, z pooled: 120 errors know the RMS to 1/sqrt(240) = 6.5 %, 25 % is ~4 of
    # its sigmas). Without the prior the 1-sigma holds the white noise alone: N^2 / T of a
    # FOG-class gyro (~0.01 deg/sqrt(h) over ~45 s: 0.008 (deg/h)^2) against the wander's
    # window-mean variance (~0.007), a ratio of ~1 / sqrt(1 + 0.9) = 0.73 to the 1-sigma
    # with the prior. Both come from the same record's noise fit, so their ratio carries
    # none of the 6.5 % sampling error of the RMS (against which a 0.75 bar on an expected
    # 0.71 failed on other seeds): below 0.85 says the prior holds a term the bare sigma
    # lacks, and with the first bar that the bare sigma understates the error.
    b = simulate.bench(**SITE, roll_deg=0.4, heading_deg=120.0)
    wander = dict(bias_instability=0.1 * D, corr_time_s=100.0)
    est, sig, bare = [], [], []
    for seed in range(40):
        errs = simulate.bins_tek_errors(jax.random.key(600 + seed))
        errs = eqx.tree_at(
            lambda e: (e.gyro_bi_sigma, e.gyro_bi_tau),
            errs,
            (jnp.asarray(0.1 * D), jnp.asarray(100.0)),
        )
        _, th, dv = simulate.bench_record(b, 120.0, 100.0, errs, jax.random.key(6600 + seed))
        kw = dict(align_s=60.0, control_s=60.0, readout=readout)
        r = _calibrate(b, th, dv, **kw, **wander)
        assert r.model["corr_time_s"] == 100.0
        est.append(np.asarray(r.bias_rad_s - calibrate.effective_bias(errs, b.c_nb, b.lat)))
        sig.append(np.asarray(r.std_rad_s))
        bare.append(np.asarray(_calibrate(b, th, dv, **kw).std_rad_s))
    rms = lambda x: float(np.sqrt(np.mean(np.array(x) ** 2)))
    assert rms(sig) == pytest.approx(rms(est), rel=0.25), (rms(sig) / D, rms(est) / D)
    assert rms(bare) < 0.85 * rms(sig), (rms(bare) / D, rms(sig) / D, rms(est) / D)


def test_bad_wander_priors_are_refused_with_one_line():
    b = simulate.bench(**SITE)
    _, th, dv = simulate.bench_record(b, 75.0, 100.0, imu.no_errors())
    kw = dict(align_s=60.0, control_s=15.0)
    bad = [(-1.0, 10.0, "--bias-instability-deg-h"), (np.nan, 10.0, "--bias-instability-deg-h"),
           (1e-6, -5.0, "--corr-time-s"), (1e-6, 0.0, "go together"), (0.0, 30.0, "go together"),
           ((1e-6, 1e-6), 30.0, "or three"), ((0.0, np.inf, 1e-6), 30.0, "finite and >= 0"),
           ((0.0, 0.0, 0.0), 30.0, "go together")]  # fmt: skip
    for bi, tau, flag in bad:
        with pytest.raises(calibrate.InputError, match=flag):
            _calibrate(b, th, dv, bias_instability=bi, corr_time_s=tau, **kw)

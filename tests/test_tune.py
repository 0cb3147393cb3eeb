"""The tuner: objective against the nonlinear Monte Carlo, gradients, optimum, acceptance."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from binscal_jax import units
from binscal_jax.calib import calibrate
from binscal_jax.cli import main as cli
from binscal_jax.errors import InputError
from binscal_jax.nav import control
from binscal_jax.sim import simulate
from binscal_jax.tuning import tune

from .helpers import central_difference

D = units.DEG_PER_H
SETUP15 = tune.Setup(control_s=15.0, bias=10.0 * D)  # ARW 0.01, VRW 0.005, 55.75 N, 100 Hz


def _pooled_rms(e):
    return float(np.sqrt(np.mean(np.asarray(e) ** 2)))


@pytest.mark.parametrize(
    ("gains", "settle_s", "tilt_urad"),
    [(control.paper_gains(), 7.5, 0.0), (control.gains(0.3, 0.02, 2.0), 9.0, 100.0)],
    ids=["paper-settle-7.5", "other-gains-base-tilt"],
)
def test_prediction_matches_the_nonlinear_monte_carlo_within_10_percent(gains, settle_s, tilt_urad):
    # 200 benches x 3 axes = 600 errors: the RMS is known to 1/sqrt(2 * 600) = 2.9 %, so
    # 10 % is > 3 sigma. The split has a transient part (paper gains from 7.5 s: ~1/3 of
    # the total) and, in the second case, a base-tilt part (100 urad: 80 % of the total
    # variance), so each has to be right.
    setup = SETUP15._replace(base_tilt=tilt_urad * 1e-6)
    pred = np.sqrt(np.mean(np.asarray(tune.window_split(gains, settle_s, setup).total)))
    err = tune.monte_carlo(gains, settle_s, setup, 200, jax.random.key(0))
    assert _pooled_rms(err) == pytest.approx(pred, rel=0.10)


@pytest.mark.parametrize("correct", [True, False], ids=["corrected", "plain"])
def test_the_window_monte_carlo_is_the_shipped_calibration_bench_by_bench(correct):
    # The vmapped Monte Carlo the predictions are checked against must be the read-out
    # `calibrate_control` ships (its leveling, control run, window and correction), not a
    # re-implementation: on the same records (a wander and per-axis noise included; 20 Hz,
    # which neither side depends on) the errors agree to rounding (1e-12 of the error's
    # scale: float64 over 1500 steps).
    setup = SETUP15._replace(
        dt=0.05,
        arw=(0.01 * units.DEG_PER_SQRT_H, 0.02 * units.DEG_PER_SQRT_H, 0.01 * units.DEG_PER_SQRT_H),
        bias_instability=0.1 * D, corr_time_s=50.0,
    )  # fmt: skip
    g, key = control.paper_gains(), jax.random.key(5)
    err = np.asarray(tune.monte_carlo(g, 7.5, setup, 3, key, correct=correct))
    th, dv, truth = tune._mc_records(jax.random.split(key, 3), setup)
    b = simulate.bench(np.degrees(setup.lat), 0.0, setup.alt)
    for i in range(3):
        r = calibrate.calibrate_control(
            th[i], dv[i], setup.dt, llh=b.llh, heading_ref_rad=float(b.heading), gains=g,
            align_s=setup.align_s, control_s=setup.control_s, settle_s=7.5,
            correct_transient=correct,
        )  # fmt: skip
        shipped = np.asarray(r.bias_rad_s) - np.asarray(truth[i])
        np.testing.assert_allclose(err[i], shipped, rtol=0, atol=1e-12 * np.max(np.abs(shipped)))


def test_per_axis_noise_reaches_the_axis_whose_loop_reads_it():
    # Accelerometer x 10x noisier than y, a vibration along y only: the loop reading gyro y's
    # drift runs on the velocity along x, so accelerometer x lands on axis y (predicted 3.3x
    # axis x) and the vibration on axis x. Prediction against the nonlinear Monte Carlo per
    # axis: 200 benches, each axis's RMS known to 1/sqrt(400) = 5 %: 15 % is 3 sigma.
    setup = SETUP15._replace(vrw=(0.05 / 60.0, 0.005 / 60.0, 0.005 / 60.0), vel_jitter=(0.0, 1e-3))
    g = control.paper_gains()
    pred = np.sqrt(np.asarray(tune.window_split(g, 7.5, setup).total))
    err = np.asarray(tune.monte_carlo(g, 7.5, setup, 200, jax.random.key(0)))
    np.testing.assert_allclose(np.sqrt(np.mean(err**2, axis=0)), pred, rtol=0.15)
    assert pred[1] > 2.5 * pred[0]


def test_wander_prediction_matches_the_nonlinear_monte_carlo_on_each_axis():
    # A Gauss-Markov bias wander stated per navigation axis (E, N, U = x, y, z on this level,
    # North-facing bench: 0.05, 0.1, 0.2 deg/h, tau 100 s) on a quiet FOG (ARW 0.002
    # deg/sqrt(h): the wander is 70-95 % of each axis's variance). The prediction is the
    # window mean's spread against the constant bias through the sampled loop; the Monte
    # Carlo draws the wander in the nonlinear simulation (`imu.gauss_markov`), at 20 Hz (the
    # sampled model is exact at any rate; K dt = 0.05). 400 benches:
    # each axis's RMS is known to 1/sqrt(800) = 3.5 %, so 12 % is 3.4 sigma. The white-noise
    # equivalent this replaced, or the figures' maximum put on every axis, miss x by > 25 %.
    setup = tune.Setup(
        control_s=60.0, dt=0.05, bias=10.0 * D, arw=0.002 * units.DEG_PER_SQRT_H,
        bias_instability=(0.05 * D, 0.1 * D, 0.2 * D), corr_time_s=100.0,
    )  # fmt: skip
    g = control.paper_gains()
    pred = np.sqrt(np.asarray(tune.window_split(g, 20.0, setup).total))
    err = np.asarray(tune.monte_carlo(g, 20.0, setup, 400, jax.random.key(3)))
    np.testing.assert_allclose(np.sqrt(np.mean(err**2, axis=0)), pred, rtol=0.12)
    bare = np.sqrt(np.asarray(tune.window_split(g, 20.0, setup._replace(corr_time_s=0.0)).total))
    assert np.all(bare < 0.55 * pred)  # the wander is most of what is predicted


def test_optimal_prediction_is_the_limit_of_the_whole_record():
    # The model's posterior on a quiet, unquantized bench is ARW^2 / T per axis with T every
    # second the gyros sat still, leveling + control (the identity with both end points
    # known; shared/ESTIMATION.md), to < 1 %: well below the control window's own limit.
    setup = SETUP15
    pred = np.sqrt(np.asarray(tune.optimal_split(setup).total))
    np.testing.assert_allclose(pred / D, tune.limit_deg_h(setup, record=True), rtol=0.01)
    assert np.all(pred / D < 0.5 * tune.limit_deg_h(setup))


def test_an_optimal_prediction_under_a_base_tilt_without_a_fitted_model_is_refused():
    # The window's base-tilt term is its start response; the optimal read-out has no such
    # term (a tilt is a fitted process of its model). Without a log's model the tuner used
    # to give the window's prediction under the optimal read-out's name (0.204 deg/h at
    # 20 urad, 15 s, against the quiet optimal 0.069): now it says what it needs, in the API
    # and in one line on the command line (`test_bad_tune_requests_are_one_clear_line`).
    setup = SETUP15._replace(base_tilt=20e-6)
    with pytest.raises(ValueError, match="fitted model"):
        tune.tune(setup, "optimal")
    with pytest.raises(ValueError, match="fitted model"):
        tune.split(control.paper_gains(), 0.0, setup, "optimal")
    assert tune.tune(setup, "window").readout == "window"  # the window's term is its own
    quiet = tune.tune(SETUP15, "optimal")
    assert quiet.readout == "optimal" and quiet.settle_s == 0.0


@pytest.mark.slow
def test_optimal_prediction_matches_a_monte_carlo_of_the_shipped_calibration():
    # The shipped path (`calibrate_control(readout="optimal")`: the likelihood fit of the
    # model on each record, then its posterior) scatters as predicted: 100 benches, 300
    # errors know the RMS to 4 %: 12 % is 3 of those sigmas (the bar is 10 %).
    setup = SETUP15
    pred = np.sqrt(np.asarray(tune.optimal_split(setup).total))
    err = tune.monte_carlo(control.paper_gains(), 0.0, setup, 100, jax.random.key(1), "optimal")
    assert _pooled_rms(err) == pytest.approx(float(np.mean(pred)), rel=0.12)


@pytest.mark.parametrize("correct", [True, False], ids=["corrected", "plain"])
def test_objective_gradient_matches_finite_differences(correct):
    setup = SETUP15._replace(base_tilt=10e-6)
    kmax = tune.k_max(setup)
    y0 = np.asarray(tune.y_from_gains(control.paper_gains(), kmax))
    model = tune._model(setup)
    f = jax.jit(lambda y: tune._cost(jnp.asarray(y), (jnp.asarray(5.0), model, kmax, 1.0, correct)))
    g = np.asarray(jax.grad(f)(jnp.asarray(y0)))
    fd = central_difference(f, y0, 1e-5)  # smooth in y on this scale
    np.testing.assert_allclose(g, fd, rtol=1e-5, atol=1e-9)


def test_tuner_recovers_the_optimum_from_different_starting_gains():
    # At a fixed settle time BFGS from gains 0.6x to 1.6x the optimum ends at the same gains
    # and cost: the optimum is a point, not where a start happens to stop. (Not from
    # everywhere: from an overdamped start, 1.6 K1 with 0.6 K2, BFGS runs to a second,
    # nearly undamped minimum at K1 ~ 0.003 with 1.5x the RMS; that is why `tune` starts
    # from the paper's gains and the classical design, see test_15_s_acceptance.) The
    # paper's plain average: its optimum trades the transient against the noise inside the
    # bounds, where the corrected read-out's runs to K_max (its limit, the gyros' own mean).
    setup = SETUP15
    settle = 3.0
    g_opt = tune.optimise_gains(setup, settle, control.paper_gains(), correct=False)
    c = lambda g: float(jnp.sum(tune.window_split(g, settle, setup, correct=False).total))
    for f in ((0.6, 1.6, 0.6), (0.8, 1.2, 0.8), (1.2, 0.8, 1.2), (0.6, 1.0, 1.0), (1.0, 1.0, 0.6)):
        start = control.gains(
            *(f[i] * float(getattr(g_opt, k)) for i, k in enumerate("k1 k2 k3".split()))
        )
        g = tune.optimise_gains(setup, settle, start, correct=False)
        assert c(g) == pytest.approx(c(g_opt), rel=1e-5)
        for k in ("k1", "k2", "k3"):
            assert float(getattr(g, k)) == pytest.approx(float(getattr(g_opt, k)), rel=2e-3)
        assert c(g) <= c(start)


def test_15_s_acceptance_tuned_window_beats_the_paper_and_nears_the_limit():
    # Issue 8: tuned `window` RMS <= 0.75x the paper's method (its gains, settle 10 s, the
    # plain average), <= 1.5x the limit ARW/sqrt(T) (the prediction is checked against the
    # Monte Carlo above).
    tuned = tune.tune(SETUP15)
    rms = float(np.sqrt(np.mean(tuned.rms_deg_h**2)))
    paper = tune.window_split(control.paper_gains(), 10.0, SETUP15, correct=False)
    paper10 = np.sqrt(np.mean(np.asarray(paper.total))) / D
    limit = tune.limit_deg_h(SETUP15)
    assert rms <= 0.75 * paper10, (rms, paper10)
    assert rms <= 1.5 * limit, (rms, limit)
    # the baselines are never better than the tuned set
    for base in (tune.best_settle(control.paper_gains(), SETUP15), tune.classical(SETUP15)):
        assert float(jnp.sum(base.split.total)) >= float(jnp.sum(tuned.split.total)) * (1 - 1e-6)


@pytest.mark.slow
def test_60_s_acceptance_tuned_window_within_1_15x_the_limit():
    setup = SETUP15._replace(control_s=60.0)
    tuned = tune.tune(setup)
    assert np.all(tuned.rms_deg_h <= 1.15 * tune.limit_deg_h(setup)), tuned.rms_deg_h


def test_optimal_prediction_from_a_log_is_the_sigma_calibrate_reports_on_the_same_record():
    # One model for the tuner and calibrate (issue 22): `binscal tune --from-log --readout
    # optimal` fits, on the log's record, the model calibrate's optimal read-out fits
    # (`calibrate.record_model`), so its prediction for that record is calibrate's 1-sigma:
    # the same fit from the same starts, its posterior covariance once from the fit's filter
    # and once from a filter on zeros (the covariance does not see the data): float rounding
    # apart, 1e-6. Physics of the fitted model on a quiet bench (ARW 0.01 deg/sqrt(h), 60 s
    # leveling + 15 s control): the posterior is the white-noise limit ARW/sqrt(75 s) to the
    # fitted density's own error (7500 samples of five channels: about 1 %; bar 10 %), and a
    # record 4x longer halves it (var ~ 1/T for white noise with the base's figures at their
    # floors: 2 %).
    from binscal_jax.calib import calibrate
    from binscal_jax.nav import imu
    from binscal_jax.sim import simulate

    b = simulate.bench(55.75, 37.62, 150.0)
    errs = imu.errors(gyro_bias_deg_h=[3.0, -2.0, 5.0], arw_deg_sqrt_h=0.01, vrw_m_s_sqrt_h=0.005)
    _, th, dv = simulate.bench_record(b, 75.0, 100.0, errs, jax.random.key(2))
    kw = dict(llh=b.llh, heading_ref_rad=float(b.heading), align_s=60.0)
    m, c_nb = calibrate.record_model(th, dv, 0.01, record_s=75.0, progress=False, **kw)
    r = calibrate.calibrate_control(th, dv, 0.01, control_s=15.0, readout="optimal", **kw)
    setup = tune.Setup(control_s=15.0, align_s=60.0, lat=float(b.lat), alt=150.0)
    tuned = tune.tune(setup, "optimal", model=m.params, c_nb=c_nb)
    assert tuned.readout == "optimal" and tuned.settle_s == 0.0
    pred = np.sqrt(np.asarray(tuned.split.total))
    np.testing.assert_allclose(pred, np.asarray(r.std_rad_s), rtol=1e-6)
    np.testing.assert_allclose(pred / D, 0.01 / np.sqrt(75.0 / 3600.0), rtol=0.10)
    longer = tune.optimal_split(setup._replace(control_s=240.0), m.params, c_nb)
    np.testing.assert_allclose(np.sqrt(np.asarray(longer.total)) / pred, 0.5, rtol=0.02)
    # the passport's figures say where the fit stopped: a finite gradient, as a JSON number
    summary = json.loads(json.dumps(calibrate.model_summary(m)))
    assert summary["fit_gradient_max"] == m.gradient_max and np.isfinite(m.gradient_max)


def test_cli_tune_prints_the_tuned_set_and_baselines_and_calibrate_applies_it(tmp_path, capsys):
    out = tmp_path / "tune.json"
    args = ["tune", "--control-s", "8", "--arw", "0.01", "--vrw", "0.005", "--bias-deg-h", "10"]
    assert cli.main([*args, "--json", "--out", str(out)]) == 0
    printed = json.loads(capsys.readouterr().out)
    saved = json.loads(out.read_text())
    assert printed == saved
    for k in ("k1", "k2", "k3", "settle_s", "readout"):
        assert k in saved
    assert len(saved["predicted_rms_deg_h"]) == 3
    assert [b["name"] for b in saved["baselines"]] == ["paper", "classical"]

    from .test_cli_calibrate import _write_bench_log

    log = tmp_path / "b.csv"
    _write_bench_log(log, 3)
    cal = ["calibrate", str(log), "--align-s", "60", "--control-s", "8", "--tuning", str(out)]
    assert cli.main(cal) == 0
    p = json.loads(capsys.readouterr().out)
    assert p["gains"] == {"k1": saved["k1"], "k2": saved["k2"], "k3": saved["k3"]}
    assert p["settle_s"] == pytest.approx(saved["settle_s"])
    assert cli.main([*cal, "--k1", "0.5"]) == 0  # an explicit flag overrides the file
    assert json.loads(capsys.readouterr().out)["gains"]["k1"] == 0.5


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--control-s", "-5"], "--control-s must be a positive number"),
        (["--control-s", "15", "--bias-instability-deg-h", "0.1"], "go together"),
        (
            ["--control-s", "15", "--bias-instability-deg-h", "0.1", "0.2", "--corr-time-s", "9"],
            "or three (E, N, U)",
        ),
        (
            [
                "--control-s",
                "15",
                "--bias-instability-deg-h",
                "0",
                "0",
                "nan",
                "--corr-time-s",
                "9",
            ],
            "finite and >= 0",
        ),
        (["--control-s", "15", "--arw", "-1"], "--arw must be a number >= 0"),
        (["--control-s", "15", "--from-log", "nope.csv"], "nope.csv"),
        (["--record-s", "50"], "must be longer than the --align-s 60 s"),
        (["--control-s", "15", "--start-s", "nan"], "--start-s must be a number >= 0"),
        (["--control-s", "15", "--readout", "optimal", "--base-tilt-urad", "20"], "--from-log"),
    ],
)
def test_bad_tune_requests_are_one_clear_line(capsys, extra, message):
    assert cli.main(["tune", *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1, err


def test_tune_from_a_log_shorter_than_the_record_it_tunes_for_is_refused(tmp_path, capsys):
    # The log's noise and its base's turn between leveling and control are read off a
    # stretch as long as the record tuned for; a shorter one was extrapolated silently (a
    # 5 s log gave an ARW of 0 on x) or broke inside the spectrum fit (0.2 s).
    from .test_cli_calibrate import _write_bench_log

    log = tmp_path / "b.csv"
    _write_bench_log(log, 0)  # 360 s
    args = ["tune", "--from-log", str(log), "--control-s", "15", "--start-s", "300"]
    assert cli.main(args) == 2
    err = capsys.readouterr().err.strip()
    assert "shorter than --start-s 300 + --align-s 60 + --control-s 15" in err, err
    assert len(err.splitlines()) == 1


@pytest.mark.parametrize(
    ("gains", "settle_s"),
    [(control.paper_gains(), 10.0), (control.gains(0.3, 0.005, 0.5), 10.0)],
    ids=["paper", "slow-loop"],
)
def test_vibration_prediction_matches_the_nonlinear_monte_carlo(gains, settle_s):
    # A base that vibrates (a horizontal velocity of 2 mm/s RMS, white per sample: real
    # motion, sensed by the accelerometers as w_k - w_{k-1}) on an otherwise near-perfect
    # sensor: the read-out error is what the loop makes of the vibration, in the window
    # (readout_covariance's vel_jitter) and at its start (velocity error -w_c, leveling
    # tilted by (w_c - w_0) / T_al). 120 benches x 2 horizontal axes: the pooled RMS is
    # known to 1/sqrt(2 * 240) = 4.6 %, so 15 % is a 3-sigma band. The start terms are most
    # of the slow loop's error (the window term alone predicts 7x too little), so dropping
    # or mis-signing them fails here.
    setup = tune.Setup(
        control_s=30.0, arw=1e-4 * units.DEG_PER_SQRT_H, vrw=1e-5 / 60, bias=0.0,
        vel_jitter=2e-3,
    )  # fmt: skip
    pred = np.sqrt(np.mean(np.asarray(tune.window_split(gains, settle_s, setup).total)[:2]))
    err = tune.monte_carlo(gains, settle_s, setup, 120, jax.random.key(11))
    assert _pooled_rms(np.asarray(err)[:, :2]) == pytest.approx(pred, rel=0.15)


def test_a_base_tilt_counts_by_its_step_from_the_leveling_mean_not_by_its_motion_in_control():
    # The tuner's base tilt is one step between the leveling's mean attitude and the start
    # of control (`analytic.start_cases` through the loop). Against calibrate itself, on the
    # same noisy record with and without a 100 urad tilt about East (the difference is the
    # tilt's effect: the estimate is linear in the inputs to second order, ~A = 1e-4):
    # a tilt over the first 10 s of control is sensed alike by gyros and accelerometers and
    # cancels (below 1e-3 of the step's effect); one over the last 10 s of leveling leaves
    # (1 - 1/12) A off the leveling mean, and moves x by that much of the tuner's start term
    # (2 %: the second-order terms and the sampled ramp).
    from binscal_jax.nav import imu

    b = simulate.bench(55.75, 37.62, 150.0)
    dt, tilt, n = 0.01, 100e-6, 7500  # 60 s leveling + 15 s control
    g, settle = control.paper_gains(), 7.5
    setup = tune.Setup(control_s=15.0, lat=float(b.lat), alt=150.0, base_tilt=tilt)
    step = float(np.sqrt(tune.window_split(g, settle, setup).disturbance[0]))
    t = np.arange(n + 1) * dt
    errs = imu.errors(arw_deg_sqrt_h=0.01, vrw_m_s_sqrt_h=0.005)
    kw = dict(llh=b.llh, heading_ref_rad=float(b.heading), align_s=60.0, control_s=15.0)

    def estimate(theta_e):
        theta = jnp.zeros((n + 1, 3)).at[:, 0].set(theta_e)
        th, dv = simulate.base_motion_increments(b, theta, dt)
        th, dv = imu.apply_errors(errs, th, dv, dt, jax.random.key(4))
        r = calibrate.calibrate_control(th, dv, dt, gains=g, settle_s=settle, **kw)
        return np.asarray(r.bias_rad_s)

    still = estimate(np.zeros(n + 1))
    in_control = estimate(tilt * np.clip((t - 60.0) / 10.0, 0.0, 1.0)) - still
    in_leveling = estimate(tilt * np.clip((t - 50.0) / 10.0, 0.0, 1.0)) - still
    assert np.max(np.abs(in_control)) < 1e-3 * step
    assert abs(in_leveling[0]) == pytest.approx((1.0 - 1.0 / 12.0) * step, rel=0.02)
    assert np.max(np.abs(in_leveling[1:])) < 0.01 * step


def test_per_axis_arw_sets_each_axis_noise_alone():
    # A tuple ARW (x, y, z) gives each axis the noise of a scalar setup with that axis's
    # figure: the loops are decoupled to the Earth-rate couplings (~1e-4 relative here).
    a, b = 0.01 * units.DEG_PER_SQRT_H, 0.05 * units.DEG_PER_SQRT_H
    g = control.paper_gains()
    per_axis = np.asarray(tune.window_split(g, 5.0, SETUP15._replace(arw=(a, a, b))).noise)
    only_a = np.asarray(tune.window_split(g, 5.0, SETUP15._replace(arw=a)).noise)
    only_b = np.asarray(tune.window_split(g, 5.0, SETUP15._replace(arw=b)).noise)
    np.testing.assert_allclose(per_axis[:2], only_a[:2], rtol=1e-3)
    np.testing.assert_allclose(per_axis[2], only_b[2], rtol=1e-3)
    lim = float(np.sqrt((2 * a**2 + b**2) / 3 / 15.0)) / D
    assert tune.limit_deg_h(SETUP15._replace(arw=(a, a, b))) == pytest.approx(lim, rel=1e-12)


def test_tuner_picks_only_gains_whose_1_sigma_calibrate_can_measure():
    # calibrate's window 1-sigma fits the long-run variance of the read-out series from 2
    # loop time constants on, on every base, so the series (leveling + control after the
    # settle time) must hold 4 of those: `measurable` says so before the tuner takes a set,
    # and calibrate refuses exactly the sets it rejects there, on a quiet bench as on a
    # wandering one.
    from binscal_jax.calib import calibrate
    from binscal_jax.sim import simulate

    setup = tune.Setup(control_s=15.0, align_s=30.0, bias=10.0 * D)
    slow, fast = control.gains(0.05, 2e-4, 0.05), control.paper_gains()
    assert tune.measurable(fast, 5.0, setup) and not tune.measurable(slow, 5.0, setup)
    b = simulate.bench(55.75, 37.62, 150.0)
    errs = simulate.bins_tek_errors(jax.random.key(2))
    kw = dict(llh=b.llh, heading_ref_rad=b.heading, align_s=30.0, control_s=15.0, settle_s=5.0)
    for record in (simulate.disturbed_bench_record, simulate.bench_record):
        _, th, dv = record(b, 45.0, 100.0, errs, jax.random.key(3))
        r = calibrate.calibrate_control(th, dv, 0.01, gains=fast, **kw)
        assert np.all(np.isfinite(np.asarray(r.std_rad_s)))
        with pytest.raises(InputError, match="1-sigma needs"):
            calibrate.calibrate_control(th, dv, 0.01, gains=slow, **kw)
    tuned = tune.tune(setup)
    assert tune.measurable(tuned.gains, tuned.settle_s, setup)


@pytest.fixture(scope="module")
def bench_logs():
    """1200 s at 100 Hz of one sensor (ARW 0.01 deg/sqrt(h), VRW 0.005 m/s/sqrt(h)) on a
    quiet base, a rocking one (20 arcsec Gauss-Markov tilt and yaw, 30 s, sensed alike) and
    a vibrating one (a 2 mm/s horizontal base velocity, white per sample)."""
    from binscal_jax.nav import imu
    from binscal_jax.sim import simulate

    b = simulate.bench(55.75, 37.62, 150.0)
    errs = imu.errors(gyro_bias_deg_h=[3.0, -2.0, 5.0], arw_deg_sqrt_h=0.01, vrw_m_s_sqrt_h=0.005)
    _, th, dv = simulate.bench_record(b, 1200.0, 100.0, errs, jax.random.key(1))
    _, th_r, dv_r = simulate.disturbed_bench_record(b, 1200.0, 100.0, errs, jax.random.key(1))
    dv_v = np.array(dv)
    w = 2e-3 * np.random.default_rng(0).normal(size=(dv_v.shape[0] + 1, 2))
    dv_v[:, :2] += np.diff(w, axis=0)
    # a sway: the base moves sideways (0.3 Hz, 2 mm/s^2, i.e. 200 urad of apparent 1 s tilt
    # as on the RLG log) without turning, which the accelerometers see and the gyros do not
    t = 0.01 * np.arange(1, dv_v.shape[0] + 1)
    dv_s = np.array(dv)
    dv_s[:, :2] += 0.01 * 2e-3 * np.stack([np.sin(1.9 * t), np.cos(1.9 * t)], axis=1)
    logs = {"quiet": (th, dv), "rocking": (th_r, dv_r), "vibrating": (th, dv_v)}
    logs["swaying"] = (th, dv_s)
    return b, {k: (np.asarray(a), np.asarray(v)) for k, (a, v) in logs.items()}


def test_noise_from_a_log_leaves_out_what_the_loops_cancel(bench_logs):
    # What the horizontal loops see of each base: the gyro's own ARW (rocking, sensed
    # alike by gyros and accelerometers, cancels), the accelerometer's VRW, the vibration
    # as a velocity; the azimuth loop sees the yaw wander. Tolerances: the horizontal
    # figures come from the residual's spectrum up to 1 Hz (256 s Welch segments of a
    # 1200 s record, ~8 averages a bin, x and y pooled). The ARW is read below ~0.05 Hz,
    # where a tenth-decade band holds 1-10 bins: ~10 % per band, a few bands: 25 %. The VRW
    # shows between 0.05 and 1 Hz on the quiet bench only (hundreds of bins): 20 %; the
    # vibration dominates 0.1-1 Hz on its bench: 10 %. The z ARW: Allan over tau to
    # 100 s, points within sqrt(tau / L) = 13-30 %: 25 %.
    # Each horizontal axis alone has half the bins: its own figure within sqrt(2) times
    # those tolerances, the mean of the two within them.
    b, logs = bench_logs
    arw, vrw = 0.01 * units.DEG_PER_SQRT_H, 0.005 / 60.0
    nz = {k: tune.noise_from_log(th, dv, 0.01, b.lat, b.alt, 60.0) for k, (th, dv) in logs.items()}

    def near(x, value, rel):  # per axis at sqrt(2) rel, their mean at rel
        x = np.asarray(x)
        each = np.all(np.abs(x / value - 1.0) < np.sqrt(2.0) * rel)
        return bool(each and abs(np.mean(x) / value - 1.0) < rel)

    for k in ("quiet", "rocking", "vibrating"):
        assert near(nz[k].arw[:2], arw, 0.25), (k, nz[k].arw)
    assert nz["quiet"].arw[2] == pytest.approx(arw, rel=0.25)
    assert near(nz["quiet"].vrw[:2], vrw, 0.20), nz["quiet"].vrw
    # no vibration: the fit's floor per axis (its f^2 term against the VRW's flat one near
    # 1 Hz) stays below a twentieth of the vibrating bench's 2 mm/s
    assert max(nz["quiet"].vel_jitter) < 0.1e-3 and max(nz["rocking"].vel_jitter) < 0.1e-3
    assert near(nz["vibrating"].vel_jitter, 2e-3, 0.10), nz["vibrating"].vel_jitter
    # rocking: the z gyro keeps the yaw wander (20 arcsec, 30 s: an Allan white term of
    # ~0.09 deg/sqrt(h), 9x the sensor's); the raw horizontal gyros carry the tilt's too,
    # which the residual removes
    assert nz["rocking"].arw[2] > 5 * arw
    from binscal_jax.calib import calibrate

    raw, _ = calibrate.fit_noise(logs["rocking"][0] / 0.01, 0.01, 100.0)
    assert np.all(raw[:2] > 3 * arw)
    # quiet, vibrating and swaying bases do not turn (the last two move the accelerometers'
    # 1 s tilt by ~280 and ~200 urad, the gyros see nothing); the rocking one does: its 1 s
    # tilt moves by ~20 arcsec = 97 urad against the leveling mean, in both sensors
    for k in ("quiet", "vibrating", "swaying"):
        assert nz[k].base_tilt < 5e-6, k
    assert 40e-6 < nz["rocking"].base_tilt < 150e-6


@pytest.mark.slow
def test_rocking_prediction_from_the_log_matches_calibrate_on_fresh_rocking_benches(bench_logs):
    # The tuner's setup from the rocking bench's 1200 s log (`noise_from_log`: Gauss-Markov
    # tilt and yaw of 20 arcsec, 30 s, sensed alike), its window prediction for the paper's
    # gains (60 s leveling + 60 s control, settle 20 s), against `calibrate_control` itself
    # on 80 fresh records of the same base (drifts of 10 deg/h): per axis the RMS is known
    # to 1/sqrt(160) = 8 %, so 20 % is 2.5 sigma, on x and y. z is the yaw's window
    # increment (0.6 deg/h), which `noise_from_log` takes for white noise (its z fit) and
    # overstates by 1.3x (benchmarks/RESULTS.md: a fitted yaw was tried and withdrawn); the
    # bar there is that z is not understated.
    from binscal_jax.nav import imu

    b, logs = bench_logs
    nz = tune.noise_from_log(*logs["rocking"], 0.01, b.lat, b.alt, 60.0)
    setup = tune.Setup(control_s=60.0, lat=float(b.lat), alt=b.alt, bias=10.0 * D, **nz._asdict())
    g = control.paper_gains()
    pred = np.sqrt(np.asarray(tune.window_split(g, 20.0, setup).total))
    record = jax.jit(lambda k, e: simulate.disturbed_bench_record(b, 120.0, 100.0, e, k)[1:])
    err = []
    for s in range(80):
        bias = 10.0 * np.asarray(jax.random.normal(jax.random.key(50 + s), (3,)))
        e = imu.errors(gyro_bias_deg_h=bias, arw_deg_sqrt_h=0.01, vrw_m_s_sqrt_h=0.005)
        th, dv = record(jax.random.key(700 + s), e)
        r = calibrate.calibrate_control(
            th, dv, 0.01, llh=b.llh, heading_ref_rad=float(b.heading), align_s=60.0,
            control_s=60.0, settle_s=20.0, gains=g,
        )  # fmt: skip
        err.append(np.asarray(r.bias_rad_s - calibrate.effective_bias(e, b.c_nb, b.lat)))
    rms = np.sqrt(np.mean(np.array(err) ** 2, axis=0))
    np.testing.assert_allclose(rms[:2], pred[:2], rtol=0.20)
    assert rms[2] < 1.2 * pred[2]


def test_the_setup_takes_each_figure_left_out_from_the_log_or_else_a_default(bench_logs):
    from binscal_jax.tuning import experiment

    # no log: the defaults in SI (0.01 deg/sqrt(h), 0.005 m/s/sqrt(h), 100 Hz, 10 deg/h,
    # 45 deg at sea level), and the figures given converted from display units
    s = experiment.setup_for(30.0)
    assert (s.arw, s.vrw, s.dt) == pytest.approx((0.01 * units.DEG_PER_SQRT_H, 0.005 / 60, 0.01))
    assert (s.lat, s.alt, s.bias, s.base_tilt) == pytest.approx((np.radians(45.0), 0.0, 10 * D, 0))
    s = experiment.setup_for(30.0, arw_deg_sqrt_h=0.02, base_tilt_urad=3.0, bias_deg_h=1.0)
    assert (s.arw, s.base_tilt, s.bias) == pytest.approx((0.02 * units.DEG_PER_SQRT_H, 3e-6, D))
    # the quiet bench's own ARW and VRW (within the tolerances of the test above), its
    # site and rate; a figure given overrides the log's, the others stay the log's
    b, logs = bench_logs
    th, dv = logs["quiet"]
    site = dict(lat_deg=55.75, alt_m=150.0, dt_s=0.01, dtheta=th, dv=dv)
    s = experiment.setup_for(60.0, **site)
    np.testing.assert_allclose(s.arw[:2], 0.01 * units.DEG_PER_SQRT_H, rtol=0.25 * np.sqrt(2))
    np.testing.assert_allclose(s.vrw[:2], 0.005 / 60.0, rtol=0.20 * np.sqrt(2))
    assert s.lat == pytest.approx(float(b.lat)) and s.alt == 150.0 and s.base_tilt < 5e-6
    given = experiment.setup_for(60.0, arw_deg_sqrt_h=0.03, **site)
    assert given.arw == pytest.approx(0.03 * units.DEG_PER_SQRT_H)
    assert given.vrw == s.vrw and given.vel_jitter == s.vel_jitter


def test_noise_from_a_log_keeps_each_axis_and_maps_it_to_its_loop(bench_logs):
    # A lopsided sensor and base: accelerometer x 4x noisier than y, vibration along x only.
    # The loop that reads gyro y's drift runs on the velocity along x, so the residual's y
    # column holds accelerometer x; noise_from_log must give the figures back per sensor
    # axis (tolerances per axis as in the test above: VRW 28 %, vibration 14 %).
    from binscal_jax.nav import imu

    b, logs = bench_logs
    errs = imu.errors(arw_deg_sqrt_h=0.01, vrw_m_s_sqrt_h=np.array([0.01, 0.0025, 0.005]))
    _, th, dv = simulate.bench_record(b, 1200.0, 100.0, errs, jax.random.key(2))
    nz = tune.noise_from_log(np.asarray(th), np.asarray(dv), 0.01, b.lat, b.alt, 60.0)
    assert nz.vrw[0] == pytest.approx(0.01 / 60.0, rel=0.28), nz.vrw
    assert nz.vrw[1] == pytest.approx(0.0025 / 60.0, rel=0.28), nz.vrw
    th_q, dv_q = logs["quiet"]
    dv_x = np.array(dv_q)
    w = 2e-3 * np.random.default_rng(3).normal(size=dv_x.shape[0] + 1)
    dv_x[:, 0] += np.diff(w)
    nz = tune.noise_from_log(th_q, dv_x, 0.01, b.lat, b.alt, 60.0)
    assert nz.vel_jitter[0] == pytest.approx(2e-3, rel=0.14), nz.vel_jitter
    assert nz.vel_jitter[1] < 0.1e-3, nz.vel_jitter


def test_a_noisy_azimuth_axis_does_not_choose_the_horizontal_settle_time():
    # The settle time is shared by the three loops, but the horizontal and azimuth gains are
    # decoupled, so the horizontal problem of (ARW, ARW, 30 ARW) is that of (ARW, ARW, ARW):
    # the horizontal RMS relative to its limit ARW/sqrt(T) must come out the same (5 %: the
    # settle grid's steps move it by ~1-2 %). A cost summed in absolute terms lets the z
    # axis (900x the variance) pick the settle time alone: 1.77x the limit instead of 1.19x
    # at 15 s (measured). The case of a parked vehicle's yaw wander (tune.noise_from_log).
    h = 0.01 * units.DEG_PER_SQRT_H
    ratio = {}
    for arw in ((h, h, h), (h, h, 30 * h)):
        s = tune.Setup(control_s=15.0, arw=arw, bias=10 * D)
        t = tune.tune(s)
        ratio[arw[2]] = t.rms_deg_h[:2] / (h / np.sqrt(15.0) / D)
    np.testing.assert_allclose(ratio[30 * h], ratio[h], rtol=0.05)

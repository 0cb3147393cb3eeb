"""The window read-out's covariance under the fitted state-space model (`model.window`)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from binscal_jax import units
from binscal_jax.calib import calibrate
from binscal_jax.model import analytic, statespace, window
from binscal_jax.nav import align, control, earth
from binscal_jax.sim import montecarlo, simulate

D = units.DEG_PER_H
LAT, ALT, DT = float(np.radians(55.75)), 150.0, 0.01


def _white(arw, vrw):
    """The model with white gyro and accelerometer noise only (the rest at its floors)."""
    return statespace.floors()._replace(n_g=jnp.full(3, arw), n_a=jnp.asarray(vrw))


@pytest.mark.parametrize("settle_s", [0.0, 20.0])
def test_under_white_noise_it_is_the_sampled_loops_readout_covariance(settle_s):
    # White gyro and accelerometer noise alone: the window mean's covariance is the exact
    # discrete propagation of `analytic.readout_covariance` (another construction: the
    # loop's own 5 states from known initial errors). What the model adds here is the
    # start: the accelerometers' noise in the leveling mean, a tilt error of
    # VRW / (g sqrt(T_al)) ~ 5e-7 rad that the loops take out within their settle time,
    # and the floors' measurement noise. From 20 s (five time constants) it is gone to
    # 1e-5 of the variance; from 0 s it adds ~0.1 % (the rise of the rates from the tilt).
    arw, vrw = 0.01 * units.DEG_PER_SQRT_H, 0.002 * units.M_S_PER_SQRT_H
    g = control.paper_gains()
    k0 = int(round(settle_s / DT))
    cov = window.window_covariance(
        _white(arw, vrw), LAT, ALT, g, DT, np.eye(3), n_align=6000, k0=k0, n_ctrl=6000
    )
    ref = analytic.readout_covariance(
        g, LAT, arw, vrw, settle_s=settle_s, control_s=60.0, dt=DT, alt=ALT, position=False
    )
    rtol = 1e-5 if settle_s else 2e-3
    np.testing.assert_allclose(np.diag(cov), np.diag(np.asarray(ref)), rtol=rtol)


def test_a_stated_wander_adds_its_mean_over_the_window():
    # A Gauss-Markov bias wander of 0.1 deg/h, tau 1000 s, beside white noise: over a
    # 40 s window the loops follow it (their time constants are seconds), so the window
    # mean errs, against the constant bias, by the wander's own 40 s mean, whose variance
    # is `statespace.gm_mean_variance` (~sigma^2 for tau >> T): the covariance grows by it
    # to within the loop's lag (a few % of the variance).
    arw, vrw = 0.01 * units.DEG_PER_SQRT_H, 0.002 * units.M_S_PER_SQRT_H
    g = control.paper_gains()
    wander = statespace.Wander(0.1 * D, 1000.0)
    kw = dict(n_align=6000, k0=2000, n_ctrl=6000)
    p = _white(arw, vrw)
    plain = window.window_covariance(p, LAT, ALT, g, DT, np.eye(3), **kw)
    with_w = window.window_covariance(p, LAT, ALT, g, DT, np.eye(3), wander=wander, **kw)
    extra = np.diag(with_w - plain)
    expected = statespace.gm_mean_variance(0.1 * D, 1000.0, 40.0)
    np.testing.assert_allclose(extra, expected, rtol=0.05)


@pytest.mark.slow
def test_the_fitted_models_window_sigma_holds_the_start_on_a_vibrating_base():
    # A base vibrating at 2 mm/s (a velocity white from sample to sample), 60 s leveling +
    # 15 s control, paper gains from 7.5 s: the control run starts at zero velocity while
    # the base moves, a step the loops still ring with at 7.5 s, one event per record. The
    # model fitted to each record (`fit_record_model`) must find the vibration (the
    # velocity channel's white noise 2 mm/s, within 10 %) and its window covariance must
    # hold the scatter of the corrected window read-out within 25 % (40 records, x and y
    # pooled: 80 errors know the RMS to 8 %). Without the start's draw of the measurement
    # noise (`window_covariance`'s P0) the 1-sigma falls to ~0.24 against ~0.5 deg/h.
    errs = simulate.bins_tek_errors(jax.random.key(0))
    cfg = montecarlo.Config(55.75, 37.62, ALT, rate_hz=100.0)._replace(
        align_s=60.0, control_s=15.0, vibration_m_s=2e-3
    )
    recs = montecarlo.records(cfg, errs, 40, jax.random.key(9))
    est, sig, fitted = [], [], []
    g = control.paper_gains()
    win = calibrate.Window(DT, 60.0, 15.0, 7.5)
    for i in range(recs.n_seeds):
        b, e, th, dv = recs.seed(i)
        r = calibrate.calibrate_control(
            th, dv, DT, llh=b.llh, heading_ref_rad=b.heading, align_s=60.0, control_s=15.0,
            settle_s=7.5,
        )  # fmt: skip
        s0, c = align.align_reference(dv[: win.n_align], b.heading, b.llh)
        m = calibrate.fit_record_model(th, dv, DT, s0, c, g, b.lat, b.alt)
        cov = window.window_covariance(
            m.params, b.lat, b.alt, g, DT, c, n_align=win.n_align, k0=win.k0, n_ctrl=win.n_ctrl
        )
        t = calibrate.window_correction(g, c, earth.Site(b.lat, b.alt), win)
        cn = np.asarray(c)
        sig.append(np.sqrt(np.diag(t @ cn.T @ cov @ cn @ t.T)))
        est.append(
            np.asarray(r.bias_rad_s) - np.asarray(calibrate.effective_bias(e, b.c_nb, b.lat))
        )
        fitted.append(np.mean(np.asarray(m.params.sigma_v)))
    est, sig = np.array(est)[:, :2] / D, np.array(sig)[:, :2] / D
    np.testing.assert_allclose(np.mean(fitted), 2e-3, rtol=0.1)
    np.testing.assert_allclose(np.sqrt(np.mean(sig**2)), np.sqrt(np.mean(est**2)), rtol=0.25)

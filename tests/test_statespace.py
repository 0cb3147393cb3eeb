"""The state-space model of a stationary record (`statespace`, `calibrate.fit_record_model`)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from binscal_jax import units
from binscal_jax.calib import calibrate, checks
from binscal_jax.model import statespace
from binscal_jax.nav import align, control, earth, imu
from binscal_jax.sim import simulate

from .helpers import (
    RLG_ANGLE_COUNT,
    RLG_VELOCITY_COUNT,
    count_with_carry,
    random_bench,
    rlg_class_errors,
)

D = units.DEG_PER_H
DT = 0.01


def _kalman(y, Z, Bfb, Q, H, R, P0, stride=1):
    """The textbook time-varying Kalman filter (NumPy, scaled units), the known feedback
    input included, updated at every `stride`-th sample only (the feedback of every sample
    still an input): eps (scaled) and its covariance at the last update, and the innovation
    log-likelihood. Joseph's form of the update (and a symmetric prediction): the short form
    (I - K H) P loses its digits where a lightly damped rocking state is measured far more
    precisely than its prior (seen: 1-8 % of the drifts' posterior std, changing with the
    diffuse prior's size, where the Joseph form agrees with `run_filter` to 1e-6)."""
    n = Z.shape[0]
    x, P, ll = np.zeros(n), P0.copy(), 0.0
    last = (y.shape[0] - 1) // stride * stride
    for k in range(last + 1):
        if k:
            x, P = Z @ x + Bfb @ y[k - 1], Z @ P @ Z.T + Q
            P = 0.5 * (P + P.T)
        if k % stride:
            continue
        S = H @ P @ H.T + R
        nu = y[k] - H @ x
        K = np.linalg.solve(S, H @ P).T
        ll += -0.5 * (nu @ np.linalg.solve(S, nu) + np.linalg.slogdet(S)[1])
        J = np.eye(n) - K @ H
        x, P = x + K @ nu, J @ P @ J.T + K @ R @ K.T
    return x[5:8], P[5:8, 5:8], ll


@pytest.mark.parametrize("stride", [1, 7])
def test_steady_state_filter_with_regression_effects_is_the_kalman_filter(stride):
    # The fast form (`run_filter`: the unknown constants and initial errors as a regression
    # with a flat prior, the stochastic states at the steady-state covariance) against the
    # textbook filter over the same model, with a prior of 1e4 (scaled units) on the
    # constants and the steady-state covariance on the stochastic states: the same posterior
    # to 5e-5 (a finite prior pulls it by ~(posterior std / prior std)^2 ~ 1e-5; a broader
    # one costs the textbook filter its float64 precision), the
    # same log-likelihood up to the prior's constant (compared as differences between two
    # parameter sets). Base tilt, yaw, vibration and rocking processes all switched on,
    # each horizontal axis with its own figures, the measurement channels correlated. With a
    # stride of 7 (`coarse`: measured every 7th sample, the feedback of all samples an
    # input) against the same textbook filter that skips 6 updates out of 7.
    rng = np.random.default_rng(0)
    m = 1500
    y = jnp.asarray(rng.normal(size=(m, 5)) * np.array([1e-3, 1e-3, 1e-5, 1e-5, 1e-5]))
    g, lat, c = control.paper_gains(), 0.9, jnp.asarray(np.eye(3))
    lower = jnp.array([2e-5, 1e-8, -2e-8, 3e-9, 1e-8, 4e-8, -1e-8, 2e-9, 3e-8, -2e-8])
    p = statespace.Params(
        jnp.array([3e-6, 2e-6, 4e-6]), 8e-5, jnp.array([1e-4, 1.5e-4]),
        jnp.array([1e-7, 2e-7, 1.5e-7]), jnp.array([2e-6, 3e-6]), jnp.array([0.5, 0.1]),
        3e-6, 0.2, jnp.array([1e-4, 5e-5]), jnp.array([3.0, 1.0]), lower,
        jnp.array([2e-5, 1e-5, 5e-6]), jnp.array([12.0, 9.0, 15.0]), jnp.array([0.1, 0.3, 0.9]),
    )  # fmt: skip
    p2 = p._replace(sigma_v=2e-4, sqrt_q_tilt=1e-6)
    lls = []
    for q in (p, p2):
        out = statespace.run_filter(y, q, lat, 100.0, g, DT, c, stride=stride)
        Z, Bfb, Q, H, R = (np.asarray(a) for a in statespace.matrices(q, lat, 100.0, g, DT, c))
        st = np.r_[0:5, 10 : statespace.N_STATES]
        A, Qa = Z[np.ix_(st, st)], Q[np.ix_(st, st)]
        AN, QN = np.eye(st.size), np.zeros_like(Qa)
        for _ in range(stride):  # the stride's steps, NumPy
            AN, QN = A @ AN, A @ QN @ A.T + Qa
        Pst = np.asarray(
            statespace.steady_covariance(
                jnp.asarray(AN), jnp.asarray(QN), jnp.asarray(H[:, st]), jnp.asarray(R)
            )
        )
        P0 = np.zeros((statespace.N_STATES,) * 2)
        P0[np.ix_(st, st)] = Pst
        P0[np.r_[0:10], np.r_[0:10]] += 1e8  # diffuse: 1e4 in std, scaled units
        ys = np.asarray(y) / statespace.MEASUREMENT_SCALE
        eps, cov, ll = _kalman(ys, Z, Bfb, Q, H, R, P0, stride)
        s = statespace.STATE_SCALE[5:8]
        # an entry near zero is compared on its posterior std (the prior's pull, 1e-5 of it)
        sd = np.sqrt(np.diag(cov)) * s
        np.testing.assert_allclose(np.asarray(out.eps_n), eps * s, rtol=5e-5, atol=1e-5 * sd.min())
        np.testing.assert_allclose(np.asarray(out.cov_n), cov * np.outer(s, s), rtol=5e-5)
        lls.append((float(out.loglik), ll))
    assert lls[0][0] - lls[1][0] == pytest.approx(lls[0][1] - lls[1][1], rel=1e-5, abs=1e-3)


def test_block_mean_model_is_the_per_sample_model_averaged():
    # `statespace.block_mean` (the model measured by the mean of each block of N samples)
    # against the per-sample recurrence x_(k+1) = A x_k + Bf y_k + Bb beta + w_k unrolled by
    # hand in NumPy: the state (x_N, xbar_0) at the first step from x_0 = X0 beta, the
    # transition (A^N, the block mean's map), the constants' and the inputs' terms and the
    # joint noise covariance of (x_(j+1)N, xbar_j), all to float64 rounding (1e-12).
    rng = np.random.default_rng(1)
    n, nb, N, m = 4, 3, 5, 23
    A = rng.normal(size=(n, n)) * 0.3 + np.eye(n) * 0.5
    Bb, Bf, H = rng.normal(size=(n, nb)), rng.normal(size=(n, 2)), rng.normal(size=(2, n))
    L = rng.normal(size=(n, n))
    Q, R, X0, ys = L @ L.T, np.eye(2) * 0.3, rng.normal(size=(n, nb)), rng.normal(size=(m, 2))
    args = (jnp.asarray(a) for a in (A, Bb, Q, Bf, H, R, X0, ys))
    A_aug, Bb_aug, Q_aug, H_aug, R_aug, X1, z1, u, yb = (
        np.asarray(o) for o in statespace.block_mean(*args, N)
    )

    def block(k0, x_map, b_map):
        """From x_k0 = x_map x0' + b_map beta (+ inputs from zero): x_(k0+N) and the block
        mean as (map of x0', map of beta, input part, map of each w_l)."""
        Mx, Mb, c, W = x_map, b_map, np.zeros(n), np.zeros((N, n, n))
        acc = [np.zeros_like(Mx), np.zeros_like(Mb), np.zeros(n), np.zeros((N, n, n))]
        for i in range(N):
            for a, v in zip(acc, (Mx, Mb, c, W), strict=True):
                a += v / N
            Mx, Mb, c = A @ Mx, A @ Mb + Bb, A @ c + Bf @ ys[k0 + i]
            W = np.einsum("ab,lbc->lac", A, W)
            W[i] += np.eye(n)
        return (Mx, Mb, c, W), acc

    (mx, mb, c, _), (ax, ab, ac, _) = block(0, X0, np.zeros((n, nb)))
    np.testing.assert_allclose(X1, np.concatenate([mx + mb, ax + ab]), atol=1e-12)
    np.testing.assert_allclose(z1, np.concatenate([c, ac]), atol=1e-12)
    (mx, mb, c, W), (ax, ab, ac, aw) = block(N, np.eye(n), np.zeros((n, nb)))
    np.testing.assert_allclose(A_aug, np.block([[mx, 0 * mx], [ax, 0 * ax]]), atol=1e-12)
    np.testing.assert_allclose(Bb_aug, np.concatenate([mb, ab]), atol=1e-12)
    np.testing.assert_allclose(u[0], np.concatenate([c, ac]), atol=1e-12)
    G = np.concatenate([W, aw], axis=1)  # (N, 2n, n)
    np.testing.assert_allclose(Q_aug, np.einsum("lab,bc,ldc->ad", G, Q, G), atol=1e-12)
    np.testing.assert_allclose(H_aug, np.concatenate([0 * H, H], axis=1))
    np.testing.assert_allclose(R_aug, R / N)
    np.testing.assert_allclose(yb, ys[: m // N * N].reshape(-1, N, 2).mean(axis=1))


def _fit(b, th, dv, align_s):
    s0, c = align.align_reference(dv[: int(round(align_s / DT))], b.heading, b.llh)
    m = calibrate.fit_record_model(th, dv, DT, s0, c, control.paper_gains(), b.lat, b.alt)
    c = np.asarray(c)
    return m, c.T @ m.eps_n, np.sqrt(np.diag(c.T @ m.cov_n @ c))


def _half_difference_std(e):
    """sqrt(mean((e_(k+1) - e_k)^2) / 2) per column: a white error's std, less for a slow one."""
    return np.sqrt(0.5 * np.mean(np.diff(e, axis=0) ** 2, axis=0))


def _measurement_level(params, lat, alt, c_nb):
    """Half the variance of a sample-to-sample difference of each measurement channel's
    part that the fitted model holds outside the SINS's errors (V_E, V_N, Phi_E, Phi_N,
    Phi_U) [m/s, rad]: the white measurement noise R and the stationary base processes
    (tilt and yaw, vibration, rocking: states 10-20, which no other state drives), by
    SciPy's discrete Lyapunov solver on the model's matrices (another construction than the
    filter's Riccati doubling)."""
    from scipy.linalg import solve_discrete_lyapunov

    from binscal_jax.model import window

    Z, _, Q, H, R = window.unscaled_matrices(params, lat, alt, control.paper_gains(), DT, c_nb)
    g = np.r_[10:21]
    assert not np.any(Z[np.ix_(g, np.setdiff1d(np.arange(Z.shape[0]), g))])
    Zg, Qg, Hg = Z[np.ix_(g, g)], Q[np.ix_(g, g)], H[:, g]
    P = solve_discrete_lyapunov(Zg, Qg)
    dZ = Zg - np.eye(g.size)
    return np.sqrt(0.5 * np.diag(Hg @ (dZ @ P @ dZ.T + Qg) @ Hg.T) + np.diag(R))


# The two Monte Carlos of the model (16 and 24 fitted benches, minutes of CPU) are `slow`: the
# optimal read-out's acceptance is in test_calibrate.py; the filter's exactness above is quick.
@pytest.mark.slow
def test_quantized_rlg_class_bench_reaches_the_record_limit_and_fits_the_counts():
    # RLG class (ARW 0.001 deg/sqrt(h)), increments counted with carry at 0.1 arcsec and
    # 1.2225e-3 m/s like the recorded log, 120 s leveling + 60 s control, any heading and
    # tilt, both hemispheres. Counting with carry leaves a bounded error of the integrated
    # angle and velocity, within one count, that is not white: where a channel's increment
    # is a small fraction of a count per sample (a horizontal velocity on a level bench)
    # it is a slow sawtooth, where it is counts per sample it is near-white with std
    # q/sqrt(12). The simulation knows that error exactly (counted minus true integral, in
    # the navigation frame), so what the fit must find is compared with the error itself:
    # half the variance of its sample-to-sample difference, per channel (0.5-1.2 q/sqrt(12)
    # on these benches), against the same figure of the fitted model's processes that enter
    # the measurement alone (`_measurement_level`: the likelihood may give the counts'
    # error to the white noise, the vibration or the base's tilt and rocking, which it
    # cannot tell apart at one sample; what it cannot do is lose it or double it). Within
    # 15 % on average over the 16 benches per channel kind (a sawtooth is not Gaussian, so
    # the Gaussian fit's level need not equal the difference's exactly; the per-channel
    # ratio's bench-to-bench scatter is ~10 %, so the mean is known to ~2 %). A model that
    # held the counts nowhere would give the SINS's own per-sample noise, at most 0.2
    # q/sqrt(12) here (ARW sqrt(dt) against 0.1 arcsec / sqrt(12)). The posterior over the
    # whole record: RMS within 1.3x ARW/sqrt(180 s) (48 errors know the RMS to 10 %: 1.3 is
    # 3 of those above 1) and so well inside the 1.1x ARW/sqrt(60 s); the 1-sigma
    # within 25 % of the RMS (2.5 of the ratio's sigmas).
    rng = np.random.default_rng(3)
    qa, qv = RLG_ANGLE_COUNT, RLG_VELOCITY_COUNT
    est, sig, ratio = [], [], []
    for i in range(16):
        b, errs = random_bench(rng), rlg_class_errors(rng)
        _, th, dv = simulate.bench_record(b, 180.0, 100.0, errs, jax.random.key(2000 + i))
        th_q, dv_q = (jnp.asarray(count_with_carry(x, q)) for x, q in ((th, qa), (dv, qv)))
        # the gate `calibrate_control` puts before this fit lets the counted bench through
        checks.check_stationary(th_q, dv_q, DT, what=f"bench {i}")
        c_nb = np.asarray(b.c_nb)
        count_error = np.concatenate(
            [
                np.cumsum(np.asarray(dv_q) - np.asarray(dv), axis=0) @ c_nb.T[:, :2],
                np.cumsum(np.asarray(th_q) - np.asarray(th), axis=0) @ c_nb.T,
            ],
            axis=1,
        )
        m, bias, s = _fit(b, th_q, dv_q, 120.0)
        est.append(bias - np.asarray(calibrate.effective_bias(errs, b.c_nb, b.lat)))
        sig.append(s)
        level = _measurement_level(m.params, b.lat, b.alt, c_nb)
        ratio.append(level / _half_difference_std(count_error))
    ratio = np.array(ratio)
    np.testing.assert_allclose(
        [ratio[:, :2].mean(), ratio[:, 2:].mean()], 1.0, rtol=0.15, err_msg=str(ratio)
    )
    arw = 0.001 * units.DEG_PER_SQRT_H
    rms = np.sqrt(np.mean(np.array(est) ** 2))
    assert rms < 1.3 * arw / np.sqrt(180.0), rms / (arw / np.sqrt(180.0))
    assert np.sqrt(np.mean(np.array(sig) ** 2)) == pytest.approx(rms, rel=0.25)


@pytest.mark.slow
def test_quiet_bench_posterior_uses_the_leveling_too():
    # 60 s leveling + 15 s control, BINS-TEK class (ARW 0.01 deg/sqrt(h)), any heading and
    # tilt: the drift's information is T/N^2 with T every second the gyros sat still, 75 s
    # (shared/ESTIMATION.md). RMS within 1.2x ARW/sqrt(75 s) (the bar; 72 errors
    # know the RMS to 8 %), far below the control window's own limit ARW/sqrt(15 s)
    # (0.45x of it); the 1-sigma within 25 % of the RMS (3 of the ratio's sigmas).
    rng = np.random.default_rng(7)
    est, sig = [], []
    for i in range(24):
        b = random_bench(rng)
        errs = simulate.bins_tek_errors(jax.random.key(i))
        _, th, dv = simulate.bench_record(b, 75.0, 100.0, errs, jax.random.key(1000 + i))
        m, bias, s = _fit(b, th, dv, 60.0)
        est.append(bias - np.asarray(calibrate.effective_bias(errs, b.c_nb, b.lat)))
        sig.append(s)
        assert m.adequacy["innovation_samples"] == 7500
    arw = 0.01 * units.DEG_PER_SQRT_H
    rms = np.sqrt(np.mean(np.array(est) ** 2))
    assert rms < 1.2 * arw / np.sqrt(75.0), rms / (arw / np.sqrt(75.0))
    assert np.sqrt(np.mean(np.array(sig) ** 2)) == pytest.approx(rms, rel=0.25)


def _quiet_bins_tek_bench():
    """A quiet BINS-TEK-class bench (ARW 0.01 deg/sqrt(h), a random site, heading and tilt),
    60 s leveling + 15 s control at 100 Hz run through the paper's loops: the bench, the
    levelled reference C_nb, the gains, the model's measurements y and the fit's quiet start."""
    rng = np.random.default_rng(11)
    b = random_bench(rng)
    errs = simulate.bins_tek_errors(jax.random.key(5))
    _, th, dv = simulate.bench_record(b, 75.0, 100.0, errs, jax.random.key(105))
    s0, c = align.align_reference(dv[: int(round(60.0 / DT))], b.heading, b.llh)
    g = control.paper_gains()
    _, v_en, phi_n, _ = calibrate.control_run_states(s0, th, dv, DT, g, c)
    y = jnp.concatenate([v_en, phi_n], axis=1)[:-1]
    quiet, _ = calibrate.start_params(th, dv, DT)
    return b, c, g, y, quiet


def test_gauss_markov_mean_variance_limits():
    # tau << T: the white limit 2 sigma^2 tau / T; tau >> T: the wander is a constant,
    # variance sigma^2; no wander: 0.
    s = 0.1 * D
    assert statespace.gm_mean_variance(s, 1.0, 1e4) == pytest.approx(2 * s**2 * 1e-4, rel=1e-3)
    assert statespace.gm_mean_variance(s, 1e6, 1.0) == pytest.approx(s**2, rel=1e-5)
    assert statespace.gm_mean_variance(0.0, 10.0, 60.0) == 0.0
    assert earth.RATE > 0  # (the site model is imported for the benches above)


def test_a_wander_stated_per_axis_is_the_isotropic_one_where_equal_and_stays_on_its_axis():
    # The filter at fixed parameters (the quiet start of a quiet BINS-TEK bench, 60 s +
    # 15 s) with a wander prior far slower than the record (0.1 deg/h, tau 1e5 s): over 75 s
    # it is a constant the data cannot tell from the drift, so the drift's posterior
    # variance on a stated axis gains the prior's variance of the wander's record mean
    # against the constant, sigma^2 (1 - T / (3 tau)) = 0.99975 sigma^2
    # (`gm_mean_variance`); within 5 %: the filter starts the wander's stochastic part at
    # its steady-state covariance beside b0's prior (`run_filter`), which adds the steady
    # state's own uncertainty of b, a few % of sigma^2 at this noise. Stated on U alone (a
    # yaw creep of the base), E and N keep the unstated posterior to 1e-9 of sigma^2 (their
    # stand-in wander is 1e-12 of the variance, `wander_sigma`). Three equal figures are the
    # isotropic prior exactly.
    b, c, g, y, quiet = _quiet_bins_tek_bench()
    sigma, tau = 0.1 * D, 1e5

    def cov(wander):
        out = statespace.filter_at(y, quiet, b.lat, b.alt, g, DT, c, wander=wander)
        return np.asarray(out.eps_n), np.asarray(out.cov_n)

    _, none = cov(None)
    eps_iso, iso = cov(statespace.Wander(sigma, tau))
    eps_3, three = cov(statespace.Wander((sigma, sigma, sigma), tau))
    _, z_only = cov(statespace.Wander((0.0, 0.0, sigma), tau))
    np.testing.assert_array_equal(three, iso)
    np.testing.assert_array_equal(eps_3, eps_iso)
    gained = (np.diag(z_only) - np.diag(none)) / sigma**2
    expected = statespace.gm_mean_variance(sigma, tau, 75.0) / sigma**2
    np.testing.assert_allclose(gained[:2], 0.0, atol=1e-9)
    assert gained[2] == pytest.approx(expected, rel=0.05)
    np.testing.assert_allclose((np.diag(iso) - np.diag(none)) / sigma**2, expected, rtol=0.05)


def test_tied_parameters_are_fitted_as_one():
    # `statespace.fit` with AXES_ONE_ARW_WHITE: the three gyro densities are one parameter,
    # so they come out equal (to float64 rounding) even from a start that gives them
    # different values, and the measurement channels' correlation (tie -1) is held at its
    # start (0). A few BFGS steps on noise suffice: the tie is in the parameterisation, not
    # in the optimum. One tie, one compilation (each tie is a program of its own).
    rng = np.random.default_rng(4)
    y = jnp.asarray(rng.normal(size=(1200, 5)) * np.array([1e-3, 1e-3, 1e-5, 1e-5, 1e-5]))
    g, c = control.paper_gains(), jnp.asarray(np.eye(3))
    p0 = statespace.Params(jnp.array([1e-6, 3e-6, 2e-6]), 1e-5, 1e-3, 1e-5, 1e-6, 0.1)
    tie = statespace.AXES_ONE_ARW_WHITE
    r = statespace.fit(y, p0, 0.6, 0.0, g, DT, c, stride=50, tie=tie, max_steps=0, bfgs_steps=5)
    p = r.params.axes()
    np.testing.assert_allclose(p.n_g, p.n_g[0], rtol=1e-12)
    assert np.all(np.asarray(p.meas_lower) == 0.0)


def test_a_bfgs_fit_reports_the_gradient_where_it_stopped():
    # BFGS alone (max_steps 0, the read-outs' fit) stops on a small step, not on a vanishing
    # gradient, so the fit reports the gradient at its result (`RecordModel.gradient_max`
    # in the passport). 40 BFGS steps on noise (the first few are its line search's, at the
    # start) stop far from the maximum: the reported gradient must be the negative
    # log-likelihood's there, per fitted coordinate (tied entries moved together), against a
    # central difference (step 1e-5 in log parameters:
    # truncation ~h^2 |f^(3)| / 6, rounding ~1e-16 |f| / h with |f| ~ 1e4: ~1e-7; 1e-4
    # relative with an absolute floor of 1e-3), and it must not be zero.
    rng = np.random.default_rng(4)
    y = jnp.asarray(rng.normal(size=(1200, 5)) * np.array([1e-3, 1e-3, 1e-5, 1e-5, 1e-5]))
    g, c = control.paper_gains(), jnp.asarray(np.eye(3))
    p0 = statespace.Params(jnp.array([1e-6, 3e-6, 2e-6]), 1e-5, 1e-3, 1e-5, 1e-6, 0.1)
    tie = np.asarray(statespace.AXES_XY_ARW)
    kw = dict(stride=50, tie=statespace.AXES_XY_ARW, max_steps=0, bfgs_steps=40)
    r = statespace.fit(y, p0, 0.6, 0.0, g, DT, c, **kw)
    t_record = y.shape[0] * DT
    u = np.asarray(statespace._to_u(r.params.to_vector(), DT, t_record))

    @jax.jit
    def nll(v):
        p = statespace.Params.from_vector(statespace._from_u(v, DT, t_record))
        return -statespace.run_filter(y, p, 0.6, 0.0, g, DT, c, stride=50).loglik

    h = 1e-5
    n = tie.max() + 1
    fd = np.array(
        [float(nll(u + h * (tie == j)) - nll(u - h * (tie == j))) / (2 * h) for j in range(n)]
    )
    grad = np.asarray(r.gradient)
    np.testing.assert_allclose(grad, fd, rtol=1e-4, atol=1e-3)
    assert np.max(np.abs(grad)) > 100 * statespace.GRAD_TOL  # not a maximum
    # and the fit moved from its start (the tied x, y densities start at their mean), else
    # the start's gradient would pass as well
    start = p0._replace(n_g=jnp.array([2e-6, 2e-6, 2e-6])).to_vector()
    assert float(r.out.loglik) > -float(nll(statespace._to_u(start, DT, t_record))) + 1.0


def test_steady_covariance_gradient_is_exact_where_the_measurement_noise_is_nearly_singular():
    # The noise figures where BFGS stalled on the RLG log (window 1200 s, 5 s block means):
    # a velocity noise 5e-8 m/s beside 4e-6, a vibration rate of 1800 1/s, measurement
    # channels correlated (the condition of R ~1e12). There the doubling's own derivative
    # was off by 1e6 (its inverses of I + G_k H_k lose the digits the iteration's value
    # recovers) and the value held a DARE residual of 1e-7 of |P|. The implicit derivative
    # (`steady_covariance`'s Stein-equation tangent) must match a central difference in log
    # parameters to 1e-5 (the difference's truncation ~h^2 = 1e-8, its rounding ~1e-15/h =
    # 1e-11, relative), and the value must solve the DARE to 1e-12 of |P|.
    p = np.array([
        6.15e-08, 4.78e-11, 6.37e-07, 3.49e-06, 4.12e-06, 5.11e-08, 3.04e-05, 6.93e-06,
        4.23e-06, 3.60e-06, 6.45e-06, 1.07e-02, 3.20e-02, 4.60e-12, 1.39e-06, 4.03e-02,
        8.72e-05, 1.81e03, 5.58e-04, -8.73e-07, 3.21e-04, -6.96e-06, 2.83e-04, -3.00e-06,
        3.58e-05, 7.83e-06, -5.28e-06, -2.46e-05, -1.16e-05,
        1e-12, 1e-12, 1e-12, 10.0, 10.0, 10.0, 0.5, 0.5, 0.5,  # no rocking (not in st)
    ])  # fmt: skip
    signed = statespace.SIGNED
    u = jnp.asarray(np.where(signed, p / 1e-5, np.log(np.abs(p))))  # all O(1)
    rng = np.random.default_rng(0)
    y = jnp.asarray(rng.normal(size=(1000, 5)) * np.array([1e-4, 1e-4, 1e-5, 1e-5, 1e-5]))
    W = jnp.asarray(rng.normal(size=(20, 20)))
    st = np.r_[0:5, 10:15]

    def model(u):
        q = statespace.Params.from_vector(jnp.where(signed, 1e-5 * u, jnp.exp(u)))
        Z, Bfb, Q, H, R = statespace.matrices(q, 0.6, 0.0, control.paper_gains(), DT, jnp.eye(3))
        X0 = jnp.zeros((10, 10))
        A, _, Qa, Ha, Ra = statespace.block_mean(
            Z[np.ix_(st, st)], X0, Q[np.ix_(st, st)], Bfb[st], H[:, st], R, X0, y, 500
        )[:5]
        return A, Qa, Ha, Ra

    def fun(u):
        return jnp.sum(statespace.steady_covariance(*model(u)) * W)

    A, Q, H, R = model(u)
    P = statespace.steady_covariance(A, Q, H, R)
    S = H @ P @ H.T + R
    K = A @ P @ H.T @ jnp.linalg.inv(S)
    assert float(jnp.abs(A @ P @ A.T + Q - K @ S @ K.T - P).max()) < 1e-12 * float(jnp.abs(P).max())
    f, g = jax.jit(fun), jax.jit(jax.grad(fun))(u)
    h = 1e-4
    for i in (3, 5, 16, 19, 24):  # n_a, sigma_v_N, sqrt_q_vib_N, l_21, l_43
        e = jnp.zeros(p.size).at[i].set(h)
        fd = (float(f(u + e)) - float(f(u - e))) / (2 * h)
        assert float(g[i]) == pytest.approx(fd, rel=1e-5, abs=1e-7 * abs(float(f(u)))), i


@pytest.mark.slow
def test_fit_reaches_the_same_maximum_from_starts_far_apart():
    # A quiet BINS-TEK-class bench (ARW 0.01 deg/sqrt(h)), 60 s leveling + 15 s control,
    # 0.5 s block means. The fit from `start_params`' quiet start and from the same start
    # with every noise figure 30x too large must end at one certified maximum: the same
    # log-likelihood to 0.01 (the stopping test |grad| < 1e-3 per unit log-parameter leaves
    # ~grad^2 / curvature ~ 1e-6 of it; its sampling scatter is ~1) and the same drift
    # 1-sigma to 1 % (a 1e-3 residual step in the log density moves it by < 0.1 %). (A start
    # 30x too small is not asked for: there the tilt and measurement noises sit on the
    # likelihood's plateau far below the other noises, where its slope in log-parameters
    # vanishes; such a start ended 0.46 below, 1 % off in the 1-sigma. Hence the several
    # starts of `calibrate.fit_record_model`.)
    b, c, g, y, quiet = _quiet_bins_tek_bench()
    fits = []
    for k in (1.0, 30.0):
        p0 = statespace.Params(*[f * k if i < 5 else f for i, f in enumerate(quiet)])
        r = statespace.fit(y, p0, b.lat, b.alt, g, DT, c, stride=50, average=True)
        assert r.converged
        fits.append((float(r.out.loglik), np.sqrt(np.diag(np.asarray(r.out.cov_n)))))
    assert fits[1][0] == pytest.approx(fits[0][0], abs=1e-2)
    np.testing.assert_allclose(fits[1][1], fits[0][1], rtol=1e-2)


@pytest.mark.parametrize("zeta", [0.02, 0.4, 0.999])
def test_rocking_blocks_are_the_oscillator_sampled_exactly(zeta):
    # `statespace.rock_blocks` (closed form) against the oscillator theta'' = -w0^2 theta
    # - 2 zeta w0 theta' + q w sampled by Van Loan's method (the matrix exponential of
    # [[-A, G G^T], [0, A^T]] dt), with q^2 = 4 zeta w0^3 sigma^2, the intensity whose
    # stationary variance is sigma^2: F and Q to float64 rounding (1e-12 relative), and the
    # stationary covariance diag(sigma^2, w0^2 sigma^2) kept (P = F P F^T + Q).
    from scipy.linalg import expm

    sigma, w0, dt = 2e-5, 13.0, 0.01
    F, Q = (np.asarray(a) for a in statespace.rock_blocks(sigma, w0, zeta, dt))
    A = np.array([[0.0, 1.0], [-(w0**2), -2.0 * zeta * w0]])
    GG = np.array([[0.0, 0.0], [0.0, 4.0 * zeta * w0**3 * sigma**2]])
    M = expm(np.block([[-A, GG], [np.zeros((2, 2)), A.T]]) * dt)
    F_vl = M[2:, 2:].T
    Q_vl = F_vl @ M[:2, 2:]
    np.testing.assert_allclose(F, F_vl, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(Q, Q_vl, rtol=1e-9, atol=1e-12 * np.abs(Q_vl).max())
    P = np.diag([sigma**2, (w0 * sigma) ** 2])
    np.testing.assert_allclose(F @ P @ F.T + Q, P, rtol=1e-12, atol=1e-12 * P.max())


@pytest.mark.slow
def test_fit_finds_a_rocking_base_and_whitens_its_attitude_innovations():
    # A parked vehicle rocks about a resonance (the recorded RLG log: lines at 0.7-3 Hz in
    # its attitude). Simulated here by an independent generator, not the model's own
    # process: a sum of 40 sinusoids of random phase between 1.8 and 2.2 Hz, 20 urad std
    # about E and N, 8 urad about U, on a quiet BINS-TEK-class bench (90 s + 30 s, 100 Hz).
    # The fit must find the resonance (frequency within 10 % of 2 Hz, the band's half
    # width) and its size: the realized std of the rocking within 0.75-1.5x (the band's
    # forty lines beat, so over 120 s one oscillator's std and the slow tilt share the
    # envelope differently at different maxima of the likelihood: seen 1.12x and 1.44x on
    # the E axis under two XLA configurations), and the attitude channels' innovations must
    # be white: lag-1 autocorrelation below
    # 0.1 (the first-order tilt alone, the rocking held at its floor, leaves 0.3-0.9 there:
    # a 2 Hz line sampled at 100 Hz is correlated 0.99 from one sample to the next).
    b = simulate.bench(45.0, 10.0, 100.0, roll_deg=1.0, pitch_deg=-2.0, heading_deg=70.0)
    rng = np.random.default_rng(11)
    t = np.arange(12001) * DT
    f = rng.uniform(1.8, 2.2, (40, 3))
    ph = rng.uniform(0, 2 * np.pi, (40, 3))
    theta = np.sum(np.sin(2 * np.pi * f[None] * t[:, None, None] + ph[None]), axis=1)
    theta *= np.array([20e-6, 20e-6, 8e-6]) / np.sqrt(20.0)
    th, dv = simulate.base_motion_increments(b, jnp.asarray(theta), DT)
    errs = simulate.bins_tek_errors(jax.random.key(5))
    th, dv = imu.apply_errors(errs, th, dv, DT, jax.random.key(6))
    s0, c = align.align_reference(dv[:9000], b.heading, b.llh)
    m = calibrate.fit_record_model(
        th, dv, DT, s0, c, control.paper_gains(), b.lat, b.alt, tie=statespace.AXES_ONE_ARW
    )
    p = m.params.axes()
    np.testing.assert_allclose(np.asarray(p.rock_freq), 2 * np.pi * 2.0, rtol=0.1)
    ratio = np.asarray(p.sigma_rock) / theta.std(axis=0)
    assert np.all((ratio > 0.75) & (ratio < 1.5)), ratio
    r1 = np.asarray(m.adequacy["innovation_lag1_autocorrelation"])
    assert np.all(np.abs(r1[2:]) < 0.1), r1

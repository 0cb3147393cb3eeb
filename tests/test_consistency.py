"""`calib.consistency`: chi^2 of repeated records against their reported 1-sigmas."""

import numpy as np
import pytest

from binscal_jax.calib import consistency


def test_a_wander_s_window_means_have_the_gauss_markov_closed_form():
    # the plain mean over T of a Gauss-Markov process (std s, correlation tau): variance
    # 2 s^2 (tau / T)^2 (T / tau - 1 + e^(-T / tau)); two records [a, a + T), [b, b + T)
    # apart (b >= a + T): s^2 (tau / T)^2 e^(-(b - a) / tau) (e^(T / tau) + e^(-T / tau) - 2).
    # The midpoint rule on 1 s steps errs by ~(1 s / tau)^2 / 24 relative: 1e-3 is ample.
    s, tau, T = 0.05, 325.0, 180.0
    starts = np.array([630.0, 1050.0, 1320.0])
    c = consistency.wander_window_cov(starts, T, s, tau)
    x = T / tau
    np.testing.assert_allclose(np.diag(c), 2 * s**2 * (x - 1 + np.exp(-x)) / x**2, rtol=1e-3)
    for i, j in ((0, 1), (1, 2), (0, 2)):
        far = s**2 / x**2 * np.exp(-(starts[j] - starts[i]) / tau) * (2 * np.cosh(x) - 2)
        assert c[i, j] == pytest.approx(far, rel=1e-3) and c[j, i] == c[i, j]


def test_chi2_per_dof_is_chi2_of_n_minus_1_under_correlated_errors_and_catches_a_wrong_sigma():
    # Five records sharing a wander (the RLG log's windows and creep prior) plus their own
    # noise, a common offset: drawn from the covariance itself, chi^2 / 4 must average 1
    # (4000 draws: its mean to 1.1 %, 3 % is 2.7 of those) with chi2_4 / 4's 9 % and 99.7 %
    # quantiles 0.25 and 4.0 (within 0.05 and 0.4: the draws' quantile errors); treating the
    # same errors as independent drops the mean to two thirds (0.66 here): the shared part
    # is in the sigma and not in the scatter.
    rng = np.random.default_rng(0)
    starts = np.array([630.0, 780.0, 1050.0, 1200.0, 1320.0])
    shared = consistency.wander_window_cov(starts, 180.0, 0.056, 325.0)
    own = np.array([0.024, 0.031, 0.07, 0.02, 0.013])
    sigma = np.sqrt(own**2 + np.diag(shared))[:, None]
    cov = consistency.record_cov(sigma, [shared])
    np.testing.assert_allclose(cov[0], np.diag(own**2) + shared, rtol=1e-12)
    chol = np.linalg.cholesky(cov[0])
    draws = 0.3 + np.einsum("ij,dj->di", chol, rng.standard_normal((4000, 5)))
    v = np.array([consistency.chi2_per_dof(d[:, None], cov)[0] for d in draws])
    assert v.mean() == pytest.approx(1.0, rel=0.03)
    q = np.quantile(v, [0.09, 0.997])
    assert abs(q[0] - 0.25) < 0.05 and abs(q[1] - 4.0) < 0.4, q
    indep = consistency.record_cov(sigma)
    v_indep = np.array([consistency.chi2_per_dof(d[:, None], indep)[0] for d in draws])
    assert v_indep.mean() < 0.8

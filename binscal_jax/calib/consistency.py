"""Whether reported 1-sigmas hold on repeated records of one sensor: the records' scatter
against what their error bars say, for a log whose true biases are unknown (several windows
of one recorded log, as `notebooks/06_real_log.py` and the RLG tests read it). NumPy only.

The statistic is chi^2 per degree of freedom of the estimates about their common value.
Where the errors of different records are correlated, the plain sum of squared
deviations over sigma^2 is wrong. A bias wander slower than the records' span is the case
here: it is in each record's 1-sigma (the error against the constant bias), but the records
share it, so their scatter cannot show it. The generalised least-squares residual under the
records' covariance is chi^2 with n - 1 degrees of freedom whatever the correlations, and
for independent records it is chi^2 about their weighted mean.
"""

import numpy as np


def chi2_per_dof(est, cov) -> np.ndarray:
    """chi^2 per degree of freedom of estimates est (n, k) of one constant per column about
    their common value, under the covariance cov (k, n, n) of their errors between the
    records: e^T (S^-1 - S^-1 1 1^T S^-1 / 1^T S^-1 1) e / (n - 1) per column (the
    generalised least-squares residual; chi^2_(n-1) / (n - 1) where S is right).

    **Returns:** (k,)."""
    est = np.asarray(est, dtype=float)
    n = est.shape[0]
    if n < 2:
        raise ValueError("chi2 per dof needs at least two records")
    one = np.ones(n)
    out = []
    for k, s in enumerate(np.asarray(cov, dtype=float)):
        si = np.linalg.inv(s)
        p = si - np.outer(si @ one, one @ si) / (one @ si @ one)
        out.append(est[:, k] @ p @ est[:, k] / (n - 1))
    return np.array(out)


def wander_window_cov(starts_s, length_s, sigma, tau_s, step_s=1.0) -> np.ndarray:
    """Covariance (n, n) between records [start, start + length_s) of the plain mean over
    each of a stationary first-order Gauss-Markov wander (std sigma, correlation time
    tau_s): sigma^2 times the mean of exp(-|t - s| / tau) over t in one record and s in the
    other, on midpoints every step_s [s] (the midpoint rule's relative error is
    ~(step_s / tau)^2 / 24: 1e-6 for 1 s steps and a correlation of minutes). A drift
    estimate that weights the record otherwise (the optimal read-out) holds a similar share
    of the wander when it is slower than the record: over 180 s and tau 325 s the plain
    mean's variance is 0.84 sigma^2, and no weighting gives more than sigma^2."""
    t = np.asarray(starts_s, dtype=float)[:, None] + np.arange(0.5 * step_s, length_s, step_s)
    d = np.abs(t[:, None, :, None] - t[None, :, None, :])
    return sigma**2 * np.exp(-d / tau_s).mean(axis=(2, 3))


def record_cov(sigma, shared=None) -> np.ndarray:
    """The records' error covariance per column (k, n, n) from their reported 1-sigmas
    sigma (n, k): independent, or, where `shared` (k, n, n; None entries or zeros for
    columns without one) is the part of each record's variance the records share (a stated
    wander's `wander_window_cov`), that part correlated as given and the rest of each
    record's reported variance, clipped at zero, independent."""
    sigma = np.asarray(sigma, dtype=float)
    n, k = sigma.shape
    out = np.array([np.diag(sigma[:, j] ** 2) for j in range(k)])
    if shared is None:
        return out
    for j in range(k):
        c = shared[j]
        if c is None:
            continue
        c = np.asarray(c, dtype=float)
        out[j] = np.diag(np.clip(sigma[:, j] ** 2 - np.diag(c), 0.0, None)) + c
    return out


__all__ = ["chi2_per_dof", "record_cov", "wander_window_cov"]

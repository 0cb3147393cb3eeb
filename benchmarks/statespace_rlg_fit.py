"""Does the likelihood fit reach one answer on the RLG log's five windows? (issue 22)

For each window (120 s leveling + 60 s control, the windows of tests/test_calibrate.py) the
model in its 5 s block-mean set-up (`statespace.run_filter(..., stride=500, average=True)`)
is fitted (`statespace.fit`: BFGS, then trust-region Newton steps with the exact Hessian)
from the certified starts of `calibrate.fit_record_model` (`calibrate.fit_starts`: the quiet
start, the moving one with its gyro density x `MOVING_ARW_FACTORS`, the rocking one).
Printed per start: whether the fit is a certified maximum (gradient and curvature test),
its steps, log-likelihood, fitted common ARW, the drifts and their 1-sigma (body axes,
deg/h) and the Hessian's lowest eigenvalue; then the most likely start's drifts over the
five windows: scatter, RMS 1-sigma, chi2/dof.

Usage (the repository root, `shared/` beside it):
    python benchmarks/statespace_rlg_fit.py [TIE]     (TIE: AXES_ONE_ARW_WHITE, the default,
                                                       or another tie of `statespace`)
"""

import sys
import time

import numpy as np
from statespace_rlg_log import WINDOWS_S, open_log, window_measurements, windows_summary

from binscal_jax import units
from binscal_jax.calib import calibrate
from binscal_jax.model import statespace
from binscal_jax.nav import control


def main(tie_name):
    tie = getattr(statespace, tie_name)
    log, llh = open_log()
    dt = log.dt
    g = control.paper_gains()
    est, sig = [], []
    for w0 in WINDOWS_S:
        th, dv, c, y = window_measurements(log, w0, llh, g)
        cn = np.asarray(c)
        starts = calibrate.fit_starts(th, dv, dt, certify=True)
        rows = []
        for name, p0 in starts.items():
            t = time.time()
            r = statespace.fit(y, p0, llh[0], llh[2], g, dt, c, stride=500, average=True, tie=tie)
            eps = cn.T @ np.asarray(r.out.eps_n) / units.DEG_PER_H
            sd = np.sqrt(np.diag(cn.T @ np.asarray(r.out.cov_n) @ cn)) / units.DEG_PER_H
            lam = np.linalg.eigvalsh(np.asarray(r.hessian))[0]
            rows.append((float(r.out.loglik), eps, sd))
            print(f"{w0:6g} {name:12s} {time.time() - t:5.1f} s certified {r.converged!s:5s} "
                  f"steps {r.steps:4d} ll {float(r.out.loglik):9.4f} ARW "
                  f"{float(r.params.n_g[0]) / units.DEG_PER_SQRT_H:.5f} eps {np.round(eps, 4)} "
                  f"sd {np.round(sd, 4)} lowest curvature {lam:.1e}", flush=True)  # fmt: skip
        _, eps, sd = max(rows, key=lambda r: r[0])
        est.append(eps)
        sig.append(sd)
    print(f"most likely starts: {windows_summary(est, sig)}")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "AXES_ONE_ARW_WHITE")

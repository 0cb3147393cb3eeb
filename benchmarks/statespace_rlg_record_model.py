"""`calibrate.fit_record_model` on the RLG log's five windows (issue 22, piece "fit").

For each window (120 s leveling + 60 s control, the windows of tests/test_calibrate.py,
heading 90.6 deg, paper gains) the record model is fitted as a caller gets it: all starts of
`fit_record_model`, the most likely certified maximum kept (an `InputError` if none is).
Printed per window: the seconds of the fit (the first window's include the compilation),
its steps, log-likelihood, fitted common ARW, the drifts and their 1-sigma (body axes,
deg/h); then over the five windows: scatter, RMS 1-sigma and chi2/dof per axis.

Usage (the repository root, `shared/` beside it):
    python benchmarks/statespace_rlg_record_model.py [STRIDE [TIE]]
        (STRIDE: block means of STRIDE samples, 500 = 5 s, the default; TIE: a tie of
        `statespace`, AXES_ONE_ARW_WHITE the default)
"""

import sys
import time

import numpy as np
from statespace_rlg_log import WINDOWS_S, open_log, window_record, windows_summary

from binscal_jax import units
from binscal_jax.calib import calibrate
from binscal_jax.model import statespace
from binscal_jax.nav import control


def main(stride, tie_name):
    tie = getattr(statespace, tie_name)
    log, llh = open_log()
    dt = log.dt
    g = control.paper_gains()
    est, sig = [], []
    for w0 in WINDOWS_S:
        th, dv, s0, c = window_record(log, w0, llh)
        t = time.time()
        m = calibrate.fit_record_model(
            th,
            dv,
            dt,
            s0,
            c,
            g,
            llh[0],
            llh[2],
            t0_s=w0,
            stride=stride,
            average=True,
            tie=tie,
            certify=True,
        )
        cn = np.asarray(c)
        eps = cn.T @ m.eps_n / units.DEG_PER_H
        sd = np.sqrt(np.diag(cn.T @ m.cov_n @ cn)) / units.DEG_PER_H
        print(f"{w0:6g} {time.time() - t:5.1f} s steps {m.steps:4d} ARW "
              f"{float(np.asarray(m.params.n_g).ravel()[0]) / units.DEG_PER_SQRT_H:.5f} "
              f"eps {np.round(eps, 4)} sd {np.round(sd, 4)}", flush=True)  # fmt: skip
        est.append(eps)
        sig.append(sd)
    print(f"{windows_summary(est, sig)}")


if __name__ == "__main__":
    a = sys.argv[1:]
    main(int(a[0]) if a else 500, a[1] if len(a) > 1 else "AXES_ONE_ARW_WHITE")

"""The drifts' 1-sigma over the RLG log's five windows with the gyro ARW profiled out (issue 22).

The model of `benchmarks/statespace_rlg_log.py` in its 5 s block-mean set-up
(`statespace.run_filter(..., stride=500, average=True)`), every parameter per axis but one
common gyro ARW, which is held on a grid (1e-4 to 2.5e-3 deg/sqrt(h)) while the others are
fitted (two starts, each restarted once from its optimum). Printed per window: the profile
log-likelihood, drifts and 1-sigma at each grid point; the likelihood-weighted mixture of
the posteriors (a flat prior in log ARW over the grid); and over the five windows the
scatter and chi2 per dof against the mixture's 1-sigma and against the profile maximum's.

Usage (the repository root, `shared/` beside it): python benchmarks/statespace_rlg_profile.py
"""

import jax.numpy as jnp
import numpy as np
from statespace_rlg_log import LOG, WINDOWS_S, window_measurements

from binscal_jax import io, units
from binscal_jax.calib import calibrate
from binscal_jax.model import statespace
from binscal_jax.nav import control

GRID = (1e-4, 2e-4, 4e-4, 7e-4, 1e-3, 1.5e-3, 2.5e-3)  # deg/sqrt(h)
TIE = (-1, -1, -1) + tuple(range(26))  # the gyro densities held at the start


def main():
    log = io.read_imu_log(LOG)
    dt = log.dt
    llh = jnp.array([np.radians(log.lat_deg), np.radians(log.lon_deg), log.alt_m])
    g = control.paper_gains()
    est, sig, sig_max = [], [], []
    for w0 in WINDOWS_S:
        th, dv, c, y = window_measurements(log, w0, llh, g)
        cn = np.asarray(c)
        _, moving = calibrate.start_params(th, dv, dt)
        rows = []
        for arw in GRID:
            best = None
            for tilt in (1.0, 10.0):
                p = moving._replace(
                    n_g=jnp.full(3, arw * units.DEG_PER_SQRT_H),
                    sqrt_q_tilt=moving.sqrt_q_tilt * tilt,
                )
                for _ in range(2):  # a start, then a restart from its optimum
                    r = statespace.fit(
                        y, p, llh[0], llh[2], g, dt, c, stride=500, average=True, tie=TIE,
                        max_steps=400,
                    )  # fmt: skip
                    p = r.params
                if best is None or float(r.out.loglik) > float(best.out.loglik):
                    best = r
            eps = cn.T @ np.asarray(best.out.eps_n) / units.DEG_PER_H
            sd = np.sqrt(np.diag(cn.T @ np.asarray(best.out.cov_n) @ cn)) / units.DEG_PER_H
            rows.append((float(best.out.loglik), eps, sd))
            print(f"{w0:g} ARW {arw:.1e} ll {rows[-1][0]:8.2f} eps {np.round(eps, 4)} "
                  f"sd {np.round(sd, 4)}", flush=True)  # fmt: skip
        ll = np.array([r[0] for r in rows])
        w = np.exp(ll - ll.max())
        w /= w.sum()
        e, s = np.array([r[1] for r in rows]), np.array([r[2] for r in rows])
        mean = w @ e
        est.append(mean)
        sig.append(np.sqrt(w @ (s**2 + (e - mean) ** 2)))
        sig_max.append(s[int(np.argmax(ll))])
        print(f"{w0:g} weights {np.round(w, 2)} mixture eps {np.round(mean, 4)} "
              f"sd {np.round(sig[-1], 4)}")  # fmt: skip
    est, sig, sig_max = np.array(est), np.array(sig), np.array(sig_max)

    def chi2(s):
        return np.round(np.sum((est - est.mean(0)) ** 2 / s**2, axis=0) / (len(est) - 1), 2)

    print(f"scatter {np.round(est.std(0, ddof=1), 4)} deg/h; mixture RMS 1-sigma "
          f"{np.round(np.sqrt(np.mean(sig**2, 0)), 4)}, chi2/dof {chi2(sig)}; at the "
          f"profile maximum chi2/dof {chi2(sig_max)}")  # fmt: skip


if __name__ == "__main__":
    main()

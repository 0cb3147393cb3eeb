"""The likelihood along the horizontal gyros' white density on the RLG log (issue 22).

For each of the log's five quiet windows (120 s leveling + 60 s control,
`statespace_rlg_log.WINDOWS_S`; or one stretch given on the command line) the state-space
model is fitted at every sample with the gyro densities tied as the optimal read-out ties
them (`calibrate.MODEL_TIE`: the horizontal pair one, the vertical its own), then profiled:
the horizontal density held on a grid (half decades, 3e-5 to 1e-2 deg/sqrt(h)) while every
other parameter is refitted, each grid point started from its neighbour's maximum
(continuation, outwards from the fitted value in both directions). Printed per window: the
free fit (densities, log-likelihood, drifts and 1-sigma in body axes [deg/h]) and each
profile point; over the windows the scatter and chi2 per dof of the free fits and of each
window's most likely point (`statespace_rlg_log.windows_summary`).

Usage (the repository root, `shared/` beside it):
    python benchmarks/statespace_rlg_profile.py                 # the five 180 s windows
    python benchmarks/statespace_rlg_profile.py 1050 450        # one stretch: start, length [s]
"""

import sys
import time

import jax.numpy as jnp
import numpy as np
import statespace_rlg_log as rlg

from binscal_jax import units
from binscal_jax.calib import calibrate
from binscal_jax.model import statespace
from binscal_jax.nav import control

GRID = 10 ** np.arange(-4.5, -1.9, 0.5)  # deg/sqrt(h)
# calibrate.MODEL_TIE with the horizontal density held (its index -1, the others shifted)
HOLD = tuple(-1 if i == 0 else i - 1 for i in calibrate.MODEL_TIE)


def body(out, c):
    """The drifts and their 1-sigma in body axes [deg/h] from a filter output."""
    eps = c.T @ np.asarray(out.eps_n) / units.DEG_PER_H
    sd = np.sqrt(np.diag(c.T @ np.asarray(out.cov_n) @ c)) / units.DEG_PER_H
    return eps, sd


def profile(log, llh, w0, gains):
    """Free fit and continuation profile of one window: (free (eps, sd), best (eps, sd))."""
    dt = log.dt
    th, dv, s0, c = rlg.window_record(log, w0, llh)
    cn = np.asarray(c)
    t = time.perf_counter()
    m = calibrate.fit_record_model(
        th, dv, dt, s0, c, gains, llh[0], llh[2], tie=calibrate.MODEL_TIE
    )
    _, v_en, phi_n, _ = calibrate.control_run_states(s0, th, dv, dt, gains, c)
    y = jnp.concatenate([v_en, phi_n], axis=1)[:-1]
    out = statespace.filter_at(y, m.params, llh[0], llh[2], gains, dt, c)
    eps, sd = body(out, cn)
    ng = np.asarray(m.params.axes().n_g) / units.DEG_PER_SQRT_H
    print(f"{w0:g} s free: n_g {np.round(ng, 5)} deg/sqrt(h), ll {float(out.loglik):.2f}, "
          f"eps {np.round(eps, 4)}, 1-sigma {np.round(sd, 4)} "
          f"({time.perf_counter() - t:.0f} s)", flush=True)  # fmt: skip
    free = (eps, sd)
    best = (float(out.loglik), eps, sd)
    i0 = int(np.argmin(np.abs(np.log(GRID) - np.log(max(ng[0], GRID[0])))))
    for order in (range(i0, len(GRID)), range(i0 - 1, -1, -1)):
        p = m.params
        for i in order:
            n_g = jnp.asarray(p.axes().n_g).at[:2].set(GRID[i] * units.DEG_PER_SQRT_H)
            r = statespace.fit(
                y, p._replace(n_g=n_g), llh[0], llh[2], gains, dt, c, tie=HOLD, max_steps=0
            )
            if not (r.converged and np.isfinite(float(r.out.loglik))):
                print(f"    n_g x, y {GRID[i]:.1e}: not converged ({r.steps} steps)")
                continue
            p = r.params
            eps, sd = body(r.out, cn)
            ll = float(r.out.loglik)
            nz = float(p.axes().n_g[2]) / units.DEG_PER_SQRT_H
            print(f"    n_g x, y {GRID[i]:.1e} (z {nz:.4f}): ll {ll:.2f}, eps "
                  f"{np.round(eps, 4)}, 1-sigma {np.round(sd, 4)}", flush=True)  # fmt: skip
            if ll > best[0]:
                best = (ll, eps, sd)
    return free, best[1:]


def main(argv):
    log, llh = rlg.open_log()
    gains = control.paper_gains()
    if argv:
        rlg.RECORD_S = float(argv[1])
        profile(log, llh, float(argv[0]), gains)
        return
    rows = [profile(log, llh, w0, gains) for w0 in rlg.WINDOWS_S]
    for k, name in enumerate(("free fits", "most likely profile points")):
        est = [r[k][0] for r in rows]
        sig = [r[k][1] for r in rows]
        print(f"{name}: {rlg.windows_summary(est, sig)}")


if __name__ == "__main__":
    main(sys.argv[1:])

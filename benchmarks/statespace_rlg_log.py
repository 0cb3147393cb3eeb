"""Does the state-space model (`model.statespace`) hold on the recorded RLG log? (issue 22)

For each of the log's five quiet windows (120 s leveling + 60 s control, the windows of
tests/test_calibrate.py) the controlled loops run from the first sample
(`calibrate.control_run_states`) and the model is fitted by maximum likelihood from six
starts (`calibrate`'s quiet and moving starts, and the moving one with a gyro ARW of 0.001
deg/sqrt(h), and with 1e-4, 3e-4, 3e-3), in each of the measurement set-ups given on the
command line. Printed:

- the computed velocity's narrow spectral lines (vibration lines a point sample aliases);
- the gyro-minus-tilt ARW of each window (`noise.base.residual_noise`, x and y), the
  independent figure the fitted ARW is compared with;
- per start: log-likelihood, fitted ARW, normalised innovations' mean square and lag-1
  autocorrelation per channel (V_E, V_N, Phi_E, Phi_N, Phi_U), Ljung-Box Q over lags 1-10,
  the drifts and their 1-sigma (body axes, deg/h);
- the best start's drifts over the five windows: scatter, RMS 1-sigma, chi2 per dof.

Whiteness test: |rho_1| > 3 / sqrt(m) for one channel of m white samples has a false-alarm
rate of 0.27 %; over 5 channels x 5 windows (25 tests) 6.5 %. Ljung-Box Q10 > 23.2 is the
1 % point of chi2 with 10 dof (25 tests: 22 %).

Usage (the repository root, `shared/` beside it):
    python benchmarks/statespace_rlg_log.py point:100:axes mean:100:axes mean:500:axes
a set-up is `point|mean : stride : axes|onearw|shared` (`statespace.run_filter`'s stride
and average, `statespace.fit`'s tie: AXES, AXES_ONE_ARW, SHARED); `point:1:shared` is the
model as first written (slow: about a minute a fit on two cores).
"""

import sys
from pathlib import Path

import jax.numpy as jnp
import numpy as np
from scipy import signal, stats

from binscal_jax import io, units
from binscal_jax.calib import calibrate
from binscal_jax.model import statespace
from binscal_jax.nav import align, control
from binscal_jax.noise import base

LOG = (
    Path(__file__).resolve().parents[1]
    / ".."
    / "shared"
    / "data"
    / "real"
    / "psins_lasergyro_static_1847s.csv.gz"
)
WINDOWS_S = (630.0, 780.0, 1050.0, 1200.0, 1320.0)
ALIGN_S, RECORD_S, HEADING_DEG = 120.0, 180.0, 90.6
CHANNELS = ("V_E", "V_N", "Phi_E", "Phi_N", "Phi_U")


def open_log():
    """The RLG log (`io.read_imu_log`) and its position (lat, lon [rad], h [m])."""
    log = io.read_imu_log(LOG)
    return log, jnp.array([np.radians(log.lat_deg), np.radians(log.lon_deg), log.alt_m])


def windows_summary(est, sig) -> str:
    """The five windows' drifts (5, 3) and 1-sigmas [deg/h]: their scatter, RMS 1-sigma and
    chi2 per degree of freedom per axis, as one line."""
    est, sig = np.asarray(est), np.asarray(sig)
    chi2 = np.sum((est - est.mean(0)) ** 2 / sig**2, axis=0) / (len(est) - 1)
    rms = np.sqrt(np.mean(sig**2, 0))
    return (f"scatter {np.round(est.std(0, ddof=1), 4)} deg/h, RMS 1-sigma "
            f"{np.round(rms, 4)}, chi2/dof {np.round(chi2, 2)}")  # fmt: skip


def ljung_box(nis, lags=10):
    """Ljung-Box Q over lags 1..`lags` per channel of the normalised innovations (m, 5)."""
    e = nis - nis.mean(axis=0)
    m = e.shape[0]
    r = np.array([np.sum(e[k:] * e[:-k], axis=0) for k in range(1, lags + 1)])
    r = r / np.sum(e * e, axis=0)
    return m * (m + 2) * np.sum(r**2 / (m - np.arange(1, lags + 1))[:, None], axis=0)


def lines(y, dt, top=3):
    """The `top` strongest narrow lines (Hz, PSD / median PSD above 5 Hz) of V_E and V_N."""
    f, p = signal.welch(y[:, :2] - y[:, :2].mean(0), fs=1 / dt, nperseg=16384, axis=0)
    out = []
    for ch in range(2):
        med = np.median(p[f > 5.0, ch])
        peaks, _ = signal.find_peaks(p[:, ch], distance=50)
        best = peaks[np.argsort(p[peaks, ch])[::-1][:top]]
        out.append([(round(float(f[i]), 2), round(float(p[i, ch] / med))) for i in best])
    return out


def window_record(log, w0, llh):
    """The record of the window starting at w0 [s] (leveling + control) and its levelled
    reference: (dtheta, dv, state0, c_ref) (`align.align_reference`)."""
    dt = log.dt
    k0, n = int(round(w0 / dt)), int(round(RECORD_S / dt))
    th, dv = jnp.asarray(log.dtheta[k0 : k0 + n]), jnp.asarray(log.dv[k0 : k0 + n])
    s0, c = align.align_reference(dv[: int(ALIGN_S / dt)], np.radians(HEADING_DEG), llh)
    return th, dv, s0, c


def window_measurements(log, w0, llh, gains):
    """`window_record`'s record, its reference attitude and what the model measures there:
    (dtheta, dv, c_ref, y (m, 5))."""
    th, dv, s0, c = window_record(log, w0, llh)
    _, v_en, phi_n, _ = calibrate.control_run_states(s0, th, dv, log.dt, gains, c)
    return th, dv, c, jnp.concatenate([v_en, phi_n], axis=1)[:-1]


def main(setups):
    log = io.read_imu_log(LOG)
    dt = log.dt
    llh = jnp.array([np.radians(log.lat_deg), np.radians(log.lon_deg), log.alt_m])
    g = control.paper_gains()
    runs = []
    for w0 in WINDOWS_S:
        th, dv, c, y = window_measurements(log, w0, llh, g)
        res = [base.residual_noise(np.asarray(th), np.asarray(dv), dt, 9.7955, a) for a in (0, 1)]
        arw = [np.sqrt(r[0]) / units.DEG_PER_SQRT_H for r in res]
        print(f"window {w0:g} s: velocity lines (Hz, x median) E {lines(np.asarray(y), dt)[0]}"
              f" N {lines(np.asarray(y), dt)[1]}; gyro-minus-tilt ARW x, y "
              f"{arw[0]:.5f}, {arw[1]:.5f} deg/sqrt(h)")  # fmt: skip
        quiet, moving = calibrate.start_params(th, dv, dt)
        starts = {"quiet": quiet, "moving": moving}
        for a in (1e-4, 3e-4, 1e-3, 3e-3):  # the moving start with gyro ARWs [deg/sqrt(h)]
            starts[f"arw{a:.0e}"] = moving._replace(n_g=jnp.full(3, a * units.DEG_PER_SQRT_H))
        runs.append((w0, y, np.asarray(c), starts))
    for setup in setups:
        kind, stride, tie = setup.split(":")
        tie = {
            "axes": statespace.AXES,
            "shared": statespace.SHARED,
            "onearw": statespace.AXES_ONE_ARW,
        }[tie]
        print(f"\n== {setup}")
        est, sig, r1_all, q_all = [], [], [], []
        for w0, y, c, starts in runs:
            fits = {}
            for name, p0 in starts.items():
                r = statespace.fit(
                    y, p0, llh[0], llh[2], g, dt, jnp.asarray(c), stride=int(stride),
                    average=kind == "mean", tie=tie, max_steps=400,
                )  # fmt: skip
                nis = np.asarray(r.out.nis)
                a = statespace.adequacy(nis)
                eps = c.T @ np.asarray(r.out.eps_n) / units.DEG_PER_H
                sd = np.sqrt(np.diag(c.T @ np.asarray(r.out.cov_n) @ c)) / units.DEG_PER_H
                fits[name] = (float(r.out.loglik), eps, sd, a, ljung_box(nis))
                print(f"  {w0:6g} {name:8s} conv {r.converged!s:5s} ll {float(r.out.loglik):9.2f} "
                      f"ARW {np.round(np.asarray(r.params.n_g) / units.DEG_PER_SQRT_H, 4)} "
                      f"ms {np.round(a['innovation_mean_square'], 2)} "
                      f"r1 {np.round(a['innovation_lag1_autocorrelation'], 2)} "
                      f"Q10 {np.round(ljung_box(nis), 1)} eps {np.round(eps, 4)} "
                      f"sd {np.round(sd, 4)}")  # fmt: skip
            ll, eps, sd, a, q = max(fits.values(), key=lambda f: f[0])
            est.append(eps)
            sig.append(sd)
            m = a["innovation_samples"]
            r1_all.append(np.abs(a["innovation_lag1_autocorrelation"]) * np.sqrt(m))
            q_all.append(q)
        q99 = stats.chi2.ppf(0.99, 10)
        print(f"  best starts: {windows_summary(est, sig)}; "
              f"|rho_1| sqrt(m) > 3 in {int(np.sum(np.array(r1_all) > 3))} of 25, "
              f"Q10 > {q99:.1f} in {int(np.sum(np.array(q_all) > q99))} of 25")  # fmt: skip


if __name__ == "__main__":
    main(sys.argv[1:] or ["point:100:axes", "mean:100:axes", "mean:500:axes"])

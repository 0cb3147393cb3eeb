"""Acceptance numbers of issue 8 (not a unit test: minutes of CPU).

1. Simulated BINS-TEK benches (ARW 0.01 deg/sqrt(h), VRW 0.005 m/s/sqrt(h), biases ~10 deg/h,
   60 s leveling), N seeds: RMS error per axis over the benches for the paper gains (settle
   10 s at 15 s, 20 s at 60 s), the tuned window read-out (`tune.tune`) and the optimal
   read-out, against the limit ARW/sqrt(T); and the reported 1-sigma over the observed RMS.
2. The recorded RLG log (windows 630 ... 1320 s, 120 s leveling, heading 90.6): window-to-
   window scatter per axis and chi^2 per dof of the reported 1-sigma, paper gains vs the
   gains tuned from the log (`tune.noise_from_log`), window and optimal read-outs.

    .venv/bin/python benchmarks/acceptance_tune.py [N_SEEDS]
"""

import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import binscal_jax as bj
from binscal_jax import units
from binscal_jax.calib import calibrate
from binscal_jax.nav import control
from binscal_jax.sim import simulate
from binscal_jax.tuning import tune

D = units.DEG_PER_H
# The set-up on the RLG log: leveling [s] and the bench heading [deg]
ALIGN_S, HEADING_DEG = 120.0, 90.6
RLG = (
    Path(__file__).resolve().parents[1] / "../shared/data/real/psins_lasergyro_static_1847s.csv.gz"
)


def benches(n_seeds):
    b = simulate.bench(55.75, 37.62, 150.0)
    for t_ctrl, paper_settle in ((15.0, 10.0), (60.0, 20.0)):
        setup = tune.Setup(control_s=t_ctrl, bias=10.0 * D)
        tuned = tune.tune(setup)
        limit = tune.limit_deg_h(setup)
        record = jax.jit(lambda k, e, t=t_ctrl: simulate.bench_record(b, 60.0 + t, 100.0, e, k)[1:])
        cases = {
            f"paper, settle {paper_settle:g} s": dict(settle_s=paper_settle),
            f"tuned window (settle {tuned.settle_s:.3g} s)": dict(
                gains=tuned.gains, settle_s=tuned.settle_s
            ),
            "optimal": dict(readout="optimal"),
        }
        err = {k: [] for k in cases}
        sig = {k: [] for k in cases}
        for s in range(n_seeds):
            errs = simulate.bins_tek_errors(jax.random.key(100 + s))
            th, dv = record(jax.random.key(9000 + s), errs)
            b_eff = np.asarray(calibrate.effective_bias(errs, b.c_nb, b.lat))
            for k, kw in cases.items():
                r = calibrate.calibrate_control(
                    th,
                    dv,
                    0.01,
                    llh=b.llh,
                    heading_ref_rad=b.heading,
                    align_s=60.0,
                    control_s=t_ctrl,
                    **kw,
                )
                err[k].append(np.asarray(r.bias_rad_s) - b_eff)
                sig[k].append(np.asarray(r.std_rad_s))
        g = tuned.gains
        print(
            f"T = {t_ctrl:g} s, {n_seeds} benches, limit {limit:.4f} deg/h; tuned K = "
            f"{float(g.k1):.4g}, {float(g.k2):.4g}, {float(g.k3):.4g}, predicted "
            f"{np.round(tuned.rms_deg_h, 4)}"
        )
        for k in cases:
            rms = np.sqrt(np.mean((np.array(err[k]) / D) ** 2, axis=0))
            srms = np.sqrt(np.mean((np.array(sig[k]) / D) ** 2, axis=0))
            ratio = np.round(srms / rms, 2)
            print(f"  {k:32s} RMS/limit {np.round(rms / limit, 3)}  sigma/RMS {ratio}")


# The five windows, and nine whose 180 s lie inside the log's two step-free stretches
# (550-950 s, 1050-1500 s), 60 s apart: five windows know a scatter to about +-35 %, nine to
# +-25 %, and the two sets share only two leveling starts
WINDOW_SETS = ((630, 780, 1050, 1200, 1320), (550, 610, 670, 730, 1050, 1110, 1170, 1230, 1290))
# Dense: a window every 10 s whose leveling + control lie in a step-free stretch. Windows
# overlap, so they know the scatter no better than the independent control windows that fit
# in the stretches: (950 - 550 - 120 - T) / T + (1500 - 1050 - 120 - T) / T + 2 of them, ~10
# at 60 s (+-22 % on a scatter), ~40 at 15 s (+-11 %).
STEP_FREE = ((550, 950), (1050, 1500))


def dense_windows(t_ctrl):
    span = ALIGN_S + t_ctrl
    return [w for lo, hi in STEP_FREE for w in range(lo, int(hi - span) + 1, 10)]


def dense_scatter(log, llh, t_ctrl, gains, settle_s):
    """Window-to-window scatter per axis [deg/h] of the window read-out over `dense_windows`
    (`sweep.sweep_log`: one compiled program for every window)."""
    g = np.array([[float(gains.k1), float(gains.k2), float(gains.k3)]])
    n = int(round((ALIGN_S + t_ctrl) / log.dt))
    est = []
    for w in dense_windows(t_ctrl):
        k0 = int(round(w / log.dt))
        b, _ = bj.tuning.sweep.sweep_log(
            log.dtheta[k0 : k0 + n],
            log.dv[k0 : k0 + n],
            log.dt,
            llh=np.asarray(llh),
            heading_ref_rad=np.radians(HEADING_DEG),
            gains=g,
            align_s=ALIGN_S,
            control_s=t_ctrl,
            settle_s=settle_s,
            progress=False,
        )
        est.append(b[0] / D)
    return np.array(est).std(0, ddof=1)


def rlg():
    if not RLG.exists():
        print("RLG log not found; skipped")
        return
    log = bj.io.read_imu_log(RLG, {"heading_deg": HEADING_DEG})
    llh = jnp.array([np.radians(log.lat_deg), np.radians(log.lon_deg), log.alt_m])
    quiet = slice(int(600 / log.dt), int(1500 / log.dt))  # the windows' stretch of the log
    nz = tune.noise_from_log(
        log.dtheta[quiet], log.dv[quiet], log.dt, float(llh[0]), log.alt_m, ALIGN_S
    )
    print(
        f"RLG from the log: ARW x y z {np.round(np.array(nz.arw) / units.DEG_PER_SQRT_H, 5)} "
        f"deg/sqrt(h), VRW x y {np.round(np.array(nz.vrw[:2]) * 60, 4)} m/s/sqrt(h), base "
        f"tilt {nz.base_tilt * 1e6:.3g} urad, vibration x y "
        f"{np.round(np.array(nz.vel_jitter) * 1e3, 2)} mm/s"
    )
    for t_ctrl in (15.0, 60.0):
        setup = tune.Setup(
            control_s=t_ctrl,
            dt=log.dt,
            lat=float(llh[0]),
            alt=log.alt_m,
            **nz._asdict(),
            bias=1.0 * D,
            align_s=ALIGN_S,
        )
        tuned = tune.tune(setup)
        paper_settle = 7.5 if t_ctrl == 15.0 else None
        cases = {
            "paper window": dict(settle_s=paper_settle),
            f"tuned window {float(tuned.gains.k1):.3g},{float(tuned.gains.k2):.3g},"
            f"{float(tuned.gains.k3):.3g} settle {tuned.settle_s:.3g}": dict(
                gains=tuned.gains, settle_s=tuned.settle_s
            ),
            "optimal": dict(readout="optimal"),
        }
        for wins, (k, kw) in ((w, c) for w in WINDOW_SETS for c in cases.items()):
            est, sig = [], []
            for w in wins:
                k0 = int(round(w / log.dt))
                r = calibrate.calibrate_control(
                    jnp.asarray(log.dtheta[k0:]),
                    jnp.asarray(log.dv[k0:]),
                    log.dt,
                    llh=llh,
                    heading_ref_rad=np.radians(HEADING_DEG),
                    align_s=ALIGN_S,
                    control_s=t_ctrl,
                    **kw,
                )
                est.append(np.asarray(r.bias_rad_s) / D)
                sig.append(np.asarray(r.std_rad_s) / D)
            e, s = np.array(est), np.array(sig)
            chi2 = np.sum((e - e.mean(0)) ** 2 / s**2, axis=0) / (len(e) - 1)
            print(
                f"  T {t_ctrl:g} s {len(wins)} windows {k:44s} scatter "
                f"{np.round(e.std(0, ddof=1), 4)} chi2/dof {np.round(chi2, 2)}"
            )
        paper = dense_scatter(log, llh, t_ctrl, control.paper_gains(), paper_settle)
        mine = dense_scatter(log, llh, t_ctrl, tuned.gains, tuned.settle_s)
        print(
            f"  T {t_ctrl:g} s {len(dense_windows(t_ctrl))} dense windows, window read-out: "
            f"paper {np.round(paper, 4)}, tuned {np.round(mine, 4)} deg/h; tuned / paper "
            f"{np.round(mine / paper, 2)}"
        )


if __name__ == "__main__":
    benches(int(sys.argv[1]) if len(sys.argv) > 1 else 40)
    rlg()

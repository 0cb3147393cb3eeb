"""`binscal demo`: the main job on an embedded default bench record.

Simulates a BINS-TEK-class bench (level, North, 55.75 N, 4250 s at 100 Hz, ~10 deg/h gyro
biases with seeded random signs), calibrates it with the paper's gains over 60 s after a
300 s leveling, prints true/estimate/error/1-sigma, re-navigates the whole record with and
without the passport, compares with the traditional method on the same record, and writes
the pictures of Figs. 4-6 of the paper to figures/ (of the binscal-jax checkout when run
inside one, else of the current directory; `--out-dir` chooses).
"""

import io as _pyio
import time
from pathlib import Path

import numpy as np

from .. import io, units
from ..errors import InputError
from .common import check_outputs

FIGURES = (
    "demo_fig4_uncalibrated.png",
    "demo_fig5_estimates.png",
    "demo_fig6_calibrated.png",
    "demo_traditional_fit.png",
)

DURATION_S = 4250.0
RATE_HZ = 100.0
ALIGN_S = 300.0
CONTROL_S = 60.0
SITE = dict(lat_deg=55.75, lon_deg=37.62, alt_m=150.0)


def add_parser(sub):
    p = sub.add_parser(
        "demo",
        help="simulate a BINS-TEK-class bench, calibrate it, verify, write figures",
        description="The main job: simulate a BINS-TEK-class bench record (level, North, "
        "4250 s at 100 Hz, ~10 deg/h gyro biases), calibrate by control angular rates "
        "(K1=0.5, K2=0.0127, K3=1.0, 60 s), compare with the traditional method, re-navigate "
        "with the passport, print a table and write figures/demo_*.png.",
    )
    p.add_argument("--seed", type=int, default=2024, help="PRNG seed of the sensor (default 2024)")
    p.add_argument(
        "--no-traditional", action="store_true", help="skip the (slower) traditional method"
    )
    p.add_argument(
        "--out-dir",
        metavar="DIR",
        help="folder for the figures (default: figures/ of the binscal-jax checkout the "
        "current directory is in, else ./figures)",
    )
    p.set_defaults(func=run)


def _figure_dir(args) -> Path:
    """The figures' folder, created and checked writable (with every figure path) before
    the work starts."""
    d = io.figures_dir(args.out_dir)
    flag = "--out-dir" if args.out_dir is not None else "figures folder"
    if d.exists() and not d.is_dir():
        raise InputError(f"{flag} {d} is a file, not a folder; give a folder")
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise InputError(f"{flag} {d}: cannot create it ({e.strerror})") from None
    names = FIGURES if not args.no_traditional else FIGURES[:3]
    check_outputs(outputs=[(flag, d / n) for n in names])
    return d


def _navigate(b, state0, dtheta, dv, dt):
    from ..calib import calibrate

    v, heading_err = calibrate.bench_navigation(state0, dtheta, dv, dt, b.heading)
    return v, np.degrees(heading_err)


def _step(msg, t0):
    print(f"  [{time.perf_counter() - t0:5.1f} s] {msg}", flush=True)


def run(args) -> int:
    import jax

    from .. import plots
    from ..calib import average, calibrate
    from ..nav import align
    from ..sim import simulate

    if not 0 <= args.seed < 2**63:
        raise InputError(f"--seed {args.seed}: give a whole number in [0, 2^63)")
    out_dir = _figure_dir(args)
    t0 = time.perf_counter()
    D = units.DEG_PER_H
    print(
        f"binscal demo: BINS-TEK-class bench, {DURATION_S:.0f} s at {RATE_HZ:.0f} Hz, "
        "55.75 N, level, longitudinal axis North"
    )
    k_err, k_noise = jax.random.split(jax.random.key(args.seed))
    errs = simulate.bins_tek_errors(k_err)
    b = simulate.bench(**SITE)
    _, dth, dv = simulate.bench_record(b, DURATION_S, RATE_HZ, errs, k_noise)
    dt = 1.0 / RATE_HZ
    _step("simulated the record", t0)

    n_cal = int((ALIGN_S + CONTROL_S) * RATE_HZ)
    res = calibrate.calibrate_control(
        dth[:n_cal],
        dv[:n_cal],
        dt,
        llh=b.llh,
        heading_ref_rad=float(b.heading),
        align_s=ALIGN_S,
        control_s=CONTROL_S,
    )
    _step(f"calibrated on the first {ALIGN_S + CONTROL_S:.0f} s (control rates, 60 s)", t0)
    kw = dict(llh=b.llh, heading_ref_rad=float(b.heading), align_s=ALIGN_S, control_s=CONTROL_S)
    res_opt = calibrate.calibrate_control(dth[:n_cal], dv[:n_cal], dt, readout="optimal", **kw)
    avg = average.calibrate_average(dth[:n_cal], dv[:n_cal], dt, **kw)
    _step("the same 360 s by the optimal read-out and by the static average", t0)
    truth = np.asarray(calibrate.effective_bias(errs, b.c_nb, b.lat)) / D
    est = np.asarray(res.bias_rad_s) / D
    std = np.asarray(res.std_rad_s) / D
    t_avg = res.control_s - res.settle_s
    limit = 0.01 / np.sqrt(t_avg / 3600.0)

    trad = None
    if not args.no_traditional:
        from ..calib import traditional

        trad = traditional.calibrate_traditional(
            dth, dv, dt, llh=b.llh, heading_ref_rad=float(b.heading), align_s=ALIGN_S
        )
        _step("traditional method on the whole record (free run, nonlinear least squares)", t0)

    n_al = int(ALIGN_S * RATE_HZ)
    s0 = align.align(dv[:n_al], b.heading, b.llh)
    v_raw, h_raw = _navigate(b, s0, dth[n_al:], dv[n_al:], dt)
    v_fix, h_fix = _navigate(b, s0, dth[n_al:] - res.bias_rad_s[None, :] * dt, dv[n_al:], dt)
    if trad is not None:
        v_trad, _ = _navigate(b, s0, dth[n_al:] - trad.bias_rad_s[None, :] * dt, dv[n_al:], dt)
    _step("re-navigated the whole record with and without the passport", t0)

    print()
    print("  gyro bias [deg/h]   axis      truth*   estimate     error    1-sigma")
    for i, ax in enumerate(("x right", "y fwd", "z up")):
        print(
            f"  control rates       {ax:7s} {truth[i]:+9.3f} {est[i]:+10.3f} "
            f"{est[i] - truth[i]:+9.3f} {std[i]:10.3f}"
        )
    for name, r in (("control, optimal", res_opt), ("static average", avg)):
        e, s_ = np.asarray(r.bias_rad_s) / D, np.asarray(r.std_rad_s) / D
        for i, ax in enumerate(("x right", "y fwd", "z up")):
            print(
                f"  {name:18s}  {ax:7s} {truth[i]:+9.3f} {e[i]:+10.3f} "
                f"{e[i] - truth[i]:+9.3f} {s_[i]:10.3f}"
            )
    if trad is not None:
        te, ts = np.asarray(trad.bias_rad_s) / D, np.asarray(trad.std_rad_s) / D
        tl = np.asarray(trad.bias_linear_rad_s) / D
        for i, ax in enumerate(("x right", "y fwd", "z up")):
            print(
                f"  traditional (NL)    {ax:7s} {truth[i]:+9.3f} {te[i]:+10.3f} "
                f"{te[i] - truth[i]:+9.3f} {ts[i]:10.3f}"
            )
        for i, ax in enumerate(("x right", "y fwd", "z up")):
            print(
                f"  traditional (lin.)  {ax:7s} {truth[i]:+9.3f} {tl[i]:+10.3f} "
                f"{tl[i] - truth[i]:+9.3f}"
            )
    print("  * truth is the effective bias b + (S + Gamma) w_ie^b: what a static bench can see")
    print(
        f"  statistical limit ARW/sqrt(T) over the {t_avg:.0f} s averaging window: "
        f"{limit:.3f} deg/h"
    )
    print(
        f"  data used: control {ALIGN_S + CONTROL_S:.0f} s (of which {CONTROL_S:.0f} s "
        f"control)" + (f"; traditional {DURATION_S:.0f} s" if trad is not None else "")
    )

    sp_raw = np.max(np.hypot(v_raw[:, 0], v_raw[:, 1]))
    sp_fix = np.max(np.hypot(v_fix[:, 0], v_fix[:, 1]))
    print()
    print(f"  navigation of the {DURATION_S - ALIGN_S:.0f} s after leveling, free-inertial:")
    print(
        f"    max |dV_h|     without passport {sp_raw:9.2f} m/s, with {sp_fix:7.3f} m/s  "
        f"-> {sp_raw / sp_fix:.0f}x smaller (paper: > 10x)"
    )
    print(
        f"    max |heading|  without passport {np.max(np.abs(h_raw)):9.3f} deg, with "
        f"{np.max(np.abs(h_fix)):7.4f} deg"
    )
    if trad is not None:
        sp_trad = np.max(np.hypot(v_trad[:, 0], v_trad[:, 1]))
        print(
            f"    max |dV_h|     with the traditional passport {sp_trad:7.3f} m/s "
            f"({sp_raw / sp_trad:.0f}x, but fitted to this very {DURATION_S:.0f} s run; the "
            f"control method used its first {ALIGN_S + CONTROL_S:.0f} s)"
        )

    t_nav = ALIGN_S + dt * np.arange(v_raw.shape[0])
    figs = {
        FIGURES[0]: plots.navigation_errors(
            t_nav, v_raw, h_raw, "Bench run without calibration, ~10 deg/h biases (cf. Fig. 4)"
        ),
        FIGURES[1]: plots.control_figure(res, truth_deg_h=truth),
        FIGURES[2]: plots.navigation_errors(
            t_nav, v_fix, h_fix, "The same run with the passport applied (cf. Fig. 6)"
        ),
    }
    if trad is not None:
        figs[FIGURES[3]] = plots.traditional_figure(trad)
    print()
    for name, fig in figs.items():
        path = out_dir / name
        buf = _pyio.BytesIO()
        fig.savefig(buf, format="png", dpi=110)
        io.write_bytes_atomic(path, buf.getvalue())
        print(f"  figure: {path}")
    print(f"  done in {time.perf_counter() - t0:.1f} s")
    return 0

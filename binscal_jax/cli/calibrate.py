"""`binscal calibrate LOG...`: gyro biases of stationary bench logs, as passports.

Several logs print one passport per line (JSON Lines) in input order; records of the same
length and rate share one compiled program. Outputs (--out, --plot) are written only after
every log has been calibrated, so a bad log leaves nothing behind.
"""

import io as _pyio
import json
import sys
from pathlib import Path

import numpy as np

from .. import io, units
from ..errors import InputError
from ..io.passport import add_accel_floor, figures_deg_h, figures_rfu, make_passport
from ..nav.frames import body_to_rfu, rfu_to_frame
from . import common


def add_parser(sub):
    p = sub.add_parser(
        "calibrate",
        help="estimate gyro biases of stationary bench logs (passport JSON)",
        description="Estimate the gyro biases of a stationary bench log by control angular "
        "rates (the paper's method: level over --align-s, then run the SINS with control "
        "rates K1-K3 for --control-s and average the read-out from --settle-s) or by the "
        "traditional free-inertial fit, or by the static average (mean gyro rate over the "
        "control window minus the Earth rate). Prints the passport JSON (one line per log) unless "
        "--out is given. On a static bench the estimate is the effective bias "
        "b + (S + Gamma) w_ie^b.",
    )
    p.add_argument("logs", nargs="+", metavar="LOG", help="IMU log(s), CSV or CSV.gz")
    p.add_argument(
        "--method",
        choices=("control", "traditional", "average"),
        default="control",
        help="control: the paper's control rates (default); traditional: free-inertial fit; "
        "average: static average of the gyro rates over --control-s minus the Earth rate",
    )
    p.add_argument(
        "--start-s",
        type=float,
        default=0.0,
        help="skip this much of the log first [s] (to pick a quiet window; default 0)",
    )
    p.add_argument(
        "--align-s", type=float, default=300.0, help="leveling window from the start [s] (300)"
    )
    p.add_argument(
        "--control-s", type=float, default=60.0, help="control window after leveling [s] (60)"
    )
    p.add_argument(
        "--settle-s",
        type=float,
        default=None,
        help="start of the averaging inside the control window [s]; default five time "
        "constants of the slowest loop (20 s for the paper's gains)",
    )
    p.add_argument("--k1", type=float, default=None, help="velocity damping K1 [1/s] (0.5)")
    p.add_argument(
        "--k2", type=float, default=None, help="leveling gain K2 [rad/s per m/s] (0.0127)"
    )
    p.add_argument("--k3", type=float, default=None, help="azimuth gain K3 [1/s] (1.0)")
    p.add_argument(
        "--readout",
        choices=("window", "optimal"),
        default=None,
        help="window: the paper's average over [settle, T], corrected for the loops' "
        "transient (default); optimal: the posterior of the drifts under the record's "
        "fitted state-space model, over leveling + control (calibrate.optimal_readout)",
    )
    common.add_wander_flags(p, "the 1-sigma is then against the constant bias")
    p.add_argument(
        "--tuning",
        metavar="TUNE.json",
        help="gains, settle time and read-out from `binscal tune --out` (explicit --k1/--k2/"
        "--k3/--settle-s/--readout override it)",
    )
    p.add_argument(
        "--heading-std-deg",
        type=float,
        metavar="S",
        help="1-sigma of a roughly known heading [deg]: the horizontal 1-sigma then carries "
        "the Earth rate's projection it leaves (without a heading at all, sidecar heading_deg "
        "null or absent and no --heading, the projection of a uniform heading)",
    )
    p.add_argument("--out", metavar="P.json", help="write the passport(s) here, not to stdout")
    p.add_argument(
        "--plot", metavar="F.png", help="draw the read-out during the control window (Fig. 5)"
    )
    common.add_log_flags(p)
    p.set_defaults(func=run)


# figure formats by suffix (what matplotlib's Agg, PDF, SVG and PS back ends write)
# What every static method estimates (the passport's `estimates`, `calibrate.effective_bias`).
ESTIMATES = "effective bias b + (S + Gamma) w_ie^b (static bench)"
PLOT_FORMATS = ("png", "pdf", "svg", "svgz", "eps", "ps", "jpg", "jpeg", "tif", "tiff", "webp")


def apply_tuning(args):
    """Fill --k1/--k2/--k3/--settle-s/--readout left unset from --tuning, then the paper's
    defaults (one-line InputError on a bad file)."""
    from ..io.tuning import read_tuning
    from ..nav.control import PAPER_GAINS

    tuned = read_tuning(args.tuning) if getattr(args, "tuning", None) else {}
    for k in ("k1", "k2", "k3"):
        if getattr(args, k) is None:
            setattr(args, k, float(tuned.get(k, PAPER_GAINS[k])))
    if args.settle_s is None and "settle_s" in tuned:
        args.settle_s = float(tuned["settle_s"])
    if args.readout is None:
        args.readout = tuned.get("readout", "window")


def _check_args(args):
    apply_tuning(args)
    if not np.isfinite(args.start_s) or args.start_s < 0:
        raise InputError(f"--start-s must be a finite number >= 0, got {args.start_s:g}")
    for name in ("align_s", "control_s", "k1", "k2", "k3"):
        v = getattr(args, name)
        if not np.isfinite(v) or v <= 0:
            flag = "--" + name.replace("_", "-")
            raise InputError(f"{flag} must be a positive number, got {v:g}")
    if args.settle_s is not None and not (0 <= args.settle_s < args.control_s):
        raise InputError(
            f"--settle-s {args.settle_s:g} must lie in [0, --control-s {args.control_s:g})"
        )
    s = args.heading_std_deg
    if s is not None and not (np.isfinite(s) and 0 <= s <= 180):
        raise InputError(f"--heading-std-deg must be a number of degrees in [0, 180], got {s:g}")
    if args.plot and args.method != "control":
        raise InputError("--plot draws the control window; use it with --method control")
    if args.plot:
        fmt = Path(args.plot).suffix.lower().lstrip(".")
        if fmt not in PLOT_FORMATS:
            raise InputError(
                f"--plot {args.plot}: unknown figure format {fmt or '(no suffix)'!r}; end the "
                f"name in one of .{', .'.join(PLOT_FORMATS)}"
            )
    common.check_outputs(
        inputs=common.log_inputs(args.logs),
        outputs=[("--out", args.out)]
        + [("--plot", f) for f in (_figure_targets(args.plot, args.logs) if args.plot else [])],
    )


def _figure_targets(plot, logs) -> list[Path]:
    """The figure of each log: `--plot` itself for one log, else `<plot stem>_<log name
    without .csv/.csv.gz><suffix>` (bench.day1.csv -> f_bench.day1.png)."""
    plot = Path(plot)
    if len(logs) == 1:
        return [plot]
    return [plot.with_name(f"{plot.stem}_{io.sidecar_path(g).stem}{plot.suffix}") for g in logs]


def _calibrate_at(log: io.ImuLog, args):
    import jax.numpy as jnp

    from ..calib import calibrate
    from ..nav import control

    name = log.path.name
    # the heading is the one attitude angle leveling cannot give; without it the horizontal
    # 1-sigma carries the Earth rate's unknown projection (`calib.heading`)
    common.require(log, [("lat_deg", "--lat")])
    if log.heading_deg is None and args.method == "traditional":
        raise InputError(
            f"{name}: heading_deg unknown: the traditional fit needs the bench heading (its "
            "heading residual); give --heading, or use --method control or average, which "
            "take an unknown heading into the 1-sigma"
        )
    llh = jnp.array([np.radians(log.lat_deg), np.radians(log.lon_deg or 0.0), log.alt_m or 0.0])
    heading = float(np.radians(log.heading_deg or 0.0))
    k0 = int(round(args.start_s / log.dt))
    dtheta, dv = jnp.asarray(log.dtheta[k0:]), jnp.asarray(log.dv[k0:])
    start = log.start_time + k0 * log.dt
    if args.method != "traditional":  # the traditional fit checks its own record
        _check_quiet(log, args, k0, start)
        common.require_duration(
            log,
            args.start_s + args.align_s + args.control_s,
            f"--start-s {args.start_s:g} + --align-s {args.align_s:g} + --control-s "
            f"{args.control_s:g}",
        )
    if args.method == "control":
        gains = control.gains(args.k1, args.k2, args.k3)
        # the flags checked in the user's units (deg/h), the values then given in SI
        bi = args.bias_instability_deg_h
        calibrate.check_wander(common.one_or_three(bi), args.corr_time_s, name)
        bi_si = common.one_or_three([x * units.DEG_PER_H for x in bi])
        res = calibrate.calibrate_control(
            dtheta,
            dv,
            log.dt,
            llh=llh,
            heading_ref_rad=heading,
            align_s=args.align_s,
            control_s=args.control_s,
            settle_s=args.settle_s,
            gains=gains,
            what=name,
            readout=args.readout,
            bias_instability=bi_si,
            corr_time_s=args.corr_time_s,
        )
        t0 = start + args.align_s
        passport = make_passport(
            res.bias_rad_s,
            res.std_rad_s,
            body_frame=log.body_frame,
            method="control",
            gains={"k1": args.k1, "k2": args.k2, "k3": args.k3},
            # the data the estimate uses: the optimal read-out's is leveling + control
            window_s=[start if res.readout == "optimal" else t0 + res.settle_s, t0 + res.control_s],
            log=str(log.path),
            align_s=args.align_s,
            control_s=args.control_s,
            settle_s=res.settle_s,
            readout=res.readout,
            tuning=args.tuning,
            estimates=ESTIMATES,
            noise_model=res.model,
        )
        return passport, res
    if args.method == "average":
        return _calibrate_average(log, args, dtheta, dv, llh=llh, heading=heading, start=start)
    from ..calib import traditional

    try:
        res = traditional.calibrate_traditional(
            dtheta, dv, log.dt, llh=llh, heading_ref_rad=heading, align_s=args.align_s
        )
    except InputError as e:  # name the file (and the cut) in the one-line message
        cut = (
            f" (counted after --start-s {args.start_s:g} s: a smaller --start-s leaves more)"
            if args.start_s > 0
            else ""
        )
        raise InputError(f"{name}: {e}{cut}") from None
    passport = make_passport(
        res.bias_rad_s,
        res.std_rad_s,
        body_frame=log.body_frame,
        method="traditional",
        gains=None,
        window_s=[start + w for w in res.window_s],
        log=str(log.path),
        align_s=args.align_s,
        gyro_bias_linear_fit_deg_h=[
            round(float(x), 6)
            for x in rfu_to_frame(res.bias_linear_rad_s, log.body_frame) / units.DEG_PER_H
        ],
        estimates=ESTIMATES,
    )
    return passport, res


def _check_quiet(log, args, k0: int, start: float) -> None:
    """Refuse windows the motion detector calls moving, naming the times in the log's clock
    (the library's own check names them from the window's start)."""
    from ..calib import checks

    n = int(round((args.align_s + args.control_s) / log.dt))
    checks.check_stationary(log.dtheta[k0 : k0 + n], log.dv[k0 : k0 + n], log.dt,
                            what=log.path.name, t0=start)  # fmt: skip


def _calibrate_one(log: io.ImuLog, args):
    """The passport of one log: the method at the sidecar's heading (or at 0 when none is
    known), then the heading's uncertainty (`heading.account_heading`, on the passport's own
    rounded figures) and the class the figures imply (`stationarity.estimate_class`)."""
    from ..calib import heading as hd
    from ..calib import stationarity

    passport, res = _calibrate_at(log, args)
    lat = float(np.radians(log.lat_deg))
    known = log.heading_deg is not None
    s_deg = args.heading_std_deg
    bias, std = figures_rfu(passport)
    k0 = int(round(args.start_s / log.dt))
    n = int(round(args.align_s / log.dt))
    bias_h, std_h = hd.account_heading(
        bias, std, log.dv[k0 : k0 + n], lat, log.alt_m or 0.0,
        heading_rad=np.radians(log.heading_deg) if known else None,
        heading_std_rad=None if s_deg is None else np.radians(s_deg),
    )  # fmt: skip
    passport.update(figures_deg_h(bias_h, std_h, log.body_frame))
    passport["heading_known"] = False if not known else (0.0 if s_deg is None else float(s_deg))
    averaging_s = passport["window_s"][1] - passport["window_s"][0]
    passport["sensor_class"] = stationarity.estimate_class(bias_h, std, averaging_s)
    note = hd.heading_note(bias_h, lat)
    if note is not None:
        passport["heading_note"] = note
    return passport, res


def _calibrate_average(log, args, dtheta, dv, *, llh, heading, start):
    """--method average: `average.calibrate_average` over the same windows."""
    from ..calib import average

    res = average.calibrate_average(
        dtheta, dv, log.dt, llh=llh, heading_ref_rad=heading, align_s=args.align_s,
        control_s=args.control_s, what=log.path.name,
    )  # fmt: skip
    t0 = start + args.align_s
    passport = make_passport(
        res.bias_rad_s,
        res.std_rad_s,
        body_frame=log.body_frame,
        method="average",
        gains=None,
        window_s=[t0, t0 + args.control_s],
        log=str(log.path),
        align_s=args.align_s,
        control_s=args.control_s,
        estimates=ESTIMATES,
    )
    return passport, res


def _with_accel_floor(passport: dict, log: io.ImuLog, args) -> dict:
    """`passport.add_accel_floor` of the floor `calibrate.leveling_accel_floor` finds in the
    leveling window (the accelerometers' grade it shows)."""
    from ..calib import calibrate

    lat, alt = np.radians(log.lat_deg), log.alt_m or 0.0
    k0 = int(round(args.start_s / log.dt))
    dv = log.dv[k0 : k0 + int(round(args.align_s / log.dt))]
    heading = np.radians(log.heading_deg or 0.0)
    floor, err = calibrate.leveling_accel_floor(dv, log.dt, lat, alt, heading)
    return add_accel_floor(passport, floor, err)


def _figure_bytes(res, log, fmt: str) -> bytes:
    from .. import plots

    fig = plots.control_figure(
        res,
        to_frame=body_to_rfu(log.body_frame).T,  # RFU -> the log's axes
        title=f"{log.path.name}: gyro bias read-out ({log.body_frame} axes, cf. Fig. 5)",
    )
    buf = _pyio.BytesIO()
    fig.savefig(buf, format=fmt, dpi=110)
    return buf.getvalue()


def run(args) -> int:
    _check_args(args)
    results = []
    n = len(args.logs)
    for i, path in enumerate(args.logs):
        if n > 1 and sys.stderr.isatty():  # a script's stderr holds only a refusal's line
            print(f"calibrating {i + 1}/{n}: {path}", file=sys.stderr, flush=True)
        log = io.read_imu_log(path, common.log_overrides(args))
        passport, res = _calibrate_one(log, args)
        results.append((log, _with_accel_floor(passport, log, args), res))
    lines = [_json_line(p, log) for log, p, _ in results]
    if args.plot:
        fmt = Path(args.plot).suffix.lower().lstrip(".")
        figs = [_figure_bytes(res, log, fmt) for log, _, res in results]
    # Everything computed: only now write.
    if args.out:
        if n == 1:
            io.write_json_atomic(args.out, results[0][1])
        else:
            io.write_bytes_atomic(Path(args.out), ("\n".join(lines) + "\n").encode())
    else:
        print("\n".join(lines))
    if args.plot:
        for target, data in zip(_figure_targets(args.plot, args.logs), figs):
            io.write_bytes_atomic(target, data)
    return 0


def _json_line(passport: dict, log: io.ImuLog) -> str:
    """The passport as one line of strict JSON; a non-finite number (which JSON cannot hold)
    is refused rather than printed as NaN."""
    try:
        return json.dumps(passport, allow_nan=False)
    except ValueError:
        raise InputError(
            f"{log.path.name}: the estimate is not a finite number; check the windows and "
            "the gains against the log's sampling rate"
        ) from None

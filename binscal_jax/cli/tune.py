"""`binscal tune`: control gains K1-K3, settle time and read-out for a time budget.

Prints the tuned set and the baselines (the paper's gains with their best settle time, the
classical sqrt(2)/2 design) with their predicted RMS per axis and its split
(`binscal_jax.tuning.tune`); --out writes the JSON that `binscal calibrate --tuning` applies.
"""

import json
import sys
from pathlib import Path

import numpy as np

from .. import io, units
from ..errors import InputError
from . import common


def add_parser(sub):
    p = sub.add_parser(
        "tune",
        help="tune the control gains K1-K3 and the settle time for a time budget",
        description="Tune the control gains K1-K3 and the settle time of the control-rate "
        "calibration for a control window of --control-s seconds, a sensor (--arw, --vrw, "
        "optional Gauss-Markov bias instability) or the noise of a log (--from-log), the "
        "expected bias size and an optional base tilt. Prints the tuned set and the "
        "baselines (paper gains, classical design) with predicted RMS per axis [deg/h].",
    )
    budget = p.add_mutually_exclusive_group(required=True)
    budget.add_argument("--control-s", type=float, help="control window T [s]")
    budget.add_argument(
        "--record-s",
        type=float,
        help="the whole record's budget, leveling + control [s]: the control window is "
        "what --align-s leaves of it",
    )
    p.add_argument("--arw", type=float, help="angle random walk [deg/sqrt(h)] (0.01)")
    p.add_argument("--vrw", type=float, help="velocity random walk [m/s/sqrt(h)] (0.005)")
    p.add_argument(
        "--bias-deg-h", type=float, default=10.0, help="expected gyro bias, RMS per axis (10)"
    )
    common.add_wander_flags(p, "the tuner predicts the error against the constant bias")
    p.add_argument(
        "--base-tilt-urad",
        type=float,
        default=None,
        help="RMS tilt of the base between leveling and control, per axis [urad] (0)",
    )
    p.add_argument("--readout", choices=("window", "optimal"), default="window")
    p.add_argument(
        "--from-log",
        metavar="LOG",
        help="take ARW, VRW and the base tilt from this log; with --readout optimal, the "
        "state-space model calibrate fits (from --start-s over the record)",
    )
    p.add_argument(
        "--start-s",
        type=float,
        default=0.0,
        help="with --from-log: where in the log the stationary record starts [s] (0)",
    )
    p.add_argument("--align-s", type=float, default=60.0, help="leveling window [s] (60)")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.add_argument("--out", metavar="TUNE.json", help="write the result (for calibrate --tuning)")
    common.add_log_flags(p)
    p.set_defaults(func=run)


def _check(args):
    pos = [(n, f) for n, f in (("control_s", "--control-s"), ("record_s", "--record-s"),
           ("align_s", "--align-s")) if getattr(args, n) is not None]  # fmt: skip
    nonneg = [
        ("arw", "--arw"),
        ("vrw", "--vrw"),
        ("bias_deg_h", "--bias-deg-h"),
        ("base_tilt_urad", "--base-tilt-urad"),
        ("start_s", "--start-s"),
    ]
    for name, flag in pos:
        v = getattr(args, name)
        if not np.isfinite(v) or v <= 0:
            raise InputError(f"{flag} must be a positive number, got {v:g}")
    for name, flag in nonneg:
        v = getattr(args, name)
        if v is not None and (not np.isfinite(v) or v < 0):
            raise InputError(f"{flag} must be a number >= 0, got {v:g}")
    if args.record_s is not None:
        if args.record_s <= args.align_s:
            raise InputError(
                f"--record-s {args.record_s:g} s must be longer than the --align-s "
                f"{args.align_s:g} s of leveling it holds"
            )
        args.control_s = args.record_s - args.align_s
    if args.control_s < 1.0 or args.control_s > 3600.0:
        raise InputError(f"--control-s {args.control_s:g} s: tune for 1 s to 3600 s")
    from ..calib import calibrate

    args.bias_instability_deg_h = common.one_or_three(args.bias_instability_deg_h)
    calibrate.check_wander(args.bias_instability_deg_h, args.corr_time_s, "")
    if args.out and not Path(args.out).parent.resolve().is_dir():
        raise InputError(f"{args.out}: the folder {Path(args.out).parent} does not exist")


def _setup(args):
    """`experiment.setup_for` of the flags, and of the --from-log log's noise and site."""
    from ..tuning import experiment

    site = dict(lat_deg=args.lat, alt_m=args.alt, dt_s=1.0 / args.rate if args.rate else None)
    record = {}
    source, log = "flags", None
    if args.from_log:
        log = io.read_imu_log(args.from_log, common.log_overrides(args))
        common.require(log, [("lat_deg", "--lat")])
        site = dict(lat_deg=log.lat_deg, alt_m=log.alt_m, dt_s=log.dt)
        k0 = int(round(args.start_s / log.dt))
        if k0 >= log.dtheta.shape[0]:
            raise InputError(
                f"{log.path.name}: --start-s {args.start_s:g} s is past the log's end "
                f"({log.dtheta.shape[0] * log.dt:g} s)"
            )
        # the noise and the base's turn between leveling and control are read off a record
        # as long as the one tuned for (a shorter one would be extrapolated silently)
        common.require_duration(
            log,
            args.start_s + args.align_s + args.control_s,
            f"--start-s {args.start_s:g} + --align-s {args.align_s:g} + --control-s "
            f"{args.control_s:g}",
        )
        record = dict(dtheta=log.dtheta[k0:], dv=log.dv[k0:])
        source = str(log.path)
    try:
        setup = experiment.setup_for(
            args.control_s,
            arw_deg_sqrt_h=args.arw,
            vrw_m_s_sqrt_h=args.vrw,
            bias_deg_h=args.bias_deg_h,
            bias_instability_deg_h=args.bias_instability_deg_h,
            corr_time_s=args.corr_time_s,
            base_tilt_urad=args.base_tilt_urad,
            align_s=args.align_s,
            **site,
            **record,
        )
    except ValueError as e:  # the noise fits of a log too short for them (`noise_from_log`)
        if log is None:
            raise
        n = record["dtheta"].shape[0]
        raise InputError(
            f"{log.path.name}: {n * log.dt:g} s from --start-s {args.start_s:g} s are too short "
            f"to read the noise off ({e})"
        ) from None
    return setup, source, log


def _log_model(log: io.ImuLog, setup, args):
    """The optimal read-out's model of the log's record from --start-s (leveling +
    control: `calibrate.record_model`, the fit `binscal calibrate --readout optimal` makes)
    and the levelled bench attitude."""
    import jax.numpy as jnp

    from ..calib import calibrate

    k0 = int(round(args.start_s / log.dt))
    record_s = setup.align_s + setup.control_s
    common.require_duration(
        log,
        args.start_s + record_s,
        f"--start-s {args.start_s:g} + --align-s {setup.align_s:g} + --control-s "
        f"{setup.control_s:g}",
    )
    llh = jnp.array([np.radians(log.lat_deg), np.radians(log.lon_deg or 0.0), log.alt_m or 0.0])
    return calibrate.record_model(
        jnp.asarray(log.dtheta[k0:]), jnp.asarray(log.dv[k0:]), log.dt, llh=llh,
        heading_ref_rad=float(np.radians(log.heading_deg or 0.0)), align_s=setup.align_s,
        record_s=record_s, what=log.path.name,
        bias_instability=setup.bias_instability, corr_time_s=setup.corr_time_s,
        t0_s=log.start_time + k0 * log.dt,
    )  # fmt: skip


def run(args) -> int:
    _check(args)
    from ..calib import calibrate
    from ..nav import control
    from ..tuning import tune

    setup, source, log = _setup(args)
    if args.readout == "optimal" and log is None:  # a tilt needs the log's model (one line)
        try:
            tune.check_optimal_setup(setup)
        except ValueError as e:
            raise InputError(str(e)) from None
    fitted = None
    if log is not None and args.readout == "optimal":
        fitted, c_nb = _log_model(log, setup, args)
        source += f" (state-space model fitted from {args.start_s:g} s over {fitted.record_s:g} s)"
    model = dict(model=fitted.params, c_nb=c_nb) if fitted is not None else {}
    tuned = tune.tune(setup, args.readout, **model)
    paper = tune.best_settle(control.paper_gains(), setup)
    classical = tune.classical(setup)
    result = tuned.as_dict()
    result.update(
        {
            "control_s": setup.control_s,
            "limit_deg_h": round(tune.limit_deg_h(setup), 6),
            "noise_source": source,
            # per axis (x, y, z): from a log, the horizontal loops see less than the z gyro
            "arw_deg_sqrt_h": [
                round(float(v), 8) for v in tune.arw_axes(setup) / units.DEG_PER_SQRT_H
            ],
            "vrw_m_s_sqrt_h": [
                round(float(v), 8) for v in tune.vrw_axes(setup) / units.M_S_PER_SQRT_H
            ],
            "bias_deg_h": args.bias_deg_h,
            "bias_instability_deg_h": args.bias_instability_deg_h,
            "corr_time_s": args.corr_time_s,
            "base_tilt_urad": round(setup.base_tilt * 1e6, 4),
            "vibration_mm_s": [round(float(v) * 1e3, 4) for v in tune.jitter_axes(setup)],
            "baselines": [paper.as_dict(), classical.as_dict()],
        }
    )
    if fitted is not None:
        # the fitted gyro densities over the whole record: the optimal read-out's limit
        n_g = np.asarray(fitted.params.axes().n_g)
        record_s = setup.align_s + setup.control_s
        limit = float(np.sqrt(np.mean(n_g**2) / record_s)) / units.DEG_PER_H
        result["record_limit_deg_h"] = round(limit, 6)
        result["noise_model"] = calibrate.model_summary(fitted)
    if args.out:
        io.write_json_atomic(args.out, result)
    if args.json:
        print(json.dumps(result))
        return 0
    rows = [result, *result["baselines"]]
    w = sys.stdout.write
    w(
        f"control window {setup.control_s:g} s, ARW x y z "
        f"{' '.join(f'{a:.3g}' for a in result['arw_deg_sqrt_h'])} deg/sqrt(h), "
        f"VRW x y z {' '.join(f'{a:.3g}' for a in result['vrw_m_s_sqrt_h'])} m/s/sqrt(h), bias "
        f"{args.bias_deg_h:g} deg/h, base tilt {result['base_tilt_urad']:g} urad, vibration "
        f"x y {' '.join(f'{a:.3g}' for a in result['vibration_mm_s'])} mm/s; "
        f"limit ARW/sqrt(T) {result['limit_deg_h']:.4f} deg/h\n"
    )
    if fitted is not None:
        arw = " ".join(f"{a:.3g}" for a in result["noise_model"]["gyro_arw_deg_sqrt_h"])
        w(
            f"optimal read-out on the model fitted to {log.path.name} from {args.start_s:g} s "
            f"over {fitted.record_s:g} s: gyro ARW x y z {arw} deg/sqrt(h), limit over the "
            f"record {result['record_limit_deg_h']:.4f} deg/h\n"
        )
    head = f"{'':10s} {'k1':>9s} {'k2':>9s} {'k3':>9s} {'settle_s':>8s} {'readout':>8s}"
    w(head + "  rms x y z [deg/h]\n")
    for r in rows:
        rms = " ".join(f"{x:.4f}" for x in r["predicted_rms_deg_h"])
        w(
            f"{r['name']:10s} {r['k1']:9.4g} {r['k2']:9.4g} {r['k3']:9.4g} "
            f"{r['settle_s']:8.3g} {r['readout']:>8s}  {rms}\n"
        )
    return 0

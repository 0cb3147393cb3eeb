"""`binscal allan LOG`: Allan deviation of a static log and the fitted noise figures.

Prints the figures in the conventions users mix up (datasheet, Allan, filter), the
per-sample sigma at the log's rate and the record length each figure needs; `--json` prints
the JSON instead; `--plot` draws the log-log curves with the fitted slopes; `--kalibr`
writes a Kalibr imu.yaml. Outputs are written only after everything is computed.
"""

import io as _pyio
import json
import sys
from pathlib import Path

import numpy as np

from .. import io
from ..errors import InputError
from . import common


def add_parser(sub):
    p = sub.add_parser(
        "allan",
        help="Allan deviation and noise figures (ARW, bias instability, VRW, ...) of a log",
        description="Overlapping Allan deviation per gyro and accelerometer axis of a static "
        "log (allantools) with 68 %% bounds, and the fitted figures: angle random walk, bias "
        "instability, rate random walk, quantization; velocity random walk, accelerometer "
        "bias instability. Record the sensor at rest: motion shows as noise.",
    )
    p.add_argument("log", metavar="LOG", help="IMU log, CSV or CSV.gz")
    p.add_argument("--json", action="store_true", help="print the figures as JSON")
    p.add_argument("--plot", metavar="F.png", help="draw the Allan deviations with the fit")
    p.add_argument("--kalibr", metavar="F.yaml", help="write a Kalibr imu.yaml")
    p.add_argument("--start-s", type=float, default=0.0, help="skip this much first [s] (0)")
    p.add_argument(
        "--length-s", type=float, default=None, help="use this much of the log [s] (all)"
    )
    common.add_log_flags(p)
    p.set_defaults(func=run)


def _check_args(args):
    if not np.isfinite(args.start_s) or args.start_s < 0:
        raise InputError(f"--start-s must be >= 0, got {args.start_s:g}")
    if args.length_s is not None and not (np.isfinite(args.length_s) and args.length_s > 0):
        raise InputError(f"--length-s must be a positive number, got {args.length_s:g}")
    for path in (args.plot, args.kalibr):
        if path and not Path(path).parent.resolve().is_dir():
            raise InputError(f"{path}: the folder {Path(path).parent} does not exist")


def _fmt3(v, f="{:.4g}"):
    return "  ".join(f.format(x) for x in v)


def _yes(flags) -> str:
    return " ".join("yes" if x else "no, a bound" for x in flags)


def _text(rep, name) -> str:
    from ..noise import gauss_markov_prior

    need = rep["record_needed_s"]
    prior = gauss_markov_prior(
        np.asarray(rep["gyro_bias_instability_deg_h"]),
        np.asarray(rep["gyro_bias_instability_tau_s"]),
    )
    q = rep["gyro_quantum_arcsec"]
    lines = [
        f"{name}: {rep['record_s']:g} s at {rep['sample_rate_hz']:g} Hz (axes x y z of the "
        "log's body frame, RFU after reading)",
        "gyros",
        f"  angle random walk    {_fmt3(rep['gyro_arw_deg_sqrt_h'])} deg/sqrt(h)"
        f"  = {_fmt3(rep['gyro_arw_deg_s_sqrt_hz'])} deg/s/sqrt(Hz)"
        f"  = {_fmt3(rep['gyro_arw_deg_h_sqrt_hz'])} deg/h/sqrt(Hz)",
        f"  per-sample sigma     {_fmt3(rep['gyro_sample_sigma_deg_s'])} deg/s at "
        f"{rep['sample_rate_hz']:g} Hz",
        f"  bias instability     {_fmt3(rep['gyro_bias_instability_deg_h'])} deg/h "
        f"(resolved: {_yes(rep['gyro_bias_instability_resolved'])};"
        f" at tau {_fmt3(rep['gyro_bias_instability_tau_s'])} s)",
        f"  as a wander prior    {_fmt3(prior[0])} deg/h over {_fmt3(prior[1])} s "
        "(Gauss-Markov std and correlation time whose deviation peaks at the bias "
        "instability, an upper figure where unresolved: binscal calibrate "
        "--bias-instability-deg-h / --corr-time-s)",
        f"  rate random walk     {_fmt3(rep['gyro_rate_random_walk_deg_h_sqrt_h'])} deg/h/sqrt(h)",
        f"  quantization (fit)   {_fmt3(rep['gyro_quantization_arcsec'])} arcsec; increments "
        + (
            "quantized at " + " ".join("-" if x is None else f"{x:.4g}" for x in q) + " arcsec"
            if any(x is not None for x in q)
            else "not quantized"
        ),
        "accelerometers",
        f"  velocity random walk {_fmt3(rep['accel_vrw_m_s_sqrt_h'])} m/s/sqrt(h)"
        f"  = {_fmt3(rep['accel_vrw_ug_sqrt_hz'])} ug/sqrt(Hz)",
        f"  per-sample sigma     {_fmt3(rep['accel_sample_sigma_mg'])} mg at "
        f"{rep['sample_rate_hz']:g} Hz",
        f"  bias instability     {_fmt3(rep['accel_bias_instability_ug'])} ug "
        f"(resolved: {_yes(rep['accel_bias_instability_resolved'])})",
        "static record needed to know each figure to 10 % (1-sigma) [s]",
    ]
    for key, vals in need.items():
        ok = ["ok" if v <= rep["record_s"] else "longer" for v in vals]
        lines.append(f"  {key:22s} {_fmt3(vals, '{:.3g}')}  ({' '.join(ok)})")
    return "\n".join(lines)


def run(args) -> int:
    from .. import noise

    _check_args(args)
    log = io.read_imu_log(args.log, common.log_overrides(args))
    i0 = int(round(args.start_s / log.dt))
    i1 = log.n if args.length_s is None else i0 + int(round(args.length_s / log.dt))
    need = (i1 - i0) * log.dt
    common.require_duration(log, args.start_s + need, "--start-s + --length-s")
    n = i1 - i0
    if n < 300:
        raise InputError(
            f"{log.path.name}: {n} samples are too few for an Allan deviation; record at "
            "least a few minutes at rest"
        )
    from ..calib.stationarity import detect_motion

    found = detect_motion(log.dtheta[i0:i1], log.dv[i0:i1], log.dt, t0=log.start_time + i0 * log.dt)
    if not found.stationary:  # the figures are still computed: motion shows as noise
        print(
            f"{log.path.name}: note: not at rest at {found.where()} (the specific force's "
            "direction or the body rate changes beyond the log's own noise): that motion "
            "counts as noise here; choose a quiet stretch with --start-s and --length-s",
            file=sys.stderr,
        )
    rep = noise.noise_report(log.dtheta[i0:i1], log.dv[i0:i1], log.dt)
    public = {k: v for k, v in rep.items() if not k.startswith("_")}
    public["log"] = str(log.path)
    out = json.dumps(public) if args.json else _text(rep, log.path.name)
    fig_bytes = None
    if args.plot:
        fig = noise.allan_figure(rep, title=f"{log.path.name}: Allan deviation")
        buf = _pyio.BytesIO()
        fig.savefig(buf, format="png", dpi=110)
        fig_bytes = buf.getvalue()
    yaml = noise.kalibr_yaml(rep) if args.kalibr else None
    # everything computed: only now write
    print(out)
    if fig_bytes is not None:
        io.write_bytes_atomic(Path(args.plot), fig_bytes)
    if yaml is not None:
        io.write_bytes_atomic(Path(args.kalibr), yaml.encode())
    return 0

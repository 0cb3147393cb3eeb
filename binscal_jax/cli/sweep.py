"""`binscal sweep LOG`: the control-rate calibration of one log for every gain set of a grid.

Writes one CSV row per gain set (k1, k2, k3, settle_s, bias_x/y/z_deg_h in the log's body
axes, std_x/y/z_deg_h), vmapped over the gain sets and sharded over every visible device
(`binscal_jax.tuning.sweep`). Nothing is written unless the whole sweep succeeds.
"""

from pathlib import Path

import numpy as np

from .. import io, units
from ..errors import InputError
from . import common

_HEADER = (
    "k1,k2,k3,settle_s,bias_x_deg_h,bias_y_deg_h,bias_z_deg_h,std_x_deg_h,std_y_deg_h,std_z_deg_h"
)


def add_parser(sub):
    p = sub.add_parser(
        "sweep",
        help="calibrate one log for every gain set of a grid (CSV)",
        description="Calibrate one stationary log by control rates for every combination of "
        "the gain lists --k1, --k2, --k3 (A:B:N or a,b,c) and write one CSV row per gain set. "
        "Vmapped over the gain sets in chunks, sharded over every visible device.",
    )
    p.add_argument("log", metavar="LOG", help="IMU log, CSV or CSV.gz")
    p.add_argument("--align-s", type=float, default=300.0, help="leveling window [s] (300)")
    p.add_argument("--control-s", type=float, default=60.0, help="control window [s] (60)")
    p.add_argument("--start-s", type=float, default=0.0, help="skip this much first [s] (0)")
    p.add_argument("--k1", default="0.5", help="K1 values [1/s]: A:B:N or a,b,c (0.5)")
    p.add_argument("--k2", default="0.0127", help="K2 values [rad/s per m/s] (0.0127)")
    p.add_argument("--k3", default="1.0", help="K3 values [1/s] (1.0)")
    p.add_argument(
        "--settle-s",
        type=float,
        default=None,
        help="start of the averaging [s]; default five time constants of each gain set "
        "(at most half the control window)",
    )
    p.add_argument("--readout", choices=("window", "optimal"), default="window")
    p.add_argument(
        "--chunk",
        type=int,
        default=None,
        help="gain sets per compiled batch (default: the sets split over the CPU cores, at "
        "most 1024)",
    )
    p.add_argument(
        "--cpu-devices",
        type=int,
        default=None,
        help="XLA devices to split the host CPU into for sharding (default 1: the batches "
        "then run in one thread per core)",
    )
    p.add_argument("--out", metavar="SWEEP.csv", required=True, help="the CSV to write")
    common.add_log_flags(p)
    p.set_defaults(func=run)


def _cpu_devices(n: int | None) -> None:
    """Before JAX starts its backend: split the host CPU into n XLA devices, so that the sweep
    shards over them as it does over GPUs. By default (n None or 1) the CPU stays one device
    and the sweep runs its batches in one thread per core instead (`sweep.host_workers`): on
    the 2-core machine of benchmarks/bench_sweep.py a 64 x 64 sweep took 4.6 s that way
    against 5.1 s on two devices, whole process, medians of 4 alternating cold runs (the
    sharded program compiles slower). (Compiled programs are cached by `binscal` itself, see
    cli.py.)"""
    import os

    from jax._src import xla_bridge

    if n is None or n == 1 or xla_bridge.backends_are_initialized():
        return
    flags = os.environ.get("XLA_FLAGS", "")
    if "xla_force_host_platform_device_count" not in flags:
        os.environ["XLA_FLAGS"] = f"{flags} --xla_force_host_platform_device_count={n}"


def run(args) -> int:
    if args.cpu_devices is not None and args.cpu_devices < 1:
        raise InputError(f"--cpu-devices must be >= 1, got {args.cpu_devices}")
    from ..tuning import sweep
    from .calibrate import io_frame

    for name in ("align_s", "control_s"):
        v = getattr(args, name)
        if not np.isfinite(v) or v <= 0:
            raise InputError(f"--{name.replace('_', '-')} must be a positive number, got {v:g}")
    if not np.isfinite(args.start_s) or args.start_s < 0:
        raise InputError(f"--start-s must be >= 0, got {args.start_s:g}")
    if args.chunk is not None and args.chunk < 1:
        raise InputError(f"--chunk must be >= 1, got {args.chunk}")
    if not Path(args.out).parent.resolve().is_dir():
        raise InputError(f"{args.out}: the folder {Path(args.out).parent} does not exist")
    gains = sweep.grid(
        sweep.parse_range(args.k1, "--k1"),
        sweep.parse_range(args.k2, "--k2"),
        sweep.parse_range(args.k3, "--k3"),
    )
    log = io.read_imu_log(args.log, common.log_overrides(args))
    common.require(log, [("lat_deg", "--lat"), ("heading_deg", "--heading")])
    common.require_duration(
        log,
        args.start_s + args.align_s + args.control_s,
        f"--start-s {args.start_s:g} + --align-s {args.align_s:g} + --control-s {args.control_s:g}",
    )
    _cpu_devices(args.cpu_devices)
    k0 = int(round(args.start_s / log.dt))
    llh = np.array([np.radians(log.lat_deg), np.radians(log.lon_deg or 0.0), log.alt_m or 0.0])
    bias, std = sweep.sweep_log(
        log.dtheta[k0:],
        log.dv[k0:],
        log.dt,
        llh=llh,
        heading_ref_rad=float(np.radians(log.heading_deg)),
        gains=gains,
        align_s=args.align_s,
        control_s=args.control_s,
        settle_s=args.settle_s,
        readout=args.readout,
        chunk=args.chunk,
        what=log.path.name,
    )
    b = io_frame(bias, log.body_frame) / units.DEG_PER_H
    s = np.abs(io_frame(std, log.body_frame)) / units.DEG_PER_H
    if args.settle_s is not None:
        settle = np.full(gains.shape[0], args.settle_s)
    elif args.readout == "optimal":
        settle = np.zeros(gains.shape[0])
    else:
        settle = sweep.default_settle(gains, llh[0], llh[2], args.control_s)
    lines = [_HEADER]
    for g, st, bi, si in zip(gains, settle, b, s):
        vals = [*g, st, *bi, *si]
        lines.append(",".join(f"{v:.10g}" for v in vals))
    io.write_bytes_atomic(Path(args.out), ("\n".join(lines) + "\n").encode())
    return 0

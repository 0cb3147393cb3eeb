"""`binscal sweep LOG`: the control-rate calibration of one log for every gain set of a grid.

Writes one CSV row per gain set (k1, k2, k3, settle_s, bias_x/y/z_deg_h in the log's body
axes, std_x/y/z_deg_h), vmapped over the gain sets and sharded over every visible device
(`binscal_jax.tuning.sweep`). Nothing is written unless the whole sweep succeeds.

Several processes (`--coordinator HOST:PORT --num-processes N --process-id I`, or
`--distributed` where JAX detects the cluster): every process runs the same command, sweeps
its slice of the grid and gets every row (`sweep.sweep_log`); process 0 alone writes the
CSV, atomically, and the others wait until it is written, so that every process's exit 0
means the CSV is in place. A process that fails tells the others (`sweep.agree`): each
process prints one line on stderr and exits non-zero. A process that dies outright (killed,
out of memory) is found by JAX's heartbeats within --timeout-s; the runtime then aborts
the others, and `_quiet_runtime` turns its fatal report into one line.
"""

import os
import subprocess
import sys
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
        help="gain sets per compiled batch (default: the sets split over the CPU cores, one "
        "batch for --readout optimal; at most 1024)",
    )
    p.add_argument(
        "--cpu-devices",
        type=int,
        default=None,
        help="XLA devices to split the host CPU into for sharding (default 1: the batches "
        "then run in one thread per core)",
    )
    p.add_argument("--out", metavar="SWEEP.csv", required=True, help="the CSV to write")
    g = p.add_argument_group(
        "several processes (jax.distributed; every process runs the same command, process 0 "
        "writes the CSV)"
    )
    g.add_argument("--coordinator", metavar="HOST:PORT", help="address of process 0")
    g.add_argument("--num-processes", type=int, metavar="N", help="processes taking part")
    g.add_argument("--process-id", type=int, metavar="I", help="this process, 0 to N-1")
    g.add_argument(
        "--distributed",
        action="store_true",
        help="join the processes of a cluster that JAX detects (SLURM, Open MPI); flags "
        "given above override what it detects",
    )
    g.add_argument(
        "--timeout-s",
        type=float,
        default=120.0,
        help="how long a process waits for the others to join, and after how long without "
        "heartbeats a process counts as dead [s] (120)",
    )
    common.add_log_flags(p)
    p.set_defaults(func=run)


def _cpu_devices(n: int | None) -> None:
    """Before JAX starts its backend: split the host CPU into n XLA devices, so that the sweep
    shards over them as it does over GPUs. By default (n None or 1) the CPU stays one device
    and the sweep runs its batches in one thread per core instead (`sweep.host_workers`):
    the sharded program compiles slower. (Compiled programs are cached by `binscal`
    itself, see `cli.main`.)"""
    from jax._src import xla_bridge

    if n is None or n == 1 or xla_bridge.backends_are_initialized():
        return
    flags = os.environ.get("XLA_FLAGS", "")
    if "xla_force_host_platform_device_count" not in flags:
        os.environ["XLA_FLAGS"] = f"{flags} --xla_force_host_platform_device_count={n}"


def _cluster(args) -> dict | None:
    """The `sweep.join` arguments the flags ask for, checked; None for one process."""
    explicit = (args.coordinator, args.num_processes, args.process_id)
    if not args.distributed and all(v is None for v in explicit):
        return None
    if not args.distributed and any(v is None for v in explicit):
        raise InputError(
            "--coordinator, --num-processes and --process-id go together (or give "
            "--distributed where JAX detects the cluster)"
        )
    if args.coordinator is not None:
        host, _, port = args.coordinator.rpartition(":")
        if not host or not port.isdigit() or not 0 < int(port) < 65536:
            raise InputError(
                f"--coordinator {args.coordinator!r}: give HOST:PORT of process 0 "
                "(e.g. node01:12345)"
            )
    if args.num_processes is not None and args.num_processes < 1:
        raise InputError(f"--num-processes must be >= 1, got {args.num_processes}")
    if args.process_id is not None and not (
        0 <= args.process_id < (args.num_processes or args.process_id + 1)
    ):
        raise InputError(
            f"--process-id {args.process_id}: give 0 to --num-processes - 1 "
            f"({(args.num_processes or 1) - 1})"
        )
    if not np.isfinite(args.timeout_s) or args.timeout_s <= 0:
        raise InputError(f"--timeout-s must be a positive number, got {args.timeout_s:g}")
    return dict(
        coordinator=args.coordinator,
        num_processes=args.num_processes,
        process_id=args.process_id,
        timeout_s=args.timeout_s,
    )


# The child of `_quiet_runtime`: copies its stdin (the command's stderr) to its stderr and
# the pipe of fd argv[3] (the command's stdout) to its stdout, less gloo's connection notes
# ("[Gloo] Rank 0 is connected to 1 peer ranks...", printed on stdout). A fatal abseil
# report (`Fmmdd hh:mm:ss.uuuuuu thread file.cc:line] message`, more lines, a stack trace:
# the process is aborting), or an error report of the distributed runtime's own files
# (`Emmdd ... coordination_service.cc:line] ...`, the report before such an abort), ends
# the copying: nothing more is copied, and one line is written instead, argv[1] + the
# report's status (the fatal one's where there is one) + argv[2]. Ends at EOF of both.
_FILTER = r"""
import os, re, selectors, sys
head, tail, fd_out = sys.argv[1].encode(), sys.argv[2].encode(), int(sys.argv[3])
absl = re.compile(rb"^(F|E(?=\S+ +\S+ +\d+ \S*(?:coordination|distributed)))"
                  rb"\d{4} [\d:.]+ +\d+ [^ ]+\] (.*)$")
state, said = 0, b""  # 0 copying; 1 dropping; 2 dropping, said ends with ':' and goes on

def status(msg):
    for sep in (b"absl::Status: ", b"to all tasks: "):
        if sep in msg:
            return msg.split(sep, 1)[1].strip()
    return msg.strip()

def err(line):
    global state, said
    m = absl.match(line.rstrip(b"\r\n"))
    if m and (state == 0 or m.group(1) == b"F"):
        said, state = status(m.group(2)), 1
        state = 2 if said.endswith(b":") else 1
    elif state == 2 and line.strip():
        said, state = said + b" " + line.strip(), 1
    elif state == 0:
        os.write(2, line)

def out(line):
    if not line.startswith(b"[Gloo]"):
        os.write(1, line)

sel = selectors.DefaultSelector()
bufs = {0: b"", fd_out: b""}
for fd, f in ((0, err), (fd_out, out)):
    sel.register(fd, selectors.EVENT_READ, f)
while bufs:
    for key, _ in sel.select():
        fd, chunk = key.fd, os.read(key.fd, 1 << 16)
        parts = re.split(rb"(?<=[\n\r])", bufs[fd] + chunk)
        bufs[fd] = parts.pop()
        if not chunk:
            parts.append(bufs.pop(fd))
            sel.unregister(fd)
        for line in parts:
            if line:
                key.data(line)
if state:
    os.write(2, head + said + tail + b"\n")
"""


def _quiet_runtime(head: str, tail: str) -> None:
    """Route this process's stdout and stderr (fds 1, 2) through a small child process
    (`_FILTER`) that passes them on unchanged, except gloo's connection notes, and a fatal
    report of JAX's distributed runtime (another process died or never joined, and the
    runtime aborts this one), which becomes one line, `head` + its status + `tail`. The
    child outlives an abort of this process, reads both to the end and exits."""
    err_r, err_w = os.pipe()
    out_r, out_w = os.pipe()
    subprocess.Popen(
        [sys.executable, "-S", "-c", _FILTER, head, tail, str(out_r)],
        stdin=err_r,
        pass_fds=(out_r,),
        start_new_session=True,
    )
    for fd in (err_r, out_r):
        os.close(fd)
    sys.stdout.flush()
    sys.stderr.flush()
    os.dup2(out_w, 1)
    os.dup2(err_w, 2)
    os.close(out_w)
    os.close(err_w)


def run(args) -> int:
    if args.cpu_devices is not None and args.cpu_devices < 1:
        raise InputError(f"--cpu-devices must be >= 1, got {args.cpu_devices}")
    cluster = _cluster(args)
    if cluster is None:
        return _sweep(args, 0)
    _cpu_devices(args.cpu_devices)
    from ..tuning import sweep

    tty = sys.stderr.isatty()  # before stderr becomes a pipe to the filter
    who = "" if args.process_id is None else f" (process {args.process_id})"
    _quiet_runtime(
        f"binscal sweep: error{who}: the JAX distributed runtime stopped this process (",
        f"): another process died, or not every process joined within --timeout-s "
        f"{args.timeout_s:g} with the same --coordinator and --num-processes",
    )
    pid, _ = sweep.join(**cluster)
    try:
        return _sweep(args, pid, progress=tty and pid == 0)
    finally:
        sweep.leave()


def _sweep(args, pid: int, progress: bool | None = None) -> int:
    """The sweep; in a run of several processes, the part of process `pid` (`progress`: the
    tqdm bar, default when stderr is a terminal)."""
    from ..tuning import sweep

    try:
        log, gains, llh = _prepare(args, pid)
    except BaseException as e:
        sweep.agree(e)  # the others learn it at their first `agree`
        raise
    bias, std, settle = sweep.sweep_log(
        log.dtheta[int(round(args.start_s / log.dt)) :],
        log.dv[int(round(args.start_s / log.dt)) :],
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
        progress=progress,
        return_settle=True,
    )
    failed = None
    if pid == 0:
        try:
            _write(args, log, gains, bias, std, settle)
        except BaseException as e:
            failed = e
    sweep.agree(failed)  # every process exits 0 only once the CSV is there
    if failed is not None:
        raise failed
    return 0


def _prepare(args, pid: int):
    """Checks of the flags and the log, read; (log, gains (n, 3), llh)."""
    from ..tuning import sweep

    for name in ("align_s", "control_s"):
        v = getattr(args, name)
        if not np.isfinite(v) or v <= 0:
            raise InputError(f"--{name.replace('_', '-')} must be a positive number, got {v:g}")
    if not np.isfinite(args.start_s) or args.start_s < 0:
        raise InputError(f"--start-s must be >= 0, got {args.start_s:g}")
    if args.chunk is not None and args.chunk < 1:
        raise InputError(f"--chunk must be >= 1, got {args.chunk}")
    if pid == 0 and not Path(args.out).parent.resolve().is_dir():
        raise InputError(f"{args.out}: the folder {Path(args.out).parent} does not exist")
    gains = sweep.grid(
        sweep.parse_range(args.k1, "--k1"),
        sweep.parse_range(args.k2, "--k2"),
        sweep.parse_range(args.k3, "--k3"),
    )
    _cpu_devices(args.cpu_devices)
    overrides = common.log_overrides(args)
    dt = io.declared_dt(args.log, overrides)
    if dt is not None:  # its programs compile while the log is read and checked
        rows = range(gains.shape[0])[sweep.process_rows(gains.shape[0])]
        sweep.compile_early(
            dt,
            n_sets=len(rows),
            align_s=args.align_s,
            control_s=args.control_s,
            readout=args.readout,
            chunk=args.chunk,
        )
    log = io.read_imu_log(args.log, overrides)
    common.require(log, [("lat_deg", "--lat"), ("heading_deg", "--heading")])
    common.require_duration(
        log,
        args.start_s + args.align_s + args.control_s,
        f"--start-s {args.start_s:g} + --align-s {args.align_s:g} + --control-s {args.control_s:g}",
    )
    llh = np.array([np.radians(log.lat_deg), np.radians(log.lon_deg or 0.0), log.alt_m or 0.0])
    return log, gains, llh


def _write(args, log, gains, bias, std, settle) -> None:
    """The CSV, atomically: one row per gain set, in the log's body axes [deg/h]; `settle`
    the sweep's settle time per gain set [s]."""
    from ..nav.frames import rfu_to_frame as io_frame

    b = io_frame(bias, log.body_frame) / units.DEG_PER_H
    s = np.abs(io_frame(std, log.body_frame)) / units.DEG_PER_H
    if args.settle_s is None and args.readout == "optimal":
        settle = np.zeros(gains.shape[0])  # the filter reads the whole run
    lines = [_HEADER]
    for g, st, bi, si in zip(gains, settle, b, s):
        vals = [*g, st, *bi, *si]
        lines.append(",".join(f"{v:.10g}" for v in vals))
    io.write_bytes_atomic(Path(args.out), ("\n".join(lines) + "\n").encode())

"""`binscal navigate LOG`: free-inertial navigation of an IMU log.

Without `--align-s` the initial attitude comes from the sidecar/flags and navigation starts
at the first sample (the start of its interval); with it, the first N s are levelled (roll
and pitch from the accelerometers, heading from the sidecar/flags: no gyrocompassing, see
`align`) and navigation starts at the end of that window. The initial velocity is zero (a
log starts at rest) unless `--velocity` gives it. `--passport` subtracts the gyro biases of
a calibration passport. `--output-rate HZ` writes every (rate / HZ)-th state (plus the last
one), computed without the states between (`sins.run(output_every=k)`).

A log is reported as a bench (final errors) or as moving by `calib.stationarity`, the one
motion detector; the --align-s window must be at rest by the same detector.

The initial state, the run and the Euler angles of the output are one compiled program
(`sim.trajectory.navigate`), the output is written by a vectorised formatter, and the CLI
keeps compiled programs in a persistent cache (`cli`).
"""

import sys
import time
from pathlib import Path

import numpy as np

from .. import io
from ..errors import InputError
from ..io.passport import read_passport
from ..nav import frames
from .common import (
    add_log_flags,
    check_outputs,
    log_inputs,
    log_overrides,
    require,
    require_duration,
)

# An initial speed above 10 km/s (near the Earth's escape velocity) is no vehicle's.
_MAX_SPEED = 1.0e4  # m/s


def add_parser(sub):
    p = sub.add_parser(
        "navigate",
        help="free-inertial navigation of an IMU log",
        description="Navigate an IMU log (contract format) free-inertially and write the "
        "states in the navigation-output format. Prints a one-line summary (with the final "
        "errors when the log is a bench, and the largest errors against --truth if given).",
    )
    p.add_argument("log", metavar="LOG", help="IMU log (.csv or .csv.gz, sidecar <log>.json)")
    p.add_argument("--out", required=True, metavar="NAV.csv", help="navigation output to write")
    p.add_argument(
        "--align-s",
        type=float,
        metavar="N",
        help="level over the first N s and navigate from there (default: initial attitude "
        "from the sidecar/flags, navigation from the first sample)",
    )
    p.add_argument(
        "--passport",
        metavar="P.json",
        help="calibration passport: its gyro_bias_deg_h are subtracted from the increments",
    )
    p.add_argument(
        "--vertical",
        choices=("free", "hold"),
        default="free",
        help="vertical channel: free (pure inertial) or hold (altitude and vertical speed "
        "held at the initial ones); default free",
    )
    p.add_argument(
        "--velocity",
        type=float,
        nargs=3,
        metavar=("VE", "VN", "VU"),
        help="initial velocity, East North Up [m/s] (default 0: the log starts at rest; "
        "not with --align-s, which needs rest)",
    )
    p.add_argument(
        "--truth",
        metavar="TRUTH.csv",
        help="a truth file (navigation-output format) to compare with: prints max errors",
    )
    p.add_argument(
        "--output-rate",
        type=float,
        metavar="HZ",
        help="write the state at HZ (the log's rate divided by a whole number; the last "
        "state is always written); default every sample",
    )
    add_log_flags(p)
    p.set_defaults(func=run)


def _output_every(rate_hz: float, out_hz) -> int:
    """Samples per output row for --output-rate (a whole divisor of the log's rate)."""
    if out_hz is None:
        return 1
    if not (np.isfinite(out_hz) and 0 < out_hz <= rate_hz):
        raise InputError(
            f"--output-rate {out_hz:g}: give a rate in Hz above 0 and at most the log's "
            f"{rate_hz:g} Hz"
        )
    k = int(round(rate_hz / out_hz))
    if abs(k * out_hz - rate_hz) > 1e-6 * rate_hz:
        raise InputError(
            f"--output-rate {out_hz:g}: the log's {rate_hz:g} Hz is not a whole multiple of "
            f"it; give the log's rate divided by a whole number (e.g. {rate_hz / 10:g})"
        )
    return k


def _looks_stationary(log: io.ImuLog) -> bool:
    from ..calib.stationarity import detect_motion

    motion = log.motion if log.motion is not None else detect_motion(log.dtheta, log.dv, log.dt)
    return motion.stationary


def _check_at_rest(log: io.ImuLog, n0: int) -> None:
    """Refuse to level over a window that is not at rest by `stationarity.leveling_rest`
    (moving by the motion detector, naming where, or its mean specific force not gravity)."""
    from ..calib import stationarity

    lat = np.radians(log.lat_deg)
    rest = stationarity.leveling_rest(
        log.dtheta[:n0], log.dv[:n0], log.dt, lat, log.alt_m, t0=log.start_time
    )
    window = f"the --align-s window ({log.start_time:g} to {log.time[n0 - 1]:g} s)"
    if not rest.motion.stationary:
        raise InputError(
            f"{log.path.name}: {window} is not at rest: the specific force's direction or the "
            f"body rate changes beyond the log's own noise at {rest.motion.where()}; level over "
            "a quiet stretch (a shorter --align-s)"
        )
    if not rest.force_is_gravity:
        raise InputError(
            f"{log.path.name}: {window} is not at rest: mean specific force "
            f"{rest.force.force_m_s2:.4g} m/s^2 where gravity is {rest.force.gravity_m_s2:.4g}; "
            "level over a stationary window (or check the units)"
        )


def run(args) -> int:
    import jax

    from ..nav import sins
    from ..sim import trajectory

    t_start = time.perf_counter()
    out = Path(args.out)
    check_outputs(
        inputs=log_inputs([args.log]) + [("--passport", args.passport), ("--truth", args.truth)],
        outputs=[("--out", out)],
    )
    if args.align_s is not None and not (np.isfinite(args.align_s) and args.align_s > 0):
        raise InputError(f"--align-s {args.align_s:g}: give a positive number of seconds")
    if args.velocity is not None:
        if args.align_s is not None:
            raise InputError("--velocity with --align-s: leveling needs the vehicle at rest")
        v = np.asarray(args.velocity, dtype=float)
        if not np.all(np.abs(v) <= _MAX_SPEED) or np.linalg.norm(v) > _MAX_SPEED:
            raise InputError(
                f"--velocity {' '.join(f'{v:g}' for v in args.velocity)}: give three finite "
                f"numbers [m/s] of a speed up to {_MAX_SPEED:g} m/s"
            )
    # the unit check by the log's own evidence (the motion detector on the whole record, NumPy)
    # runs below while the navigation computes: JAX dispatches it asynchronously
    log = io.read_imu_log(args.log, log_overrides(args), evidence=False)
    name = log.path.name
    keys = [("lat_deg", "--lat"), ("lon_deg", "--lon"), ("alt_m", "--alt")]
    keys.append(("heading_deg", "--heading"))
    if args.align_s is None:
        keys += [("roll_deg", "--roll"), ("pitch_deg", "--pitch")]
    require(log, keys)
    truth_table = io.read_navigation(args.truth) if args.truth else None  # before the work
    every = _output_every(1.0 / log.dt, args.output_rate)
    dtheta = log.dtheta
    if args.passport is not None:
        bias = read_passport(args.passport, log.body_frame, log=log.path)["gyro_bias_rfu_rad_s"]
        dtheta = dtheta - bias[None, :] * log.dt
    d = np.pi / 180.0
    llh0 = np.array([log.lat_deg * d, log.lon_deg * d, log.alt_m])
    heading = log.heading_deg * d
    v0 = np.zeros(3)
    if args.align_s is not None:
        n0 = int(round(args.align_s / log.dt))
        if n0 < 1:
            raise InputError(
                f"--align-s {args.align_s:g}: shorter than one sample of {name} "
                f"({log.dt:g} s); give at least {log.dt:g} s"
            )
        require_duration(log, args.align_s + log.dt, f"--align-s {args.align_s:g} plus a sample")
        _check_at_rest(log, n0)
        euler0 = np.array([0.0, 0.0, heading])
        t0 = float(log.time[n0 - 1])
    else:
        n0 = 0
        euler0 = np.array([log.roll_deg * d, log.pitch_deg * d, heading])
        if args.velocity is not None:
            v0 = np.asarray(args.velocity, dtype=float)
        if not np.all(np.isfinite(v0)):
            raise InputError("--velocity: give three finite numbers [m/s]")
        t0 = log.start_time
    n = log.n - n0
    if n > 200_000 and sys.stderr.isatty():  # a script's stderr holds only a refusal's line
        print(f"binscal navigate: navigating {n} samples ...", file=sys.stderr, flush=True)
    nav = trajectory.navigate(
        dtheta, log.dv, log.dt, llh0, euler0, v0, n_level=n0, vertical=args.vertical,
        output_every=every,
    )  # fmt: skip
    states, euler, moved = nav.states, nav.euler_rad, nav.moved
    log = io.confirm_units(log)  # a refusal here: nothing is written
    states = jax.tree.map(np.asarray, states)
    nav_time = np.concatenate([[t0], log.time[n0:]])[sins.output_indices(n, every)]
    finite = np.all(np.isfinite(np.asarray(states.llh)), axis=1)
    finite &= np.all(np.isfinite(np.asarray(states.v_n)), axis=1)
    finite &= np.all(np.isfinite(np.asarray(states.q_nb)), axis=1)
    if not finite.all():  # never write NaN: say where the solution broke down
        k = int(np.argmin(finite))
        raise InputError(
            f"{name}: the navigation diverges (not a finite number) at t = {nav_time[k]:g} s; "
            "check the time unit and sampling rate (--rate), the units of the data, and "
            "--velocity; nothing written"
        )
    lat_deg = np.degrees(np.abs(np.asarray(states.llh[:, 0])))
    if lat_deg.max() > frames.MAX_LATITUDE_DEG:
        k = int(np.argmax(lat_deg > frames.MAX_LATITUDE_DEG))
        raise InputError(
            f"{name}: the navigation reaches latitude {lat_deg[k]:.4g} deg at t = "
            f"{nav_time[k]:g} s, where the ENU frame is singular (binscal works within "
            f"+-{frames.MAX_LATITUDE_DEG:g} deg); check --lat and --velocity; nothing written"
        )
    truth = (
        trajectory.max_errors_against_table(truth_table, nav_time, states, Path(args.truth).name)
        if args.truth
        else None
    )
    io.write_navigation(out, nav_time, states, euler_rad=np.asarray(euler))

    parts = [f"{name}: {n * log.dt:g} s navigated from t = {t0:g} s ({n} samples at "
             f"{1.0 / log.dt:g} Hz, vertical {args.vertical}"
             + (", passport biases removed" if args.passport else "")
             + (f", every {every}th state written" if every > 1 else "") + ")"]  # fmt: skip
    moved = dict(zip(("horizontal", "vertical", "velocity"), np.asarray(moved)[:, None]))
    if _looks_stationary(log):
        parts.append(
            f"bench: final position error {moved['horizontal'][0]:.4g} m horizontal, "
            f"{moved['vertical'][0]:.4g} m vertical, velocity error "
            f"{moved['velocity'][0]:.4g} m/s"
        )
    else:
        parts.append(
            f"moving: final position {moved['horizontal'][0]:.6g} m from the start, speed "
            f"{float(np.linalg.norm(states.v_n[-1])):.4g} m/s"
        )
    if truth is not None:
        parts.append(
            f"vs truth ({truth['span'][0]:g}-{truth['span'][1]:g} s): max "
            f"{truth['horizontal']:.3g} m horizontal, {truth['vertical']:.3g} m "
            f"vertical, {truth['velocity']:.3g} m/s, {np.degrees(truth['attitude']):.3g} deg"
        )
    parts.append(f"wrote {out} in {time.perf_counter() - t_start:.1f} s")
    print("binscal navigate: " + "; ".join(parts))
    return 0

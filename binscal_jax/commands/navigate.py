"""`binscal navigate LOG`: free-inertial navigation of an IMU log.

Without `--align-s` the initial attitude comes from the sidecar/flags and navigation starts
at the first sample (the start of its interval); with it, the first N s are levelled (roll
and pitch from the accelerometers, heading from the sidecar/flags: no gyrocompassing, see
`align`) and navigation starts at the end of that window. The initial velocity is zero (a
log starts at rest) unless `--velocity` gives it. `--passport` subtracts the gyro biases of
a calibration passport.
"""

import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from .. import align, earth, io, rotations, sins, trajectory
from ..io import InputError
from ..passport import read_passport
from ._common import (
    add_log_flags,
    check_outputs,
    log_inputs,
    log_overrides,
    require,
    require_duration,
)

# A log is taken for a bench (true velocity 0, true position the initial one, so the final
# state is the error) when every 1 s mean of the specific force stays within 0.05 m/s^2
# (5 mg) and of the body rate within 1e-3 rad/s (0.06 deg/s) of the whole-record mean: any
# start, stop or turn of a vehicle breaks that, sensor noise of 1-s means does not.
_BENCH_FORCE = 0.05  # m/s^2
_BENCH_RATE = 1e-3  # rad/s
# Leveling needs rest: the mean specific force of the window must be gravity within 0.5 m/s^2
# (50 mg: far above accelerometer biases, far below a vehicle accelerating or units of g).
_REST_FORCE = 0.5  # m/s^2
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
    add_log_flags(p)
    p.set_defaults(func=run)


def _looks_stationary(log: io.ImuLog) -> bool:
    k = max(1, int(round(1.0 / log.dt)))
    m = log.n // k
    if m < 2:
        return False
    f = log.dv[: m * k].reshape(m, k, 3).sum(axis=1) / (k * log.dt)
    w = log.dtheta[: m * k].reshape(m, k, 3).sum(axis=1) / (k * log.dt)
    df = np.abs(f - f.mean(axis=0)[None, :]).max()
    dw = np.abs(w - w.mean(axis=0)[None, :]).max()
    return bool(df < _BENCH_FORCE and dw < _BENCH_RATE)


def _check_at_rest(log: io.ImuLog, n0: int) -> None:
    """Refuse to level over a window whose mean specific force is not gravity (hard motion,
    or accelerometers in other units than m/s^2). A steady horizontal acceleration cannot be
    told from a tilt this way (it changes |f| only to second order), so it is not caught."""
    f = float(np.linalg.norm(log.dv[:n0].sum(axis=0))) / (n0 * log.dt)
    g = float(earth.gravity(np.radians(log.lat_deg), log.alt_m))
    if abs(f - g) > _REST_FORCE:
        raise InputError(
            f"{log.path.name}: the --align-s window ({log.start_time:g} to "
            f"{log.time[n0 - 1]:g} s) is not at rest: mean specific force {f:.4g} m/s^2 where "
            f"gravity is {g:.4g}; level over a stationary window (or check the units)"
        )


def _truth_errors(truth_path, truth, nav_time, states) -> dict:
    """Max errors of the navigation against a truth file (read as `truth`), over the times
    both cover (the truth linearly interpolated to the navigation times)."""
    name = Path(truth_path).name
    tt = truth[:, 0]
    keep = (nav_time >= tt[0] - 1e-9) & (nav_time <= tt[-1] + 1e-9)
    if not keep.any():
        raise InputError(
            f"{name}: the truth covers {tt[0]:g}-{tt[-1]:g} s, the navigation "
            f"{nav_time[0]:g}-{nav_time[-1]:g} s: no overlap; give the truth of this log"
        )
    t = nav_time[keep]
    d = np.pi / 180.0
    cols = []
    for j in range(1, 10):
        y = truth[:, j]
        if j in (7, 9):  # roll and heading wrap
            y = np.unwrap(y * d) / d
        cols.append(np.interp(t, tt, y))
    c = np.column_stack(cols)
    e = jnp.asarray(c[:, 6:9] * d)
    q = jax.jit(jax.vmap(rotations.quat_from_euler))(e[:, 0], e[:, 1], e[:, 2])
    t_states = sins.NavState(
        q_nb=q,
        v_n=jnp.asarray(c[:, 3:6]),
        llh=jnp.asarray(np.column_stack([c[:, 0] * d, c[:, 1] * d, c[:, 2]])),
    )
    est = jax.tree.map(lambda a: a[np.nonzero(keep)[0]], states)
    out = {k: float(v.max()) for k, v in trajectory.state_errors(est, t_states).items()}
    out["span"] = (float(t[0]), float(t[-1]))
    return out


def run(args) -> int:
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
    log = io.read_imu_log(args.log, log_overrides(args))
    name = log.path.name
    keys = [("lat_deg", "--lat"), ("lon_deg", "--lon"), ("alt_m", "--alt")]
    keys.append(("heading_deg", "--heading"))
    if args.align_s is None:
        keys += [("roll_deg", "--roll"), ("pitch_deg", "--pitch")]
    require(log, keys)
    truth_table = io.read_navigation(args.truth) if args.truth else None  # before the work
    dtheta = log.dtheta
    if args.passport is not None:
        bias = read_passport(args.passport, log.body_frame, log=log.path)["gyro_bias_rfu_rad_s"]
        dtheta = dtheta - bias[None, :] * log.dt
    d = np.pi / 180.0
    llh0 = jnp.array([log.lat_deg * d, log.lon_deg * d, log.alt_m])
    heading = log.heading_deg * d
    if args.align_s is not None:
        n0 = int(round(args.align_s / log.dt))
        if n0 < 1:
            raise InputError(
                f"--align-s {args.align_s:g}: shorter than one sample of {name} "
                f"({log.dt:g} s); give at least {log.dt:g} s"
            )
        require_duration(log, args.align_s + log.dt, f"--align-s {args.align_s:g} plus a sample")
        _check_at_rest(log, n0)
        s0 = align.align(jnp.asarray(log.dv[:n0]), heading, llh0)
        t0 = float(log.time[n0 - 1])
    else:
        n0 = 0
        q0 = rotations.quat_from_euler(log.roll_deg * d, log.pitch_deg * d, heading)
        v0 = np.zeros(3) if args.velocity is None else np.asarray(args.velocity, dtype=float)
        s0 = sins.NavState(q_nb=q0, v_n=jnp.asarray(v0), llh=llh0)
        t0 = log.start_time
    n = log.n - n0
    if n > 200_000 and sys.stderr.isatty():  # a script's stderr holds only a refusal's line
        print(f"binscal navigate: navigating {n} samples ...", file=sys.stderr, flush=True)
    res = sins.run(
        s0,
        jnp.asarray(dtheta[n0:]),
        jnp.asarray(log.dv[n0:]),
        log.dt,
        vertical=args.vertical,
    )
    nav_time = np.concatenate([[t0], log.time[n0:]])
    finite = np.all(np.isfinite(np.asarray(res.states.llh)), axis=1)
    finite &= np.all(np.isfinite(np.asarray(res.states.v_n)), axis=1)
    finite &= np.all(np.isfinite(np.asarray(res.states.q_nb)), axis=1)
    if not finite.all():  # never write NaN: say where the solution broke down
        k = int(np.argmin(finite))
        raise InputError(
            f"{name}: the navigation diverges (not a finite number) at t = {nav_time[k]:g} s; "
            "check the time unit and sampling rate (--rate), the units of the data, and "
            "--velocity; nothing written"
        )
    lat_deg = np.degrees(np.abs(np.asarray(res.states.llh[:, 0])))
    if lat_deg.max() > io.MAX_LATITUDE_DEG:
        k = int(np.argmax(lat_deg > io.MAX_LATITUDE_DEG))
        raise InputError(
            f"{name}: the navigation reaches latitude {lat_deg[k]:.4g} deg at t = "
            f"{nav_time[k]:g} s, where the ENU frame is singular (binscal works within "
            f"+-{io.MAX_LATITUDE_DEG:g} deg); check --lat and --velocity; nothing written"
        )
    truth = _truth_errors(args.truth, truth_table, nav_time, res.states) if args.truth else None
    io.write_navigation(out, nav_time, res.states)

    parts = [f"{name}: {n * log.dt:g} s navigated from t = {t0:g} s ({n} samples at "
             f"{1.0 / log.dt:g} Hz, vertical {args.vertical}"
             + (", passport biases removed" if args.passport else "") + ")"]  # fmt: skip
    final = sins.NavState(
        q_nb=res.states.q_nb[-1:], v_n=res.states.v_n[-1:], llh=res.states.llh[-1:]
    )
    start = sins.NavState(q_nb=s0.q_nb[None, :], v_n=s0.v_n[None, :], llh=s0.llh[None, :])
    moved = trajectory.state_errors(final, start)
    if _looks_stationary(log):
        parts.append(
            f"bench: final position error {moved['horizontal'][0]:.4g} m horizontal, "
            f"{moved['vertical'][0]:.4g} m vertical, velocity error "
            f"{moved['velocity'][0]:.4g} m/s"
        )
    else:
        parts.append(
            f"moving: final position {moved['horizontal'][0]:.6g} m from the start, speed "
            f"{float(jnp.linalg.norm(res.states.v_n[-1])):.4g} m/s"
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

"""`binscal simulate`: write a simulated IMU log (+ sidecar) of a bench or a trajectory.

The log and its sidecar hold only what a real recording would (increments or rates, site,
initial attitude, rate, body frame). The truth goes elsewhere: the true trajectory in the
navigation-output format (`<log>_truth.csv`), and the true sensor errors in
`<log>_truth.json`, so that tools reading the log cannot peek at the answer.
"""

import json
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .. import io, units
from ..errors import InputError
from ..nav import frames
from .common import add_log_flags, check_outputs

if TYPE_CHECKING:
    from ..nav import imu

# The most samples one simulated log may hold (6 float64 columns: ~1 GB in memory, 55 h at
# 100 Hz); beyond it the run would exhaust memory rather than fail cleanly.
MAX_SAMPLES = 20_000_000
# Clocks are written with 9 decimals (io.TIME_FMT): exact up to 1e7 s.
MAX_CLOCK_S = 1.0e7

_DEFAULT_SITE = dict(lat=55.75, lon=37.62, alt=150.0, roll=0.0, pitch=0.0, heading=0.0)


def add_parser(sub):
    p = sub.add_parser(
        "simulate",
        help="write a simulated IMU log (+ sidecar) of a bench or a moving trajectory",
        description="Simulate a stationary bench or a moving ground vehicle, apply a sensor "
        "error model (eq. (1): biases, scale factors, cross-couplings, noise, bias "
        "instability) with a seed, and write the log in the contract format plus its sidecar. "
        "The truth goes to a separate file (--truth, navigation-output format) and the true "
        "errors to <truth>.json, never into the sidecar. Defaults: 55.75 N, 37.62 E, 150 m, "
        "level, heading 0, 100 Hz, a perfect IMU, RFU axes.",
    )
    p.add_argument("--out", required=True, metavar="LOG.csv[.gz]", help="log to write")
    p.add_argument(
        "--truth",
        metavar="TRUTH.csv",
        help="truth file to write (default: <log>_truth.csv beside the log)",
    )
    p.add_argument(
        "--kind",
        choices=("bench", "trajectory"),
        default="bench",
        help="a stationary bench or a moving trajectory (default bench)",
    )
    p.add_argument(
        "--route",
        metavar="ROUTE.json",
        help="trajectory segments: a JSON list of {duration_s, speed_m_s, turn_deg, "
        "slope_deg} (default: the built-in 600 s ground-vehicle route)",
    )
    p.add_argument(
        "--duration",
        type=float,
        metavar="S",
        help="length [s] (bench default 600; a trajectory is cut to it, default its whole route)",
    )
    p.add_argument(
        "--start-time",
        type=float,
        default=0.0,
        metavar="S",
        help="clock at the start of the record [s] (default 0; a log's time need not start at 0)",
    )
    p.add_argument(
        "--rates", action="store_true", help="write rates (gyro_*, accel_*) instead of increments"
    )
    p.add_argument("--seed", type=int, default=0, help="PRNG seed of the noise (default 0)")
    add_log_flags(p)
    e = p.add_argument_group(
        "sensor errors (eq. (1), body axes of the written log; default: a perfect IMU)"
    )
    vec = dict(type=float, nargs="+", metavar="X")
    e.add_argument("--gyro-bias-deg-h", **vec, default=[0.0], help="gyro biases [deg/h], 1 or 3")
    e.add_argument(
        "--gyro-scale-ppm", **vec, default=[0.0], help="gyro scale-factor errors [ppm], 1 or 3"
    )
    e.add_argument(
        "--gyro-cross-arcsec",
        **vec,
        default=[0.0],
        help="gyro cross-couplings [arcsec], 1 or 6 (xy xz yx yz zx zy)",
    )
    e.add_argument("--accel-bias-mg", **vec, default=[0.0], help="accelerometer biases [mg]")
    e.add_argument(
        "--accel-scale-ppm", **vec, default=[0.0], help="accelerometer scale errors [ppm]"
    )
    e.add_argument(
        "--accel-cross-arcsec", **vec, default=[0.0], help="accelerometer cross-couplings [arcsec]"
    )
    e.add_argument(
        "--arw-deg-sqrt-h",
        type=float,
        metavar="X",
        default=0.0,
        help="angle random walk [deg/sqrt(h)]",
    )
    e.add_argument(
        "--vrw-m-s-sqrt-h",
        type=float,
        metavar="X",
        default=0.0,
        help="velocity random walk [m/s/sqrt(h)]",
    )
    e.add_argument(
        "--gyro-bi-deg-h",
        type=float,
        metavar="X",
        default=0.0,
        help="gyro bias instability sigma [deg/h]",
    )
    e.add_argument(
        "--gyro-bi-tau-s",
        type=float,
        metavar="X",
        default=3600.0,
        help="its correlation time [s] (3600)",
    )
    e.add_argument(
        "--accel-bi-mg",
        type=float,
        metavar="X",
        default=0.0,
        help="accelerometer bias instability [mg]",
    )
    e.add_argument(
        "--accel-bi-tau-s",
        type=float,
        metavar="X",
        default=3600.0,
        help="its correlation time [s] (3600)",
    )
    p.set_defaults(func=run)


def _progress(msg: str) -> None:
    """A progress line on stderr, only for a person at a terminal (a script's stderr then
    holds nothing but a refusal's one line)."""
    if sys.stderr.isatty():
        print(f"binscal simulate: {msg}", file=sys.stderr, flush=True)


def _vector(flag: str, values, sizes=(1, 3)):
    if len(values) not in sizes:
        raise InputError(f"{flag}: {len(values)} values given; give {' or '.join(map(str, sizes))}")
    if not all(np.isfinite(values)):
        raise InputError(f"{flag}: values must be finite numbers")
    return values[0] if len(values) == 1 else list(values)


def _error_model(args) -> tuple["imu.ImuErrors", dict]:
    from ..nav import imu

    kw = dict(
        gyro_bias_deg_h=_vector("--gyro-bias-deg-h", args.gyro_bias_deg_h),
        gyro_scale_ppm=_vector("--gyro-scale-ppm", args.gyro_scale_ppm),
        gyro_cross_arcsec=_vector("--gyro-cross-arcsec", args.gyro_cross_arcsec, (1, 6)),
        accel_bias_mg=_vector("--accel-bias-mg", args.accel_bias_mg),
        accel_scale_ppm=_vector("--accel-scale-ppm", args.accel_scale_ppm),
        accel_cross_arcsec=_vector("--accel-cross-arcsec", args.accel_cross_arcsec, (1, 6)),
        arw_deg_sqrt_h=args.arw_deg_sqrt_h,
        vrw_m_s_sqrt_h=args.vrw_m_s_sqrt_h,
        gyro_bi_deg_h=args.gyro_bi_deg_h,
        gyro_bi_tau_s=args.gyro_bi_tau_s,
        accel_bi_mg=args.accel_bi_mg,
        accel_bi_tau_s=args.accel_bi_tau_s,
    )
    for flag in ("gyro_bi_tau_s", "accel_bi_tau_s"):
        if not (np.isfinite(kw[flag]) and kw[flag] > 0):
            raise InputError(f"--{flag.replace('_', '-')} must be positive, got {kw[flag]:g}")
    for flag in ("arw_deg_sqrt_h", "vrw_m_s_sqrt_h", "gyro_bi_deg_h", "accel_bi_mg"):
        if not (np.isfinite(kw[flag]) and kw[flag] >= 0):
            raise InputError(f"--{flag.replace('_', '-')} must be >= 0, got {kw[flag]:g}")
    return imu.errors(**kw), kw


def _route(args) -> list:
    from ..sim import trajectory

    if args.route is None:
        return trajectory.ground_vehicle_600s()
    return trajectory.read_route(args.route)


def _check_site(site: dict) -> dict:
    """The site and start attitude as the reader accepts them: latitude within the ENU
    frame's limit, pitch within +-90 deg (refused beyond: not an angle of the same attitude),
    longitude, roll and heading wrapped (`frames.wrap_deg_180`, `frames.wrap_deg_360`), the
    height within the reader's range."""
    for k, v in site.items():
        if not np.isfinite(v):
            raise InputError(f"--{k} {v:g}: give a finite number")
    lim = frames.MAX_LATITUDE_DEG
    if not -lim <= site["lat"] <= lim:
        raise InputError(
            f"--lat {site['lat']:g}: give a latitude within +-{lim:g} deg (the ENU navigation "
            "frame is singular at the poles)"
        )
    lo, hi = io.PITCH_RANGE_DEG
    if not lo <= site["pitch"] <= hi:
        raise InputError(f"--pitch {site['pitch']:g}: give a pitch within +-{hi:g} deg")
    lo, hi = io.ALTITUDE_RANGE_M
    if not lo <= site["alt"] <= hi:
        raise InputError(f"--alt {site['alt']:g}: give a height in [{lo:g}, {hi:g}] m")
    out = dict(site)
    out["lon"] = frames.wrap_deg_180(site["lon"])
    out["roll"] = frames.wrap_deg_180(site["roll"])
    out["heading"] = frames.wrap_deg_360(site["heading"])
    return out


def run(args) -> int:
    import jax
    import jax.numpy as jnp

    from ..nav import imu
    from ..sim import simulate, trajectory

    t_start = time.perf_counter()
    out = Path(args.out)
    if not out.name.lower().endswith((".csv", ".csv.gz")):
        raise InputError(f"--out {out}: the log name must end in .csv or .csv.gz")
    truth = (
        Path(args.truth)
        if args.truth
        else io.sidecar_path(out).with_name(
            io.sidecar_path(out).stem + "_truth.csv" + (".gz" if out.name.endswith(".gz") else "")
        )
    )
    if not truth.name.lower().endswith((".csv", ".csv.gz")):
        raise InputError(f"--truth {truth}: the truth file name must end in .csv or .csv.gz")
    check_outputs(
        inputs=[("--route", args.route)],
        outputs=[
            ("--out", out),
            ("--out (its sidecar)", io.sidecar_path(out)),
            ("--truth", truth),
            ("--truth (its .json of true errors)", io.sidecar_path(truth)),
        ],
    )
    frame = (args.body_frame or "RFU").upper()
    if frame not in frames.BODY_FRAMES:
        raise InputError(
            f"--body-frame {args.body_frame}: use one of {', '.join(frames.BODY_FRAMES)}"
        )
    rate = 100.0 if args.rate is None else args.rate
    if not 0 < rate <= 1e5:
        raise InputError(f"--rate {rate:g}: give a sampling rate in (0, 1e5] Hz")
    dt = 1.0 / rate
    site = {k: (getattr(args, k) if getattr(args, k) is not None else v)
            for k, v in _DEFAULT_SITE.items()}  # fmt: skip
    site = _check_site(site)
    if args.duration is not None and not (np.isfinite(args.duration) and args.duration > 0):
        raise InputError(f"--duration {args.duration:g}: give a positive number of seconds")
    if args.duration is not None and args.duration * rate > MAX_SAMPLES:
        raise InputError(
            f"--duration {args.duration:g} at --rate {rate:g}: {args.duration * rate:.3g} "
            f"samples, more than {MAX_SAMPLES:.3g}; simulate a shorter log or a lower rate"
        )
    if not np.isfinite(args.start_time) or abs(args.start_time) > MAX_CLOCK_S:
        raise InputError(
            f"--start-time {args.start_time:g}: give a clock within +-{MAX_CLOCK_S:g} s "
            "(written to the nanosecond)"
        )
    if not 0 <= args.seed < 2**63:
        raise InputError(f"--seed {args.seed}: give a whole number in [0, 2^63)")
    errs, err_kw = _error_model(args)
    key = jax.random.key(args.seed)

    if args.kind == "bench":
        duration = 600.0 if args.duration is None else args.duration
        n = int(round(duration * rate))
        if n > MAX_SAMPLES:
            raise InputError(
                f"bench of {duration:g} s at --rate {rate:g}: {n} samples, more than "
                f"{MAX_SAMPLES:.3g}; give a shorter --duration or a lower --rate"
            )
        if n < 2:
            raise InputError(f"--duration {duration:g}: give at least 2 samples")
        _progress(f"bench, {n} samples at {rate:g} Hz ...")
        b = simulate.bench(site["lat"], site["lon"], site["alt"], site["roll"], site["pitch"],
                           site["heading"])  # fmt: skip
        dtheta, dv = simulate.bench_increments(b, n, dt)
        s = b.true_state()
        states = jax.tree.map(lambda a: jnp.broadcast_to(a, (n + 1, *a.shape)), s)
        start = dict(roll_deg=site["roll"], pitch_deg=site["pitch"], heading_deg=site["heading"])
    else:
        if args.roll or args.pitch:
            raise InputError(
                "--roll/--pitch: a trajectory starts level on the road; give only --heading"
            )
        segs = _route(args)
        route_s = sum(s.duration_s for s in segs)
        if route_s * rate > MAX_SAMPLES:
            raise InputError(
                f"--route of {route_s:g} s at --rate {rate:g}: more than {MAX_SAMPLES:.3g} "
                "samples; give a shorter route or a lower --rate"
            )
        duration = route_s if args.duration is None else args.duration
        if not 0 < duration <= route_s + 0.5 * dt:
            raise InputError(
                f"--duration {duration:g}: the route lasts {route_s:g} s; give at most that "
                "(or a longer --route)"
            )
        _progress(f"trajectory of {route_s:g} s at {rate:g} Hz ...")
        try:
            tr = trajectory.trajectory(segs, lat_deg=site["lat"], lon_deg=site["lon"],
                                       alt_m=site["alt"], heading_deg=site["heading"],
                                       rate_hz=rate)  # fmt: skip
        except ValueError as e:
            raise InputError(f"route: {e}") from None
        n = min(tr.n, int(round(duration * rate)))  # cut the whole route's output to length
        if n < 2:
            raise InputError(f"--duration {duration:g}: give at least 2 samples")
        dtheta, dv = tr.dtheta[:n], tr.dv[:n]
        states = jax.tree.map(lambda a: a[: n + 1], tr.states)
        eul0 = np.degrees([tr.roll[0], tr.pitch[0], tr.heading[0]])
        start = dict(roll_deg=float(eul0[0]), pitch_deg=float(eul0[1]),
                     heading_deg=float(eul0[2]))  # fmt: skip

    # errors act in the sensor's own axes (those of the written file)
    th_rfu, dv_rfu = imu.apply_errors_in_frame(errs, dtheta, dv, dt, key, frame=frame)
    th_rfu, dv_rfu = np.asarray(th_rfu), np.asarray(dv_rfu)
    t = args.start_time + dt * np.arange(n + 1)
    if abs(t[-1]) > MAX_CLOCK_S:
        raise InputError(
            f"--start-time {args.start_time:g} + {n * dt:g} s: the clock passes "
            f"{MAX_CLOCK_S:g} s (written to the nanosecond); give a smaller --start-time"
        )
    try:  # what binscal's reader would refuse is not written
        io.check_log_values(out.name, "increments", th_rfu, dv_rfu, dt)
    except InputError as e:
        raise InputError(
            f"the simulated log would be refused by binscal's reader ({e}); give smaller "
            "sensor errors (--gyro-*, --accel-*) or another --rate"
        ) from None
    meta = dict(
        latitude_deg=site["lat"],
        longitude_deg=site["lon"],
        altitude_m=site["alt"],
        **start,
        sample_rate_hz=rate,
        body_frame=frame,
    )
    _progress(f"writing {out} ...")
    truth_meta = dict(
        note="true sensor errors of the simulated log (display units, body axes of the log)",
        log=out.name,
        kind=args.kind,
        seed=args.seed,
        body_frame=frame,
        gyro_bias_deg_h=(np.asarray(errs.gyro_bias) / units.DEG_PER_H).tolist(),
        accel_bias_mg=(np.asarray(errs.accel_bias) / units.MG).tolist(),
        error_flags=err_kw,
    )
    files = io.imu_log_files(out, t[1:], th_rfu, dv_rfu, meta, body_frame=frame,
                             kind="rates" if args.rates else "increments")  # fmt: skip
    files.append((truth, io.navigation_bytes(truth, t, states)))
    files.append(
        (
            io.sidecar_path(truth),
            (json.dumps(truth_meta, indent=1, allow_nan=False) + "\n").encode(),
        )
    )
    io.write_files_atomic(files)  # all four, or none
    print(
        f"binscal simulate: wrote {out} ({n} samples, {n * dt:g} s at {rate:g} Hz, {args.kind}, "
        f"{'rates' if args.rates else 'increments'}, {frame}), sidecar "
        f"{io.sidecar_path(out).name}, truth {truth} in {time.perf_counter() - t_start:.1f} s"
    )
    return 0

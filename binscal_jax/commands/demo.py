"""`binscal demo`: the main job on an embedded default bench record."""

import time

import jax
import numpy as np

from .. import align, io, plots, rotations, simulate, sins, units

DURATION_S = 4250.0
RATE_HZ = 100.0
ALIGN_S = 60.0
SITE = dict(lat_deg=55.75, lon_deg=37.62, alt_m=150.0)


def add_parser(sub):
    p = sub.add_parser(
        "demo",
        help="simulate a BINS-TEK-class bench record, navigate it, write figures",
        description="Simulate a BINS-TEK-class bench (level, North, 4250 s at 100 Hz, ~10 deg/h "
        "gyro biases), align, navigate free-inertial, print a summary, write figures/.",
    )
    p.add_argument("--seed", type=int, default=2024, help="PRNG seed of the sensor (default 2024)")
    p.set_defaults(func=run)


def run(args) -> int:
    t0 = time.perf_counter()
    key = jax.random.key(args.seed)
    k_err, k_noise = jax.random.split(key)
    errs = simulate.bins_tek_errors(k_err)
    b = simulate.bench(**SITE)
    t, dth, dv = simulate.bench_record(b, DURATION_S, RATE_HZ, errs, k_noise)
    dt = 1.0 / RATE_HZ
    n_align = int(ALIGN_S * RATE_HZ)
    s0 = align.align(dv[:n_align], b.heading, b.llh)
    out = sins.run(s0, dth[n_align:], dv[n_align:], dt, vertical="hold")
    v = np.asarray(out.states.v_n)
    heading = np.asarray(jax.vmap(rotations.euler_from_quat)(out.states.q_nb)[:, 2])
    heading_err = np.degrees(np.angle(np.exp(1j * (heading - float(b.heading)))))
    t_nav = ALIGN_S + dt * np.arange(v.shape[0])
    bias_dph = np.asarray(errs.gyro_bias) / units.DEG_PER_H
    print(f"binscal demo: bench {DURATION_S:.0f} s at {RATE_HZ:.0f} Hz, 55.75 N, level, North")
    print(f"  true gyro biases [deg/h]: {np.array2string(bias_dph, precision=3)}")
    print("  uncalibrated free-inertial navigation after a 60 s leveling:")
    print(f"    max |dV_horizontal| = {np.max(np.hypot(v[:, 0], v[:, 1])):.2f} m/s")
    print(f"    max |heading error| = {np.max(np.abs(heading_err)):.2f} deg")
    fig = plots.navigation_errors(
        t_nav, v[:, :2], heading_err, "Uncalibrated bench, ~10 deg/h gyro biases (cf. Fig. 4)"
    )
    path = io.figure_path("demo_uncalibrated.png")
    fig.savefig(path, dpi=110)
    print(f"  figure: {path}")
    print(f"  done in {time.perf_counter() - t0:.1f} s")
    return 0

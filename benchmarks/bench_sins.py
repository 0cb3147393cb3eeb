"""Benchmark of the mechanization: a 4250 s bench record at 100 Hz (425 000 steps).

Reports the compile time and the median navigation time after compile (7 runs), next to two
baselines measured in the same run: the floor of `lax.scan` itself (a trivial body over the
same length) and a vmapped batch of 8 records (time per record).

    make bench      # or: .venv/bin/python benchmarks/bench_sins.py
"""

import statistics
import time

import jax
import jax.numpy as jnp

import binscal_jax as bj

DURATION_S, RATE_HZ, REPEATS = 4250.0, 100.0, 7


def _median_time(f, *args):
    ts = []
    for _ in range(REPEATS):
        t = time.perf_counter()
        jax.block_until_ready(f(*args))
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)


def main():
    b = bj.simulate.bench(55.75, 37.62, 150.0)
    errs = bj.simulate.bins_tek_errors(jax.random.key(0))
    _, dth, dv = bj.simulate.bench_record(b, DURATION_S, RATE_HZ, errs, jax.random.key(1))
    n = dth.shape[0]
    dt = 1.0 / RATE_HZ
    s0 = b.true_state()

    nav = jax.jit(lambda s, a, c: bj.sins.run(s, a, c, dt, vertical="hold"))
    t = time.perf_counter()
    compiled = nav.lower(s0, dth, dv).compile()
    t_compile = time.perf_counter() - t
    t_run = _median_time(compiled, s0, dth, dv)

    @jax.jit
    def floor(x):
        return jax.lax.scan(lambda c, xi: (c + xi[0], c), jnp.zeros(()), x)

    floor(dth)
    t_floor = _median_time(floor, dth)

    batch = 8
    keys = jax.random.split(jax.random.key(2), batch)
    recs = [bj.simulate.bench_record(b, DURATION_S, RATE_HZ, errs, k) for k in keys]
    ths = jnp.stack([r[1] for r in recs])
    dvs = jnp.stack([r[2] for r in recs])
    nav_b = jax.jit(jax.vmap(lambda a, c: bj.sins.run(s0, a, c, dt, vertical="hold").states.v_n))
    nav_b(ths, dvs)
    t_batch = _median_time(nav_b, ths, dvs)

    print(
        f"binscal-jax sins benchmark: {n} steps ({DURATION_S:.0f} s at {RATE_HZ:.0f} Hz), "
        f"jax {jax.__version__} on {jax.devices()[0].platform}, median of {REPEATS}"
    )
    print(f"  compile                         {t_compile:8.3f} s")
    print(f"  navigate (after compile)        {t_run:8.3f} s   {1e9 * t_run / n:6.0f} ns/step")
    print(f"  baseline: empty lax.scan        {t_floor:8.3f} s   {1e9 * t_floor / n:6.0f} ns/step")
    print(f"  vmap batch of {batch}, per record   {t_batch / batch:8.3f} s")


if __name__ == "__main__":
    main()

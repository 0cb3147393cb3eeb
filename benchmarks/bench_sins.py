"""Benchmark of the mechanization: a 4250 s bench record at 100 Hz (425 000 steps).

Reports, median of 7 after compile, in one run: the full-rate `sins.run` (every state), the
decimated path (`output_every=10` and `100`), a vmapped batch of 8 records (time per record,
full rate and decimated), and two baselines measured in the same run: the floor of
`lax.scan` itself (a trivial body over the same length) and the full-rate run of the code
as it was before decimation existed (one row per step; kept here verbatim as `_legacy_run`
so that "full rate no slower than before" is measured, not assumed).

    make bench      # or: .venv/bin/python benchmarks/bench_sins.py
"""

import os
import statistics
import time

import jax
import jax.numpy as jnp

import binscal_jax as bj
from binscal_jax.nav import sins

DURATION_S, RATE_HZ, REPEATS = 4250.0, 100.0, 7


def _median_time(f, *args):
    ts = []
    for _ in range(REPEATS):
        t = time.perf_counter()
        jax.block_until_ready(f(*args))
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)


def _legacy_run(state0, dtheta, dv, dt):
    """`sins.run` before output_every (commit a7f66f3): one scan, the carry as output row,
    the body increments (coning, sculling) computed inside the loop from the previous
    increments in the carry, as every step did until the increments moved out of the scan."""
    alt_ref = state0.llh[2]

    def body(c, x):
        c, prev = c
        inc = sins.body_increment(prev[0:3], x[0:3], prev[3:6], x[3:6])
        c, _ = sins.step(c, inc, dt, vertical="hold", alt_ref=alt_ref, feedback=sins.NoFeedback())
        return (c, x), c

    xs = jnp.concatenate([dtheta, dv], axis=1)
    carry0 = sins.pack_carry(state0)
    _, rows = jax.lax.scan(body, (carry0, xs[0]), xs)
    return sins.unpack_carry(jnp.concatenate([carry0[None, :], rows]))


def main():
    b = bj.sim.simulate.bench(55.75, 37.62, 150.0)
    errs = bj.sim.simulate.bins_tek_errors(jax.random.key(0))
    _, dth, dv = bj.sim.simulate.bench_record(b, DURATION_S, RATE_HZ, errs, jax.random.key(1))
    n = dth.shape[0]
    dt = 1.0 / RATE_HZ
    s0 = b.true_state()

    def nav(k, wide=False):
        return jax.jit(
            lambda s, a, c: sins.run(s, a, c, dt, vertical="hold", output_every=k, batched=wide)
        )

    t = time.perf_counter()
    full = nav(1).lower(s0, dth, dv).compile()
    t_compile = time.perf_counter() - t
    dec10 = nav(10).lower(s0, dth, dv).compile()
    dec100 = nav(100).lower(s0, dth, dv).compile()
    legacy = jax.jit(lambda s, a, c: _legacy_run(s, a, c, dt)).lower(s0, dth, dv).compile()
    # the form of the step meant for wide vmapped batches, here on one trajectory (the price
    # of using it unbatched; benchmarks/bench_sweep.py measures what it buys at 1024 wide)
    full_wide = nav(1, wide=True).lower(s0, dth, dv).compile()

    @jax.jit
    def floor(x):
        return jax.lax.scan(lambda c, xi: (c + xi[0], c), jnp.zeros(()), x)

    floor(dth)
    batch = 8
    keys = jax.random.split(jax.random.key(2), batch)
    recs = [bj.sim.simulate.bench_record(b, DURATION_S, RATE_HZ, errs, k) for k in keys]
    ths = jnp.stack([r[1] for r in recs])
    dvs = jnp.stack([r[2] for r in recs])

    def batched(k, wide=False):
        f = lambda a, c: (
            sins.run(s0, a, c, dt, vertical="hold", output_every=k, batched=wide).states.v_n
        )
        g = jax.jit(jax.vmap(f))
        g(ths, dvs)
        return g

    nav_b, nav_b10, nav_bw10 = batched(1), batched(10), batched(10, wide=True)
    # alternate the contenders so that a load change on a shared machine hits them alike
    names = ("legacy", "full", "full_wide", "dec10", "dec100", "floor", "b1", "b10", "bw10")
    rounds = {k: [] for k in names}
    for _ in range(2):
        rounds["legacy"].append(_median_time(legacy, s0, dth, dv))
        rounds["full"].append(_median_time(full, s0, dth, dv))
        rounds["full_wide"].append(_median_time(full_wide, s0, dth, dv))
        rounds["dec10"].append(_median_time(dec10, s0, dth, dv))
        rounds["dec100"].append(_median_time(dec100, s0, dth, dv))
        rounds["floor"].append(_median_time(floor, dth))
        rounds["b1"].append(_median_time(nav_b, ths, dvs) / batch)
        rounds["b10"].append(_median_time(nav_b10, ths, dvs) / batch)
        rounds["bw10"].append(_median_time(nav_bw10, ths, dvs) / batch)
    t_ = {k: min(v) for k, v in rounds.items()}  # the quieter of two medians

    print(
        f"binscal-jax sins benchmark: {n} steps ({DURATION_S:.0f} s at {RATE_HZ:.0f} Hz), "
        f"jax {jax.__version__} on {jax.devices()[0].platform}, {os.cpu_count()} CPUs "
        f"(possibly shared), median of {REPEATS} (the lower of 2 alternating rounds)"
    )

    def row(label, sec):
        print(f"  {label:40s}{sec:8.3f} s   {1e9 * sec / n:6.0f} ns/step")

    print(f"  {'compile (full rate)':40s}{t_compile:8.3f} s")
    row("baseline: full rate before output_every", t_["legacy"])
    row("full rate (output_every=1)", t_["full"])
    row("full rate, batched form on one record", t_["full_wide"])
    row("decimated, output_every=10", t_["dec10"])
    row("decimated, output_every=100", t_["dec100"])
    row("baseline: empty lax.scan", t_["floor"])
    row(f"vmap batch of {batch}, per record, full rate", t_["b1"])
    row(f"vmap batch of {batch}, per record, every 10", t_["b10"])
    row(f"vmap batch of {batch}, batched form, every 10", t_["bw10"])


if __name__ == "__main__":
    main()

"""The navigation CSV writer (`io.navigation_bytes`, vectorised fixed-point rows) against
`np.savetxt` of the same table at the same formats, on a navigation-sized table: 425 001 rows
(a 4250 s record at 100 Hz) x 10 columns. Best of REPEATS each, in one process. The texts
are compared first: the same rows, differing only where the fixed-point rows round an
exact-looking tie the other way (one unit in the last printed digit; `io.logs`).

    .venv/bin/python benchmarks/bench_csv.py
"""

import io as pyio
import time
from types import SimpleNamespace

import numpy as np

from binscal_jax import io

REPEATS = 3
N = 425_001


def main():
    rng = np.random.default_rng(0)
    t = np.arange(N) * 0.01
    llh = np.column_stack([np.radians(55.75 + 1e-5 * rng.standard_normal(N)),
                           np.radians(37.62 + 1e-5 * rng.standard_normal(N)),
                           150.0 + rng.standard_normal(N)])  # fmt: skip
    states = SimpleNamespace(llh=llh, v_n=rng.standard_normal((N, 3)), q_nb=None)
    euler = 0.1 * rng.standard_normal((N, 3))
    table = io.navigation_table(t, states, euler_rad=euler)
    fmts = [io.TIME_FMT, "%.13f", "%.13f", "%.9f"] + ["%.12f"] * 6  # navigation_bytes'

    def savetxt():
        buf = pyio.StringIO()
        header = ",".join(io.NAVIGATION_COLUMNS)
        np.savetxt(buf, table, delimiter=",", fmt=fmts, header=header, comments="")
        return buf.getvalue().encode("ascii")

    def ours():
        return io.navigation_bytes("nav.csv", t, states, euler_rad=euler)

    a, b = ours().decode().splitlines(), savetxt().decode().splitlines()
    assert len(a) == len(b) and a[0] == b[0]
    differ = [(x, y) for x, y in zip(a[1:], b[1:]) if x != y]
    for x, y in differ:  # one unit in the last place of one field at most
        fx, fy = x.split(","), y.split(",")
        (j,) = [j for j in range(len(fx)) if fx[j] != fy[j]]
        last = 10.0 ** -len(fx[j].split(".")[1])
        assert abs(float(fx[j]) - float(fy[j])) <= 1.5 * last, (x, y)
    print(f"{len(differ)} of {len(a) - 1} rows differ by one unit in a last digit (ties)")
    best = {}
    for name, f in (("io.navigation_bytes", ours), ("np.savetxt", savetxt)):
        times = []
        for _ in range(REPEATS):
            t0 = time.perf_counter()
            f()
            times.append(time.perf_counter() - t0)
        best[name] = min(times)
        print(f"{name:20s} best of {REPEATS}: {best[name]:.2f} s")
    print(f"np.savetxt / navigation_bytes: {best['np.savetxt'] / best['io.navigation_bytes']:.1f}x")


if __name__ == "__main__":
    main()

"""The traditional fit: the hand-written Levenberg-Marquardt of `traditional` against
optimistix GaussNewton and Dogleg (forward-mode Jacobians, QR), on three 4250 s BINS-TEK
records: the whole `calibrate_traditional`, first call (compiles) and then per record.
Slow (minutes); not part of `make bench`.

    .venv/bin/python benchmarks/bench_traditional.py hand|gn|dogleg
"""

import sys
import time

import equinox as eqx
import jax
import lineax as lx
import numpy as np
import optimistix as optx

from binscal_jax import units
from binscal_jax.calib import traditional as tr
from binscal_jax.sim import simulate

D = units.DEG_PER_H
hand = tr._levenberg_marquardt


def make_optx(solver_name):
    def fit(pb, theta0, max_steps, tol=1e-6):
        if solver_name == "gn":
            solver = optx.GaussNewton(rtol=1e-9, atol=tol, linear_solver=lx.QR())
        else:
            solver = optx.Dogleg(rtol=1e-9, atol=tol, linear_solver=lx.QR())
        sol = _solve(solver, theta0, pb, max_steps)
        theta = sol.value
        jac = tr._jacobian(theta, pb)
        return theta, int(sol.stats["num_steps"]), jac

    return fit


@eqx.filter_jit
def _solve(solver, theta0, pb, max_steps):
    return optx.least_squares(
        lambda th, pb: tr._corrected_outputs(th, pb).reshape(-1),
        solver,
        theta0,
        args=pb,
        options=dict(jac="fwd"),
        max_steps=max_steps,
        throw=False,
    )


b = simulate.bench(55.75, 37.62, 150.0)
recs = []
for s in (1, 2, 3):
    errs = simulate.bins_tek_errors(jax.random.key(s))
    _, th, dv = simulate.bench_record(b, 4250.0, 100.0, errs, jax.random.key(100 + s))
    recs.append((th, dv))
which = sys.argv[1]
tr._levenberg_marquardt = hand if which == "hand" else make_optx(which)
ts = []
res = []
for th, dv in recs:
    t = time.perf_counter()
    r = tr.calibrate_traditional(th, dv, 0.01, llh=b.llh, heading_ref_rad=0.0, align_s=60.0)
    jax.block_until_ready(r.bias_rad_s)
    ts.append(time.perf_counter() - t)
    res.append(np.asarray(r.bias_rad_s) / D)
print(
    which,
    f"first (compile) {ts[0]:.2f} s, then",
    [f"{x:.2f}" for x in ts[1:]],
    "steps",
    int(r.n_steps),
)
print(np.array(res))

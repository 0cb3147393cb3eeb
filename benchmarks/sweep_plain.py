"""The plain baseline of `binscal sweep`: the same 32 x 32 gain sweep of one log as a
straightforward vmapped JAX script (vmap `sins.run` with the control rates over the gain
sets, then the window mean of the read-out). Used by bench_sweep.py.

    .venv/bin/python benchmarks/sweep_plain.py LOG ALIGN_S CONTROL_S SETTLE_S OUT.csv
"""

import sys

import jax
import jax.numpy as jnp
import numpy as np

import binscal_jax as bj


def build(path, align_s, control_s, settle_s):
    """The sweep as one vmapped call: returns (run, k1, k2); run() -> biases (1024, 3)."""
    log = bj.io.read_imu_log(path)
    dt = log.dt
    llh = jnp.array([np.radians(log.lat_deg), np.radians(log.lon_deg or 0.0), log.alt_m or 0.0])
    na, nc = int(round(align_s / dt)), int(round(control_s / dt))
    dth, dv = jnp.asarray(log.dtheta), jnp.asarray(log.dv)
    s0 = bj.nav.align.align(dv[:na], np.radians(log.heading_deg), llh)
    c_ref = bj.nav.rotations.dcm_from_quat(s0.q_nb)
    k1, k2 = np.meshgrid(np.linspace(0.2, 1.0, 32), np.geomspace(0.003, 0.05, 32), indexing="ij")
    k0 = int(np.ceil(settle_s / dt))

    @jax.jit
    def one(a, b):
        g = bj.nav.control.gains(a, b, 1.0)
        out = bj.nav.sins.run(
            s0,
            dth[na : na + nc],
            dv[na : na + nc],
            dt,
            vertical="hold",
            feedback=bj.nav.control.ControlRates(g, c_ref),
        )
        c = jax.vmap(bj.nav.rotations.dcm_from_quat)(out.states.q_nb[:-1])
        r = jnp.einsum("nji,nj->ni", c, out.omega_c_n)
        return jnp.mean(r[k0:], axis=0)

    run = lambda: jax.vmap(one)(jnp.asarray(k1.ravel()), jnp.asarray(k2.ravel()))
    return run, k1, k2


def main(path, align_s, control_s, settle_s, out):
    run, k1, k2 = build(path, align_s, control_s, settle_s)
    bias = run()
    rows = np.column_stack([k1.ravel(), k2.ravel(), np.asarray(bias) / bj.units.DEG_PER_H])
    np.savetxt(out, rows, delimiter=",", header="k1,k2,bias_x_deg_h,bias_y_deg_h,bias_z_deg_h")


if __name__ == "__main__":
    a = sys.argv[1:]
    main(a[0], float(a[1]), float(a[2]), float(a[3]), a[4])

# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Fig. 2 of the paper: the attitude under control rates, for several gain sets
# The control rates of eq. (9) close the Schuler loop: each horizontal channel becomes a
# damped oscillator with omega_n = sqrt(nu^2 + K2 g) and zeta = K1 / (2 omega_n), the azimuth
# a first-order loop with time constant 1/K3. Higher gains settle faster but pass more
# noise into the attitude; the paper tuned them by hand. Here three gain sets run in one
# `vmap` over the same noisy record (~10 deg/h biases, ARW 0.01 deg/sqrt(h)).

# %%
import os

import jax
import jax.numpy as jnp
import numpy as np

from binscal_jax import align, analytic, calibrate, control, io, plots, rotations, simulate, sins

QUICK = os.environ.get("BINSCAL_QUICK") == "1"
CONTROL_S = 30.0 if QUICK else 60.0
RATE_HZ = 100.0

# %%
b = simulate.bench(55.75, 37.62, 150.0)
errs = simulate.bins_tek_errors(jax.random.key(3))
_, dth, dv = simulate.bench_record(b, 60.0 + CONTROL_S, RATE_HZ, errs, jax.random.key(4))
n_al = int(60.0 * RATE_HZ)
s0 = align.align(dv[:n_al], b.heading, b.llh)
c_ref = rotations.dcm_from_quat(s0.q_nb)
sets = {
    "slow (0.2, 0.002, 0.3)": (0.2, 0.002, 0.3),
    "paper (0.5, 0.0127, 1.0)": (0.5, 0.0127, 1.0),
    "fast (1.5, 0.1, 3.0)": (1.5, 0.1, 3.0),
}
k = np.array(list(sets.values()))
gains = control.Gains(k1=jnp.asarray(k[:, 0]), k2=jnp.asarray(k[:, 1]), k3=jnp.asarray(k[:, 2]))


def attitude_errors(g):
    out = sins.run(
        s0,
        dth[n_al:],
        dv[n_al:],
        1.0 / RATE_HZ,
        vertical="hold",
        feedback=control.ControlRates(g, c_ref),
    )
    c = jax.vmap(rotations.dcm_from_quat)(out.states.q_nb)
    return jax.vmap(rotations.small_angle_error, in_axes=(0, None))(c, b.c_nb)


phi = np.degrees(np.asarray(jax.vmap(attitude_errors)(gains)))
t = np.arange(phi.shape[1]) / RATE_HZ

# %% [markdown]
# Loop parameters from the gains, and the settling time used by `calibrate`:

# %%
for name, kk in sets.items():
    lp = analytic.loop_parameters(control.gains(*kk), b.lat, b.alt)
    print(
        f"{name:26s} omega_n = {float(lp.omega_n):.3f} rad/s, zeta = {float(lp.zeta):.2f}, "
        f"settle = {calibrate.default_settle_s(control.gains(*kk), b.lat, b.alt):5.1f} s"
    )
# the paper's set: omega_n ~ 0.353 rad/s, zeta ~ 0.71 (SUMMARY.md)
lp = analytic.loop_parameters(control.paper_gains(), b.lat, b.alt)
assert abs(float(lp.omega_n) - 0.353) < 0.002 and abs(float(lp.zeta) - 0.71) < 0.01

# %%
fig = plots.attitude_errors_by_gains(t, phi, list(sets))
fig.savefig(io.figure_path("02_gain_sets.png"), dpi=110)

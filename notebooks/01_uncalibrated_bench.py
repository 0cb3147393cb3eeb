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
# # Fig. 4 of the paper: the uncalibrated bench
# A BINS-TEK-class sensor (~10 deg/h gyro biases) sits level, pointing North, for 4250 s.
# After a 300 s leveling it navigates free-inertially: the gyro drifts drive Schuler
# oscillations of hundreds of m/s. Eq. (4) predicts the start of it:
# dV_E(t) ~ R eps_N (1 - cos(nu t)), dV_N(t) ~ -R eps_E (1 - cos(nu t)).

# %%
import os

import jax
import numpy as np

import binscal_jax as bj
from binscal_jax import io, plots, units
from binscal_jax.nav import align, earth, rotations, sins
from binscal_jax.sim import simulate

QUICK = os.environ.get("BINSCAL_QUICK") == "1"
DURATION_S = 1200.0 if QUICK else 4250.0
ALIGN_S = 300.0
RATE_HZ = 25.0 if QUICK else 100.0  # quick: the Schuler dynamics are far below 25 Hz

# %%
k_err, k_noise = jax.random.split(jax.random.key(2024))
errs = simulate.bins_tek_errors(k_err)
b = simulate.bench(55.75, 37.62, 150.0)
_, dth, dv = simulate.bench_record(b, DURATION_S, RATE_HZ, errs, k_noise)
n_al = int(ALIGN_S * RATE_HZ)
s0 = align.align(dv[:n_al], b.heading, b.llh)
out = sins.run(s0, dth[n_al:], dv[n_al:], 1.0 / RATE_HZ, vertical="hold")
v = np.asarray(out.states.v_n[:, :2])
heading = np.asarray(jax.vmap(rotations.euler_from_quat)(out.states.q_nb)[:, 2])
heading_err_deg = np.degrees(np.angle(np.exp(1j * (heading - float(b.heading)))))
t = ALIGN_S + np.arange(v.shape[0]) / RATE_HZ

# %% [markdown]
# Eq. (4) at t = 300 s after leveling (the Earth-rate couplings are still negligible):

# %%
eps_n = np.asarray(b.c_nb @ bj.calib.calibrate.effective_bias(errs, b.c_nb, b.lat))  # ENU drift
nu = float(earth.schuler_frequency(b.lat, b.alt))
r = float(np.sqrt(np.prod(earth.radii(b.lat)))) + 150.0
k = int(300.0 * RATE_HZ)
predicted = r * (1 - np.cos(nu * 300.0)) * np.array([eps_n[1], -eps_n[0]])
print("dV at 300 s: simulated", v[k], " eq. (4)", predicted)
np.testing.assert_allclose(v[k], predicted, rtol=0.05)  # couplings ~ Omega t and tilts

# %%
fig = plots.navigation_errors(
    t, v, heading_err_deg, "Bench run without calibration, ~10 deg/h gyro biases (cf. Fig. 4)"
)
fig.savefig(io.figure_path("01_uncalibrated_bench.png"), dpi=110)
print(
    "max |dV_h| =",
    np.max(np.hypot(v[:, 0], v[:, 1])),
    "m/s;",
    "gyro biases [deg/h]:",
    np.asarray(errs.gyro_bias) / units.DEG_PER_H,
)

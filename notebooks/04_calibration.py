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
# # Figs. 5 and 6 of the paper: the calibration and its check, and the statistical limit
# Control rates for 60 s after a 300 s leveling (K1 = 0.5, K2 = 0.0127, K3 = 1.0); the
# read-out b = C_bn omega_c is averaged from the settling time on. Then the whole record is
# navigated again with the passport (the paper's verification: > 10x smaller errors).
# Finally a Monte Carlo over noise seeds against the limit ARW / sqrt(T).

# %%
import os

import jax
import matplotlib.pyplot as plt
import numpy as np

from binscal_jax import io, plots, units
from binscal_jax.calib import calibrate
from binscal_jax.nav import align
from binscal_jax.sim import montecarlo, simulate

QUICK = os.environ.get("BINSCAL_QUICK") == "1"
DURATION_S = 1500.0 if QUICK else 4250.0
N_SEEDS = 20 if QUICK else 200
# Quick mode samples at 25 Hz (the loops and the Schuler dynamics are far below it; the
# read-out's limit depends on the noise density, not on the rate); the full run keeps
# BINS-TEK's 100 Hz.
RATE_HZ = 25.0 if QUICK else 100.0
DT, D = 1.0 / RATE_HZ, units.DEG_PER_H
N_CAL, N_ALIGN = int(360.0 * RATE_HZ), int(300.0 * RATE_HZ)  # 300 s leveling + 60 s control

# %%
b = simulate.bench(55.75, 37.62, 150.0)
k_err, k_noise = jax.random.split(jax.random.key(2024))
errs = simulate.bins_tek_errors(k_err)
_, dth, dv = simulate.bench_record(b, DURATION_S, RATE_HZ, errs, k_noise)
res = calibrate.calibrate_control(
    dth[:N_CAL], dv[:N_CAL], DT, llh=b.llh, heading_ref_rad=float(b.heading)
)
truth = np.asarray(calibrate.effective_bias(errs, b.c_nb, b.lat)) / D
est, std = np.asarray(res.bias_rad_s) / D, np.asarray(res.std_rad_s) / D
print("truth   ", truth, "\nestimate", est, "\n1-sigma ", std)
assert np.all(np.abs(est - truth) < 0.35)  # the single-log bar

fig = plots.control_figure(res, truth_deg_h=truth)
fig.savefig(io.figure_path("04_fig5_estimates.png"), dpi=110)

# %%
s0 = align.align(dv[:N_ALIGN], b.heading, b.llh)


def nav(dtheta):
    v, h = calibrate.bench_navigation(s0, dtheta, dv[N_ALIGN:], DT, b.heading)
    return v, np.degrees(h)


v_raw, h_raw = nav(dth[N_ALIGN:])
v_fix, h_fix = nav(dth[N_ALIGN:] - res.bias_rad_s[None, :] * DT)
ratio = np.max(np.hypot(*v_raw.T)) / np.max(np.hypot(*v_fix.T))
print(f"max horizontal velocity error reduced {ratio:.0f}x")
assert ratio > 10  # the paper's claim
t = 300.0 + np.arange(v_raw.shape[0]) * DT
fig = plots.navigation_errors(
    t,
    [v_raw, v_fix],
    [h_raw, h_fix],
    "Bench run without and with the passport (cf. Figs. 4 and 6)",
    labels=["without passport", "with passport"],
)
fig.savefig(io.figure_path("04_fig6_verification.png"), dpi=110)

# %% [markdown]
# Monte Carlo: the same sensor, new noise each seed. The RMS error should sit at the
# statistical limit ARW / sqrt(T_avg) and the reported 1-sigma should match the scatter.

# %%
# the same bench, 300 s leveling + 60 s control, N_SEEDS records from one program
config = montecarlo.Config(55.75, 37.62, 150.0, align_s=300.0, control_s=60.0, rate_hz=RATE_HZ)
recs = montecarlo.records(config, errs, N_SEEDS, jax.random.key(10_000))
out = montecarlo.readout_errors(
    recs,
    lambda bench, a, c, dt: calibrate.calibrate_control(
        a, c, dt, llh=bench.llh, heading_ref_rad=float(bench.heading)
    ),
    lambda bench, e: calibrate.effective_bias(e, bench.c_nb, bench.lat),
)
errors, sigmas, r = out.error / D, out.std / D, out.results[-1]
limit = 0.01 / np.sqrt((r.control_s - r.settle_s) / 3600.0)
print("RMS error per axis [deg/h]", np.sqrt((errors**2).mean(0)), " limit", limit)
print("mean reported 1-sigma     ", sigmas.mean(0))

fig, ax = plt.subplots(figsize=(7, 4), constrained_layout=True)
for i, name in enumerate("xyz"):
    ax.hist(
        errors[:, i],
        bins=20,
        histtype="step",
        label=f"{name}: rms {np.sqrt(np.mean(errors[:, i] ** 2)):.3f}",
    )
ax.axvline(-limit, color="k", ls="--", label=f"+-ARW/sqrt(T) = {limit:.3f} deg/h")
ax.axvline(limit, color="k", ls="--")
ax.set_xlabel("estimate - truth [deg/h]")
ax.set_title(f"{N_SEEDS} seeds, 60 s control, ARW 0.01 deg/sqrt(h)")
ax.legend(fontsize=8)
fig.savefig(io.figure_path("04_monte_carlo.png"), dpi=110)

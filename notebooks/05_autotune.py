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
# # Auto-tuning K1-K3 for a time budget
# The paper tunes its gains by hand. Here `binscal_jax.tuning.tune` does it: for a control window of
# T seconds, a sensor (ARW, VRW), the expected drift size and the base motion, it predicts the
# squared read-out error per axis from the sampled linear model of the loop (transient +
# noise + base disturbance, `tune.split`), minimises it over the gains and the settle time
# with optimistix, and compares it with the paper's gains (best settle time), a classical
# second-order design (damping sqrt(2)/2, tau = T/10) and the limit ARW/sqrt(T). The window
# read-out is the one `binscal calibrate` gives, corrected for the loops' known transient by
# (I + M)^-1, so the tuned loops run as fast as the sampling allows from the first second;
# the Pareto front below is the trade the paper's plain average has to make.
#
# Expectations, asserted below: no design beats ARW/sqrt(T); the tuned gains are never
# worse than the paper's at the same budget and much better at short ones (the paper's loop
# needs ~20 s to settle); the tuner's prediction matches a Monte Carlo through the nonlinear
# SINS; the sweep map has its minimum near the tuned gains. The same on the command line:
# `binscal tune --control-s 15 --arw 0.01 --vrw 0.005 --bias-deg-h 10`.

# %%
import os

import jax
import matplotlib.pyplot as plt
import numpy as np

from binscal_jax import io, units
from binscal_jax.nav import control
from binscal_jax.tuning import sweep, tune

QUICK = os.environ.get("BINSCAL_QUICK") == "1"
D = units.DEG_PER_H
BUDGETS_S = (15.0,) if QUICK else (5.0, 10.0, 15.0, 30.0, 60.0, 120.0, 300.0)
N_SEEDS = 24 if QUICK else 96
GRID_N = 7 if QUICK else 15
setup = tune.Setup(control_s=15.0)  # BINS-TEK class: ARW 0.01 deg/sqrt(h), VRW 0.005, 10 deg/h
print(setup)

# %% [markdown]
# ## The 15 s budget: tuned against the baselines

# %%
tuned = tune.tune(setup)
optimal = tuned._replace(readout="optimal", split=tune.split(tuned.gains, 0.0, setup, "optimal"))
paper = tune.best_settle(control.paper_gains(), setup)
classical = tune.classical(setup)
limit = tune.limit_deg_h(setup)
for t in (tuned, optimal, paper, classical):
    d = t.as_dict()
    print(
        f"{t.name:9s} {t.readout:7s} K = ({d['k1']:.3g}, {d['k2']:.3g}, {d['k3']:.3g}), "
        f"settle {d['settle_s']:5.2f} s: RMS {np.round(d['predicted_rms_deg_h'], 4)} deg/h "
        f"(transient {np.round(d['transient_rms_deg_h'], 4)}, "
        f"noise {np.round(d['noise_rms_deg_h'], 4)})"
    )
print(f"limit ARW/sqrt(T) = {limit:.4f} deg/h")
rms = lambda t: float(np.sqrt(np.mean(t.rms_deg_h**2)))
assert rms(tuned) >= 0.99 * limit  # nothing beats the averaging limit (1 %: the model's dt)
# the paper's own method: its gains, 10 s to settle, the plain average (no correction)
paper_10 = tune.Tuned(
    "paper", paper.gains, 10.0, "window", tune.window_split(paper.gains, 10.0, setup, correct=False)
)
print(f"paper's method (settle 10 s, plain average): RMS {rms(paper_10):.4f} deg/h")
assert rms(tuned) <= 0.75 * rms(paper_10)  # the bar of the tuning issue at 15 s
assert rms(tuned) <= rms(paper)  # and never worse than the paper's gains at their best settle
assert rms(optimal) <= 1.1 * limit

# %% [markdown]
# ## Does the prediction hold? Monte Carlo through the nonlinear SINS
# New drifts (N(0, 10 deg/h) per axis), new noise per seed, the same seeds for every gain set
# (common random numbers). The RMS over n seeds errs by ~1/sqrt(2n) relative, so the bar is
# three of those.

# %%
key = jax.random.key(11)
for t in (tuned, paper):
    err = np.asarray(tune.monte_carlo(t.gains, t.settle_s, setup, N_SEEDS, key)) / D
    seen = np.sqrt(np.mean(err**2))
    print(f"{t.name:6s}: Monte Carlo RMS {seen:.4f} deg/h, predicted {rms(t):.4f}")
    assert abs(seen / rms(t) - 1.0) < 3.0 / np.sqrt(2.0 * err.size), (t.name, seen, rms(t))

# %% [markdown]
# ## Error against the time budget

# %%
front = tune.budget_front(setup, budgets_s=BUDGETS_S)
opt_front = [
    float(np.sqrt(np.mean(np.asarray(tune.optimal_split(setup._replace(control_s=b)).total)))) / D
    for b in BUDGETS_S
]
# the optimal read-out uses the leveling's seconds too: its limit is the whole record's
record_limit = [tune.limit_deg_h(setup._replace(control_s=b), record=True) for b in BUDGETS_S]
for row, o, r in zip(front, opt_front, record_limit):
    print(
        f"T = {row['control_s']:5.0f} s: tuned {row['tuned']:.4f}, paper {row['paper']:.4f}, "
        f"classical {row['classical']:.4f}, optimal read-out {o:.4f}, limit {row['limit']:.4f}"
        f" (record {r:.4f})"
    )
    assert row["tuned"] <= 1.001 * min(row["paper"], row["classical"])
    assert row["tuned"] >= 0.99 * row["limit"]
    assert 0.99 * r <= o < row["limit"]

# %% [markdown]
# ## The transient against the noise at a fixed budget (Pareto front)
# Weighting the transient by w and re-tuning traces the front: a small w accepts a slow
# loop with residual transient, a large w pushes the bandwidth up and pays in noise.

# %%
# the paper's plain average from 3 s on (a fifth of the window); the tuned read-out,
# corrected, has no transient left to trade
pareto = tune.pareto_front(setup, settle_s=3.0, weights=(0.01, 0.1, 1.0, 10.0, 100.0))
tr = np.array([p["transient_rms_deg_h"] for p in pareto])
no = np.array([p["noise_rms_deg_h"] for p in pareto])
print("transient", np.round(tr, 4), "\nnoise    ", np.round(no, 4))
assert np.all(np.diff(tr) <= 1e-6) and np.all(
    np.diff(no) >= -1e-6
)  # a front: one falls as the other rises

# %% [markdown]
# ## A K1 x K2 sweep (K3 and the settle time of the tuned set), Monte Carlo per gain set

# %%
# up to the fastest K1 the sampling allows (`tune.k_max`), where the tuned set sits
k1s = np.geomspace(0.05, float(tune.k_max(setup)[0]), GRID_N)
k2s = np.geomspace(1e-3, 1.0, GRID_N)
grid = sweep.grid(k1s, k2s, [float(tuned.gains.k3)])
errs = sweep.sweep_seeds(grid, tuned.settle_s, setup, N_SEEDS // 2, jax.random.key(12)) / D
rms_map = np.sqrt(np.mean(errs**2, axis=(1, 2))).reshape(GRID_N, GRID_N)
i, j = np.unravel_index(np.argmin(rms_map), rms_map.shape)
print(f"sweep minimum {rms_map[i, j]:.4f} deg/h at K1 = {k1s[i]:.3g}, K2 = {k2s[j]:.3g}")
k1t, k2t = float(tuned.gains.k1), float(tuned.gains.k2)
print(f"tuned: {rms(tuned):.4f} deg/h at K1 = {k1t:.3g}, K2 = {k2t:.3g}")
# the tuned set is as good as the best grid point, within the Monte Carlo's error (3 sigma)
assert rms(tuned) <= rms_map[i, j] * (1.0 + 3.0 / np.sqrt(2.0 * errs.shape[1] * 3))

# %%
fig, axes = plt.subplots(1, 3, figsize=(15, 4.3), constrained_layout=True)
ax = axes[0]
b = np.array([r["control_s"] for r in front])
for name, style in (("tuned", "o-"), ("paper", "s--"), ("classical", "^:")):
    ax.loglog(b, [r[name] for r in front], style, label=f"{name} gains, window read-out")
ax.loglog(b, opt_front, "d-", label="optimal read-out")
ax.loglog(b, [r["limit"] for r in front], "k-", lw=2, alpha=0.5, label="limit ARW/sqrt(T)")
ax.loglog(b, record_limit, "k:", lw=2, alpha=0.5, label="limit over leveling + T")
ax.set_xlabel("control window T [s]")
ax.set_ylabel("predicted RMS error [deg/h]")
ax.set_title("error against the time budget", fontsize=10)
ax.grid(True, which="both", alpha=0.3)
ax.legend(fontsize=8)
ax = axes[1]
ax.semilogx(tr, no, "o-")
for p, x, y in zip(pareto, tr, no):
    ax.annotate(f"w={p['weight']:g}", (x, y), fontsize=7, xytext=(3, 3), textcoords="offset points")
ax.set_xlabel("transient residual, RMS [deg/h]")
ax.set_ylabel("noise, RMS [deg/h]")
ax.set_title(f"plain average from 3 s: transient vs noise, T = {setup.control_s:g} s", fontsize=10)
ax.grid(True, which="both", alpha=0.3)
ax = axes[2]
m = ax.pcolormesh(k1s, k2s, rms_map.T, shading="nearest", norm="log", cmap="viridis")
fig.colorbar(m, ax=ax, label="Monte Carlo RMS error [deg/h]")
ax.set_xscale("log")
ax.set_yscale("log")
ax.plot(0.5, 0.0127, "w*", ms=12, mec="k", label="paper (0.5, 0.0127)")
ax.plot(float(tuned.gains.k1), float(tuned.gains.k2), "rX", ms=10, mec="k", label="tuned")
ax.set_xlabel("K1 [1/s]")
ax.set_ylabel("K2 [rad/s per m/s]")
ax.set_title(
    f"K1 x K2 sweep, K3 = {float(tuned.gains.k3):.3g}, settle {tuned.settle_s:g} s, "
    f"T = {setup.control_s:g} s",
    fontsize=10,
)
ax.legend(fontsize=8, loc="lower right")
fig.suptitle("Auto-tuned control gains (BINS-TEK class, 10 deg/h drifts, 60 s leveling)")
fig.savefig(io.figure_path("05_autotune.png"), dpi=110)

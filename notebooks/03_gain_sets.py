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

from binscal_jax import io, plots, units
from binscal_jax.calib import calibrate
from binscal_jax.model import analytic
from binscal_jax.nav import align, control, rotations
from binscal_jax.sim import simulate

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


def control_run(g, dtheta, dvel):
    """Attitude errors against the bench (n + 1, 3) [rad] and control rates (n, 3) [rad/s]."""
    out = control.run(s0, dtheta, dvel, 1.0 / RATE_HZ, g, c_ref)
    c = jax.vmap(rotations.dcm_from_quat)(out.states.q_nb)
    phi = jax.vmap(rotations.small_angle_error, in_axes=(0, None))(c, b.c_nb)
    return phi, out.omega_c_n


phi_rad, _ = jax.vmap(control_run, in_axes=(0, None, None))(gains, dth[n_al:], dv[n_al:])
phi = np.degrees(np.asarray(phi_rad))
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
fig.savefig(io.figure_path("03_gain_sets.png"), dpi=110)


# %% [markdown]
# ## What the fast set pays: a noisier read-out
# The read-out omega_c = H x is the loop's filtered copy of the sensor noise. Expectation: in
# steady state its covariance is H P H^T, P from the Lyapunov equation F(K) P + P F(K)^T +
# G Q G^T = 0 (`analytic.stationary_covariance`); for the azimuth loop that is ARW^2 K3 / 2,
# so the instantaneous read-out noise grows like the square root of the bandwidth while the
# settling time 5 / sigma falls like one over it. That is the paper's trade-off, tuned by
# hand there (and automatically by `binscal tune`). We check the simulated read-out scatter
# of each set against H P H^T over independent noise seeds (one `vmap` over seeds and gain
# sets), then draw both sides against a bandwidth scale s: K1 s, K2 s^2, K3 s keep the
# damping and scale omega_n and K3 by s; s = 1 is the paper's set.

# %%
N_SEEDS = 16
ARW, VRW = errs.arw, errs.vrw  # [rad/sqrt(s)], [m/s/sqrt(s)]
records = jax.vmap(lambda kk: simulate.bench_record(b, 60.0 + CONTROL_S, RATE_HZ, errs, kk)[1:])(
    jax.random.split(jax.random.key(5), N_SEEDS)
)
runs = jax.vmap(  # seeds x gain sets
    lambda d1, d2: jax.vmap(control_run, in_axes=(0, None, None))(gains, d1[n_al:], d2[n_al:])
)
_, wc = runs(*records)
wc = np.asarray(wc) / units.DEG_PER_H  # (seed, set, n, 3) [deg/h]


def readout_std_analytic(g):
    """Stationary 1-sigma of omega_c (E, N, U) [rad/s] of the linear loop: sqrt(diag H P H^T)."""
    P = analytic.stationary_covariance(g, b.lat, ARW, VRW, b.alt)
    H = analytic.control_matrix(g, position=False)
    return jnp.sqrt(jnp.diag(H @ P @ H.T))


print("gain set                   settle [s]   read-out std E, U [deg/h]: simulated / analytic")
for j, (name, kk) in enumerate(sets.items()):
    g = control.gains(*kk)
    settle = calibrate.default_settle_s(g, b.lat, b.alt)
    expect = np.asarray(readout_std_analytic(g)) / units.DEG_PER_H
    k0 = int(control.window_start(settle, 1.0 / RATE_HZ))
    if k0 > wc.shape[2] - 5 * RATE_HZ:
        print(f"{name:26s} {settle:6.1f}      does not settle in the {CONTROL_S:g} s window")
        continue
    # every seed has the same sensor errors, so the across-seed mean at each instant is the
    # deterministic part (drift + what is left of the transient); the rest is loop noise
    tail = wc[:, j, k0:, :]
    dev = tail - tail.mean(axis=0, keepdims=True)
    seen = np.sqrt(np.mean(dev**2, axis=(0, 1)) * N_SEEDS / (N_SEEDS - 1))
    print(
        f"{name:26s} {settle:6.1f}      {seen[0]:.3f} / {expect[0]:.3f}    "
        f"{seen[2]:.3f} / {expect[2]:.3f}"
    )
    # Tolerance: the slowest correlation time of omega_c is ~1/(zeta omega_n) = 4 s for the
    # paper's set, so 16 seeds x >= 10 s give >= 40 independent values: the sample std errs
    # by <= 1/sqrt(2 * 40) = 11 % (1-sigma); 35 % is three of those (unbiased: the
    # across-seed mean removes N/(N-1) of the variance, corrected above).
    assert np.all(np.abs(seen / expect - 1.0) < 0.35), (name, seen, expect)

scale = np.logspace(-0.7, 1.0, 35)
paper = np.array([0.5, 0.0127, 1.0])
scaled = control.Gains(
    k1=jnp.asarray(paper[0] * scale), k2=jnp.asarray(paper[1] * scale**2),
    k3=jnp.asarray(paper[2] * scale),
)  # fmt: skip
std_curve = np.asarray(jax.vmap(readout_std_analytic)(scaled)) / units.DEG_PER_H
settle_curve = np.array(
    [calibrate.default_settle_s(control.gains(*(paper * [s, s * s, s])), b.lat) for s in scale]
)
# the two sides move as expected: noise up ~ sqrt(s), settling down ~ 1/s
assert np.all(np.diff(std_curve[:, 2]) > 0) and np.all(np.diff(settle_curve) < 0)
slope = np.polyfit(np.log(scale), np.log(std_curve[:, 2]), 1)[0]
assert abs(slope - 0.5) < 0.02, slope  # azimuth: sigma^2 = ARW^2 K3 / 2 exactly

# %%
fig = plots.gain_tradeoff(
    t_s=np.arange(wc.shape[2]) / RATE_HZ,
    readout_deg_h=wc[0, :, :, 0],
    labels=list(sets),
    scale=scale,
    std_deg_h=std_curve,
    settle_s=settle_curve,
    marks={name: float(np.sqrt(kk[1] / paper[1])) for name, kk in sets.items()},
)
fig.savefig(io.figure_path("03_readout_tradeoff.png"), dpi=110)

# %% [markdown]
# ## Explore the gains yourself
# Move K1-K3 and both sides of the trade-off redraw at once (each compiled once): on the
# left the closed-form loop response of eq. (10) (`analytic.damped_response`) to a
# 10 deg/h drift on every axis, with the settling time `calibrate` would use; on the right
# the predicted 1-sigma of the window read-out for that settling time and this record
# (`analytic.readout_covariance`: white gyro and accelerometer noise through the sampled
# loop), next to ARW/sqrt(T) of the averaging window and of the whole control run. Faster
# gains shorten the transient and lengthen the window, but pass more noise.
# Without ipywidgets, or run headless, the cell draws the paper's set and moves on.

# %%
t_explore = jnp.linspace(0.0, CONTROL_S, 601)
u_drift = analytic.nav_inputs(b.c_nb, jnp.full(3, 10.0 * units.DEG_PER_H), jnp.zeros(3))
response = jax.jit(
    lambda k1, k2, k3: (
        analytic.damped_response(
            control.gains(k1, k2, k3), b.lat, b.alt, t_explore, u_drift
        ).omega_c
    )
)


def predicted_std_deg_h(g, settle_s):
    """Predicted 1-sigma (x, y, z body axes) [deg/h] of the window read-out over
    [settle_s, CONTROL_S] of this bench."""
    cov = analytic.readout_covariance(
        g, b.lat, ARW, VRW, settle_s=settle_s, control_s=CONTROL_S, dt=1.0 / RATE_HZ,
        alt=b.alt, c_nb=b.c_nb,
    )  # fmt: skip
    return np.sqrt(np.diag(np.asarray(cov))) / units.DEG_PER_H


def arw_limit_deg_h(t_s):
    """ARW/sqrt(T) [deg/h]: the 1-sigma of a plain mean of T seconds of gyro data."""
    return float(ARW) / np.sqrt(t_s) / units.DEG_PER_H


def explore(k1=0.5, log10_k2=float(np.log10(0.0127)), k3=1.0):
    import matplotlib.pyplot as plt

    g = control.gains(k1, 10.0**log10_k2, k3)
    settle = calibrate.default_settle_s(g, b.lat, b.alt)
    w = np.asarray(response(k1, 10.0**log10_k2, k3)) / units.DEG_PER_H
    fig, (ax, bx) = plt.subplots(
        1, 2, figsize=(10, 3.4), constrained_layout=True, gridspec_kw={"width_ratios": [2, 1]}
    )
    for i, name in enumerate(("E", "N", "U")):
        ax.plot(np.asarray(t_explore), w[:, i], label=f"omega_c {name}")
    ax.axvline(settle, color="k", ls="--", lw=0.8, label=f"settle {settle:.1f} s")
    ax.set_xlabel("time since control start [s]")
    ax.set_ylabel("control rate [deg/h]")
    ax.set_title(f"K1 = {k1:.3g} 1/s, K2 = {10.0**log10_k2:.3g} rad/s per m/s, K3 = {k3:.3g} 1/s")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    if settle < CONTROL_S - 1.0 / RATE_HZ:
        bx.bar(["x", "y", "z"], predicted_std_deg_h(g, settle), color="C0", label="read-out")
        bx.axhline(
            arw_limit_deg_h(CONTROL_S - settle), color="C1", ls="--", label="ARW/sqrt(window)"
        )
        bx.axhline(arw_limit_deg_h(CONTROL_S), color="C3", ls=":", label="ARW/sqrt(control run)")
        bx.set_title(f"predicted 1-sigma, window {CONTROL_S - settle:.1f} s")
    else:
        bx.text(0.5, 0.5, "does not settle\nin the control window", ha="center", va="center")
        bx.set_title("predicted 1-sigma")
    bx.set_ylabel("read-out 1-sigma [deg/h]")
    bx.grid(True, axis="y", alpha=0.3)
    bx.set_ylim(0.0, 1.45 * bx.get_ylim()[1])  # room for the legend above the bars
    bx.legend(loc="upper center", fontsize=7, ncol=1)
    return fig


# The paper's set. Expectation: the read-out is a linear function of the gyro noise of the
# control run only (the leveling uses the accelerometers), so its variance cannot fall below
# ARW^2 / T_control, the information limit of those data; it may fall below ARW^2 /
# T_window, since the attitude error at the window's start carries the gyro noise before it.
# The loop passes the noise at a few times the limit at most (the trade-off figure above).
settle_paper = calibrate.default_settle_s(control.paper_gains(), b.lat, b.alt)
std_paper = predicted_std_deg_h(control.paper_gains(), settle_paper)
print(
    f"paper's set, predicted 1-sigma x, y, z [deg/h]: {std_paper}; ARW/sqrt(T) of the "
    f"window {arw_limit_deg_h(CONTROL_S - settle_paper):.4f}, of the control run "
    f"{arw_limit_deg_h(CONTROL_S):.4f}"
)
assert np.all(std_paper > arw_limit_deg_h(CONTROL_S)) and np.all(
    std_paper < 10.0 * arw_limit_deg_h(CONTROL_S)
)

try:
    import ipywidgets as widgets

    widgets.interact(
        explore,
        k1=widgets.FloatLogSlider(value=0.5, base=10, min=-1.5, max=0.7, step=0.05),
        log10_k2=widgets.FloatSlider(value=np.log10(0.0127), min=-3.5, max=-0.5, step=0.05),
        k3=widgets.FloatLogSlider(value=1.0, base=10, min=-1.0, max=1.0, step=0.05),
    )
except ImportError:
    explore()

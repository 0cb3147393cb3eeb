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
# # A recorded log: a ring-laser-gyro IMU on a parked vehicle
# **This is the path to follow with your own log**: point `LOG` at it (CSV or CSV.gz in the
# contract format of `shared/DESIGN.md`, with its sidecar; other units and column names are
# declared there, see the README), set the bench heading, and run the cells. Each cell is
# also one command: `binscal allan LOG --plot allan.png`, `binscal calibrate LOG --start-s S
# --align-s 120 --control-s 60 --method control|average [--readout optimal]`,
# `binscal tune --from-log LOG --control-s 60`.
#
# The log (`shared/data/real/psins_lasergyro_static_1847s`, see its README): 30 min at
# 100 Hz, 0.1 arcsec gyro counts, a vehicle parked "with some disturbance": the base rocks and
# tilts in small steps, the gyros and accelerometers sense it alike. The true biases are
# unknown, so the checks are the window-to-window scatter against each method's 1-sigma.

# %%
import os
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from binscal_jax import io, noise, units
from binscal_jax.calib import average, calibrate, consistency
from binscal_jax.errors import InputError
from binscal_jax.nav import control
from binscal_jax.tuning import tune

QUICK = os.environ.get("BINSCAL_QUICK") == "1"
ROOT = io.project_root(Path.cwd()) or Path.cwd()  # the repository; shared/ lies beside it
LOG = ROOT.parent / "shared" / "data" / "real" / "psins_lasergyro_static_1847s.csv.gz"
LOG = Path(os.environ.get("BINSCAL_REAL_LOG", LOG))
if not LOG.exists():
    raise SystemExit(
        f"{LOG}: the recorded log is not here (it ships in shared/data/real beside the "
        "repository); set BINSCAL_REAL_LOG to a log of yours to run this notebook"
    )
HEADING_DEG = 90.6  # the file header's heading: the bench reference (levelling cannot give it)
STARTS_S = [630.0, 780.0, 1050.0, 1200.0, 1320.0]  # quiet windows (README of the log)
ALIGN_S, CONTROL_S, D = 120.0, 60.0, units.DEG_PER_H
log = io.read_imu_log(LOG, {"heading_deg": HEADING_DEG})
llh = np.array([np.radians(log.lat_deg), np.radians(log.lon_deg), log.alt_m])
print(
    f"{log.path.name}: {log.n} samples at {1 / log.dt:g} Hz, {log.lat_deg:.4f} N, {log.body_frame}"
)

# %% [markdown]
# ## Allan deviation and the fitted noise figures
# Expectation: a navigation-grade RLG has an ARW of ~0.001-0.005 deg/sqrt(h), but the parked
# vehicle's rocking and vibration sit on top of it at short tau, and the 0.1 arcsec counts
# show as a quantization slope -1 at the shortest tau. Over the quietest stretch:

# %%
quiet = slice(int(630 / log.dt), int(1500 / log.dt))
rep = noise.noise_report(log.dtheta[quiet], log.dv[quiet], log.dt)
for key in ("gyro_arw_deg_sqrt_h", "gyro_bias_instability_deg_h", "gyro_quantum_arcsec",
            "accel_vrw_m_s_sqrt_h", "accel_bias_instability_ug"):  # fmt: skip
    print(f"{key:30s} {rep[key]}")
assert all(np.isfinite(rep["gyro_arw_deg_sqrt_h"])) and all(
    np.isfinite(rep["accel_vrw_m_s_sqrt_h"])
)
# the counts of 0.1 arcsec are found in the data (the log's README: 4.848e-7 rad per count)
assert all(q is not None and abs(q - 0.1) < 1e-3 for q in rep["gyro_quantum_arcsec"])
fig = noise.allan_figure(rep, title=f"{LOG.name}, 630-1500 s")
fig.savefig(io.figure_path("06_allan.png"), dpi=110)

# %% [markdown]
# ## Three estimates per window, each with its own 1-sigma
# - control rates, the paper's window read-out (gains K1 = 0.5, K2 = 0.0127, K3 = 1.0);
# - control rates, the `optimal` read-out;
# - the static average: the mean gyro rate over the same 60 s minus C_bn omega_ie.
#
# The traditional fit needs half a Schuler period (42 min) of free navigation: this 31 min
# record does not allow it.
#
# Expectation: on a rocking base the static average carries the rocking (the gyros turn with
# the base, and the levelled attitude does not), while the control loops are driven by the
# velocity error, which the accelerometers keep free of the rocking: the control read-out
# is the steadier of the two in x and y. Each 1-sigma must match its own scatter (chi2 per
# degree of freedom of the window-to-window scatter within [0.25, 4]).


# %%
def window(s):
    k = int(round(s / log.dt))
    return log.dtheta[k:], log.dv[k:]


def run_windows(method, starts=STARTS_S, **kw):
    est, sig = [], []
    for s in starts:
        th, dv = window(s)
        args = dict(
            llh=llh, heading_ref_rad=np.radians(HEADING_DEG), align_s=ALIGN_S, what=LOG.name
        )
        if method == "average":
            r = average.calibrate_average(th, dv, log.dt, control_s=CONTROL_S, **args)
        else:
            r = calibrate.calibrate_control(th, dv, log.dt, control_s=CONTROL_S, **args, **kw)
        est.append(np.asarray(r.bias_rad_s) / D)
        sig.append(np.asarray(r.std_rad_s) / D)
    return np.array(est), np.array(sig)


def chi2_dof(est, sig, shared_z=None):
    """Window-to-window scatter against each window's reported 1-sigma, chi2 per degree of
    freedom (`consistency.chi2_per_dof`): x and y pooled (the mean of their two), z alone
    (as tests/test_calibrate.py); shared_z: the part of the z variance the windows share
    (a stated creep's `consistency.wander_window_cov`)."""
    cov = consistency.record_cov(sig, None if shared_z is None else [None, None, shared_z])
    chi2 = consistency.chi2_per_dof(est, cov)
    return chi2[:2].mean(), chi2[2]


# %% [markdown]
# The optimal read-out fits a model to each 180 s record, and no single record tells a creep
# of the parked vehicle's heading, slower than itself, from the z drift. That creep enters as
# a stated prior on U: the wander `binscal allan` gives for the z gyro of the whole log (its
# bias instability, unresolved at the longest tau, read as the Gauss-Markov bias peaking
# there: an upper figure). The windows share that creep where they lie closer than its
# correlation time, so the z check counts their common part out (`consistency`).

# %%
whole = noise.noise_report(log.dtheta, log.dv, log.dt)
creep_deg_h, creep_tau_s = (
    float(x)
    for x in noise.gauss_markov_prior(
        whole["gyro_bias_instability_deg_h"][2], whole["gyro_bias_instability_tau_s"][2]
    )
)
print(f"z creep prior: {creep_deg_h:.4f} deg/h over {creep_tau_s:.0f} s")
creep = dict(bias_instability=(0.0, 0.0, creep_deg_h * D), corr_time_s=creep_tau_s)

# QUICK mode fits the optimal read-out's model on one window only (a likelihood fit of the
# whole record a window; tests/test_calibrate.py checks its five windows' chi2)
opt_starts = STARTS_S[:1] if QUICK else STARTS_S
methods = {
    "control, window read-out": run_windows("control"),
    "control, optimal read-out": run_windows("control", opt_starts, readout="optimal", **creep),
    "static average": run_windows("average"),
}
shared = {
    "control, optimal read-out": consistency.wander_window_cov(
        opt_starts, ALIGN_S + CONTROL_S, creep_deg_h, creep_tau_s
    )
}
for name, (est, sig) in methods.items():
    if len(est) < 2:
        print(f"{name:27s} (QUICK: one window) {np.round(est[0], 4)} +- {np.round(sig[0], 4)} "
              "deg/h")  # fmt: skip
        continue
    cxy, cz = chi2_dof(est, sig, shared.get(name))
    scatter, mean_sig = est.std(axis=0, ddof=1), np.sqrt(np.mean(sig**2, axis=0))
    print(f"{name:27s} scatter x, y, z {np.round(scatter, 4)} deg/h, mean 1-sigma "
          f"{np.round(mean_sig, 4)}; chi2/dof xy {cxy:.2f}, z {cz:.2f}")  # fmt: skip
    # the optimal read-out's z holds the creep prior, an upper figure: it can be checked
    # for not understating only (tests/test_calibrate.py)
    z_low = 0.0 if name in shared else 0.25
    assert 0.25 <= cxy <= 4.0 and z_low <= cz <= 4.0, (name, cxy, cz)
ctrl_xy = methods["control, window read-out"][0][:, :2].std(axis=0, ddof=1)
avg_xy = methods["static average"][0][:, :2].std(axis=0, ddof=1)
print("static average scatter / control scatter, x and y:", np.round(avg_xy / ctrl_xy, 1))
assert np.all(avg_xy > 3.0 * ctrl_xy)  # the control read-out is much steadier on this base

# %%
fig, axes = plt.subplots(1, 3, figsize=(13, 4), sharex=True, constrained_layout=True)
for i, ax in enumerate(axes):
    for j, (name, (est, sig)) in enumerate(methods.items()):
        x = np.array(STARTS_S[: len(est)]) + ALIGN_S + (j - 1) * 15.0
        ax.errorbar(x, est[:, i], yerr=sig[:, i], fmt="o", capsize=3, label=name)
    ax.set_title(f"gyro {'xyz'[i]} ({('right', 'forward', 'up')[i]})", fontsize=10)
    ax.set_xlabel("control window start in the log [s]")
    ax.grid(True, alpha=0.3)
axes[0].set_ylabel("estimated bias + Earth-rate residual [deg/h]")
axes[0].legend(fontsize=8, loc="best")
fig.suptitle(f"{LOG.name}: five 60 s windows after 120 s leveling, 1-sigma bars")
fig.savefig(io.figure_path("06_real_log_windows.png"), dpi=110)

# %% [markdown]
# ## Gains tuned for this sensor and this base
# `tune.noise_from_log` reads the noise off the log as the loops see it (what `binscal tune
# --from-log` does): the horizontal gyro signal less the tilt the accelerometers imply (the
# rocking, sensed alike, cancels in the loops), its spectrum up to 1 Hz split into gyro
# noise, white accelerometer noise and vibration (a bounded base velocity that the loop takes
# for a velocity error); the z gyro as
# it is (yaw wander); the tilt between leveling and control. The tuner then sets K1-K3 and
# the settle time for the budget. Expectation: not worse than the paper's gains on the same
# windows. Five windows give scatters known to about +-35 %, and the vehicle's tilt steps
# are not the white tilt the model assumes, so what happens is printed, not asserted.

# %%
nz = tune.noise_from_log(log.dtheta[quiet], log.dv[quiet], log.dt, llh[0], llh[2], ALIGN_S)
print(f"from the log: ARW x y z {np.round(np.array(nz.arw) / units.DEG_PER_SQRT_H, 4)} "
      f"deg/sqrt(h), VRW x y {np.round(np.array(nz.vrw[:2]) * 60, 4)} m/s/sqrt(h), "
      f"base tilt {nz.base_tilt * 1e6:.1f} urad, "
      f"vibration x y {np.round(np.array(nz.vel_jitter) * 1e3, 2)} mm/s")  # fmt: skip
for budget in [15.0] if QUICK else [15.0, 60.0]:
    setup = tune.Setup(control_s=budget, dt=log.dt, lat=float(llh[0]), alt=float(llh[2]),
                       bias=0.1 * D, align_s=ALIGN_S, **nz._asdict())  # fmt: skip
    tuned = tune.tune(setup)
    rows = {}
    paper_settle = 10.0 if budget < 20.0 else None  # their default 20 s does not fit in 15 s
    for name, g, settle in (("paper", control.paper_gains(), paper_settle),
                            ("tuned", tuned.gains, tuned.settle_s)):  # fmt: skip
        est = []
        try:
            for s in STARTS_S:
                th, dv = window(s)
                r = calibrate.calibrate_control(
                    th, dv, log.dt, llh=llh, heading_ref_rad=np.radians(HEADING_DEG),
                    align_s=ALIGN_S, control_s=budget, settle_s=settle, gains=g, what=LOG.name,
                )  # fmt: skip
                est.append(np.asarray(r.bias_rad_s) / D)
        except InputError as e:  # e.g. a loop too slow for the read-out's own 1-sigma
            print(f"{name} gains at T = {budget:g} s refused: {e}")
            est = [np.full(3, np.nan)] * 2
        rows[name] = np.array(est).std(axis=0, ddof=1)
    k = tuned.as_dict()
    print(f"T = {budget:g} s: tuned K = ({k['k1']:.3g}, {k['k2']:.3g}, {k['k3']:.3g}), settle "
          f"{tuned.settle_s:g} s; window scatter x, y, z: tuned {np.round(rows['tuned'], 3)}, "
          f"paper {np.round(rows['paper'], 3)} deg/h")  # fmt: skip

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
# # Which method for which record length: Monte Carlo against the statistical limit
# The same BINS-TEK-class sensor (~10 deg/h biases, ARW 0.01 deg/sqrt(h)) on a quiet bench,
# new noise for every seed, records of 1.5 min to 71 min. Each method gets the whole record
# (60 s of leveling first):
# - **control rates, window read-out** (the paper): control for the rest of the record, the
#   read-out averaged from the settling time on;
# - **traditional** (free-inertial fit of the Schuler responses, nonlinear): only where the
#   record holds half a Schuler period (42 min) of free navigation, which is why the paper
#   calls it slow.
#
# Expectation: white rate noise N cannot be averaged better than N / sqrt(T); the control
# read-out reaches that with T its averaging window (about 1.0x, SUMMARY.md), and the
# traditional fit, which reads the drifts off a Schuler-filtered random walk, stays above
# it. Each method's reported 1-sigma should match its observed scatter.

# %%
import os

import jax
import numpy as np
from tqdm.auto import tqdm

from binscal_jax import io, plots, units
from binscal_jax.calib import calibrate, traditional
from binscal_jax.sim import montecarlo, simulate

QUICK = os.environ.get("BINSCAL_QUICK") == "1"
N_SEEDS = 6 if QUICK else 24
TRAD_LENGTHS_S = [3000.0] if QUICK else [3000.0, 4250.0]
# Quick mode checks the same claims on fewer lengths (a short and a long window, and the
# traditional's record): each length is a record shape that every method compiles anew.
LENGTHS_S = ([90.0, 300.0] if QUICK else [90.0, 150.0, 300.0, 900.0]) + TRAD_LENGTHS_S
TRAD_SEEDS = 3 if QUICK else 12
# Quick mode samples at 25 Hz: the loops (omega_n 0.35 rad/s, K3 dt = 0.04) and the Schuler
# fit are far below that rate, and the read-outs' limits depend on the noise density, not
# on the rate; the full run keeps BINS-TEK's 100 Hz.
RATE_HZ = 25.0 if QUICK else 100.0
DT, ALIGN_S, D = 1.0 / RATE_HZ, 60.0, units.DEG_PER_H
ARW_DEG_SQRT_H = 0.01

b = simulate.bench(55.75, 37.62, 150.0)
errs = simulate.bins_tek_errors(jax.random.key(7))
truth = np.asarray(calibrate.effective_bias(errs, b.c_nb, b.lat)) / D
print("true effective biases [deg/h]:", np.round(truth, 3))


# %%
def control_method(dth, dv, length_s):
    r = calibrate.calibrate_control(
        dth, dv, DT, llh=b.llh, heading_ref_rad=float(b.heading),
        align_s=ALIGN_S, control_s=length_s - ALIGN_S,
    )  # fmt: skip
    return np.asarray(r.bias_rad_s) / D, np.asarray(r.std_rad_s) / D, r.control_s - r.settle_s


def traditional_method(dth, dv, length_s):
    r = traditional.calibrate_traditional(
        dth, dv, DT, llh=b.llh, heading_ref_rad=float(b.heading), align_s=ALIGN_S
    )
    return np.asarray(r.bias_rad_s) / D, np.asarray(r.std_rad_s) / D, length_s - ALIGN_S


METHODS = {
    "control rates, window read-out": (control_method, LENGTHS_S, N_SEEDS),
    "traditional (nonlinear fit)": (traditional_method, TRAD_LENGTHS_S, TRAD_SEEDS),
}


def monte_carlo(method, lengths, n_seeds):
    """Per record length: RMS error over seeds and axes, mean reported 1-sigma, and the
    averaging time the method used [s]."""
    rows = []
    for length in lengths:
        config = montecarlo.Config(
            55.75, 37.62, 150.0, align_s=ALIGN_S, control_s=length - ALIGN_S, rate_hz=RATE_HZ
        )
        recs = montecarlo.records(config, errs, n_seeds, jax.random.key(1000))
        err, sig = [], []
        for seed in tqdm(range(n_seeds), desc=f"{length:5.0f} s", leave=False):
            _, _, dth, dv = recs.seed(seed)
            est, std, t_avg = method(dth, dv, length)
            err.append(est - truth)
            sig.append(std)
        err, sig = np.array(err), np.array(sig)
        rows.append((length, np.sqrt(np.mean(err**2)), np.sqrt(np.mean(sig**2)), t_avg, err.size))
    return np.array(rows)


results = {}
for name, (method, lengths, n_seeds) in METHODS.items():
    print(f"== {name}")
    results[name] = monte_carlo(method, lengths, n_seeds)
    for length, rms, sig, t_avg, n in results[name]:
        limit = ARW_DEG_SQRT_H / np.sqrt(t_avg / 3600.0)
        print(
            f"   {length:6.0f} s: RMS {rms:.4f} deg/h, reported 1-sigma {sig:.4f}, "
            f"limit N/sqrt({t_avg:.0f} s) = {limit:.4f}  ({rms / limit:.2f}x)"
        )

# %% [markdown]
# The checks, with tolerances from the number of samples: an RMS over n independent
# axis-samples errs by about 1/sqrt(2n) relative, so three of those bound the comparison.

# %%
for name, rows in results.items():
    for length, rms, sig, t_avg, n in rows:
        tol = 3.0 / np.sqrt(2.0 * n)
        # the reported 1-sigma is neither under- nor overstated
        assert abs(rms / sig - 1.0) < tol + 0.1, (name, length, rms, sig)
ctrl = results["control rates, window read-out"]
for length, rms, sig, t_avg, n in ctrl:
    limit = ARW_DEG_SQRT_H / np.sqrt(t_avg / 3600.0)
    # the control read-out sits at the averaging limit of its window (1.05x measured in the
    # issues; the boundary term adds a few per cent at short windows)
    assert rms / limit < 1.15 + 3.0 / np.sqrt(2.0 * n), (length, rms, limit)
trad = results["traditional (nonlinear fit)"]
# at the same record length the control read-out beats the traditional fit
ctrl_at = np.array([ctrl[ctrl[:, 0] == length, 1][0] for length in trad[:, 0]])
print("traditional RMS / control RMS at the same lengths:", np.round(trad[:, 1] / ctrl_at, 2))

# %%
fig = plots.methods_vs_record_length(
    {name: rows[:, :3] for name, rows in results.items()},
    limit_s=np.geomspace(70.0, 4500.0, 50),
    arw_deg_sqrt_h=ARW_DEG_SQRT_H,
    align_s=ALIGN_S,
    title=f"{N_SEEDS} seeds per length, ARW {ARW_DEG_SQRT_H} deg/sqrt(h), ~10 deg/h biases",
)
fig.savefig(io.figure_path("07_methods_vs_record_length.png"), dpi=110)

# %% [markdown]
# # The error equations (2)-(14) next to the nonlinear SINS
#
# The paper explains both calibration methods with the linearised error equations of a
# stationary SINS. Here the full linear model (`binscal_jax.model.analytic.error_model`, with the
# Earth-rate couplings and the latitude error the paper drops) and the paper's simplified
# closed forms are run beside the nonlinear mechanization (`sins.run`):
#
# 1. free INS with small biases over the paper's 4250 s record: full model vs eq. (4);
# 2. the control-rate loop of eq. (9) with 10 deg/h biases: F(K) vs eq. (10), steady states
#    (11), (13);
# 3. mode periods (Schuler split by Foucault, the Earth-rate mode) and loop parameters;
# 4. the read-out noise of eq. (14) against the averaging limit N / sqrt(T).

# %%
import os

import jax
import jax.numpy as jnp
import numpy as np

from binscal_jax import io, plots, units
from binscal_jax.model import analytic
from binscal_jax.nav import control, imu, rotations, sins
from binscal_jax.sim import simulate

# %% parameters
QUICK = os.environ.get("BINSCAL_QUICK") == "1"
FREE_S = 1500.0 if QUICK else 4250.0  # the paper's record is 4250 s
CONTROL_S = 60.0  # the paper's control window
DT = 0.01  # 100 Hz, as BINS-TEK
bench = simulate.bench(55.75, 37.6, 150.0, roll_deg=1.0, pitch_deg=-0.5, heading_deg=30.0)
gains = control.paper_gains()


def nonlinear(duration_s, errs, control_gains=None):
    """Nonlinear SINS from the true state, free or with the control rates of `control_gains`
    against the bench attitude; returns time, v_n, Phi (ENU) at every sample."""
    _, th, dv = simulate.bench_record(bench, duration_s, 1.0 / DT, errs)
    if control_gains is None:
        out = sins.run(bench.true_state(), th, dv, DT, vertical="hold")
    else:
        out = control.run(bench.true_state(), th, dv, DT, control_gains, bench.c_nb)
    c = jax.vmap(rotations.dcm_from_quat)(out.states.q_nb)
    phi = jax.vmap(rotations.small_angle_error, in_axes=(0, None))(c, bench.c_nb)
    t = DT * np.arange(out.states.v_n.shape[0])
    return t, np.asarray(out.states.v_n), np.asarray(phi), out


# %% [markdown]
# ## 1. Free INS, small biases: the full model holds, eq. (4) only while W t << 1

# %%
errs_free = imu.errors(gyro_bias_deg_h=[0.1, -0.07, 0.05], accel_bias_mg=[0.05, -0.05, 0.03])
t, v, phi, _ = nonlinear(FREE_S, errs_free)
k = slice(None, None, 1000)  # every 10 s
t_f, v_f, phi_f = t[k], v[k], phi[k]
u_free = analytic.nav_inputs(bench.c_nb, errs_free.gyro_bias, errs_free.accel_bias)
F, G = analytic.error_model(bench.lat, bench.alt)
x_full = np.asarray(analytic.response(F, G, jnp.zeros(F.shape[0]), u_free, t_f))
x_sch = np.asarray(analytic.schuler_response(bench.lat, bench.alt, t_f, u_free).stack())


def rel(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


nl_free = np.concatenate([v_f[:, :2], phi_f], axis=1)
err_full = [rel(x_full[:, i], nl_free[:, i]) for i in range(5)]
print("full linear model vs nonlinear, rel. to peak (dV_E, dV_N, Phi_E, Phi_N, Phi_U):")
print("  ", np.round(err_full, 4))
# the acceptance of issue 5: 2 % of the peak for velocity and heading
assert max(err_full[0], err_full[1], err_full[4]) < 0.02

# %% [markdown]
# ## 1b. Free INS, ~10 deg/h: where the linear model parts from the nonlinear run
# Expectation: the linear model drops terms of second order in the errors (Phi x Phi, the
# attitude error in the Earth-rate projection), so while the misfit is small its size
# relative to the peak grows in proportion to the bias: doubling the bias doubles it
# (checked at 1 and 2 deg/h). At 0.1 deg/h it is ~1e-3 (section 1); at 10 deg/h it reaches
# tenths of the peak and the linear model is useless over an hour (the reason
# `traditional` fits the nonlinear SINS).

# %%
direction = np.array([1.0, -0.7, 0.5])


def free_misfit(scale_deg_h):
    """Linear (full F) vs nonlinear free run for biases scale * direction [deg/h]."""
    e = imu.errors(gyro_bias_deg_h=scale_deg_h * direction, accel_bias_mg=[0.05, -0.05, 0.03])
    tt, vv, pp, _ = nonlinear(FREE_S, e)
    tt, vv, pp = tt[k], vv[k], pp[k]
    uu = analytic.nav_inputs(bench.c_nb, e.gyro_bias, e.accel_bias)
    xl = np.asarray(analytic.response(F, G, jnp.zeros(F.shape[0]), uu, tt))
    nl = np.concatenate([vv[:, :2], pp], axis=1)
    return tt, nl, xl, np.array([rel(xl[:, i], nl[:, i]) for i in (0, 1, 4)])


_, _, _, r1 = free_misfit(1.0)
_, _, _, r2 = free_misfit(2.0)
t_big, nl_big, lin_big, r10 = free_misfit(10.0)
print("relative misfit (dV_E, dV_N, Phi_U) at  1 deg/h:", np.round(r1, 3))
print("relative misfit (dV_E, dV_N, Phi_U) at  2 deg/h:", np.round(r2, 3))
print("relative misfit (dV_E, dV_N, Phi_U) at 10 deg/h:", np.round(r10, 3))
print("ratio 2 / 1 deg/h (second order: 2):", np.round(r2 / r1, 2))
# Tolerance: the ratio is 2 up to the next order, which changes it by about the relative
# misfit of the larger case (r2, up to ~0.2 over the whole record); 0.1 + 2 r2 keeps that and
# still fails a first-order (ratio 1) or third-order (ratio 4) misfit law. At 10 deg/h the
# misfit is no longer small (0.1-0.5 of the peak over 4250 s): there the law itself bends.
assert np.all(np.abs(r2 / r1 - 2.0) < 0.1 + 2.0 * r2), (r2 / r1, r2)
assert np.all(r10 > 10 * np.array(err_full)[[0, 1, 4]])  # far beyond the small-bias misfit
miss = np.max(np.abs(lin_big[:, :2] - nl_big[:, :2]), axis=1) / np.max(np.abs(nl_big[:, :2]))
parts = t_big[np.argmax(miss > 0.05)] if np.any(miss > 0.05) else np.inf
print(
    f"at 10 deg/h the linear velocity leaves the nonlinear one by 5 % of the peak at {parts:.0f} s"
)

fig = plots.navigation_errors(
    t_big,
    [nl_big[:, :2], lin_big[:, :2]],
    [np.degrees(nl_big[:, 4]), np.degrees(lin_big[:, 4])],
    f"Free INS with ~10 deg/h gyro biases: nonlinear SINS vs the linear model "
    f"(5 % apart after {parts / 60:.0f} min)",
    labels=["nonlinear SINS", "linear model F (eqs. (2)-(3))"],
)
fig.savefig(io.figure_path("02_large_bias.png"), dpi=110)

# %% [markdown]
# ## 2. Control rates, eq. (9): the damped loops (10) and their steady states (11)-(13)

# %%
errs_ctrl = imu.errors(gyro_bias_deg_h=[10.0, -8.0, 6.0], accel_bias_mg=[0.1, -0.1, 0.05])
t_c, v_c, phi_c, out_c = nonlinear(CONTROL_S, errs_ctrl, gains)
u_ctrl = analytic.nav_inputs(bench.c_nb, errs_ctrl.gyro_bias, errs_ctrl.accel_bias)
tc = t_c[:-1]
FK, GK = analytic.error_model(bench.lat, bench.alt, gains)
wc_full = np.asarray(
    analytic.response(FK, GK, jnp.zeros(FK.shape[0]), u_ctrl, tc) @ analytic.control_matrix(gains).T
)
wc_cf = np.asarray(analytic.damped_response(gains, bench.lat, bench.alt, tc, u_ctrl).omega_c)
wc_nl = np.asarray(out_c.omega_c_n)
ss = analytic.steady_state(gains, bench.lat, bench.alt, u_ctrl)
m = tc >= 1.0
err_wc = [rel(wc_full[m, i], wc_nl[m, i]) for i in range(3)]
print("control rates: F(K) vs nonlinear after 1 s, rel. to peak:", np.round(err_wc, 5))
print("omega_c(60 s) / eps - 1 (eq. (11)):", wc_nl[-1] / np.asarray(u_ctrl[:3]) - 1)
assert max(err_wc) < 0.01
np.testing.assert_allclose(wc_nl[-1], u_ctrl[:3], rtol=0.01)

# %% [markdown]
# ## 3. Modes and loop parameters, computed (not typed in)

# %%
modes = analytic.mode_periods(bench.lat, bench.alt)
lp = analytic.loop_parameters(gains, bench.lat, bench.alt)
print(
    f"Schuler {float(modes.schuler_s) / 60:.2f} min, split by Foucault into "
    f"{float(modes.schuler_fast_s) / 60:.2f} / {float(modes.schuler_slow_s) / 60:.2f} min; "
    f"Foucault period {float(modes.foucault_s) / 3600:.1f} h; "
    f"Earth-rate mode {float(modes.earth_s) / 3600:.3f} h"
)
print(
    f"paper gains: omega_n = {float(lp.omega_n):.4f} rad/s, zeta = {float(lp.zeta):.3f}, "
    f"tau = {float(lp.tau_horizontal_s):.1f} s / {float(lp.tau_azimuth_s):.1f} s, "
    f"2 % settling {float(lp.settling_s):.1f} s"
)
assert abs(float(modes.schuler_s) / 60 - 84.4) < 0.1  # SUMMARY.md: ~84.4 min
assert abs(float(lp.omega_n) - 0.353) < 1e-3 and abs(float(lp.zeta) - 0.71) < 5e-3

# %% [markdown]
# ## 4. Read-out noise of eq. (14): analytic sigma vs the averaging limit N / sqrt(T)
#
# ARW 0.01 deg/sqrt(h), VRW 0.005 m/s/sqrt(h) (BINS-TEK class), averaging from `settle` to
# the end of the control window.

# %%
ARW = 0.01 * units.DEG_PER_SQRT_H
VRW = 0.005 * units.M_S_PER_SQRT_H
settle = 20.0
windows = np.array([10.0, 20.0, 40.0, 80.0] if QUICK else [10.0, 20.0, 40.0, 80.0, 160.0, 320.0])
sig = np.array(
    [
        np.sqrt(
            np.diag(
                np.asarray(
                    analytic.readout_covariance(
                        gains, bench.lat, ARW, VRW, settle_s=settle, control_s=settle + w, dt=0.05
                    )
                )
            )
        )
        / units.DEG_PER_H
        for w in windows
    ]
)
limit = 0.01 / np.sqrt(windows / 3600.0)  # N / sqrt(T) [deg/h]
P60 = analytic.readout_covariance(
    gains, bench.lat, ARW, VRW, settle_s=settle, control_s=CONTROL_S, dt=DT, alt=bench.alt
)
s60 = np.sqrt(np.diag(np.asarray(P60))) / units.DEG_PER_H
print(f"paper set-up (60 s, averaging 20-60 s): sigma = {np.round(s60, 4)} deg/h (E, N, U)")
print(f"averaging limit N / sqrt(40 s) = {0.01 / np.sqrt(40 / 3600):.4f} deg/h")
assert np.all(np.abs(s60 / (0.01 / np.sqrt(40 / 3600)) - 1) < 0.05)

# %% figure
D = units.DEG_PER_H
fig = plots.error_equations(
    free=dict(
        t_min=t_f / 60,
        v_nl=v_f[:, :2],
        v_full=x_full[:, :2],
        v_schuler=x_sch[:, :2],
        heading_nl=np.degrees(phi_f[:, 2]) * 60,
        heading_full=np.degrees(x_full[:, 4]) * 60,
        heading_schuler=np.degrees(x_sch[:, 4]) * 60,
    ),
    control=dict(
        t_s=tc,
        wc_nl=wc_nl / D,
        wc_full=wc_full / D,
        wc_closed=wc_cf / D,
        wc_steady=np.asarray(ss.omega_c) / D,
    ),
    noise=dict(window_s=windows, sigma_e=sig[:, 0], sigma_u=sig[:, 2], limit=limit),
    title="Error equations (2)-(14) vs the nonlinear SINS, 55.75 N",
)
fig.savefig(io.figure_path("02_error_equations.png"), dpi=110)
print("saved", io.figure_path("02_error_equations.png"))

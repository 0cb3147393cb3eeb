"""Figure functions shared by the notebooks and the command line.

They take NumPy arrays in display units and return a matplotlib Figure; saving is the
caller's job (`fig.savefig(io.figure_path(...))`).
"""

import matplotlib

matplotlib.use("Agg") if matplotlib.get_backend().lower() == "agg" else None
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from . import units  # noqa: E402


def navigation_errors(t_s, v_en_m_s, heading_err_deg, title, labels=None):
    """Fig. 4 / Fig. 6 of the paper: horizontal velocity errors and heading error versus
    time. `v_en_m_s` (n, 2) or a list of such for several runs (with `labels`)."""
    runs_v = v_en_m_s if isinstance(v_en_m_s, list) else [v_en_m_s]
    runs_h = heading_err_deg if isinstance(heading_err_deg, list) else [heading_err_deg]
    labels = labels or [None] * len(runs_v)
    fig, ax = plt.subplots(3, 1, figsize=(8, 7), sharex=True, constrained_layout=True)
    t_min = np.asarray(t_s) / 60.0
    for v, h, lab in zip(runs_v, runs_h, labels):
        ax[0].plot(t_min, v[:, 0], label=lab)
        ax[1].plot(t_min, v[:, 1], label=lab)
        ax[2].plot(t_min, h, label=lab)
    ax[0].set_ylabel("dV_E [m/s]")
    ax[1].set_ylabel("dV_N [m/s]")
    ax[2].set_ylabel("heading error [deg]")
    ax[2].set_xlabel("time [min]")
    for a in ax:
        a.grid(True, alpha=0.3)
    if labels[0] is not None:
        ax[0].legend()
    fig.suptitle(title)
    return fig


def control_estimates(
    t_s, readout_deg_h, bias_deg_h, std_deg_h, *, settle_s, control_s, truth_deg_h=None, title=None
):
    """Fig. 5 of the paper: the three bias read-outs b(t) = C_bn omega_c during the control
    window, the final estimates with their 1-sigma bands over the averaging window (shaded),
    and the truth if known. All in deg/h; `readout_deg_h` is (m, 3).

    Left column: the whole control window from t = 0, so the transient from zero to the
    drift is seen whole; right column: the averaging window, at the scale of the 1-sigma.
    One legend under the panels, off the data."""
    fig, axes = plt.subplots(
        3,
        2,
        figsize=(10, 7.5),
        sharex="col",
        constrained_layout=True,
        gridspec_kw={"width_ratios": [1.0, 1.3]},
    )
    t_s = np.asarray(t_s)
    names = ("x (right)", "y (forward)", "z (up)")
    avg = t_s >= settle_s
    for i, name in enumerate(names):
        b, s = bias_deg_h[i], std_deg_h[i]
        for j, ax in enumerate(axes[i]):
            ax.plot(t_s, readout_deg_h[:, i], lw=0.7, color="C0", label="read-out C_bn omega_c")
            ax.axvspan(settle_s, control_s, color="0.92", zorder=0, label="averaging window")
            ax.hlines(b, settle_s, control_s, color="C3", label="estimate +- 1-sigma")
            ax.fill_between([settle_s, control_s], b - s, b + s, color="C3", alpha=0.3)
            if truth_deg_h is not None:
                ax.axhline(truth_deg_h[i], color="k", ls="--", lw=0.8, label="truth")
            ax.grid(True, alpha=0.3)
        axes[i, 0].set_ylabel(f"gyro {name} [deg/h]")
        zoom = axes[i, 1]
        zoom.set_xlim(settle_s, control_s)
        seen = readout_deg_h[avg, i]
        pad = max(4.0 * s, 0.05)
        zoom.set_ylim(min(seen.min(), b - pad), max(seen.max(), b + pad))
        zoom.set_title(f"estimate {b:+.3f} +- {s:.3f} deg/h", fontsize=9, loc="right")
    axes[-1, 0].set_xlabel("time since control start [s]")
    axes[-1, 1].set_xlabel("time since control start [s] (averaging window)")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=len(labels), fontsize=8)
    fig.suptitle(title or "Gyro bias read-out during the control window (cf. Fig. 5)")
    return fig


def attitude_errors_by_gains(t_s, phi_deg, labels, title=None):
    """Fig. 2 of the paper: attitude errors (Phi_E, Phi_N, Phi_U) during the control window
    for several gain sets. `phi_deg` is (k, n, 3) [deg], one run per label."""
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True, constrained_layout=True)
    names = ("Phi_E (pitch-like) [deg]", "Phi_N (roll-like) [deg]", "Phi_U (heading) [deg]")
    for i, ax in enumerate(axes):
        for k, lab in enumerate(labels):
            ax.plot(t_s, phi_deg[k, :, i], lw=0.9, label=lab)
        ax.set_ylabel(names[i])
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("time since control start [s]")
    fig.suptitle(title or "Attitude errors under control rates for several gain sets (cf. Fig. 2)")
    return fig


def gain_tradeoff(t_s, readout_deg_h, labels, *, scale, std_deg_h, settle_s, marks):
    """The trade-off of Fig. 2 made visible. Left: the East read-out omega_c(t) [deg/h] of
    each gain set (`readout_deg_h` (k, n), one row per label). Right: against a bandwidth
    scale s, the stationary read-out 1-sigma per axis (`std_deg_h` (m, 3), E N U) and the
    settling time (`settle_s` (m,)), with the gain sets marked at their s (`marks`:
    label -> s; the paper's set at s = 1)."""
    fig, (a0, a1) = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
    t_s = np.asarray(t_s)
    for k, lab in enumerate(labels):
        a0.plot(t_s, readout_deg_h[k], lw=0.7, label=lab, zorder=3 - k)
    a0.set_xlabel("time since control start [s]")
    a0.set_ylabel("read-out omega_c E [deg/h]")
    a0.set_title("the same record under three gain sets", fontsize=10)
    a0.grid(True, alpha=0.3)
    a0.legend(loc="lower right", fontsize=8)
    for i, name in enumerate(("E", "N", "U")):
        a1.loglog(scale, std_deg_h[:, i], label=f"read-out 1-sigma {name} [deg/h]")
    a1.set_xlabel("bandwidth scale s (K1 s, K2 s^2, K3 s; paper = 1)")
    a1.set_ylabel("stationary read-out 1-sigma [deg/h]")
    a1.grid(True, which="both", alpha=0.3)
    tw = a1.twinx()
    tw.loglog(scale, settle_s, "k--", label="settling time 5/sigma [s]")
    tw.set_ylabel("settling time [s]")
    for lab, s in marks.items():
        a1.axvline(s, color="0.5", lw=0.8, ls=":")
        a1.annotate(lab.split(" ")[0], (s, 1.0), xycoords=("data", "axes fraction"),
                    ha="center", va="bottom", fontsize=8)  # fmt: skip
    h1, l1 = a1.get_legend_handles_labels()
    h2, l2 = tw.get_legend_handles_labels()
    a1.legend(h1 + h2, l1 + l2, loc="center left", fontsize=8)
    fig.suptitle("Faster loops settle sooner and pass more noise (the trade-off behind Fig. 2)")
    return fig


def methods_vs_record_length(results, limit_s, arw_deg_sqrt_h, align_s, title=None):
    """Monte Carlo accuracy of calibration methods against the record length: `results` maps
    a method's name to rows (record length [s], RMS error [deg/h], RMS reported 1-sigma
    [deg/h]); drawn on log-log axes with the averaging limit N / sqrt(T - align_s) of the
    whole record after leveling (`limit_s`: the record lengths to draw it at)."""
    fig, ax = plt.subplots(figsize=(8, 5), constrained_layout=True)
    for k, (name, rows) in enumerate(results.items()):
        rows = np.asarray(rows)
        c = f"C{k}"
        ax.loglog(rows[:, 0], rows[:, 1], "o-", color=c, label=f"{name}: RMS error")
        ax.loglog(rows[:, 0], rows[:, 2], "x:", color=c, label=f"{name}: reported 1-sigma")
    t = np.asarray(limit_s)
    ax.loglog(t, arw_deg_sqrt_h / np.sqrt((t - align_s) / 3600.0), "k--",
              label="limit ARW / sqrt(T), T = record - leveling")  # fmt: skip
    ax.set_xlabel("record length [s]")
    ax.set_ylabel("gyro bias error, RMS over seeds and axes [deg/h]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    ax.set_title(title or "Calibration methods against record length", fontsize=10)
    return fig


def error_equations(free, control, noise, title):
    """Notebook 05: the linear error equations against the nonlinear SINS, in four panels.

    - free: dict with t_min, v_nl, v_full, v_schuler ((n, 2) [m/s]) and heading_nl,
      heading_full, heading_schuler ((n,) [arcmin]) of a free run
    - control: dict with t_s, wc_nl, wc_full, wc_closed ((m, 3) [deg/h]) and wc_steady (3,)
    - noise: dict with window_s, sigma_e, sigma_u, limit (same length) [deg/h]
    """
    fig, ax = plt.subplots(2, 2, figsize=(11, 8), constrained_layout=True)
    a, t = ax[0, 0], free["t_min"]
    for i, (name, c_nl, c_full, c_sch) in enumerate(
        [("dV_E", "k", "C1--", "C0:"), ("dV_N", "0.5", "C3--", "C2:")]
    ):
        a.plot(t, free["v_nl"][:, i], c_nl, lw=2.5, label=f"nonlinear {name}")
        a.plot(t, free["v_full"][:, i], c_full, label=f"{name} full linear (with dL)")
        a.plot(t, free["v_schuler"][:, i], c_sch, label=f"{name} eq. (4)")
    a.set(xlabel="time [min]", ylabel="velocity error [m/s]", title="free INS")
    a.legend(fontsize=8)
    a = ax[0, 1]
    a.plot(t, free["heading_nl"], "k", lw=2.5, label="nonlinear")
    a.plot(t, free["heading_full"], "C1--", label="full linear")
    a.plot(t, free["heading_schuler"], "C0:", label="eq. (4)")
    a.set(xlabel="time [min]", ylabel="heading error [arcmin]", title="free INS: heading error")
    a.legend(fontsize=8)
    a, tc = ax[1, 0], control["t_s"]
    for i, name in enumerate("ENU"):
        a.plot(tc, control["wc_nl"][:, i], f"C{i}", lw=2.5, label=f"nonlinear {name}")
        a.plot(tc, control["wc_full"][:, i], "k--", lw=0.8)
        a.plot(tc, control["wc_closed"][:, i], "k:", lw=0.8)
        a.axhline(control["wc_steady"][i], color=f"C{i}", lw=0.5)
    a.set(
        xlabel="time [s]",
        ylabel="omega_c [deg/h]",
        title="control rates (9): F(K) dashed, eq. (10) dotted, (11) lines",
    )
    a.legend(fontsize=8)
    a = ax[1, 1]
    a.loglog(noise["window_s"], noise["sigma_e"], "o-", label="analytic E (= N)")
    a.loglog(noise["window_s"], noise["sigma_u"], "s-", label="analytic U")
    a.loglog(noise["window_s"], noise["limit"], "k--", label="N / sqrt(T)")
    a.set(
        xlabel="averaging window T [s]", ylabel="read-out 1-sigma [deg/h]", title="eq. (14) noise"
    )
    a.legend(fontsize=8)
    fig.suptitle(title)
    return fig


def traditional_fit(
    t_s,
    errors,
    model_linear,
    residual_linear,
    residual_nonlinear,
    *,
    bias_deg_h=None,
    bias_linear_deg_h=None,
    title="Traditional calibration: free-inertial bench run",
):
    """Left: the free-inertial errors (the paper's Fig. 4) and the linear model fitted to
    them; right: what the linear and the nonlinear fits leave.

    **Arguments:**
    - t_s: sample times [s] (k,)
    - errors, model_linear, residual_linear, residual_nonlinear: (k, 3) arrays of
      (dV_E [m/s], dV_N [m/s], heading error [deg])
    - bias_deg_h, bias_linear_deg_h: optional estimates (3,) [deg/h] for the legend
    - title: figure title

    **Returns:** a matplotlib Figure.
    """
    t_min = np.asarray(t_s) / 60.0
    fig, ax = plt.subplots(3, 2, figsize=(11, 7), sharex=True, constrained_layout=True)
    names = ["dV_E [m/s]", "dV_N [m/s]", "heading error [deg]"]
    lin_lab = "linear fit"
    nl_lab = "nonlinear fit"
    if bias_linear_deg_h is not None:
        lin_lab += " b = " + ", ".join(f"{x:.2f}" for x in np.asarray(bias_linear_deg_h))
    if bias_deg_h is not None:
        nl_lab += " b = " + ", ".join(f"{x:.2f}" for x in np.asarray(bias_deg_h))
    for i in range(3):
        ax[i, 0].plot(t_min, np.asarray(errors)[:, i], label="free-inertial run")
        ax[i, 0].plot(t_min, np.asarray(model_linear)[:, i], "--", label="linear model")
        ax[i, 1].plot(t_min, np.asarray(residual_linear)[:, i], label=lin_lab)
        ax[i, 1].plot(t_min, np.asarray(residual_nonlinear)[:, i], label=nl_lab)
        ax[i, 0].set_ylabel(names[i])
        ax[i, 1].set_ylabel("residual " + names[i])
        for a in ax[i]:
            a.grid(True, alpha=0.3)
    ax[0, 0].legend()
    ax[0, 1].legend(title="[deg/h]" if bias_deg_h is not None else None, fontsize="small")
    ax[2, 0].set_xlabel("time [min]")
    ax[2, 1].set_xlabel("time [min]")
    fig.suptitle(title)
    return fig


def traditional_figure(result, title="Traditional calibration: free-inertial bench run"):
    """`traditional_fit` of a `traditional.TraditionalResult` (of the nonlinear fit)."""
    to_disp = np.array([1.0, 1.0, 1.0 / units.DEG])[None, :]
    y = np.asarray(result.outputs) * to_disp
    lin = np.asarray(result.model_linear) * to_disp
    return traditional_fit(
        np.asarray(result.t_s),
        y,
        lin,
        y - lin,
        np.asarray(result.residuals) * to_disp,
        bias_deg_h=np.asarray(result.bias_rad_s) / units.DEG_PER_H,
        bias_linear_deg_h=np.asarray(result.bias_linear_rad_s) / units.DEG_PER_H,
        title=title,
    )


def control_figure(result, truth_deg_h=None, to_frame=None, title=None):
    """`control_estimates` of a `calibrate.ControlResult`; `to_frame` (3x3) maps the RFU
    results into the axes of the log (default: RFU)."""
    m = np.eye(3) if to_frame is None else np.asarray(to_frame)
    f = lambda v: np.asarray(v) @ m.T / units.DEG_PER_H
    return control_estimates(
        np.asarray(result.t_s),
        f(result.readout_rad_s),
        f(result.bias_rad_s),
        np.abs(f(result.std_rad_s)),
        settle_s=result.settle_s,
        control_s=result.control_s,
        truth_deg_h=truth_deg_h,
        title=title,
    )

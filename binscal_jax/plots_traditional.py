"""Figure of the traditional method: the free-inertial errors, the linear fit, the residuals.

Like `plots`, the figure function takes NumPy arrays in display units and returns a
matplotlib Figure; `traditional_figure` converts a `TraditionalResult` for it.
"""

import matplotlib

matplotlib.use("Agg") if matplotlib.get_backend().lower() == "agg" else None
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from . import units  # noqa: E402


def traditional_fit(
    t_s,
    errors,
    model_linear,
    residual_linear,
    residual_nonlinear,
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

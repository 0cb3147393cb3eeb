"""Figure functions shared by the notebooks and the command line.

They take NumPy arrays in display units and return a matplotlib Figure; saving is the
caller's job (`fig.savefig(io.figure_path(...))`).
"""

import matplotlib

matplotlib.use("Agg") if matplotlib.get_backend().lower() == "agg" else None
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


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

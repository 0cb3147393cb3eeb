"""Allan deviation of a static IMU log and the noise figures fitted to it (`binscal allan`).

Deviation: the overlapping Allan deviation of each gyro and accelerometer axis (allantools,
`oadev`, rate data) on a log-spaced tau grid from dt to a third of the record, with
1-sigma (68 %) confidence bounds from the chi-squared distribution of each point
(`allantools.edf_simple`, white-FM equivalent degrees of freedom, `confidence_interval`).

Fit (ours): the Allan variance of independent noise terms adds (IEEE Std 952, Annex C),

    AVAR(tau) = 3 Q^2 / tau^2 + N^2 / tau + (2 ln 2 / pi) B^2 + K^2 tau / 3,

The rest of this module's notes (derivation, choices): docs/modules.md, section
`binscal_jax.noise.allan`.
"""

from dataclasses import dataclass

import numpy as np

from .. import units

_BI_FACTOR = 0.664  # flicker floor of the Allan deviation, in units of B (IEEE 952)
_FLICKER = 2.0 * np.log(2.0) / np.pi
_TRUST_REL = 0.1  # relative 1-sigma error for "trusted"
_MIN_BIAS_TAU_S = 1.0  # shortest correlation time taken for a bias (not vibration) [s]


@dataclass(frozen=True)
class AllanCurve:
    """Overlapping Allan deviation of k series (SI units of the rate).

    - tau_s: (m,) averaging times [s]
    - adev, lo, hi: (m, k) deviation and its 68 % confidence bounds
    - edf: (m, k) equivalent degrees of freedom of each point
    - length_s: record length [s]; dt: sampling interval [s]
    """

    tau_s: np.ndarray
    adev: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    edf: np.ndarray
    length_s: float
    dt: float


@dataclass(frozen=True)
class NoiseFit:
    """Fitted noise terms per axis (k,), SI (module docstring).

    - q: quantization [rad or m/s]; n: white (random walk) [rad/sqrt(s), m/s/sqrt(s)]
    - b: bias instability, min(ADEV)/0.664 [rad/s, m/s^2]; b_resolved: minimum inside
      the curve; b_tau_s: where it was read
    - k: rate random walk [rad/s/sqrt(s), m/s^2/sqrt(s)]
    - n_tau_s: where the white term dominates most (the reading point of N)
    """

    q: np.ndarray
    n: np.ndarray
    b: np.ndarray
    b_resolved: np.ndarray
    b_tau_s: np.ndarray
    k: np.ndarray
    n_tau_s: np.ndarray
    gm_sigma: np.ndarray
    gm_tau_s: np.ndarray

    def terms(self, tau):
        """(4, m, k) AVAR terms of the fit: quantization, white, bias (the Gauss-Markov
        part; a flicker floor shows in its level), rate random walk."""
        tau = np.asarray(tau, dtype=float)[:, None]
        gm = np.where(
            self.gm_tau_s > 0,
            self.gm_sigma**2 * gauss_markov_avar(tau, 1.0, np.maximum(self.gm_tau_s, 1e-300)),
            0.0,
        )
        floor = np.where(self.gm_tau_s > 0, 0.0, _FLICKER * (self.b * _BI_FACTOR) ** 2 / _FLICKER)
        bias = np.where(self.b_resolved, gm + np.where(self.gm_tau_s > 0, 0.0, floor), 0.0)
        return np.stack([3 * self.q**2 / tau**2, self.n**2 / tau, bias, self.k**2 * tau / 3.0])

    def model_adev(self, tau):
        """(m, k) deviation of the fitted model."""
        return np.sqrt(self.terms(tau).sum(axis=0))


def tau_grid(n: int, dt: float, per_decade: int = 10, max_fraction: float = 1.0 / 3.0):
    """Log-spaced averaging times m dt (distinct integers m) from dt to max_fraction n dt."""
    m_max = max(1, int(n * max_fraction))
    ms = np.unique(np.round(np.logspace(0, np.log10(m_max), per_decade * 8)).astype(int))
    ms = ms[ms <= m_max]
    # thin to about per_decade points per decade (the dense start gives every integer)
    keep, last = [], 0.0
    for m in ms:
        if not keep or np.log10(m) - last >= 1.0 / per_decade - 1e-12:
            keep.append(m)
            last = np.log10(m)
    return np.array(keep) * dt


def allan_curve(rate, dt: float, taus=None) -> AllanCurve:
    """Overlapping Allan deviation of each column of `rate` (n, k) sampled at dt [s]
    (allantools), with 68 % chi-squared bounds. NumPy in and out."""
    import allantools

    rate = np.asarray(rate, dtype=float)
    n, k = rate.shape
    taus = tau_grid(n, dt) if taus is None else np.asarray(taus, dtype=float)
    out_t, dev = None, []
    for j in range(k):
        t, d, _, _ = allantools.oadev(rate[:, j], rate=1.0 / dt, data_type="freq", taus=taus)
        out_t = t if out_t is None else out_t
        dev.append(d[: len(out_t)])
    dev = np.stack(dev, axis=1)
    ms = np.round(out_t / dt).astype(int)
    edf = np.array([allantools.edf_simple(n, int(m), 0) for m in ms])  # white FM
    lo, hi = np.empty_like(dev), np.empty_like(dev)
    for i, e in enumerate(edf):
        for j in range(k):
            lo[i, j], hi[i, j] = allantools.confidence_interval(dev[i, j], e)
    edf = np.broadcast_to(edf[:, None], dev.shape).copy()
    return AllanCurve(out_t, dev, lo, hi, edf, n * dt, dt)


def band_psd(x, dt: float, f_max: float, per_decade: int = 10, segment_s: float = 256.0):
    """One-sided power spectral density of the columns of x (n, m) [unit^2/Hz], averaged
    over the columns and in log-spaced frequency bands up to f_max [Hz].

    Welch's method (`scipy.signal.welch`: Hann window, half-overlapping segments of
    min(segment_s, record / 4), each less its mean) after a straight line through the whole
    record is taken out (a ramp, e.g. Earth rate in an integrated angle, would leak into
    every bin; a line per segment instead takes ~20 % of a random walk's power out of the
    lowest bins of simulated gyro angles). Each band holds the mean of its Welch
    bins, so that every decade weighs alike in a fit.

    **Returns:** (f [Hz], psd, bins, width [Hz]): band centre (mean bin frequency), band
    mean, the number of Welch bins in the band and their total width (sum(psd * width) is
    the variance in the bands).
    """
    from scipy.signal import welch

    x = np.asarray(x, dtype=float).reshape(x.shape[0], -1)
    t = np.arange(x.shape[0], dtype=float)
    x = x - np.polynomial.polynomial.polyval(t, np.polynomial.polynomial.polyfit(t, x, 1)).T
    n_seg = int(min(segment_s, x.shape[0] * dt / 4.0) / dt)
    f, p = welch(x, fs=1.0 / dt, nperseg=n_seg, axis=0, detrend="constant")
    p = p.mean(axis=1)
    keep = (f > 0) & (f <= f_max)
    f, p = f[keep], p[keep]
    if f.size == 0:
        raise ValueError(f"band_psd: no Welch bin below f_max = {f_max:g} Hz; a longer record")
    edges = np.geomspace(f[0], f[-1] * (1 + 1e-9), int(np.log10(f[-1] / f[0]) * per_decade) + 2)
    band = np.clip(np.searchsorted(edges, f, side="right") - 1, 0, edges.size - 2)
    bins = np.bincount(band, minlength=edges.size - 1)
    used = bins > 0
    fc = np.bincount(band, weights=f, minlength=edges.size - 1)[used] / bins[used]
    pc = np.bincount(band, weights=p, minlength=edges.size - 1)[used] / bins[used]
    return fc, pc, bins[used], bins[used] * (f[1] - f[0] if f.size > 1 else f[0])


def nonneg_lstsq(a, y):
    """Least squares a c ~ y with c >= 0, by trying every subset of columns (exact)."""
    best, best_c = np.inf, np.zeros(a.shape[1])
    ncol = a.shape[1]
    for mask in range(1, 2**ncol):
        cols = [j for j in range(ncol) if mask >> j & 1]
        c, *_ = np.linalg.lstsq(a[:, cols], y, rcond=None)
        if np.any(c < 0):
            continue
        r = np.sum((a[:, cols] @ c - y) ** 2)
        if r < best:
            best, best_c = r, np.zeros(ncol)
            best_c[cols] = c
    return best_c


def gauss_markov_avar(tau, sigma2, t_corr):
    """AVAR of a first-order Gauss-Markov rate of variance sigma2 and correlation time
    t_corr: (2 sigma2 T / tau) [1 - (T / 2 tau)(3 - 4 e^(-tau/T) + e^(-2 tau/T))]; it peaks
    at 0.38 sigma2 (deviation 0.62 sigma) near tau = 1.9 T and falls as 2 sigma2 T / tau
    beyond."""
    x = np.asarray(tau, dtype=float) / t_corr
    return 2.0 * sigma2 / x * (1.0 - (3.0 - 4.0 * np.exp(-x) + np.exp(-2.0 * x)) / (2.0 * x))


def gauss_markov_prior(b, tau_b_s):
    """The first-order Gauss-Markov bias (std sigma, correlation time T) whose Allan
    deviation peaks at the bias instability `b` (any unit; the IEEE figure, peak / 0.664)
    at tau_b_s [s]: the peak of `gauss_markov_avar` is 0.381 sigma^2 at tau = 1.89 T, so
    sigma = 0.664 b / 0.617 = 1.08 b and T = tau_b / 1.89. What `binscal calibrate
    --bias-instability-deg-h X --corr-time-s T` takes from a `binscal allan` report. For an
    unresolved figure (the deviation still falling at the record's longest tau) it is a
    bound, not a measurement: the largest wander of that correlation time the record
    allows.

    **Returns:** (sigma in the unit of b, T [s])."""
    x = np.linspace(0.5, 5.0, 4501)
    avar = gauss_markov_avar(x, 1.0, 1.0)
    i = int(np.argmax(avar))
    return _BI_FACTOR * np.asarray(b) / np.sqrt(avar[i]), np.asarray(tau_b_s) / x[i]


def fit_curve(curve: AllanCurve) -> NoiseFit:
    """Fit Q, N, flicker floor, K and a Gauss-Markov bias (sigma^2 for each correlation time
    T on the tau grid; the T of the smallest misfit wins, or none) per axis, each by the
    exact non-negative weighted least squares of `nonneg_lstsq` on the relative misfit
    (weight 1 / the relative error of each AVAR point, sqrt(edf)/2).

    Bias instability B (IEEE convention, the flicker floor is 0.664 B): the highest
    deviation of the fitted bias part (floor + Gauss-Markov) / 0.664: B itself for a floor,
    0.93 sigma for a Gauss-Markov bias of std sigma. When the fit finds no bias part at
    least half the model somewhere, B is only bounded: the minimum of the measured
    deviation / 0.664, `b_resolved` False.
    """
    tau = curve.tau_s
    # The misfit is relative (weights 1 / AVAR), so a point of zero AVAR (a noise-free axis,
    # or one below the record's resolution at that tau) would weigh infinitely: floor each
    # axis at 1e-12 of its own peak, far below what its other points can resolve (edf of at
    # most the record's length). An axis that is zero everywhere has no noise to fit: zeros.
    peak = np.max(curve.adev**2, axis=0, keepdims=True)
    avar = np.maximum(curve.adev**2, 1e-12 * peak)
    base = np.stack([3 / tau**2, 1 / tau, _FLICKER * np.ones_like(tau), tau / 3.0], axis=1)
    k = avar.shape[1]
    q, n, kk = np.zeros(k), np.zeros(k), np.zeros(k)
    b, res, b_tau, n_tau = np.zeros(k), np.zeros(k, bool), np.zeros(k), np.zeros(k)
    gm_s, gm_t = np.zeros(k), np.zeros(k)
    # a bias wanders over seconds at least: shorter humps (vibration) go to the bounded term
    t_min = max(_MIN_BIAS_TAU_S, 10 * curve.dt)
    t_cands = [None] + [t for t in tau if t_min <= t <= curve.length_s / 10.0]
    for j in range(k):
        if not peak[0, j] > 0.0:  # a noise-free axis: every figure is zero, B unresolved
            b_tau[j] = n_tau[j] = tau[0]
            continue
        w = np.sqrt(curve.edf[:, j]) / 2.0  # 1 / relative error of AVAR
        best = (np.inf, None, None)
        for t_c in t_cands:
            basis = (
                base if t_c is None else np.column_stack([base, gauss_markov_avar(tau, 1.0, t_c)])
            )
            a = basis * (w / avar[:, j])[:, None]
            c = nonneg_lstsq(a, w)
            r = float(np.sum((a @ c - w) ** 2))
            if r < best[0]:
                best = (r, c, t_c)
        _, c, t_c = best
        q[j], n[j], kk[j] = np.sqrt(c[0]), np.sqrt(c[1]), np.sqrt(c[3])
        bias_part = c[2] * _FLICKER * np.ones_like(tau)
        if t_c is not None:
            gm_s[j], gm_t[j] = np.sqrt(c[4]), t_c
            bias_part = bias_part + c[4] * gauss_markov_avar(tau, 1.0, t_c)
        model = np.maximum(base @ c[:4] + bias_part - c[2] * _FLICKER, np.finfo(float).tiny)
        model = model + c[2] * _FLICKER
        i = int(np.argmax(bias_part))
        if bias_part[i] > 0.5 * model[i]:
            b[j], b_tau[j], res[j] = np.sqrt(bias_part[i]) / _BI_FACTOR, tau[i], True
        else:
            sel = np.nonzero(tau >= t_min)[0] if np.any(tau >= t_min) else np.arange(len(tau))
            i = int(sel[np.argmin(curve.adev[sel, j])])
            b[j], b_tau[j], res[j] = curve.adev[i, j] / _BI_FACTOR, tau[i], False
        share = (c[1] / tau) / model
        n_tau[j] = max(tau[int(np.argmax(share))], 1.0)
    return NoiseFit(q=q, n=n, b=b, b_resolved=res, b_tau_s=b_tau, k=kk, n_tau_s=n_tau,
                    gm_sigma=gm_s, gm_tau_s=gm_t)  # fmt: skip


def record_needed_s(tau_fig_s, rel: float = _TRUST_REL):
    """Static record length [s] that knows a figure read at tau_fig to `rel` (1-sigma):
    tau / rel^2 (module docstring)."""
    return np.asarray(tau_fig_s, dtype=float) / rel**2


def detect_quantum(increments) -> list:
    """The quantization step of each column of increments (n, k), or None per column when
    the values are not integer multiples of one step: the candidates are the smallest
    non-zero |value| or step between distinct values, divided by 1..20 (it may be several
    counts), the largest accepted when 99.9 % of the values lie within 1e-3 of a multiple
    of it (increments written as counts x step, e.g. 0.1 arcsec for a ring-laser gyro).

    Values closer than the float rounding of a running total of the column are one value:
    a logger that counts with carry and writes each increment as the difference of two
    totals leaves that rounding (n eps max|x| at most: the total is at most n max|x|) in
    every increment, and the smallest step between values would be it, not the quantum."""
    x = np.asarray(increments, dtype=float)
    out = []
    for j in range(x.shape[1]):
        col = x[:, j]
        tol = col.size * np.finfo(float).eps * float(np.max(np.abs(col), initial=0.0))
        nz = np.abs(col[np.abs(col) > tol])
        found = None
        if nz.size >= 10:
            steps = np.diff(np.unique(col))
            steps = steps[steps > tol]
            q0 = min(float(nz.min()), float(steps.min()) if steps.size else np.inf)
            for div in range(1, 21):
                q = q0 / div
                r = col / q
                if np.max(np.abs(r)) > 1e7:
                    break
                if np.mean(np.abs(r - np.round(r)) < 1e-3) > 0.999:
                    found = q
                    break
        out.append(found)
    return out


def noise_report(dtheta, dv, dt: float) -> dict:
    """The `binscal allan` figures of a static record of increments (n, 3) [rad], [m/s]
    (RFU or any body axes: per axis), as a JSON-ready dict, plus the curves and fits under
    the private keys `_gyro` and `_accel` ((AllanCurve, NoiseFit))."""
    dtheta, dv = np.asarray(dtheta, dtype=float), np.asarray(dv, dtype=float)
    g_curve = allan_curve(dtheta / dt, dt)
    a_curve = allan_curve(dv / dt, dt)
    g, a = fit_curve(g_curve), fit_curve(a_curve)
    r = lambda v, s=1.0: [float(f"{float(x) / s:.6g}") for x in v]  # noqa: E731
    qg, qa = detect_quantum(dtheta), detect_quantum(dv)
    rep = {
        "record_s": round(dtheta.shape[0] * dt, 6),
        "sample_rate_hz": round(1.0 / dt, 6),
        "gyro_arw_deg_sqrt_h": r(g.n, units.DEG_PER_SQRT_H),
        "gyro_arw_deg_s_sqrt_hz": r(g.n, units.DEG),
        "gyro_arw_deg_h_sqrt_hz": r(g.n, units.DEG_PER_H),
        "gyro_sample_sigma_deg_s": r(g.n / np.sqrt(dt), units.DEG),
        "gyro_bias_instability_deg_h": r(g.b, units.DEG_PER_H),
        "gyro_bias_instability_resolved": [bool(x) for x in g.b_resolved],
        "gyro_bias_instability_tau_s": r(g.b_tau_s),
        "gyro_bias_gauss_markov_sigma_deg_h": r(g.gm_sigma, units.DEG_PER_H),
        "gyro_bias_gauss_markov_tau_s": r(g.gm_tau_s),
        "gyro_rate_random_walk_deg_h_sqrt_h": r(g.k * 60.0, units.DEG_PER_H),
        "gyro_quantization_arcsec": r(g.q, units.ARCSEC),
        "gyro_quantum_arcsec": [
            None if x is None else float(f"{x / units.ARCSEC:.6g}") for x in qg
        ],  # fmt: skip
        "accel_vrw_m_s_sqrt_h": r(a.n, units.M_S_PER_SQRT_H),
        "accel_vrw_ug_sqrt_hz": r(a.n, units.UG),
        "accel_sample_sigma_mg": r(a.n / np.sqrt(dt), units.MG),
        "accel_bias_instability_ug": r(a.b, units.UG),
        "accel_bias_instability_resolved": [bool(x) for x in a.b_resolved],
        "accel_bias_instability_tau_s": r(a.b_tau_s),
        "accel_rate_random_walk_m_s2_sqrt_h": r(a.k * 60.0),
        "accel_quantization_m_s": r(a.q),
        "accel_quantum_m_s": [None if x is None else float(f"{x:.6g}") for x in qa],
        "record_needed_s": {
            "gyro_arw": r(record_needed_s(g.n_tau_s)),
            "gyro_bias_instability": r(record_needed_s(g.b_tau_s)),
            "gyro_rate_random_walk": r(record_needed_s(3 * g.b_tau_s)),
            "accel_vrw": r(record_needed_s(a.n_tau_s)),
            "accel_bias_instability": r(record_needed_s(a.b_tau_s)),
        },
    }
    rep["_gyro"], rep["_accel"] = (g_curve, g), (a_curve, a)
    return rep


def kalibr_yaml(rep: dict, rostopic: str = "/imu0") -> str:
    """A Kalibr `imu.yaml` (continuous-time densities, the largest axis): noise densities
    N [rad/s/sqrt(Hz), m/s^2/sqrt(Hz)] and random walks K [rad/s^2/sqrt(Hz),
    m/s^3/sqrt(Hz)]; where K is not resolved (zero fit), B / sqrt(tau_B) stands in (the
    bias change over the tau of its floor, as a random walk), said in a comment."""
    (_, g), (_, a) = rep["_gyro"], rep["_accel"]

    def walk(fit):
        k = float(np.max(fit.k))
        if k > 0:
            return k, "rate random walk fitted from the Allan deviation"
        return float(np.max(fit.b / np.sqrt(fit.b_tau_s))), "not resolved: B / sqrt(tau_B)"

    kg, why_g = walk(g)
    ka, why_a = walk(a)
    return (
        f"# binscal allan: {rep['record_s']:g} s static record at {rep['sample_rate_hz']:g} Hz\n"
        f"accelerometer_noise_density: {float(np.max(a.n)):.6e}  # [ m / s^2 / sqrt(Hz) ]\n"
        f"accelerometer_random_walk: {ka:.6e}  # [ m / s^3 / sqrt(Hz) ] {why_a}\n"
        f"gyroscope_noise_density: {float(np.max(g.n)):.6e}  # [ rad / s / sqrt(Hz) ]\n"
        f"gyroscope_random_walk: {kg:.6e}  # [ rad / s^2 / sqrt(Hz) ] {why_g}\n"
        f"rostopic: {rostopic}\n"
        f"update_rate: {rep['sample_rate_hz']:g}  # [ Hz ]\n"
    )


def allan_figure(rep: dict, title: str = ""):
    """Log-log Allan deviation of the gyros [deg/h] and accelerometers [ug] with the 68 %
    bounds, the fitted model and its slopes (-1 quantization, -1/2 white, 0 floor, +1/2
    rate random walk). Imports matplotlib (only call it when plotting)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8))
    for ax, key, scale, unit in (
        (axes[0], "_gyro", units.DEG_PER_H, "deg/h"),
        (axes[1], "_accel", units.UG, "ug"),
    ):
        curve, fit = rep[key]
        model = fit.model_adev(curve.tau_s)
        for j, name in enumerate("xyz"):
            line = ax.loglog(curve.tau_s, curve.adev[:, j] / scale, label=f"{name}")[0]
            ax.fill_between(curve.tau_s, curve.lo[:, j] / scale, curve.hi[:, j] / scale,
                            color=line.get_color(), alpha=0.2)  # fmt: skip
            ax.loglog(curve.tau_s, model[:, j] / scale, "--", color=line.get_color(), lw=1)
            terms = np.sqrt(fit.terms(curve.tau_s))[:, :, j]
            for t, slope in zip(terms, ("-1", "-1/2", "0", "+1/2")):
                if np.max(t) > 0 and np.max(t / np.maximum(model[:, j], 1e-300)) > 0.3:
                    i = int(np.argmax(t / model[:, j]))
                    ax.annotate(slope, (curve.tau_s[i], t[i] / scale), fontsize=8,
                                color=line.get_color())  # fmt: skip
        ax.set_xlabel("tau [s]")
        ax.set_ylabel(f"Allan deviation [{unit}]")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(title="axis (dashed: fit)")
    axes[0].set_title("gyros")
    axes[1].set_title("accelerometers")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig

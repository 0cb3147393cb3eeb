"""Gyro-bias calibration by control angular rates: the proposed method of the paper.

Procedure (eqs. (9)-(14) of [1]):
1. Level over the first `align_s` seconds (`align.align`); heading from the bench reference.
2. Run the SINS for `control_s` seconds with the control rates of eq. (9)
   (`control.ControlRates`) against the bench reference: zero velocity and the levelled
   attitude with the reference heading. Vertical channel held.
3. The loops settle to omega_c = eps = C_nb delta_omega_b (eq. (11), (13)); the body-axis
   read-out b(t) = C_bn(t) omega_c(t) (eq. (14), full DCM of the computed attitude, so any
   heading and a tilted bench work) is averaged over [settle_s, control_s].

What a static bench can see: constant gyro scale-factor and cross-coupling errors times the
Earth rate are indistinguishable from bias, and the accelerometer errors tilt the levelled
attitude, which mis-projects the Earth rate, so the estimate is the *effective* bias
b + (S_g + Gamma_g) omega_ie^b + C_bn (omega_ie x Phi_a) (`effective_bias`). It is also what
a navigation run on the same bench needs to subtract.

[1] The paper (docs/method.md): control angular rates for SINS gyro bias
calibration on a BINS-TEK FOG INS.

The rest of this module's notes (derivation, choices): docs/modules.md, section
`binscal_jax.calib.calibrate`.
"""

import sys
from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .. import units
from .._types import array_module, host_f64
from ..errors import InputError
from ..model import analytic, statespace
from ..nav import align, control, earth, rotations, sins
from ..nav.control import (
    Gains,
    azimuth_error,
    paper_gains,
    window_mean,
    window_start,
)
from ..nav.earth import Site
from ..nav.imu import allan_variance
from ..noise.allan import nonneg_lstsq
from .checks import (
    MIN_AVERAGING_SAMPLES,
    check_bench,
    check_sampled_stability,
    check_stationary,
    is_real,
    sampled_loop_radius,
)


class ControlResult(eqx.Module):
    """Result of `calibrate_control` (SI, RFU body axes).

    - bias_rad_s: estimated effective gyro bias [rad/s]
    - std_rad_s: its 1-sigma [rad/s] (see the module docstring)
    - t_s: time since the start of the control window of each read-out sample [s]
    - readout_rad_s: b(t) = C_bn omega_c at each sample of the control window [rad/s]
    - settle_s, control_s, align_s: the windows [s]
    - noise_std_rad_s, boundary_std_rad_s, start_std_rad_s: the parts of std_rad_s before
      the transient correction (white, bounded, the start of the control run on a moving
      base, `start_std`; zeros where a read-out has no such part)
    - gains: the control gains used
    - readout: "window", "optimal", or "window-plain" (the paper's average, uncorrected)
    - model: which error model gave the 1-sigma and its figures (`_model_info`)
    """

    bias_rad_s: Float[Array, "3"]
    std_rad_s: Float[Array, "3"]
    t_s: Float[Array, " m"]
    readout_rad_s: Float[Array, "m 3"]
    settle_s: float = eqx.field(static=True)
    control_s: float = eqx.field(static=True)
    align_s: float = eqx.field(static=True)
    noise_std_rad_s: Float[Array, "3"]
    boundary_std_rad_s: Float[Array, "3"]
    gains: Gains
    readout: str = eqx.field(static=True, default="window")
    start_std_rad_s: Float[Array, "3"] = eqx.field(default_factory=lambda: jnp.zeros(3))
    model: dict = eqx.field(static=True, default_factory=dict)


class Window(NamedTuple):
    """The windows of one calibration run [s]: leveling `align_s`, then control
    `control_s`, whose average starts `settle_s` into it; `dt` the sampling interval. The
    sample counts follow from them as `check_windows` and `control.window_start` count them.
    `settle_s` may hold one settle time per gain set (a sweep's batch): `k0` then has one
    first sample per set."""

    dt: float
    align_s: float
    control_s: float
    settle_s: float | np.ndarray = 0.0

    @property
    def n_align(self) -> int:
        """Samples of the leveling window."""
        return int(round(self.align_s / self.dt))

    @property
    def n_ctrl(self) -> int:
        """Samples of the control run."""
        return int(round(self.control_s / self.dt))

    @property
    def k0(self):
        """First sample of the window average in the control run (int, or (m,) int64)."""
        k = np.asarray(window_start(self.settle_s, self.dt)).astype(np.int64)
        return int(k) if k.ndim == 0 else k

    @property
    def t_avg_s(self):
        """The averaging time (n_ctrl - k0) dt [s]."""
        return (self.n_ctrl - self.k0) * self.dt


def default_settle_s(gains: Gains, lat, alt=0.0, *, dt=None, cap_s=None):
    """The default settle time [s]: where the window average starts when none is given.

    Five time constants of the slowest loop: `analytic.loop_parameters`' settling time to
    e^-5 of the initial transient (20 s for the paper's gains). With `dt`, of the loop as
    `sins.run` samples it where sampling slows the decay by more than 10 %: five of the
    sampled loop's time constants, dt / -ln(rho) each (rho its spectral radius,
    `checks.sampled_loop_radius`; an unstable rho >= 1 keeps the continuous value). With
    `cap_s`, at most cap_s (a sweep leaves every gain set half its window to average).

    **Arguments:**
    - gains: `control.Gains`, scalars or a batch of gain sets (leaves of shape (m,))
    - lat [rad]; alt [m]
    - dt: sampling interval [s], or None for the continuous loop
    - cap_s: the largest settle time allowed [s], or None

    **Returns:** a float, or one settle time per gain set (m,) (NumPy) for a batch.
    """
    lat, alt = float(lat), float(alt)  # one type whatever the caller's: one compiled program
    lp = analytic.loop_parameters(gains, lat, alt, tol=np.exp(-5.0))
    out = np.asarray(lp.settling_s)
    if dt is not None:
        rho = np.asarray(sampled_loop_radius(gains, lat, alt, dt))
        stable = (rho > 0.0) & (rho < 1.0)
        disc = np.where(stable, 5.0 * dt / -np.log(np.where(stable, rho, 0.5)), 0.0)
        out = np.where(disc > 1.1 * out, disc, out)
    if cap_s is not None:
        out = np.minimum(out, cap_s)
    return float(out) if out.ndim == 0 else out


def correlation_time_s(gains: Gains, lat, alt=0.0) -> float:
    """Two time constants of the slowest loop [s] (0.4 of the continuous
    `default_settle_s`): the shortest averaging time at which a control read-out series
    is taken as uncorrelated, where its Allan fit starts (`readout_std`'s tau_min)."""
    return 0.4 * default_settle_s(gains, lat, alt)


def effective_bias(errs, c_nb, lat, alt=0.0, *, accel: bool = True):
    """What a static bench sees as gyro bias [rad/s]:

        b + (S + Gamma) omega_ie^b + C_bn (omega_ie x Phi_a)     (the last with `accel`).

    The second term: scale-factor and cross-coupling errors times the Earth rate are
    indistinguishable from bias at rest. The third, the accelerometer floor
    (`accel_tilt_term`): the accelerometer error da = C_nb ((S_a + Gamma_a) f^b + b_a) tilts
    the levelled attitude by Phi_a = (-da_N, da_E, 0)/g (leveling nulls the sensed horizontal
    force: Phi x f_n = da), and every static method then projects the Earth rate with it.
    The control loops settle to omega_c = eps + omega_ie x Phi (Phi_dot = -omega_ie x Phi -
    eps + omega_c = 0, the horizontal velocity equation holding Phi at Phi_a); the static
    average subtracts C_bn_computed omega_ie = C_bn (omega_ie + Phi x omega_ie). Size:
    |omega_ie x Phi| = Omega sinL |Phi| (x, y) and Omega cosL |Phi_E| (z): 0.008-0.014 deg/h
    per mg of horizontal accelerometer error at mid latitudes, negligible for a navigation
    grade 0.1 mg, not for MEMS (several mg). Reproduced by the nonlinear run in
    tests/test_calibrate.py.
    """
    w_b = c_nb.T @ earth.omega_ie_n(lat)
    out = errs.gyro_bias + (errs.gyro_matrix - jnp.eye(3)) @ w_b
    if accel:
        out = out + accel_tilt_term(errs, c_nb, lat, alt)
    return out


def accel_tilt_term(errs, c_nb, lat, alt=0.0):
    """C_bn (omega_ie x Phi_a) [rad/s]: the Earth rate mis-projected through the levelling
    tilt Phi_a = (-da_N, da_E, 0)/g that the accelerometer errors cause (`effective_bias`)."""
    g = earth.gravity(lat, alt)
    f_b = c_nb.T @ jnp.array([0.0, 0.0, g])
    da = c_nb @ ((errs.accel_matrix - jnp.eye(3)) @ f_b + errs.accel_bias)
    phi = jnp.array([-da[1], da[0], 0.0]) / g
    return c_nb.T @ jnp.cross(earth.omega_ie_n(lat), phi)


def accel_tilt_floor(c_nb, lat, accel_error_m_s2, alt=0.0) -> np.ndarray:
    """Per body axis, the largest |C_bn (omega_ie x Phi_a)| [rad/s] over the direction of a
    horizontal accelerometer error of magnitude `accel_error_m_s2` (`accel_tilt_term`): the
    floor under any static estimate when only the accelerometers' grade is known."""
    g = float(earth.gravity(lat, alt))
    w = np.asarray(earth.omega_ie_n(lat))
    # Phi = P u a / g for a unit horizontal u = (u_E, u_N): P = [[0, -1], [1, 0], [0, 0]]
    p = np.array([[0.0, -1.0], [1.0, 0.0], [0.0, 0.0]])
    skew = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
    m = np.asarray(c_nb).T @ skew @ p  # (3, 2): body floor per unit horizontal error
    return np.linalg.norm(m, axis=1) * float(accel_error_m_s2) / g


def leveling_accel_floor(dv_align, dt: float, lat, alt, heading_rad):
    """What a bench shows of its accelerometers' grade, and the floor it implies under a
    static bias estimate: the magnitude of the mean specific force over the leveling window
    against normal gravity (the vertical accelerometer error; the horizontal one, which tilts
    the levelling, cannot be seen at rest), taken as the size of a horizontal error of
    unknown direction (`accel_tilt_floor`).

    **Arguments:**
    - dv_align: velocity increments of the leveling window (n, 3) [m/s], RFU body axes
    - dt [s]; lat [rad]; alt [m]; heading_rad: the bench heading [rad] (0 when unknown: the
      floor's size per axis hardly depends on it)

    **Returns:** (floor per RFU body axis (3,) [rad/s], accelerometer error [m/s^2]).
    """
    dv = np.asarray(dv_align)
    err = align.force_level(dv, dt, lat, alt).error_m_s2
    llh = jnp.array([lat, 0.0, alt])
    _, c_nb = align.align_reference(jnp.asarray(dv), heading_rad, llh)
    return accel_tilt_floor(c_nb, lat, err, alt), err


def _allan_points(rate: np.ndarray, dt: float, tau_max: float, tau_min, ratio: float):
    """AVAR (n_tau, k) of a rate series (n, k) at tau = m dt, m from round(tau_min / dt)
    (default 1) growing by `ratio` (at least one sample) up to tau_max (at least one point),
    and the taus [s]."""
    n = rate.shape[0]
    m = max(1, int(round((tau_min or dt) / dt)))
    ms = []
    while (m * dt <= tau_max or not ms) and 2 * m < n:
        ms.append(m)
        m = max(m + 1, int(np.ceil(m * ratio)))
    if not ms:
        raise ValueError(f"{n} samples are too few for an Allan variance")
    taus = np.array([m * dt for m in ms])
    return taus, np.stack([allan_variance(rate, dt, m) for m in ms])


def fit_noise(
    rate: np.ndarray, dt: float, tau_max: float, tau_min: float | None = None, ratio: float = 2.0
) -> tuple[np.ndarray, np.ndarray]:
    """White-rate and quantization coefficients (N [rad/s/sqrt(Hz)... i.e. rad/sqrt(s)],
    Q [rad]) per axis from AVAR(tau) = N^2/tau + 3 Q^2/tau^2 at the taus of `_allan_points`.

    Weighted least squares on the relative misfit (each AVAR point has a relative error of
    roughly sqrt(tau / L)), non-negative (`noise.nonneg_lstsq`, the solver of `binscal
    allan`'s fit: exact, by trying each subset of terms).
    An axis without noise (AVAR exactly 0 at every tau: a simulated perfect gyro, or a
    constant quantized count) has N = Q = 0; zero AVAR points of a noisy axis are raised to
    its smallest positive one (the relative weights need AVAR > 0).
    """
    taus, avar = _allan_points(rate, dt, tau_max, tau_min, ratio)
    w = 1.0 / np.sqrt(taus / (rate.shape[0] * dt))  # 1 / relative standard error
    basis = np.stack([1.0 / taus, 3.0 / taus**2], axis=1)  # (n_tau, 2)
    n2, q2 = np.zeros(rate.shape[1]), np.zeros(rate.shape[1])
    for i in range(rate.shape[1]):
        pos = avar[:, i][avar[:, i] > 0]
        if pos.size == 0:  # no noise at all on this axis
            continue
        # relative misfit (basis @ c) / avar - 1, non-negative (the `noise` fit's solver)
        a = basis * (w / np.maximum(avar[:, i], pos.min()))[:, None]
        n2[i], q2[i] = nonneg_lstsq(a, w)
    return np.sqrt(n2), np.sqrt(q2)


def readout_std(series, dt: float, t_avg: float, tau_min: float, what: str = "record"):
    """1-sigma of the `t_avg`-mean of a read-out series (n, k) from its own long-run variance
    (module docstring): fit AVAR(tau) = N^2/tau + 3 Q^2/tau^2 for tau in [tau_min, L/4]
    (L = n dt; `_allan_points` on a ratio-1.25 grid) and return the white part N/sqrt(T) and
    the bounded part sqrt(2) Q/T [unit of the series]; their root sum square is the 1-sigma.

    The T-mean's variance N^2/T + 2 Q^2/T^2 is estimated unbiased where the white noise
    dominates (`_mean_variance`): on a short series the Allan points carry few degrees of
    freedom, and a fit weighted by the points themselves, with both terms held
    non-negative, read the variance low (0.69-0.78 of it on 100 s of white noise from
    tau_min 2-8 s; tests/test_calibrate.py).

    Generic: it needs only a stationary series whose window mean is the estimate and a
    `tau_min` above the series' correlation time (the loop's, for a control read-out).
    Raises `io.InputError` (naming `what`) for a series shorter than 4 tau_min.
    """
    series = np.asarray(series)
    length = series.shape[0] * dt
    if length < 4.0 * tau_min:
        raise InputError(
            f"{what}: the 1-sigma needs {4.0 * tau_min:.3g} s of read-out series (Allan points "
            f"from {tau_min:.3g} s to a quarter of it), the windows give {length:.3g} s; "
            "lengthen --align-s"
        )
    taus, avar = _allan_points(series, dt, _readout_tau_max(length, t_avg, tau_min), tau_min, 1.25)
    parts = [_mean_variance(taus, avar[:, i], length, t_avg) for i in range(avar.shape[1])]
    white, bounded = np.array(parts).T
    return white, bounded


def _readout_tau_max(length: float, t_avg: float, tau_min: float) -> float:
    """The longest tau of `readout_std`'s Allan points [s]: a quarter of the series, or T
    itself where the series holds it (no extrapolation), and at least tau_min."""
    return max(length / 4.0, min(t_avg, length / 3.0), tau_min)


def _mean_variance(taus, avar, length: float, t_avg: float, iters: int = 5):
    """(white, bounded) parts of the 1-sigma of a T-mean (T = `t_avg`) from the Allan points
    of one series, AVAR = c_N / tau + 3 c_Q / tau^2, var = c_N / T + 2 c_Q / T^2.

    Least squares on the relative misfit with the weights of the fitted curve, not of the
    points (1 / predicted AVAR, iterated: a weight of 1 / AVAR_i favours the points that
    came out low). The white term is held non-negative (a series its bounded part
    dominates, a rocking base's attitude, would otherwise take a negative white noise);
    the bounded one is not, so that on a series the white noise dominates var is a linear
    function of the points, unbiased (held non-negative too, a fit on few points trades
    the white noise's scatter into it and reads var low). A variance read negative returns
    the white term alone (`c` the L / tau-weighted mean of tau AVAR, the same least squares
    for one term)."""
    pos = avar[avar > 0]
    if pos.size == 0:  # no noise at all
        return 0.0, 0.0
    w = 1.0 / np.sqrt(taus / length)
    basis = np.stack([1.0 / taus, 3.0 / taus**2], axis=1)
    pred = np.maximum(avar, pos.min())
    for _ in range(iters):
        a = basis * (w / pred)[:, None]
        c, *_ = np.linalg.lstsq(a, w * avar / pred, rcond=None)
        if c[0] < 0.0:  # no white noise: the bounded term alone
            c = np.array([0.0, float(np.linalg.lstsq(a[:, 1:], w * avar / pred, rcond=None)[0][0])])
        pred = np.maximum(basis @ c, pos.min())
    white2, bounded2 = c[0] / t_avg, 2.0 * c[1] / t_avg**2
    if white2 + bounded2 <= 0.0:  # w^2 = L / tau: the weights of the white term alone
        return np.sqrt(max(float(np.sum(w**2 * taus * avar) / np.sum(w**2)), 0.0) / t_avg), 0.0
    if bounded2 < 0.0:
        return np.sqrt(white2 + bounded2), 0.0
    return np.sqrt(white2), np.sqrt(bounded2)


def window_mean_std(n_white, q_quant, t_avg: float):
    """1-sigma of the T-mean of gyro noise with white density N and quantization Q:
    sqrt(N^2/T + 2 Q^2/T^2) [rad/s] (a T-mean of quantized increments errs by the difference
    of two end-point quantization errors divided by T)."""
    return np.sqrt(n_white**2 / t_avg + 2.0 * q_quant**2 / t_avg**2)


def body_readout(c_nb, omega_c_n):
    """The read-out of eq. (14) in body axes, b_k = C_bn(k) omega_c(k) = C_nb(k)^T
    omega_c(k) [rad/s] (n, 3), from the computed attitudes c_nb (n, 3, 3) at the start of
    each interval and the control rates applied over it (n, 3)."""
    return jnp.einsum("nji,nj->ni", c_nb, omega_c_n)


@eqx.filter_jit
def control_run(state0, dtheta, dv, dt, gains, c_nb_ref):
    """The control-rate run of a record from `state0` (`control.run`: the feedback of eq.
    (9) against the reference attitude `c_nb_ref`, vertical held).

    **Returns:** the body-axis read-out C_bn omega_c (n, 3) [rad/s] (eq. (14)) and the
    attitude error against the reference in body axes (n, 3) [rad].
    """
    out = control.run(state0, dtheta, dv, dt, gains, c_nb_ref)
    c_nb = jax.vmap(rotations.dcm_from_quat)(out.states.q_nb[:-1])
    readout = body_readout(c_nb, out.omega_c_n)
    phi = jax.vmap(rotations.small_angle_error, in_axes=(0, None))(c_nb, c_nb_ref)
    phi_b = jnp.einsum("nji,nj->ni", c_nb, phi)
    return readout, phi_b


def _control_readout_std(state0, dtheta, dv, gains, c_ref, *, site: Site, win: Window, what):
    """White and bounded parts of the window read-out's 1-sigma (`readout_std`), and their
    fit as passport figures (`_readout_fit`): the
    long-run variance of the read-out of the same loop run over the whole calibration
    segment `dtheta, dv` (leveling + control) from the levelled state, after the window's
    `k0` settling samples, less the loop's known response to the drift.

    The rates rise from 0 to the drift (`drift_series_response`, the drift fitted by least
    squares over the run): that rise is the transient the window is corrected for, not
    noise, and left in the series it is read as a slow wander (a fast set read from its
    first sample most of all; benchmarks/RESULTS.md). The one estimator on every base: on
    a quiet bench the series holds the gyros' white noise and the loops' bounded response
    to the accelerometers', on a rocking one also what the loops pass of the base (a tilt
    sensed alike they do not).
    """
    series, _, _, omega_c_n = control_run_states(state0, dtheta, dv, win.dt, gains, c_ref)
    om = np.asarray(omega_c_n)
    r = drift_series_response(gains, site, win.dt, om.shape[0])
    eps_n, *_ = np.linalg.lstsq(r.reshape(-1, 3), om.reshape(-1), rcond=None)
    resid = np.asarray(series) - (r @ eps_n) @ np.asarray(c_ref)  # b_k = C_bn omega_c_n(k)
    resid, t_avg = resid[win.k0 :], float(win.t_avg_s)
    tau_min = correlation_time_s(gains, site.lat_rad, site.alt_m)
    white, bounded = readout_std(resid, win.dt, t_avg, tau_min, what)
    fit = _readout_fit(white, bounded, t_avg, resid.shape[0] * win.dt, tau_min)
    return white, bounded, fit


def drift_series_response(gains, site: Site, dt: float, n: int) -> np.ndarray:
    """R (n, 3, 3): the control rates of the sampled loop started from rest with constant
    drifts eps (navigation axes), omega_c_n(k) = R_k eps for the samples k = 0 .. n-1, as
    `sins.run` steps it (`analytic.discrete_input_model`). Its mean over k0 <= k < n is the
    I + M of `window_transient`. NumPy, one step per sample (host code, no compilation)."""
    lat, alt, g = float(site.lat_rad), float(site.alt_m), host_f64(gains)
    A, B = (np.asarray(m) for m in analytic.discrete_input_model(lat, alt, g, dt, position=False))
    H = np.asarray(analytic.control_matrix(g, position=False))
    x, u = np.zeros((A.shape[0], 3)), B[:, :3]
    out = np.empty((n, 3, 3))
    for k in range(n):
        out[k] = H @ x
        x = A @ x + u
    return out


def start_std(dtheta, dv, gains, c_ref, site: Site, win: Window) -> np.ndarray:
    """The part of the window read-out's 1-sigma that the start of the control run leaves
    on a moving base [rad/s] (3, body axes), which the read-out series' long-run variance
    cannot hold (it is one event, not a stationary noise): the base's turn between leveling
    and control and its vibration velocity at the two ends of leveling
    (`analytic.start_cases`), through the window mean's response to them
    (`analytic.start_response`). Their sizes come from the calibration segment `dtheta, dv`
    (leveling + control) itself: `base.base_tilt` and `base.start_velocity`. On a quiet
    bench both are ~0; on the recorded RLG log at 15 s (a parked vehicle's sway of ~1 mm/s)
    this is most of the window-to-window scatter.

    **Arguments:** dtheta, dv: the calibration segment (n, 3) [rad, m/s]; gains; c_ref: the
    reference attitude (b -> n); site; win: the windows (`Window`).

    **Returns:** (3,) [rad/s], body axes."""
    from ..noise import base

    g = float(earth.gravity(site.lat_rad, site.alt_m))
    w = base.start_velocity(dtheta, dv, win.dt, g)
    tilt = base.base_tilt(dtheta, dv, win.dt, g, win.align_s)
    r = np.asarray(_start_response(gains, site, win))
    cov_n = tilt**2 * r[:, :2] @ r[:, :2].T + w**2 * r[:, 2:] @ r[:, 2:].T
    c = np.asarray(c_ref)
    return np.sqrt(np.clip(np.diag(c.T @ cov_n @ c), 0.0, None))


def _start_response(gains, site: Site, win: Window):
    """`analytic.start_response` in NumPy (host code: no compilation)."""
    g = host_f64(gains)
    return analytic.start_response(
        float(site.lat_rad), float(site.alt_m), g, float(win.dt),
        k0=np.asarray(win.k0, dtype=np.int64), n_ctrl=int(win.n_ctrl), align_s=float(win.align_s),
    )  # fmt: skip


def window_transient(gains, site: Site, win: Window) -> np.ndarray:
    """I + M (3 x 3, navigation axes, rows the window mean, columns the drift): the window
    mean of omega_c_n over samples k0 <= k < n_ctrl of a control run started from rest is
    (I + M) eps for constant drifts eps (`analytic.window_mean_response`): M is the loops'
    transient left in the window, known from the sampled loop and the gains. The window
    read-out is corrected by (I + M)^-1. With `gains` and `k0` carrying a leading axis (a
    batch of gain sets, as a sweep has, and `win.settle_s` one settle time per set), one
    (n, 3, 3) at once. Computed in NumPy (`drift_response`): host code, no compilation."""
    k0 = np.asarray(win.k0, dtype=np.int64)
    g = host_f64(gains)
    lat, alt = float(site.lat_rad), float(site.alt_m)
    r = drift_response(lat, alt, g, float(win.dt), k0, int(win.n_ctrl))
    return np.swapaxes(r, -1, -2)


def window_correction(gains, c_ref, site: Site, win: Window) -> np.ndarray:
    """T = C_bn (I + M)^-1 C_nb: the linear map from the plain window mean of the body-axis
    read-out to the corrected one (`window_transient`; batched like it) [3 x 3 or n x 3 x 3]."""
    c = np.asarray(c_ref)
    return c.T @ np.linalg.inv(window_transient(gains, site, win)) @ c


def drift_response(lat, alt, gains, dt, k0, n_ctrl):
    """Window mean of omega_c_n for unit drifts from rest (3 cases, 3): its transpose is
    the I + M of `window_transient`. NumPy arguments (gains and k0 may hold a batch of sets:
    (..., 3, 3)) compute it in NumPy, JAX ones in JAX (`analytic.window_mean_response`)."""
    xp = array_module(lat, alt, dt, k0, n_ctrl, *jax.tree.leaves(gains))
    u = xp.concatenate([xp.eye(3), xp.zeros((3, 3))], axis=1)
    x0 = xp.zeros((3, 5))
    return analytic.window_mean_response(lat, alt, gains, dt, x0, u, k0=k0, n_ctrl=n_ctrl)


def corrected_window(mean_b, std_parts_b, gains, c_ref, site: Site, win: Window, *, correct=True):
    """The window read-out corrected for the loops' transient: b = C_bn (I + M)^-1 C_nb
    mean_b (`window_transient`), and its 1-sigma per body axis [rad/s]: the parts of the
    window mean's noise (rows of `std_parts_b`, each (3,) body axes, independent) passed
    through the same linear map. correct False: the paper's plain average, unchanged.

    **Returns:** (b (3,), std (3,))."""
    c = np.asarray(c_ref)
    var_b = np.sum(np.asarray(std_parts_b) ** 2, axis=0)
    if not correct:
        return np.asarray(mean_b), np.sqrt(var_b)
    t = window_correction(gains, c, site, win)
    return t @ np.asarray(mean_b), np.sqrt(np.clip(np.diag(t @ np.diag(var_b) @ t.T), 0, None))


# --- the state-space model of the whole stationary record ---------------------------------
# (`model.statespace`): fitted to a record by maximum likelihood, its posterior of the drifts
# over leveling + control: the optimal read-out (`optimal_readout`). On a rocking base (the
# RLG log) a short record fixes the drifts' estimate better than the horizontal gyro density
# its 1-sigma follows (docs/modules.md, `binscal_jax.model.statespace`).

STATESPACE_MODEL = (
    "statespace: loops + drifts + accel errors + GM tilt, yaw, vibration + rocking "
    "oscillators + white noises"
)
STATESPACE_SIGMA = (
    "the posterior of the drifts under the state-space model fitted to the whole record"
)
# The optimal read-out measures the model at every sample (block means of a short record
# hardly tell the gyros' white noise from a random-walk base tilt, which the velocity
# channels tell apart per sample: benchmarks/RESULTS.md), with the gyro densities tied as
# `statespace.AXES_XY_ARW` (the horizontal pair one, the vertical its own).
MODEL_TIE = statespace.AXES_XY_ARW


class RecordModel(NamedTuple):
    """The state-space model fitted to one stationary record (`fit_record_model`).

    - params: `statespace.Params` at the likelihood's maximum
    - eps_n, cov_n: the drifts' posterior mean [rad/s] and covariance [(rad/s)^2] over the
      whole record (navigation frame)
    - adequacy: `statespace.adequacy` of the fitted model's innovations
    - wander: the stated bias-wander prior (`statespace.Wander`) or None
    - record_s: the length of the record the model was fitted on [s]
    - steps: the optimiser's steps; stride, average: the model measured every stride-th
      sample, or by the mean of each block of stride samples (`statespace.run_filter`)
    - gradient_max: the largest |d log L / d u| over the fitted coordinates u (log
      parameters, `statespace.fit`) at the kept result. BFGS stops where a step changes u
      and log L little (absolute: 0.01 in each, `statespace._fit_jit`), not where the
      gradient vanishes: a value g says a relative change delta of one parameter would
      still gain about g delta log-likelihood units. Below `statespace.GRAD_TOL` the result
      is a certified stationary point; a value in the thousands marks a fit that stopped
      short of its maximum, whose 1-sigma may be far off (benchmarks/RESULTS.md)
    """

    params: statespace.Params
    eps_n: np.ndarray
    cov_n: np.ndarray
    adequacy: dict
    wander: statespace.Wander | None
    record_s: float
    steps: int
    stride: int = 1
    average: bool = False
    gradient_max: float = float("nan")


def start_params(dtheta, dv, dt) -> tuple[statespace.Params, statespace.Params]:
    """The likelihood fit's two starting points, from each sensor's Allan fit (`fit_noise`:
    white density and quantization): a quiet base (the gyros' white density is the Allan
    one, no base motion) and a moving one (what the gyros' Allan fit holds is the base's
    tilt and yaw, sensed alike by the accelerometers; the gyros' own noise 1/30 of it). The
    fit keeps the start whose maximum is the more likely (`fit_record_model`)."""
    n = dtheta.shape[0]
    tau_max = max(n * dt / 8.0, dt)
    n_g, q_g = fit_noise(np.asarray(dtheta) / dt, dt, tau_max)
    n_a, q_a = fit_noise(np.asarray(dv) / dt, dt, tau_max)
    f = lambda x, lo=0.0: jnp.asarray(max(float(x), lo))
    quiet = statespace.Params(
        jnp.asarray(np.maximum(n_g, 1e-9)),
        f(np.mean(n_a), 1e-6),
        f(np.max(q_a), 1e-6),
        f(np.max(q_g), 1e-8),
        f(1e-8),
        f(1e-3),
        f(1e-8),
        f(1e-3),
        f(1e-8),
        f(1.0),
    )
    moving = quiet._replace(
        n_g=jnp.asarray(np.maximum(n_g / 1000.0, 1e-9)),
        sigma_v=f(np.max(q_a), 1e-4),
        sqrt_q_tilt=f(np.max(n_g[:2]), 1e-8),
        tilt_rate=f(1.0),
        sqrt_q_yaw=f(n_g[2], 1e-8),
        yaw_rate=f(1.0),
        sqrt_q_vib=f(np.max(n_a), 1e-6),
        vib_rate=f(1.0),
    )
    return quiet, moving


def rocking_start(moving: statespace.Params) -> statespace.Params:
    """The fit's third start: the moving one with the base rocking (10 urad at 1 Hz, damping
    0.2, every axis). The rocking's figures have no gradient at their floor (a noise the
    model does not hold does not move the likelihood), so only a start that rocks can find
    a resonance; the other starts keep theirs at the floor and find what they found
    without it."""
    f = lambda x: jnp.asarray(float(x))
    return moving._replace(sigma_rock=f(1e-5), rock_freq=f(2.0 * np.pi), rock_damping=f(0.2))


MOVING_ARW_FACTORS = (1.0, 10.0, 100.0)


def fit_starts(dtheta, dv, dt, *, certify=False) -> dict[str, statespace.Params]:
    """The starts of `fit_record_model`'s fit, by name, in its order: the quiet one, the
    moving one (with `certify`, with its gyro density 1, 10 and 100 times its own, 1/1000,
    1/100 and 1/10 of the Allan figure: the density is the parameter a short record fixes
    least, and the likelihood has separate maxima along it) and the rocking one."""
    quiet, moving = start_params(dtheta, dv, dt)
    factors = MOVING_ARW_FACTORS if certify else (1.0,)
    moving = {f"moving x{k:g}": moving._replace(n_g=moving.n_g * k) for k in factors}
    return {"quiet": quiet, **moving, "rocking": rocking_start(moving["moving x1"])}


def fit_record_model(
    dtheta,
    dv,
    dt,
    state0,
    c_ref,
    gains,
    lat,
    alt,
    *,
    wander=None,
    what="record",
    t0_s=0.0,
    stride=1,
    average=False,
    tie=MODEL_TIE,
    certify=False,
    progress=None,
) -> RecordModel:
    """Fit the state-space model (`model.statespace`) to a stationary record by maximum
    likelihood and return the drifts' posterior over the whole of it.

    The record (leveling + control) is run through the controlled loops from its first
    sample, from the levelled state `state0` (`control_run_states`; the feedback is a known
    input of the model, so the estimate does not depend on the gains), and the computed
    velocity and attitude are the measurements. The likelihood is fitted by BFGS from three
    fixed starts (`fit_starts`: quiet, moving, rocking) and the most likely converged
    maximum is kept (of equal ones the earliest start's): one answer for one record,
    whatever the caller. With `certify`, from five starts (the moving one with its gyro
    density scaled by `MOVING_ARW_FACTORS` too), each BFGS result that fails the gradient
    test then taken on by trust-region Newton steps to a certified local maximum
    (`statespace.fit`): ~10x the time, for the studies of the likelihood's maxima.

    **Arguments:** dtheta, dv (n, 3) [rad, m/s]; dt [s]; state0, c_ref from
    `align.align_reference`; gains; lat [rad]; alt [m]; wander: `statespace.Wander` or None;
    what: the record's name; t0_s: the record's first sample's time in the log [s] (for
    the message of a fit that does not converge); stride, average: the model measured
    every stride-th sample or by block means (`statespace.run_filter`); tie: the fitted
    parameters (`statespace.fit`; default `MODEL_TIE`, the read-out's); certify: the
    certified fit above; progress: a tqdm bar over the starts (default: when stderr is a
    terminal).

    **Returns:** `RecordModel`. Raises `InputError` naming the stretch of log when the
    likelihood fit does not converge.
    """
    progress = sys.stderr.isatty() if progress is None else progress
    _, v_en, phi_n, _ = control_run_states(state0, dtheta, dv, dt, gains, c_ref)
    y = jnp.concatenate([v_en, phi_n], axis=1)[:-1]
    starts = fit_starts(dtheta, dv, dt, certify=certify).values()
    steps = statespace.NEWTON_STEPS if certify else 0
    kw = dict(stride=stride, average=average, tie=tie, max_steps=steps)
    from tqdm.auto import tqdm

    # seconds a start at every sample: a bar where someone watches (stderr a terminal)
    bar = tqdm(starts, desc=f"{what}: noise-model fit", unit="start", disable=not progress)
    fits = [statespace.fit(y, p0, lat, alt, gains, dt, c_ref, wander=wander, **kw) for p0 in bar]
    fits = [r for r in fits if r.converged and np.isfinite(float(r.out.loglik))] or fits[:1]
    res = max(fits, key=lambda r: float(r.out.loglik))
    n = y.shape[0]
    if not res.converged or not np.isfinite(float(res.out.loglik)):
        raise InputError(
            f"{what}: the maximum-likelihood fit of the noise model over {t0_s:g} s to "
            f"{t0_s + n * dt:g} s of the log did not converge ({res.steps} steps); the "
            "stretch may not be a stationary bench: pick another with --start-s"
        )
    return RecordModel(
        res.params,
        np.asarray(res.out.eps_n),
        np.asarray(res.out.cov_n),
        statespace.adequacy(res.out.nis),
        wander,
        n * dt,
        res.steps,
        int(stride),
        bool(average),
        float(np.max(np.abs(np.asarray(res.gradient)))),
    )


def record_model(
    dtheta,
    dv,
    dt,
    *,
    llh,
    heading_ref_rad,
    align_s,
    record_s,
    what="record",
    bias_instability=0.0,
    corr_time_s=0.0,
    t0_s=0.0,
    progress=None,
) -> tuple[RecordModel, np.ndarray]:
    """The optimal read-out's model of the first `record_s` seconds of a bench record
    (leveling `align_s` first), checked as `calibrate_control` checks its record (a bench,
    stationary), levelled (`align.align_reference`) and fitted (`fit_record_model`, the
    stated wander prior): what `binscal tune --from-log` predicts the optimal read-out of a
    record of any length with (`tune.optimal_split`). Raises `InputError` like
    `calibrate_control`.

    **Returns:** (`RecordModel`, the levelled bench attitude C_nb (3, 3))."""
    check_wander(bias_instability, corr_time_s, what)
    control_s = float(record_s) - float(align_s)
    rec = check_bench(dtheta, dv, dt, llh=llh, heading_rad=heading_ref_rad, align_s=align_s,
                      control_s=control_s, what=what)  # fmt: skip
    dtheta, dv, dt, llh, site, n_align, n_ctrl = rec
    seg = slice(0, n_align + n_ctrl)
    check_stationary(dtheta[seg], dv[seg], dt, site.lat_rad, site.alt_m, what)
    state0, c_ref = align.align_reference(dv[:n_align], heading_ref_rad, llh)
    prior = wander_prior(bias_instability, corr_time_s)
    m = fit_record_model(
        dtheta[seg], dv[seg], dt, state0, c_ref, paper_gains(), site.lat_rad, site.alt_m,
        wander=prior, what=what, t0_s=t0_s, progress=progress,
    )  # fmt: skip
    return m, np.asarray(c_ref)


def _finite_or_none(x: float):
    """x as a JSON number, None (null) where it is not finite."""
    return float(x) if np.isfinite(x) else None


def model_summary(m: RecordModel) -> dict:
    """The fitted model as passport fields (display units: deg/sqrt(h), m/s/sqrt(h),
    mm/s, arcsec, urad/sqrt(s), deg/h, s) and its adequacy figures."""
    p = m.params.axes()
    v = lambda x, s=1.0: [float(e) * s for e in np.atleast_1d(np.asarray(x))]  # noqa: E731
    out = {
        "model": STATESPACE_MODEL,
        "record_s": round(m.record_s, 6),
        "gyro_arw_deg_sqrt_h": v(p.n_g, 1.0 / units.DEG_PER_SQRT_H),
        "accel_vrw_m_s_sqrt_h": float(p.n_a) / units.M_S_PER_SQRT_H,
        "velocity_noise_mm_s": v(p.sigma_v, 1e3),
        "attitude_noise_arcsec": v(p.sigma_phi, 1.0 / units.ARCSEC),
        "tilt_urad_sqrt_s": v(p.sqrt_q_tilt, 1e6),
        "tilt_corr_time_s": v(1.0 / p.tilt_rate),
        "yaw_urad_sqrt_s": 1e6 * float(p.sqrt_q_yaw),
        "yaw_corr_time_s": 1.0 / float(p.yaw_rate),
        "vibration_mm_s_sqrt_s": v(p.sqrt_q_vib, 1e3),
        "vibration_corr_time_s": v(1.0 / p.vib_rate),
        "measurement_noise_lower": v(p.meas_lower),
        "rocking_urad": v(p.sigma_rock, 1e6),
        "rocking_hz": v(p.rock_freq, 0.5 / np.pi),
        "rocking_damping": v(p.rock_damping),
        "measurement_stride": m.stride,
        "measurement_block_mean": m.average,
        "fit_steps": m.steps,
        # how far from a stationary point the fit stopped (`RecordModel.gradient_max`)
        "fit_gradient_max": _finite_or_none(m.gradient_max),
    }
    if m.wander is not None:
        out["bias_instability_deg_h"] = _wander_deg_h(m.wander.sigma)
        out["corr_time_s"] = m.wander.tau
    return out | m.adequacy


def bench_navigation(state0, dtheta, dv, dt, heading_ref_rad):
    """Free-inertial run of a bench record (vertical held): the passport check of the paper.

    **Returns:** horizontal velocity errors (n + 1, 2) [m/s] and heading errors (n + 1,)
    [rad, wrapped to (-pi, pi]] against the bench at rest (NumPy arrays).
    """
    out = sins.run(state0, dtheta, dv, dt, vertical="hold")
    heading = jax.vmap(rotations.euler_from_quat)(out.states.q_nb)[:, 2]
    err = np.angle(np.exp(1j * (np.asarray(heading) - float(heading_ref_rad))))
    return np.asarray(out.states.v_n[:, :2]), err


def _wander_figures(bias_instability) -> np.ndarray | None:
    """The stated bias instability as an array: () for one figure, (3,) for three (E, N,
    U); None for anything else (`check_wander` refuses it)."""
    if is_real(bias_instability):
        return np.asarray(float(bias_instability))
    try:
        v = [float(x) for x in bias_instability if is_real(x)]
    except TypeError:
        return None
    return np.asarray(v) if len(v) == 3 == len(bias_instability) else None


def _wander_deg_h(bias_instability):
    """A stated bias instability [rad/s] as passport figures [deg/h]: one number, or a list
    of three (E, N, U)."""
    x = _wander_figures(bias_instability) / units.DEG_PER_H
    return float(x) if x.ndim == 0 else x.tolist()


def check_wander(bias_instability, corr_time_s, what):
    """Refuse a bad wander prior (`InputError` naming the flag): not one figure or three
    (E, N, U), negative, NaN or infinite values, or one of the two without the other (a
    correlation time of 0). `what` names the record ("" where the command is the context)."""
    what = f"{what}: " if what else ""
    figures = _wander_figures(bias_instability)
    if figures is None:
        raise InputError(
            f"{what}--bias-instability-deg-h takes one figure (every axis) or three (E, N, "
            f"U), got {bias_instability!r}"
        )
    flags = ((figures, bias_instability, "--bias-instability-deg-h"),
             (corr_time_s, corr_time_s, "--corr-time-s"))  # fmt: skip
    for v, given, flag in flags:
        number = isinstance(v, np.ndarray) or is_real(v)
        if not (number and np.all(np.isfinite(v) & (np.asarray(v) >= 0.0))):
            raise InputError(f"{what}{flag} must be finite and >= 0, got {given!r}")
    if bool(np.any(figures > 0.0)) != (corr_time_s > 0.0):
        raise InputError(
            f"{what}--bias-instability-deg-h and --corr-time-s go together (a wander needs "
            "a correlation time > 0); give both or neither"
        )


def wander_prior(bias_instability, corr_time_s) -> statespace.Wander | None:
    """The `statespace.Wander` of a checked prior (`check_wander`), None where none is
    stated: one figure for every axis, or three (E, N, U)."""
    figures = _wander_figures(bias_instability)
    if not np.any(figures > 0.0):
        return None
    sigma = float(figures) if figures.ndim == 0 else tuple(float(x) for x in figures)
    return statespace.Wander(sigma, float(corr_time_s))


def wander_window_std(bias_instability, corr_time_s, gains, c_nb, site: Site, win: Window):
    """Per body axis [rad/s] (3,): the std of the window mean of the stated wander against
    the constant bias, through the sampled loop (`analytic.readout_covariance`'s wander:
    the model `tune.window_split` predicts with). Three figures are E, N, U, one is every
    axis; the bench attitude c_nb carries them into the body axes."""
    figures = _wander_figures(bias_instability)
    if not np.any(figures > 0.0):
        return np.zeros(3)
    cov = analytic.readout_covariance(
        gains, site.lat_rad, 0.0, 0.0, settle_s=win.settle_s, control_s=win.control_s,
        dt=win.dt, alt=site.alt_m, c_nb=np.asarray(c_nb), position=False,
        wander_sigma=np.broadcast_to(figures, (3,)), wander_tau_s=float(corr_time_s),
    )  # fmt: skip
    return np.sqrt(np.clip(np.diag(np.asarray(cov)), 0.0, None))


WINDOW_SIGMA = "the long-run variance of the read-out series less the loops' drift response"


def _readout_fit(noise, boundary, t: float, length: float, tau_min: float) -> dict:
    """The window 1-sigma's model as passport figures: the read-out series' fitted Allan
    variance N^2/tau + 3 Q^2/tau^2 (`readout_std` over `length` seconds of series from
    `tau_min`, for a T-mean of `t` seconds), per body axis, recovered from its parts
    N/sqrt(T) and sqrt(2) Q/T (deg/sqrt(h), arcsec), and the series and taus it was fitted
    on [s]."""
    v = lambda x, s: [float(e * s) for e in np.asarray(x)]  # noqa: E731
    return {
        "readout_white_deg_sqrt_h": v(noise, np.sqrt(t) / units.DEG_PER_SQRT_H),
        "readout_bounded_arcsec": v(boundary, t / np.sqrt(2.0) / units.ARCSEC),
        "readout_series_s": float(length),
        "readout_tau_s": [float(tau_min), float(_readout_tau_max(length, t, tau_min))],
    }


def _model_info(corrected, bias_instability, corr_time_s, wander_std, fit: dict) -> dict:
    """Which error model gave the window read-out's 1-sigma (the passport's `noise_model`):
    `WINDOW_SIGMA` with its fitted figures (`_readout_fit`), whether the window was
    corrected by (I + M)^-1, and the stated wander prior with its part of the 1-sigma
    [deg/h]."""
    out = {"sigma_from": WINDOW_SIGMA, "transient_correction": bool(corrected)} | fit
    if np.any(_wander_figures(bias_instability) > 0.0):
        out["bias_instability_deg_h"] = _wander_deg_h(bias_instability)
        out["corr_time_s"] = float(corr_time_s)
        out["wander_std_deg_h"] = [float(x) / units.DEG_PER_H for x in wander_std]
    return out


def calibrate_control(
    dtheta,
    dv,
    dt: float,
    *,
    llh,
    heading_ref_rad: float,
    align_s: float = 300.0,
    control_s: float = 60.0,
    settle_s: float | None = None,
    gains: Gains | None = None,
    what: str = "record",
    readout: str = "window",
    bias_instability: float | tuple[float, float, float] = 0.0,
    corr_time_s: float = 0.0,
    correct_transient: bool = True,
) -> ControlResult:
    """Estimate gyro biases by the control-rate method (module docstring).

    **Arguments:**
    - dtheta, dv: (n, 3) float64 RFU increments of a stationary bench record [rad], [m/s]
    - dt: sampling interval [s]
    - llh: bench position (lat, lon [rad], h [m]); heading_ref_rad: bench heading [rad]
    - align_s, control_s: leveling and control windows [s], consecutive from the start
    - settle_s: start of the averaging inside the control window [s]; default
      `default_settle_s(gains, lat, alt, dt=dt)` (20 s for the paper's gains)
    - gains: `control.Gains`; default the paper's K1 = 0.5, K2 = 0.0127, K3 = 1.0
    - what: how to name the record in error messages (a file name)
    - readout: "window" (the paper's average over [settle_s, control_s], corrected for the
      loops' transient, `corrected_window`) or "optimal" (the Kalman read-out over the
      whole control run, `optimal_readout`; settle_s unused)
    - bias_instability [rad/s], corr_time_s [s]: a stated first-order Gauss-Markov prior of
      gyro bias wander (0, 0: none), one figure for every axis or three (E, N, U: a slow
      yaw creep of the base is a wander of U alone): the 1-sigma then holds the wander's
      window mean through the loops (`wander_window_std`), against the constant bias
    - correct_transient: False gives the paper's plain window average

    **Returns:** `ControlResult`. Raises `io.InputError` for windows that do not fit the
    record or a record that is not a stationary bench.
    """
    gains = paper_gains() if gains is None else gains
    if readout not in READOUTS:
        raise InputError(f"{what}: unknown read-out {readout!r}; use --readout window or optimal")
    check_wander(bias_instability, corr_time_s, what)
    rec = check_bench(dtheta, dv, dt, llh=llh, heading_rad=heading_ref_rad, align_s=align_s,
                      control_s=control_s, what=what)  # fmt: skip
    dtheta, dv, dt, llh, site, n_align, n_ctrl = rec
    lat, alt = site
    if settle_s is not None and not (is_real(settle_s) and np.isfinite(settle_s)):
        raise InputError(f"{what}: settle_s must be a number of seconds, got {settle_s!r}")
    check_sampled_stability(gains, lat, alt, dt, what)
    settle = float(settle_s) if settle_s is not None else default_settle_s(gains, lat, alt, dt=dt)
    if readout == "optimal":
        settle = 0.0  # the optimal read-out uses the whole run
    if settle_s is None and settle >= control_s:
        raise InputError(
            f"{what}: the loops of gains K1={float(gains.k1):g}, K2={float(gains.k2):g}, "
            f"K3={float(gains.k3):g} sampled every {dt:g} s settle in {settle:.4g} s (five "
            f"time constants), longer than the {control_s:g} s control window; lengthen "
            "--control-s, raise the gains, or give --settle-s"
        )
    if not 0.0 <= settle < control_s:
        raise InputError(
            f"{what}: settle time {settle:g} s must lie in [0, the {control_s:g} s control "
            "window); lengthen --control-s or shorten --settle-s"
        )
    n_avg = n_ctrl - Window(dt, float(align_s), float(control_s), settle).k0
    if n_avg < MIN_AVERAGING_SAMPLES:
        raise InputError(
            f"{what}: at the log's sample interval of {dt:g} s ({1 / dt:.3g} Hz), the "
            f"{control_s:g} s control window after the {settle:g} s settle time holds "
            f"{n_avg} sample(s) to average, fewer than {MIN_AVERAGING_SAMPLES}; lengthen "
            f"--control-s to at least {settle + MIN_AVERAGING_SAMPLES * dt:g} s"
            + (" or shorten --settle-s" if settle_s is not None else "")
        )
    seg = slice(0, n_align + n_ctrl)
    check_stationary(dtheta[seg], dv[seg], dt, lat, alt, what)
    state0, c_ref = align.align_reference(dv[:n_align], heading_ref_rad, llh)
    ctrl = slice(n_align, n_align + n_ctrl)
    win = Window(dt, float(align_s), float(control_s), settle)
    if readout == "optimal":
        wander = (bias_instability, corr_time_s)
        return optimal_readout(
            state0, dtheta, dv, gains, c_ref, site=site, win=win, what=what, wander=wander
        )
    series, _ = control_run(state0, dtheta[ctrl], dv[ctrl], dt, gains, c_ref)
    t = dt * jnp.arange(n_ctrl, dtype=jnp.float64)
    bias = window_mean(series, win.k0)

    noise, boundary, fit = _control_readout_std(
        state0, dtheta[seg], dv[seg], gains, c_ref, site=site, win=win, what=what
    )
    start = start_std(dtheta[seg], dv[seg], gains, c_ref, site, win)
    wander_std = wander_window_std(bias_instability, corr_time_s, gains, c_ref, site, win)
    parts = [noise, boundary, start, wander_std]
    bias, std = corrected_window(bias, parts, gains, c_ref, site, win, correct=correct_transient)
    if not (np.all(np.isfinite(np.asarray(bias))) and np.all(np.isfinite(std))):
        raise InputError(  # the checks above should make this unreachable
            f"{what}: the estimate is not finite; check the windows and the gains against "
            "the log's sampling rate"
        )
    return ControlResult(
        bias_rad_s=jnp.asarray(bias),
        std_rad_s=jnp.asarray(std),
        t_s=t,
        readout_rad_s=series,
        settle_s=settle,
        control_s=float(control_s),
        align_s=float(align_s),
        noise_std_rad_s=jnp.asarray(noise),
        boundary_std_rad_s=jnp.asarray(boundary),
        gains=gains,
        readout="window" if correct_transient else "window-plain",
        start_std_rad_s=jnp.asarray(start),
        model=_model_info(
            correct_transient,
            bias_instability,
            corr_time_s,
            wander_std,
            fit,
        ),  # fmt: skip
    )


# --- read-outs -----------------------------------------------------------------------------
# `window` is the paper's average over [settle_s, control_s] (above). `optimal` is the
# posterior of the drifts under the state-space model of the whole record, leveling +
# control (`model.statespace`), fitted to the record by maximum likelihood
# (`fit_record_model`, `optimal_readout`): its limit is ARW / sqrt(T_leveling + T_control).
# The feedback is a known function of the measurements, so the information on eps, and this
# read-out's accuracy, do not depend on the gains K1-K3 (only the window's does).
#
READOUTS = ("window", "optimal")


@eqx.filter_jit
def control_run_states(state0, dtheta, dv, dt, gains, c_nb_ref):
    """The control run of `control_run`, also returning what the optimal read-out measures:
    horizontal velocity (n + 1, 2) [m/s], the attitude error against the reference in the
    navigation frame (n + 1, 3) [rad], and omega_c_n (n, 3) [rad/s]."""
    out = control.run(state0, dtheta, dv, dt, gains, c_nb_ref)
    c_all = jax.vmap(rotations.dcm_from_quat)(out.states.q_nb)
    readout = body_readout(c_all[:-1], out.omega_c_n)
    phi_n = jax.vmap(rotations.small_angle_error, in_axes=(0, None))(c_all, c_nb_ref)
    phi_u = jax.vmap(azimuth_error, in_axes=(0, None))(c_all, c_nb_ref)
    phi_n = phi_n.at[:, 2].set(phi_u)
    return readout, out.states.v_n[:, :2], phi_n, out.omega_c_n


def optimal_readout(
    state0, dtheta, dv, gains, c_ref, *, site: Site, win: Window, what="record", wander=(0.0, 0.0)
):
    """The `optimal` read-out of `calibrate_control`: the drifts' posterior mean and
    1-sigma under the state-space model of the whole stationary record (leveling + control,
    `model.statespace`), fitted to the record itself by maximum likelihood
    (`fit_record_model`). The gyros sit still during leveling too, so the estimate uses
    every second of the record: its limit is ARW / sqrt(T_leveling + T_control), not
    ARW / sqrt(T_control). The model holds the base's tilt, yaw and vibration, the
    quantization (as measurement noise), and a stated bias wander (`wander`); its fitted
    parameters and the adequacy of its innovations go into `ControlResult.model`.

    **Arguments:** state0, c_ref: the levelled state and reference attitude
    (`align.align_reference`); dtheta, dv: the record (n, 3) [rad, m/s], leveling first;
    gains (the loops run from the first sample; the estimate does not depend on them);
    site; win: the windows (`Window`; its settle time unused); what: the record's name;
    wander: the stated wander prior (bias instability [rad/s], correlation time [s]).

    **Returns:** `ControlResult` (settle_s 0; readout_rad_s the read-out series over the
    control window of the loops run from the record's first sample).
    """
    lat, alt = site
    dt = win.dt
    n_align, n_ctrl = win.n_align, win.n_ctrl
    seg = slice(0, n_align + n_ctrl)
    prior = wander_prior(*wander)
    m = fit_record_model(
        dtheta[seg], dv[seg], dt, state0, c_ref, gains, lat, alt, wander=prior, what=what,
    )  # fmt: skip
    series, _, _, _ = control_run_states(state0, dtheta[seg], dv[seg], dt, gains, c_ref)
    c = np.asarray(c_ref)
    bias = c.T @ m.eps_n
    std = np.sqrt(np.clip(np.diag(c.T @ m.cov_n @ c), 0.0, None))
    info = {"sigma_from": STATESPACE_SIGMA, "transient_correction": False}
    return ControlResult(
        bias_rad_s=jnp.asarray(bias),
        std_rad_s=jnp.asarray(std),
        t_s=dt * jnp.arange(n_ctrl, dtype=jnp.float64),
        readout_rad_s=series[n_align:],
        settle_s=0.0,
        control_s=float(win.control_s),
        align_s=float(win.align_s),
        noise_std_rad_s=jnp.asarray(std),
        boundary_std_rad_s=jnp.zeros(3),
        gains=gains,
        readout="optimal",
        model=info | model_summary(m),
    )

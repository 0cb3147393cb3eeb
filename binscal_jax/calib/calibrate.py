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

from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .. import units
from .._types import array_module
from ..errors import InputError
from ..model import analytic, statespace
from ..model import window as window_model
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
    - noise_std_rad_s: std_rad_s before the window's transient correction (the optimal
      read-out: std_rad_s); boundary_std_rad_s, start_std_rad_s: zeros (the one model's
      covariance holds every part; kept so that older callers read the same fields)
    - gains: the control gains used
    - readout: "window", "optimal", or "window-plain" (the paper's average, uncorrected)
    - model: which error model gave the 1-sigma, its fitted parameters and the adequacy of
      its innovations (`model_summary`; the passport's `noise_model`)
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
    n = dv.shape[0]
    err = abs(float(np.linalg.norm(dv.sum(axis=0)) / (n * dt)) - float(earth.gravity(lat, alt)))
    llh = jnp.array([lat, 0.0, alt])
    _, c_nb = align.align_reference(jnp.asarray(dv), heading_rad, llh)
    return accel_tilt_floor(c_nb, lat, err, alt), err


def fit_noise(
    rate: np.ndarray, dt: float, tau_max: float, tau_min: float | None = None, ratio: float = 2.0
) -> tuple[np.ndarray, np.ndarray]:
    """White-rate and quantization coefficients (N [rad/s/sqrt(Hz)... i.e. rad/sqrt(s)],
    Q [rad]) per axis from AVAR(tau) = N^2/tau + 3 Q^2/tau^2 at tau = m dt, m from
    round(tau_min/dt) (default 1) growing by `ratio` (at least one sample), up to tau_max
    (at least one point is always used).

    Weighted least squares on the relative misfit (each AVAR point has a relative error of
    roughly sqrt(tau / L)), non-negative (`noise.nonneg_lstsq`, the solver of `binscal
    allan`'s fit: exact, by trying each subset of terms).
    An axis without noise (AVAR exactly 0 at every tau: a simulated perfect gyro, or a
    constant quantized count) has N = Q = 0; zero AVAR points of a noisy axis are raised to
    its smallest positive one (the relative weights need AVAR > 0).
    """
    n = rate.shape[0]
    length = n * dt
    m = max(1, int(round((tau_min or dt) / dt)))
    ms = []
    while (m * dt <= tau_max or not ms) and 2 * m < n:
        ms.append(m)
        m = max(m + 1, int(np.ceil(m * ratio)))
    if not ms:
        raise ValueError(f"{n} samples are too few for an Allan variance")
    taus = np.array([m * dt for m in ms])
    avar = np.stack([allan_variance(rate, dt, m) for m in ms])  # (n_tau, 3)
    w = 1.0 / np.sqrt(taus / length)  # 1 / relative standard error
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
    (L = n dt; `fit_noise` on a ratio-1.25 grid) and return the white part N/sqrt(T) and the
    bounded part sqrt(2) Q/T [unit of the series]; their root sum square is the 1-sigma.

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
    tau_max = max(length / 4.0, min(t_avg, length / 3.0), tau_min)  # reach T: no extrapolation
    n_white, q_bound = fit_noise(series, dt, tau_max, tau_min, ratio=1.25)
    return n_white / np.sqrt(t_avg), np.sqrt(2.0) * q_bound / t_avg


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


def _host_gains(gains) -> control.Gains:
    """The gains as float64 NumPy arrays: the host-side models (`analytic` on NumPy
    arguments) then run without compiling."""
    return jax.tree.map(lambda k: np.asarray(k, dtype=np.float64), gains)


def window_transient(gains, site: Site, win: Window) -> np.ndarray:
    """I + M (3 x 3, navigation axes, rows the window mean, columns the drift): the window
    mean of omega_c_n over samples k0 <= k < n_ctrl of a control run started from rest is
    (I + M) eps for constant drifts eps (`analytic.window_mean_response`): M is the loops'
    transient left in the window, known from the sampled loop and the gains. The window
    read-out is corrected by (I + M)^-1. With `gains` and `k0` carrying a leading axis (a
    batch of gain sets, as a sweep has, and `win.settle_s` one settle time per set), one
    (n, 3, 3) at once. Computed in NumPy (`drift_response`): host code, no compilation."""
    k0 = np.asarray(win.k0, dtype=np.int64)
    g = _host_gains(gains)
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


# --- the state-space model of the whole stationary record ---------------------------------
# (`model.statespace`): fitted to a record by maximum likelihood; both read-outs' estimator.

STATESPACE_MODEL = (
    "statespace: loops + drifts + accel errors + GM tilt, yaw, vibration + white noises"
)
STATESPACE_SIGMA = (
    "the posterior of the drifts under the state-space model fitted to the whole record"
)
WINDOW_SIGMA = "the window mean's covariance under the state-space model fitted to the whole record"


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


MOVING_ARW_FACTORS = (1.0, 10.0, 100.0)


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
    tie=None,
    certify=False,
) -> RecordModel:
    """Fit the state-space model (`model.statespace`) to a stationary record by maximum
    likelihood and return the drifts' posterior over the whole of it.

    The record (leveling + control) is run through the controlled loops from its first
    sample, from the levelled state `state0` (`control_run_states`; the feedback is a known
    input of the model, so the estimate does not depend on the gains), and the computed
    velocity and attitude are the measurements. The likelihood is fitted by BFGS from two
    fixed starts (`start_params`' quiet one and its moving one) and the most likely
    converged maximum is kept (of equal ones the earliest start's): one answer for one
    record, whatever the caller. With `certify`, from four starts (the moving one with its
    gyro density scaled by `MOVING_ARW_FACTORS`), each BFGS result that fails the gradient
    test then taken on by trust-region Newton steps to a certified local maximum
    (`statespace.fit`): ~10x the time, for the studies of the likelihood's maxima.

    **Arguments:** dtheta, dv (n, 3) [rad, m/s]; dt [s]; state0, c_ref from
    `align.align_reference`; gains; lat [rad]; alt [m]; wander: `statespace.Wander` or None;
    what: the record's name; t0_s: the record's first sample's time in the log [s] (for
    the message of a fit that does not converge); stride, average: the model measured
    every stride-th sample or by block means (`statespace.run_filter`); tie: the fitted
    parameters (`statespace.fit`); certify: the certified fit above.

    **Returns:** `RecordModel`. Raises `InputError` naming the stretch of log when the
    likelihood fit does not converge.
    """
    _, v_en, phi_n, _ = control_run_states(state0, dtheta, dv, dt, gains, c_ref)
    y = jnp.concatenate([v_en, phi_n], axis=1)[:-1]
    quiet, moving = start_params(dtheta, dv, dt)
    # the moving start with its gyro density 1, 10 and 100 times its own (1/1000, 1/100
    # and 1/10 of the Allan figure): the density is the parameter a short record fixes
    # least, and the likelihood has separate maxima along it
    factors = MOVING_ARW_FACTORS if certify else (1.0,)
    starts = [quiet] + [moving._replace(n_g=moving.n_g * k) for k in factors]
    steps = statespace.NEWTON_STEPS if certify else 0
    kw = dict(stride=stride, average=average, tie=tie, max_steps=steps)
    fits = [statespace.fit(y, p0, lat, alt, gains, dt, c_ref, wander, **kw) for p0 in starts]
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
    )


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
        "measurement_stride": m.stride,
        "measurement_block_mean": m.average,
        "fit_steps": m.steps,
    }
    if m.wander is not None:
        out["bias_instability_deg_h"] = m.wander.sigma / units.DEG_PER_H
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


def check_wander(bias_instability, corr_time_s, what):
    """Refuse a bad wander prior (`InputError` naming the flag): negative, NaN or infinite
    values, or one of the two without the other (a correlation time of 0)."""
    for v, flag in ((bias_instability, "--bias-instability-deg-h"), (corr_time_s, "--corr-time-s")):
        if not (is_real(v) and np.isfinite(v) and v >= 0.0):
            raise InputError(f"{what}: {flag} must be a finite number >= 0, got {v!r}")
    if (bias_instability > 0.0) != (corr_time_s > 0.0):
        raise InputError(
            f"{what}: --bias-instability-deg-h and --corr-time-s go together (a wander needs "
            "a correlation time > 0); give both or neither"
        )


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
    bias_instability: float = 0.0,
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
      gyro bias wander (0, 0: none): the 1-sigma then holds the wander's mean over the
      read-out's averaging time (`statespace.gm_mean_variance`), against the constant bias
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
    prior = statespace.Wander(bias_instability, corr_time_s) if bias_instability > 0 else None
    m = fit_record_model(
        dtheta[seg], dv[seg], dt, state0, c_ref, gains, lat, alt, wander=prior, what=what
    )
    series, _ = control_run(state0, dtheta[ctrl], dv[ctrl], dt, gains, c_ref)
    cov_n = window_model.window_covariance(
        m.params, lat, alt, gains, dt, c_ref, n_align=n_align, k0=win.k0, n_ctrl=n_ctrl,
        wander=prior,
    )  # fmt: skip
    c = np.asarray(c_ref)
    mean = np.asarray(window_mean(series, win.k0))
    cov_b = c.T @ cov_n @ c
    noise = np.sqrt(np.clip(np.diag(cov_b), 0.0, None))
    if correct_transient:
        t_map = window_correction(gains, c, site, win)
        bias, cov_b = t_map @ mean, t_map @ cov_b @ t_map.T
    else:
        bias = mean
    std = np.sqrt(np.clip(np.diag(cov_b), 0.0, None))
    if not (np.all(np.isfinite(bias)) and np.all(np.isfinite(std))):
        raise InputError(  # the checks above should make this unreachable
            f"{what}: the estimate is not finite; check the windows and the gains against "
            "the log's sampling rate"
        )
    info = {"sigma_from": WINDOW_SIGMA, "transient_correction": bool(correct_transient)}
    return ControlResult(
        bias_rad_s=jnp.asarray(bias),
        std_rad_s=jnp.asarray(std),
        t_s=dt * jnp.arange(n_ctrl, dtype=jnp.float64),
        readout_rad_s=series,
        settle_s=settle,
        control_s=float(control_s),
        align_s=float(align_s),
        noise_std_rad_s=jnp.asarray(noise),
        boundary_std_rad_s=jnp.zeros(3),
        gains=gains,
        readout="window" if correct_transient else "window-plain",
        model=info | model_summary(m),
    )


# --- read-outs -----------------------------------------------------------------------------
# Both read-outs rest on one model, the state-space model of the whole stationary record
# (`model.statespace`) fitted to the record by maximum likelihood (`fit_record_model`):
# `window` is the paper's average over [settle_s, control_s] corrected for the loops' known
# transient, its 1-sigma the window mean's covariance under the fitted model
# (`model.window`); `optimal` is the model's posterior of the drifts over leveling + control
# (`optimal_readout`). docs/method.md derives both.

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
    prior = statespace.Wander(*wander) if wander[0] > 0.0 else None
    m = fit_record_model(
        dtheta[seg], dv[seg], dt, state0, c_ref, gains, lat, alt, wander=prior, what=what
    )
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

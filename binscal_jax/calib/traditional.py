"""The traditional calibration: a free-inertial run on the bench, fitted (eqs. (3)-(8) of [1]).

The INS stands still on a bench, is levelled from its accelerometers over the first
`align_s` seconds (`align.align`, heading from the bench reference) and then navigates free
inertially (`sins.run(..., vertical="hold")`). On a bench the true velocity is zero and the
true attitude is the reference, so the computed horizontal velocity and heading error *are*
the error response of the SINS to its constant gyro drifts eps = C_nb b (eq. (3)). Fitting
that response gives the drifts in ENU, and the body biases follow with the full DCM,
b = C_bn eps (eqs. (5)-(6); the small-angle forms (7)-(8) are not needed).

Two fits of the same data: **linear** (the paper's: least squares of the linearised error
equations, integrated exactly) and **nonlinear** (the mechanization itself, the default).

References: [1] the paper (docs/method.md), eqs. (2)-(8); Titterton & Weston,
*Strapdown Inertial Navigation Technology* (2004), ch. 12 (error equations, Schuler
responses); Savage, *Strapdown Analytics* (2000) (error equations).

The rest of this module's notes (derivation, choices): docs/modules.md, section
`binscal_jax.calib.traditional`.
"""

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ..errors import InputError
from ..model import analytic
from ..nav import earth, sins
from ..nav.align import align
from ..nav.frames import MAX_LATITUDE_DEG
from ..nav.imu import allan_variance
from ..nav.rotations import dcm_from_quat, quat_from_rotvec, quat_multiply, small_angle_error

# The free-inertial part of the record must cover at least this fraction of a Schuler
# period. The method reads the drifts off the Schuler-shaped response: in velocity they show
# as R eps (1 - cos nu t), the tilt/accelerometer nuisance as (da/nu) sin nu t. Over a short
# record these are t^2 and t, correlated at 0.97, and the drift estimate rests on the
# curvature of a few minutes of data, where any slow unmodelled error (bias instability, a
# warming accelerometer, a settling bench) that grows like t^2 goes straight into it; at
# half a period the correlation is 0.74, at 0.84 period (the paper's 4250 s) 0.02. With
# white noise only, shorter records do work (the sigma grows simply as N/sqrt(T),
# tests/test_traditional.py); `min_free_s` lowers the bar for such data.
MIN_SCHULER_FRACTION = 0.5

_ALLAN_TAU_S = 10.0  # cluster time of the white-noise (ARW) estimate, see `angle_random_walk`
_B_UNIT = math.pi / 180.0 / 3600.0  # the fit works in deg/h for the bias ...
_TILT_UNIT = 1e-4  # ... and in 0.1 mrad for the tilt, so the unknowns are O(1-10)


class TraditionalResult(eqx.Module):
    """Result of `calibrate_traditional`; SI units, body axes (RFU) of the record.

    **Fields:**
    - bias_rad_s: gyro bias estimate [rad/s], from the fit that was asked for
    - std_rad_s: its 1-sigma from the record's own white gyro noise [rad/s] (see the module
      docstring for what it includes)
    - bias_linear_rad_s, std_linear_rad_s: the linearised fit and its noise 1-sigma [rad/s]
      (the 1-sigma does not cover the linearisation bias)
    - eps_n_rad_s: the drifts in ENU, C_nb b, of the chosen fit [rad/s]
    - eps_n_linear_rad_s: the drifts fitted by the linear model [rad/s]
    - tilt_rad: the fitted nuisance initial tilt (Phi_E0, Phi_N0) of the chosen fit [rad]
    - window_s: (start, end) of the free-inertial part used, from the record's start [s]
    - residual_rms: RMS of the fit residuals (dV_E [m/s], dV_N [m/s], Phi_U [rad])
    - residual_rms_linear: the same for the linear fit
    - t_s: times of the fitted samples, from the record's start [s] (k,)
    - outputs: the uncorrected free-inertial errors (dV_E, dV_N [m/s], Phi_U [rad]) at t_s
      (the paper's Fig. 4), (k, 3)
    - model_linear: the linear model's fit to `outputs`, (k, 3)
    - residuals: what the chosen fit leaves, same units, (k, 3): for the nonlinear fit the
      errors of the corrected run, for the linear one outputs - model_linear
    - arw_rad_sqrt_s: white gyro noise measured from the record, per axis [rad/sqrt(s)]
    - c_nb: attitude used in b = C_bn eps (levelled roll, pitch; reference heading)
    - fit: "nonlinear" or "linear"
    - n_steps: Jacobians of the Levenberg-Marquardt iterations plus full-rate chord steps
      of the nonlinear fit (0 for the linear one)
    """

    bias_rad_s: Float[Array, "3"]
    std_rad_s: Float[Array, "3"]
    bias_linear_rad_s: Float[Array, "3"]
    std_linear_rad_s: Float[Array, "3"]
    eps_n_rad_s: Float[Array, "3"]
    eps_n_linear_rad_s: Float[Array, "3"]
    tilt_rad: Float[Array, "2"]
    window_s: tuple[float, float] = eqx.field(static=True)
    residual_rms: Float[Array, "3"]
    residual_rms_linear: Float[Array, "3"]
    t_s: Float[Array, " k"]
    outputs: Float[Array, "k 3"]
    model_linear: Float[Array, "k 3"]
    residuals: Float[Array, "k 3"]
    arw_rad_sqrt_s: Float[Array, "3"]
    c_nb: Float[Array, "3 3"]
    fit: str = eqx.field(static=True)
    n_steps: int = eqx.field(static=True)


def error_matrix(lat, alt) -> Float[Array, "6 6"]:
    """Linearised stationary error dynamics F (x' = F x + inputs) of the ENU mechanization:
    `analytic.error_model` without its decoupled longitude state.

    State x = (dV_E, dV_N [m/s], Phi_E, Phi_N, Phi_U [rad], dLat [rad]), equations in the
    module docstring (checked against the nonlinear `sins.run` in the tests).

    **Arguments:**
    - lat: latitude [rad]; alt: height [m]
    """
    f, _ = analytic.error_model(lat, alt, position=True, vertical=False)
    return f[:6, :6]  # dlon (the 7th state) feeds nothing back on a bench


def heading_weight(lat, alt) -> float:
    """R nu [m/s per rad]: weight of the heading residual against the velocity residuals
    (a tilt Phi makes a Schuler velocity oscillation of amplitude R nu Phi)."""
    r_m, r_n = earth.radii(lat)
    r = jnp.sqrt(r_m * r_n) + alt
    return float(r * earth.schuler_frequency(lat, alt))


def _outputs(states: sins.NavState, c_ref, w_psi) -> Float[Array, "k 3"]:
    """(dV_E, dV_N, w_psi Phi_U) of computed states against the bench at rest."""
    phi_u = jax.vmap(lambda q: small_angle_error(dcm_from_quat(q), c_ref)[2])(states.q_nb)
    return jnp.stack([states.v_n[:, 0], states.v_n[:, 1], w_psi * phi_u], axis=1)


def linear_responses(lat, alt, n_out: int, step_s: float, w_psi: float) -> Float[Array, "k 3 5"]:
    """Responses of the outputs (dV_E, dV_N, w_psi Phi_U) of the linear model to the five
    unknowns (eps_E, eps_N, eps_U [rad/s], Phi_E0, Phi_N0 [rad]) at t = step_s * (1..n_out).

    Exact for the linear model: the state and the constant drifts are propagated together
    with the matrix exponential of the augmented system over one `step_s`.
    """
    f = error_matrix(lat, alt)
    b = jnp.zeros((6, 3)).at[2:5, :].set(-jnp.eye(3))  # Phi' = ... - eps
    a = jnp.zeros((9, 9)).at[:6, :6].set(f).at[:6, 6:].set(b)
    phi1 = analytic.expm(a * step_s)
    z0 = jnp.zeros((9, 5))
    z0 = z0.at[6:, :3].set(jnp.eye(3))  # unit drifts
    z0 = z0.at[2, 3].set(1.0).at[3, 4].set(1.0)  # unit initial tilts

    def body(z, _):
        z = phi1 @ z
        return z, z

    _, zs = jax.lax.scan(body, z0, None, length=n_out)
    h = jnp.zeros((3, 9)).at[0, 0].set(1.0).at[1, 1].set(1.0).at[2, 4].set(w_psi)
    return jnp.einsum("ij,kjl->kil", h, zs)


def _noise_covariance(a_op, lat, alt, step_s, w_psi, q_n):
    """Covariance of theta = a_op @ y (a_op: (p, k*3) map of the stacked residuals) when y
    is the response of the linear model to white rate noise of spectral density q_n
    (3x3, ENU, [rad^2/s]) entering Phi' = ... - n.

    With x_{j+1} = P x_j + w_j (P = exp(F step), cov w_j = G q_n G^T step) and y_k = H x_k,
    theta = sum_j S_{j+1} w_j with S_j = A_j H + S_{j+1} P: one backward scan."""
    f = error_matrix(lat, alt)
    p_mat = analytic.expm(f * step_s)
    g = jnp.zeros((6, 3)).at[2:5, :].set(-jnp.eye(3))
    qd = g @ q_n @ g.T * step_s
    h = jnp.zeros((3, 6)).at[0, 0].set(1.0).at[1, 1].set(1.0).at[2, 4].set(w_psi)
    n_par = a_op.shape[0]
    a_k = a_op.reshape(n_par, -1, 3).transpose(1, 0, 2)  # (k, p, 3)

    def body(carry, a_j):
        s_next, cov = carry  # s_next = S_{j+1}; the noise w_j lands in x_{j+1}
        cov = cov + s_next @ qd @ s_next.T
        s_j = a_j @ h + s_next @ p_mat
        return (s_j, cov), None

    # y_k for k = 1..K; walk k = K..1: S_K = A_K H, and w_{k-1} enters through S_k.
    s0 = jnp.zeros((n_par, 6))
    c0 = jnp.zeros((n_par, n_par))
    (s1, cov), _ = jax.lax.scan(body, (s0, c0), a_k[::-1])
    return cov + s1 @ qd @ s1.T  # w_0 (the first interval) enters through S_1


def angle_random_walk(dtheta: Float[Array, "n 3"], dt: float) -> Float[Array, "3"]:
    """White gyro noise [rad/sqrt(s)] per axis from a static record's angle increments.

    Overlapping Allan variance (`imu.allan_variance`) at tau = 10 s: for white rate noise
    sigma_A^2(tau) = ARW^2 / tau. At 10 s the quantization noise (~1/tau^2) has died away and bias
    instability has not yet set in for a navigation-grade gyro. A constant rate (the Earth
    rate, the bias) cancels in the differences.
    """
    m = max(1, int(round(_ALLAN_TAU_S / dt)))
    n_cl = dtheta.shape[0] // m
    if n_cl < 3:
        raise InputError(
            f"record of {dtheta.shape[0] * dt:.0f} s is too short to measure the gyro noise"
        )
    avar = allan_variance(np.asarray(dtheta) / dt, dt, m)
    return jnp.asarray(np.sqrt(avar * m * dt))


def _check(dtheta, dv, dt, align_s, llh, min_free_s):
    dtheta = jnp.asarray(dtheta)
    dv = jnp.asarray(dv)
    for name, x in (("dtheta", dtheta), ("dv", dv)):
        if x.dtype != jnp.float64:
            raise InputError(
                f"{name} has dtype {x.dtype}; calibration needs float64 "
                "(import binscal_jax, which enables jax_enable_x64, and pass float64 arrays)"
            )
        if x.ndim != 2 or x.shape[1] != 3:
            raise InputError(f"{name} must have shape (n, 3), got {x.shape}")
    if dtheta.shape != dv.shape:
        raise InputError(f"dtheta {dtheta.shape} and dv {dv.shape} must have the same shape")
    if not (np.isfinite(dt) and dt > 0):
        raise InputError(f"sample interval dt must be a positive number of seconds, got {dt}")
    if not bool(jnp.all(jnp.isfinite(dtheta)) & jnp.all(jnp.isfinite(dv))):
        raise InputError("the increments contain NaN or inf")
    if not np.isfinite(align_s):
        raise InputError(
            f"alignment window align_s must be a finite number of seconds, got {align_s}"
        )
    lat_deg = math.degrees(float(llh[0]))
    if not (np.all(np.isfinite(np.asarray(llh))) and abs(lat_deg) <= MAX_LATITUDE_DEG):
        raise InputError(
            f"bench latitude {lat_deg:g} deg: give finite llh within +-{MAX_LATITUDE_DEG:g} deg "
            "(the ENU navigation frame is singular at the poles)"
        )
    n = dtheta.shape[0]
    n_align = int(round(align_s / dt))
    duration = n * dt
    if n_align < 1 or n_align >= n:
        raise InputError(
            f"alignment window of {align_s:g} s must be positive and shorter than the "
            f"{duration:.0f} s record"
        )
    lat, alt = float(llh[0]), float(llh[2])
    period = 2 * math.pi / float(earth.schuler_frequency(lat, alt))
    need = MIN_SCHULER_FRACTION * period if min_free_s is None else float(min_free_s)
    free = (n - n_align) * dt
    if free < need:
        raise InputError(
            f"record too short for the traditional method: {duration:.0f} s with "
            f"{align_s:g} s of alignment leaves {free:.0f} s of free-inertial navigation, "
            f"it needs at least {need:.0f} s ({need / 60:.0f} min, "
            f"{need / period:.2f} of the {period / 60:.1f} min Schuler period) so that the "
            f"gyro drifts separate from the accelerometer bias; record at least "
            f"{align_s + need:.0f} s, or use --method control"
        )
    return dtheta, dv, n_align


def _linear_fit(y, resp):
    """Least squares of stacked outputs y (k, 3) on responses resp (k, 3, 5)."""
    j = resp.reshape(-1, resp.shape[-1])
    a_op = jnp.linalg.pinv(j)
    sol = a_op @ y.reshape(-1)
    res = y - resp @ sol
    return sol, a_op, res


class _Problem(eqx.Module):
    """The data of the nonlinear fit (a pytree, so the jitted residuals take it whole)."""

    dtheta: Float[Array, "n 3"]
    dv: Float[Array, "n 3"]
    q0: Float[Array, "4"]
    llh: Float[Array, "3"]
    c_ref: Float[Array, "3 3"]
    dt: Float[Array, ""]
    w_psi: Float[Array, ""]
    decim: int = eqx.field(static=True)


def _corrected_outputs(theta, pb: _Problem):
    """Outputs (k, 3) of the run corrected by theta = (b [deg/h] x3, tilt [0.1 mrad] x2)."""
    b = theta[:3] * _B_UNIT
    tilt = theta[3:] * _TILT_UNIT
    # C0 = exp(-[p x]) C_levelled: C = (I - [Phi x]) C_true with Phi = p
    phi = jnp.stack([tilt[0], tilt[1], 0.0 * tilt[0]])
    q0 = quat_multiply(quat_from_rotvec(-phi), pb.q0)
    state0 = sins.NavState(q_nb=q0, v_n=jnp.zeros(3), llh=pb.llh)
    out = sins.run(state0, pb.dtheta - b[None, :] * pb.dt, pb.dv, pb.dt, vertical="hold")
    states = jax.tree.map(lambda a: a[pb.decim :: pb.decim], out.states)
    return _outputs(states, pb.c_ref, pb.w_psi)


@eqx.filter_jit
def _residuals(theta, pb: _Problem):
    return _corrected_outputs(theta, pb).reshape(-1)


@eqx.filter_jit
def _jacobian(theta, pb: _Problem):
    return jax.jacfwd(_residuals)(theta, pb)


def _levenberg_marquardt(pb: _Problem, theta0, max_steps: int, tol: float = 1e-6):
    """Minimise |r(theta)|^2 by Levenberg-Marquardt with Marquardt's diagonal scaling.

    Written out rather than optimistix (5 unknowns, a 42 500-step scan per evaluation):
    `optx.GaussNewton` (QR, forward-mode Jacobian), `optx.Dogleg` and
    `optx.LevenbergMarquardt` reach the same minimum (equal to 1e-8 deg/h) but spend more
    scans per step than this loop, which takes exactly one forward-mode Jacobian and one
    residual a step; their timings (benchmarks/bench_traditional.py) are in
    benchmarks/RESULTS.md.

    Each step here is exactly one forward-mode Jacobian (5 tangents through the scan) and
    one residual evaluation. Converged when no unknown moves by more than `tol` (1e-6 deg/h,
    1e-10 rad).

    **Returns:** (theta, number of Jacobians evaluated, the last Jacobian).
    """
    theta = theta0
    r = _residuals(theta, pb)
    cost = float(r @ r)
    lam = 1e-4
    for k in range(max_steps):
        jac = _jacobian(theta, pb)
        hess = jac.T @ jac
        grad = jac.T @ r
        # converged when the undamped (Gauss-Newton) step is below tol
        step = -jnp.linalg.solve(hess, grad)
        if float(jnp.max(jnp.abs(step))) < tol:
            return theta + step, k + 1, jac
        while True:
            step = -jnp.linalg.solve(hess + lam * jnp.diag(jnp.diag(hess)), grad)
            r_new = _residuals(theta + step, pb)
            cost_new = float(r_new @ r_new)
            if np.isfinite(cost_new) and cost_new <= cost:
                break
            lam *= 10.0
            if lam > 1e8:
                raise InputError(
                    "the nonlinear fit cannot reduce its residuals: is the record really a "
                    "static bench record? (try the linear fit or --method control)"
                )
        theta, r, cost, lam = theta + step, r_new, cost_new, max(lam / 10.0, 1e-9)
    raise InputError(
        f"the nonlinear fit did not converge in {max_steps} steps: is the record really a "
        "static bench record? (try the linear fit or --method control)"
    )


def _presum_factor(dt: float, decim: int) -> int:
    """Samples summed into one for the iterations: a divisor of `decim` (so the summed
    record has the fit times on its grid) with a summed interval of at most ~0.1 s."""
    target = max(1, int(0.1 / dt + 1e-9))
    return max(d for d in range(1, min(target, decim) + 1) if decim % d == 0)


def _presum(x, m: int):
    """Sum every m consecutive increments (the increments of an m times slower IMU)."""
    n = (x.shape[0] // m) * m
    return jnp.sum(x[:n].reshape(-1, m, x.shape[1]), axis=1)


def calibrate_traditional(
    dtheta: Float[Array, "n 3"],
    dv: Float[Array, "n 3"],
    dt: float,
    *,
    llh,
    heading_ref_rad: float,
    align_s: float,
    fit: str = "nonlinear",
    fit_step_s: float = 1.0,
    min_free_s: float | None = None,
    max_steps: int = 30,
) -> TraditionalResult:
    """Gyro biases from a free-inertial run on a stationary bench (eqs. (3)-(8) of [1]).

    Levels over the first `align_s` seconds, navigates the rest free inertially with the
    vertical channel held, fits the horizontal velocity and heading errors (linear model,
    then, by default, the full nonlinear SINS) and turns the ENU drifts into body biases
    with the full DCM. See the module docstring for the models and the uncertainty.

    **Arguments:**
    - dtheta, dv: (n, 3) float64 raw increments of the static record, RFU [rad], [m/s]
    - dt: sample interval [s]
    - llh: bench position (lat [rad], lon [rad], h [m])
    - heading_ref_rad: heading of the body forward axis from the bench reference [rad]
    - align_s: length of the levelling window at the start [s]
    - fit: "nonlinear" (default, no linearisation error) or "linear" (the paper's)
    - fit_step_s: decimation of the fitted residuals [s]
    - min_free_s: least free-inertial time accepted [s]; default half a Schuler period
    - max_steps: most Levenberg-Marquardt steps

    **Returns:** a `TraditionalResult`.

    **Raises:** `io.InputError` (one line) for bad input, a record too short for the method,
    or a nonlinear fit that does not converge (a record that is not static).
    """
    if fit not in ("nonlinear", "linear"):
        raise InputError(f"fit must be 'nonlinear' or 'linear', got {fit!r}")
    try:
        dt, align_s = float(dt), float(align_s)
    except (TypeError, ValueError):
        raise InputError(
            f"dt and align_s must be numbers of seconds, got {dt!r}, {align_s!r}"
        ) from None
    llh = jnp.asarray(llh, dtype=jnp.float64)
    dtheta, dv, n_align = _check(dtheta, dv, dt, align_s, llh, min_free_s)
    lat, alt = llh[0], llh[2]
    decim = max(1, int(round(fit_step_s / dt)))
    step_s = decim * dt
    th_run, dv_run = dtheta[n_align:], dv[n_align:]
    n_out = th_run.shape[0] // decim
    w_psi = heading_weight(lat, alt)

    # levelling and the uncorrected free-inertial run (the paper's Fig. 4)
    state0 = align(dv[:n_align], heading_ref_rad, llh)
    c_ref = dcm_from_quat(state0.q_nb)
    pb = _Problem(
        th_run, dv_run, state0.q_nb, llh, c_ref, jnp.asarray(dt), jnp.asarray(w_psi), decim
    )
    y = _corrected_outputs(jnp.zeros(5), pb)[:n_out]

    # the white gyro noise of the record, in ENU, for the covariance
    arw = angle_random_walk(dtheta, dt)
    q_n = c_ref @ jnp.diag(arw**2) @ c_ref.T

    # linear fit: eps_n, then b = C_bn eps (eqs. (5)-(6))
    resp = linear_responses(lat, alt, n_out, step_s, w_psi)
    sol_lin, a_lin, res_lin = _linear_fit(y, resp)
    eps_lin = sol_lin[:3]
    cov_eps_lin = _noise_covariance(a_lin, lat, alt, step_s, w_psi, q_n)[:3, :3]
    b_lin = c_ref.T @ eps_lin
    std_lin = jnp.sqrt(jnp.diag(c_ref.T @ cov_eps_lin @ c_ref))
    rms_lin = _rms(res_lin, w_psi)
    unw = jnp.array([[1.0, 1.0, 1.0 / w_psi]])  # back to m/s, m/s, rad
    series = dict(
        t_s=n_align * dt + step_s * jnp.arange(1, n_out + 1),
        outputs=y * unw,
        model_linear=(y - res_lin) * unw,
    )

    if fit == "linear":
        return TraditionalResult(
            bias_rad_s=b_lin,
            std_rad_s=std_lin,
            bias_linear_rad_s=b_lin,
            std_linear_rad_s=std_lin,
            eps_n_rad_s=eps_lin,
            eps_n_linear_rad_s=eps_lin,
            tilt_rad=sol_lin[3:],
            window_s=(n_align * dt, dtheta.shape[0] * dt),
            residual_rms=rms_lin,
            residual_rms_linear=rms_lin,
            **series,
            residuals=res_lin * unw,
            arw_rad_sqrt_s=arw,
            c_nb=c_ref,
            fit=fit,
            n_steps=0,
        )

    # Nonlinear fit from the linear biases: theta = (b [deg/h], tilt correction p [0.1 mrad]),
    # p = -Phi_0 undoes the initial tilt error; it starts at zero, as levelling leaves it
    # (the linear fit's tilt soaks up part of its model error). Levenberg-Marquardt
    # runs on the record summed to ~10 Hz (a 10x cheaper SINS with the same physics on a
    # static bench), then chord steps with its Jacobian fit the full-rate record.
    theta0 = jnp.concatenate([b_lin / _B_UNIT, jnp.zeros(2)])
    m = _presum_factor(dt, decim)
    pb10 = _Problem(
        _presum(th_run, m), _presum(dv_run, m), pb.q0, llh, c_ref, pb.dt * m, pb.w_psi, decim // m
    )
    theta, n_lm, jac = _levenberg_marquardt(pb10, theta0, max_steps)
    # d theta / d y of the fit: A = (J^T J)^-1 J^T with the SINS Jacobian J (of the last
    # step, whose update was below 1e-6 deg/h)
    a_theta = jnp.linalg.pinv(jac)
    # Chord steps until the full-rate fit moves less than 1e-4 deg/h and 1e-8 rad (1 % of
    # the noise); the last residuals are those at theta before a step this small.
    for n_chord in range(1, 4):
        res = _corrected_outputs(theta, pb)
        delta = a_theta @ res.reshape(-1)
        theta = theta - delta
        if m == 1 or float(jnp.max(jnp.abs(delta))) < 1e-4:
            break
    b = theta[:3] * _B_UNIT
    a_si = jnp.array([_B_UNIT] * 3 + [_TILT_UNIT] * 2)[:, None] * a_theta
    # The corrected residuals respond to gyro noise as the outputs of the linear model do
    # (linearised about zero error; see the module docstring).
    cov = _noise_covariance(a_si, lat, alt, step_s, w_psi, q_n)[:3, :3]
    return TraditionalResult(
        bias_rad_s=b,
        std_rad_s=jnp.sqrt(jnp.diag(cov)),
        bias_linear_rad_s=b_lin,
        std_linear_rad_s=std_lin,
        eps_n_rad_s=c_ref @ b,
        eps_n_linear_rad_s=eps_lin,
        tilt_rad=-theta[3:] * _TILT_UNIT,
        window_s=(n_align * dt, dtheta.shape[0] * dt),
        residual_rms=_rms(res, w_psi),
        residual_rms_linear=rms_lin,
        **series,
        residuals=res * unw,
        arw_rad_sqrt_s=arw,
        c_nb=c_ref,
        fit=fit,
        n_steps=n_lm + n_chord,
    )


def _rms(res, w_psi):
    r = jnp.sqrt(jnp.mean(res**2, axis=0))
    return r / jnp.array([1.0, 1.0, w_psi])

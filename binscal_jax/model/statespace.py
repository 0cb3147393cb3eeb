"""One linear-Gaussian state-space model of a stationary record run through the controlled
loops.

The record (leveling + control, from its first sample) is run by the SINS with the control
rates of eq. (9) (`calibrate.control_run_states`); what it computes at each sample k is the
measurement

    y_k = (V_E, V_N, Phi_ref_E, Phi_ref_N, Phi_ref_U)        [m/s, rad]

(the computed horizontal velocity and the computed attitude against the bench reference, in
the navigation frame). The state x = (dV_E, dV_N, Phi_E, Phi_N, Phi_U, eps_E, eps_N, eps_U,
da_E, da_N, theta_E, theta_N, theta_U, w_E, w_N, r_E, r_E', r_N, r_N', r_U, r_U' [, b_E,
b_N, b_U]) holds the errors against the *true* motion (velocity, attitude), the constant
drifts eps and horizontal accelerometer errors da (navigation frame), the base's own slow
tilt and yaw theta (first-order Gauss-Markov), its vibration velocity w, its rocking r
about each axis (a damped oscillator, with its rate r'), and optionally a gyro bias
wander b. The feedback of eq. (9) is a known function of y (the
computed state), so it enters as a known input and the model, the likelihood and the
posterior of eps do not depend on the gains:

    x_{k+1} = A0 x_k + B_fb y_k + w_k,     y_k = H x_k + v_k,
    H x = (dV_E + w_E, dV_N + w_N, Phi_E + theta_E + r_E, Phi_N + theta_N + r_N,
           Phi_U + theta_U + r_U),

The rest of this module's notes (derivation, choices): docs/modules.md, section
`binscal_jax.model.statespace`.
"""

from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._types import array_module, f64
from . import analytic

N_STATES = 21
EPS = slice(5, 8)
# The base's rocking: a damped oscillator per attitude channel (E, N, U), states
# (rock, rock rate) at 15 + 2 i, 16 + 2 i.
ROCK = np.r_[15:21]
# Scales of the states [m/s, rad, rad/s, m/s^2, rad, m/s] and measurements: the filter runs
# on x / scale so that every covariance entry is O(1) in float64.
STATE_SCALE = np.array(
    [1e-3, 1e-3, 1e-5, 1e-5, 1e-5, 1e-6, 1e-6, 1e-6, 1e-4, 1e-4, 1e-5, 1e-5, 1e-5, 1e-3, 1e-3]
    + [1e-5, 1e-4] * 3
)
MEASUREMENT_SCALE = STATE_SCALE[:5]
# Parameters, in the order of `Params.to_vector`, and the size of each field.
PARAM_NAMES = (
    "n_g_x", "n_g_y", "n_g_z", "n_a", "sigma_v_E", "sigma_v_N",
    "sigma_phi_E", "sigma_phi_N", "sigma_phi_U", "sqrt_q_tilt_E", "sqrt_q_tilt_N",
    "tilt_rate_E", "tilt_rate_N", "sqrt_q_yaw", "yaw_rate", "sqrt_q_vib_E", "sqrt_q_vib_N",
    "vib_rate_E", "vib_rate_N",
    "l_21", "l_31", "l_32", "l_41", "l_42", "l_43", "l_51", "l_52", "l_53", "l_54",
    "sigma_rock_E", "sigma_rock_N", "sigma_rock_U", "rock_freq_E", "rock_freq_N",
    "rock_freq_U", "rock_damping_E", "rock_damping_N", "rock_damping_U",
)  # fmt: skip
PARAM_SIZES = (3, 1, 2, 3, 2, 2, 1, 1, 2, 2, 10, 3, 3, 3)
# The strictly lower entries of the measurement noise's Cholesky factor (row by row):
# signed, so fitted as they are, not through the floor + square of the others.
SIGNED = np.r_[np.zeros(19, bool), np.ones(10, bool), np.zeros(9, bool)]
# The rocking's frequencies (capped at the Nyquist frequency pi / dt: a faster oscillator is
# one of its aliases) and damping ratios (in (0, 1): a resonance; an overdamped one is two
# first-order processes, which the tilt and the white noises already hold).
FREQS = np.r_[32:35]
DAMPINGS = np.r_[35:38]
_LOWER = np.tril_indices(5, -1)
# Which entries of `Params.to_vector` the fit frees, and which it ties together (`fit`'s
# tie: one index per entry, entries of one index fitted as one; -1: held at the start).
# AXES: every entry its own; SHARED: one figure for all horizontal axes of each noise and
# uncorrelated measurement channels (the model's 18 parameters of a quiet bench).
AXES = tuple(range(len(PARAM_NAMES)))
SHARED = (
    (0, 1, 2, 3, 4, 4, 5, 5, 5, 6, 6, 7, 7, 8, 9, 10, 10, 11, 11)
    + (-1,) * 10
    + (12, 12, 13, 14, 14, 15, 16, 16, 17)
)
# AXES with one white density for the three gyros (one make of gyro): on a rocking base a
# short record hardly tells one axis's gyro noise from that axis's tilt.
AXES_ONE_ARW = (0, 0, 0) + tuple(range(1, 36))
# AXES with one white density for the two horizontal gyros and its own for the vertical
# one: no accelerometer sees the base's yaw, so a yaw creep of the base and the vertical
# gyro's noise look alike in the computed heading and a density common to the three lets
# the yaw set the horizontal gyros' density (on the RLG log's 450 s at 1050 s it held them at
# 0.005 deg/sqrt(h); untied, 0.0008, 1450 log-likelihood units more likely:
# benchmarks/RESULTS.md). The horizontal pair is tied by the accelerometers, which see both
# through the tilt they leave.
AXES_XY_ARW = (0, 0, 1) + tuple(range(2, 37))
# AXES_ONE_ARW with independent measurement channels (the Cholesky factor's lower entries
# held at 0): a correlated factor lets the fit drive a channel's own variance to its floor
# under large off-diagonal entries, where R is numerically singular (cond > 1e12) and the
# likelihood turns to rounding noise; block means, which do not alias the base's fast
# motion, leave the channels no common fast term for the correlation to carry.
AXES_ONE_ARW_WHITE = (0, 0, 0) + tuple(range(1, 17)) + (-1,) * 10 + tuple(range(17, 26))


class Params(NamedTuple):
    """Noise parameters of the model (SI): n_g (3,) gyro white densities per body axis
    [rad/sqrt(s)], n_a accelerometer white density [m/s/sqrt(s)], sigma_v (E, N) velocity
    measurement noise [m/s], sigma_phi (E, N, U) attitude measurement noise [rad]; the
    base's tilt (per horizontal axis, E and N) and yaw as Gauss-Markov processes of
    intensity sqrt_q [rad/sqrt(s)] and rate [1/s] (rate -> 0: a random walk), and the
    base's horizontal vibration velocity (E, N) as one of intensity sqrt_q_vib
    [m/s/sqrt(s)] and rate vib_rate. A parked vehicle sways across more than along, so
    each horizontal axis has its own figures; a scalar stands for the same on every axis.
    meas_lower (10,): the strictly lower entries of the Cholesky factor of the white
    measurement noise (V_E, V_N, Phi_E, Phi_N, Phi_U) [m/s, rad], whose diagonal is
    (sigma_v, sigma_phi): a base that rocks about one axis faster than the model is
    sampled moves the three attitude channels together (0: independent channels)."""

    n_g: jax.Array
    n_a: jax.Array
    sigma_v: jax.Array
    sigma_phi: jax.Array
    sqrt_q_tilt: jax.Array
    tilt_rate: jax.Array = 1e-3
    sqrt_q_yaw: jax.Array = 1e-12
    yaw_rate: jax.Array = 1e-3
    sqrt_q_vib: jax.Array = 1e-12
    vib_rate: jax.Array = 1.0
    meas_lower: jax.Array = 0.0
    sigma_rock: jax.Array = 1e-12
    rock_freq: jax.Array = 10.0
    rock_damping: jax.Array = 0.5

    def to_vector(self):
        return jnp.concatenate(
            [jnp.broadcast_to(f64(x), (k,)) for x, k in zip(self, PARAM_SIZES, strict=True)]
        )

    @staticmethod
    def from_vector(p):
        ends = np.cumsum(PARAM_SIZES)
        parts = [p[e - k : e] for e, k in zip(ends, PARAM_SIZES, strict=True)]
        return Params(*[x[0] if k == 1 else x for x, k in zip(parts, PARAM_SIZES, strict=True)])

    def axes(self):
        """The same parameters with every field at its full size (`PARAM_SIZES`)."""
        return Params.from_vector(self.to_vector())


# Floors of the parameters [SI]: far below any sensor (1e-4 of a navigation-grade ARW, a
# nanometre per second, a nanoradian), so that the innovation covariance stays positive
# definite when a record has no such noise (a simulated perfect sensor); rates of 1e-6 1/s
# (a random walk over any record).
_FLOOR = np.repeat(
    [1e-11, 1e-9, 1e-9, 1e-9, 1e-12, 1e-6, 1e-12, 1e-6, 1e-12, 1e-6, 0.0, 1e-12, 1e-3, 1e-3],
    PARAM_SIZES,
)


def floors() -> Params:
    """Every parameter at its floor (`_FLOOR`): a perfect, unquantized sensor on a still
    base, the start of a model that then gets a sensor's own figures."""
    return Params.from_vector(jnp.asarray(_FLOOR))


# The Gauss-Markov rates (tilt E, N, yaw, vibration E, N) in `PARAM_NAMES`, and their cap in
# units of 1/dt. A process of rate r moves by the factor a = e^{-r dt} per sample; beyond
# r dt ~ 10 (a = 4.5e-5) its samples are uncorrelated to far below what any record resolves
# (a lag-1 correlation is known to 1/sqrt(m), 1e-2 for m = 1e4 samples, 1e-4 for 1e8), so it
# is white noise on the channel it enters, the same as that channel's measurement noise
# (theta and w enter only the measurement, `matrices`). There the likelihood is flat along
# r -> inf at a fixed variance q^2 / (2 r): in log-parameters a ridge without end, which BFGS
# followed until e^u overflowed (seen: vib_rate e^757 = inf, sqrt_q_vib 1.5e48 on a quantized
# RLG-class bench, 180 s at 100 Hz; the gradient and Hessian NaN, the fit not certified).
# Capped, the ridge ends at r = 10 / dt and its end is a flat direction, as a noise at its floor.
RATES = np.flatnonzero([n.endswith("_rate") or "_rate_" in n for n in PARAM_NAMES])
RATE_CAP_PER_SAMPLE = 10.0
_IS_RATE = np.isin(np.arange(len(PARAM_NAMES)), RATES)
_IS_FREQ = np.isin(np.arange(len(PARAM_NAMES)), FREQS)
_IS_DAMPING = np.isin(np.arange(len(PARAM_NAMES)), DAMPINGS)


# The slowest rocking the model fits: ROCK_MIN_PERIODS periods in the record. An oscillator
# of a period near the record's length is, over the record, a random line or parabola in
# the attitude channels, which is the drifts' own signature (seen on a quiet quantized
# bench: a "rocking" of 0.28 rad at 1e-3 rad/s, barely damped, absorbing the yaw channel);
# a base motion slower than this is the first-order tilt's or yaw's, or a stated prior.
ROCK_MIN_PERIODS = 10.0


def _floors(t_record):
    """`_FLOOR` with the rocking's frequency floor 2 pi `ROCK_MIN_PERIODS` / t_record."""
    w_min = 2.0 * jnp.pi * ROCK_MIN_PERIODS / t_record
    return jnp.where(_IS_FREQ, jnp.maximum(jnp.asarray(_FLOOR), w_min), jnp.asarray(_FLOOR))


def _caps(dt):
    """The caps of the rates (`RATE_CAP_PER_SAMPLE` / dt) and of the rocking's frequencies
    (the Nyquist frequency pi / dt) [1/s, rad/s]; other entries carry the rates' cap unused."""
    return jnp.where(_IS_FREQ, jnp.pi, RATE_CAP_PER_SAMPLE) / dt


# A damping ratio is floor + _DAMPING_SPAN sigmoid(u): within (floor, 1 - floor).
_DAMPING_SPAN = 1.0 - 2e-3


def _from_u(u, dt, t_record):
    """The parameters from the fit's unconstrained vector u (`PARAM_NAMES` order): a positive
    one is floor + e^u (relative steps, so that a density, a rate and a std of very
    different sizes have likelihood curvatures of one order; a noise the data do not want
    sinks to its floor with the likelihood flat there, no boundary and no saddle), a rate
    floor + 1 / (e^-u + 1 / r_max) with r_max = `RATE_CAP_PER_SAMPLE` / dt (e^u well below
    the cap, flat at it; a rocking frequency the same with the cap pi / dt and its floor
    from the record, `_floors`); a damping ratio floor + (1 - 2 floor) sigmoid(u), in
    (0, 1); a signed entry of the measurement noise's Cholesky factor is
    u sqrt(d_i d_j), d the factor's diagonal (sigma_v, sigma_phi): a correlation-like number
    of order one."""
    e = jnp.exp(jnp.where(SIGNED, 0.0, u))
    ur = jnp.where(_IS_RATE | _IS_FREQ, jnp.maximum(u, -600.0), 0.0)
    capped = 1.0 / (jnp.exp(-ur) + 1.0 / _caps(dt))
    damping = jax.nn.sigmoid(jnp.where(_IS_DAMPING, u, 0.0))
    floor = _floors(t_record)
    pos = floor + jnp.where(_IS_RATE | _IS_FREQ, capped, e)
    pos = jnp.where(_IS_DAMPING, floor + _DAMPING_SPAN * damping, pos)
    d = jnp.concatenate([pos[4:6], pos[6:9]])
    lower = (
        jnp.zeros_like(u)
        .at[np.flatnonzero(SIGNED)]
        .set(u[np.flatnonzero(SIGNED)] * jnp.sqrt(d[_LOWER[0]] * d[_LOWER[1]]))
    )
    return jnp.where(SIGNED, lower, pos)


def _to_u(p, dt, t_record):
    """The inverse of `_from_u` (a positive entry at or below its floor maps to 1e-6 of
    the floor above it: as good as the floor for the likelihood, finite for the fit; a rate
    at or above the cap to 0.999 of it)."""
    floor = _floors(t_record)
    x = jnp.maximum(p - floor, 1e-6 * jnp.maximum(floor, 1e-12))
    r_max = _caps(dt)
    xr = jnp.minimum(x, 0.999 * r_max)
    pos = jnp.where(_IS_RATE | _IS_FREQ, -jnp.log(1.0 / xr - 1.0 / r_max), jnp.log(x))
    zd = jnp.clip(x / _DAMPING_SPAN, 1e-6, 1.0 - 1e-6)
    pos = jnp.where(_IS_DAMPING, jnp.log(zd) - jnp.log1p(-zd), pos)
    d = jnp.concatenate([p[4:6], p[6:9]])
    r = (
        jnp.zeros_like(p)
        .at[np.flatnonzero(SIGNED)]
        .set(p[np.flatnonzero(SIGNED)] / jnp.sqrt(d[_LOWER[0]] * d[_LOWER[1]]))
    )
    return jnp.where(SIGNED, r, pos)


class Wander(NamedTuple):
    """A stated prior of gyro bias wander: first-order Gauss-Markov of stationary std
    `sigma` [rad/s] and correlation time `tau` [s], in navigation axes: one number for
    every axis (an isotropic wander, the same in any frame), or three (E, N, U; a slow yaw
    creep of the base is a wander of U alone, which no accelerometer sees). Plain floats
    (the model's size depends on it); sigma 0 everywhere: none."""

    sigma: float | tuple[float, float, float] = 0.0
    tau: float = 0.0


def has_wander(wander: Wander | None) -> bool:
    """Whether a wander prior is stated (any axis's sigma above 0)."""
    return wander is not None and bool(np.any(np.asarray(wander.sigma, dtype=float) > 0.0))


def wander_sigma(wander: Wander):
    """The wander's std per navigation axis (3,) [rad/s]. An axis stated at 0 gets 1e-6 of
    the largest: a wander of 1e-12 of the stated variance, below anything a record shows,
    whose prior information (`run_filter`'s b0) stays within 1e12 of the others' so that
    the regression effects' Cholesky factor keeps its digits."""
    s = np.broadcast_to(np.asarray(wander.sigma, dtype=float), (3,))
    return jnp.asarray(np.maximum(s, 1e-6 * s.max()))


def n_states(wander: Wander | None) -> int:
    """`N_STATES`, and the wander's three Gauss-Markov states (navigation axes)."""
    return N_STATES + (3 if has_wander(wander) else 0)


def state_scales(wander) -> np.ndarray:
    """The scales of the states (`STATE_SCALE`, and 1e-6 rad/s for the wander's): the
    filter's covariances are in units of x / scale."""
    return np.concatenate([STATE_SCALE, np.full(n_states(wander) - N_STATES, 1e-6)])


def matrices(params: Params, lat, alt, gains, dt, c_nb, wander: Wander | None = None):
    """(Z, B_fb, Q, H, R) of the model in scaled units (module docstring); c_nb the bench
    attitude (the gyro densities are per body axis). With `wander`, three more states
    b (navigation axes; an isotropic wander is the same in any frame) add to the drift:
    b_{k+1} = a b_k + sigma sqrt(1 - a^2) w_k, a = e^{-dt/tau}."""
    params = params.axes()
    phi0, fb, B, G = analytic.sampled_blocks(lat, alt, gains, dt, False, False)
    n = n_states(wander)
    Z = jnp.eye(n).at[:5, :5].set(phi0).at[:5, 5:10].set(B[:, :5])
    Bfb = jnp.zeros((n, 5)).at[:5, :5].set(fb)
    c = jnp.asarray(c_nb)
    gyro_n = c @ jnp.diag(params.n_g**2) @ c.T
    Qn = jnp.zeros((6, 6)).at[:3, :3].set(gyro_n).at[3:, 3:].set(jnp.eye(3) * params.n_a**2)
    Q = jnp.zeros((n, n)).at[:5, :5].set(G @ Qn @ G.T * dt)
    # the base's tilt (E, N) and yaw: Gauss-Markov of intensity q and rate 1/tau, exact
    # discrete form: a = e^{-rate dt}, variance q (1 - a^2) / (2 rate)
    for i, sq, rate in ((10, params.sqrt_q_tilt[0], params.tilt_rate[0]),
                        (11, params.sqrt_q_tilt[1], params.tilt_rate[1]),
                        (12, params.sqrt_q_yaw, params.yaw_rate),
                        (13, params.sqrt_q_vib[0], params.vib_rate[0]),
                        (14, params.sqrt_q_vib[1], params.vib_rate[1])):  # fmt: skip
        Z = Z.at[i, i].set(jnp.exp(-rate * dt))
        Q = Q.at[i, i].set(sq**2 * -jnp.expm1(-2.0 * rate * dt) / (2.0 * rate))
    for i in range(3):  # the rocking oscillators, exact discrete form (`rock_blocks`)
        j = ROCK[2 * i : 2 * i + 2]
        F, Qr = rock_blocks(params.sigma_rock[i], params.rock_freq[i], params.rock_damping[i], dt)
        Z = Z.at[np.ix_(j, j)].set(F)
        Q = Q.at[np.ix_(j, j)].set(Qr)
    if n > N_STATES:
        w = np.r_[N_STATES : N_STATES + 3]
        a = jnp.exp(-dt / wander.tau)
        Z = Z.at[:5, w].set(B[:, :3]).at[np.ix_(w, w)].set(a * jnp.eye(3))
        Q = Q.at[np.ix_(w, w)].set(jnp.diag(wander_sigma(wander) ** 2) * (1.0 - a * a))
    H = jnp.zeros((5, n)).at[jnp.arange(5), jnp.arange(5)].set(1.0)
    H = H.at[2, 10].set(1.0).at[3, 11].set(1.0).at[4, 12].set(1.0)
    H = H.at[0, 13].set(1.0).at[1, 14].set(1.0)
    H = H.at[2, ROCK[0]].set(1.0).at[3, ROCK[2]].set(1.0).at[4, ROCK[4]].set(1.0)
    Lr = jnp.diag(jnp.concatenate([params.sigma_v, params.sigma_phi]))
    Lr = Lr.at[_LOWER].set(params.meas_lower)
    R = Lr @ Lr.T
    s, sm = jnp.asarray(state_scales(wander)), jnp.asarray(MEASUREMENT_SCALE)
    Zs = Z * s[None, :] / s[:, None]
    Bs = Bfb * sm[None, :] / s[:, None]
    Qs = Q / (s[:, None] * s[None, :])
    Hs = H * s[None, :] / sm[:, None]
    Rs = R / (sm[:, None] * sm[None, :])
    return Zs, Bs, Qs, Hs, Rs


def rock_stationary(sigma, w0):
    """Stationary covariance diag(sigma^2, w0^2 sigma^2) of the rocking oscillator's
    (theta, theta') [rad^2, (rad/s)^2]: theta and its rate are uncorrelated at any instant
    of a stationary process, and theta' has w0 times theta's std. NumPy for NumPy numbers
    (`window_covariance`'s host code), jax.numpy for JAX arrays (`rock_blocks`)."""
    xp = array_module(sigma, w0)
    return xp.diag(xp.stack([sigma**2, (w0 * sigma) ** 2]))


def rock_blocks(sigma, w0, zeta, dt):
    """Transition F (2, 2) and noise covariance Q (2, 2) over dt of the oscillator
    (theta, theta') with theta'' = -w0^2 theta - 2 zeta w0 theta' + noise, of stationary
    covariance P = diag(sigma^2, w0^2 sigma^2), exactly: F = e^{A dt} in closed form
    (wd = w0 sqrt(1 - zeta^2), sin(wd dt) / wd as dt sinc, smooth as zeta -> 1) and
    Q = P - F P F^T, which keeps the process stationary at P."""
    wd = w0 * jnp.sqrt(jnp.maximum(1.0 - zeta * zeta, 0.0))
    c = jnp.cos(wd * dt)
    s_w = dt * jnp.sinc(wd * dt / jnp.pi)  # sin(wd dt) / wd
    e = jnp.exp(-zeta * w0 * dt)
    a = zeta * w0 * s_w
    F = e * jnp.array([[c + a, s_w], [-(w0**2) * s_w, c - a]])
    P = rock_stationary(sigma, w0)
    Q = P - F @ P @ F.T
    return F, 0.5 * (Q + Q.T)


def coarse(A, Bb, Q, Bf, ys, stride):
    """The model over `stride` N steps: x_{(j+1)N} = A^N x_jN + (sum_i A^i Bb) beta +
    u_j + w_j, with the known input u_j = sum_i A^(N-1-i) Bf y_(jN+i) and cov w_j =
    sum_i A^i Q A^iT (i = 0 .. N-1). Only whole blocks are kept: (m - 1) // N + 1
    measurements.

    **Returns:** A^N, the constants' map, the noise covariance, and u (one row a
    measurement; the last, never used, zero)."""
    n = A.shape[0]
    _, pw = jax.lax.scan(lambda P, _: (A @ P, P), jnp.eye(n), None, length=stride)
    AN = A @ pw[-1]
    BbN = jnp.einsum("iab,bc->ac", pw, Bb)
    QN = jnp.einsum("iab,bc,idc->ad", pw, Q, pw)
    mc = (ys.shape[0] - 1) // stride + 1
    blocks = ys[: (mc - 1) * stride].reshape(mc - 1, stride, ys.shape[1])
    kern = jnp.einsum("iab,bc->iac", pw[::-1], Bf)  # A^(N-1-i) Bf
    u = jnp.einsum("iac,jic->ja", kern, blocks)
    u = jnp.concatenate([u, jnp.zeros((1, n))])
    return AN, BbN, 0.5 * (QN + QN.T), u


def block_mean(A, Bb, Q, Bf, H, R, X0, ys, stride):
    """The model measured by the mean of each block of `stride` N samples, exactly: the
    state zeta_j = (x_jN, xbar_(j-1)) holds the block's start and the previous block's
    mean, xbar_j = Abar x_jN + Bbar beta + ubar_j + wbar_j with Abar = S_N / N,
    S_i = sum_(l<i) A^l, Bbar = sum_i S_i Bb / N, ubar_j = sum_l S_(N-1-l) Bf y_(jN+l) / N
    and wbar_j = sum_l S_(N-1-l) w_(jN+l) / N, correlated with the step's w_j of `coarse`.
    The measurement H xbar_(j-1) + vbar (cov R / N: the per-sample white noise averaged).
    A mean over N dt rejects what a sample at one instant aliases: a vibration line at
    f >> 1 / (N dt) enters the block mean with a gain |sin(pi f N dt) / (N sin(pi f dt))|,
    a point sample with gain 1.

    The filter starts at the first block's end (x_N, xbar_0); X0 maps beta to x_0.

    **Returns:** (A_aug, Bb_aug, Q_aug, H_aug, R_aug, X1, z1, u, y): the augmented model,
    the state's map from beta and its known part at the first step, the known inputs (one
    row a step; the last, never used, zero) and the block means (m // N rows)."""
    n, N = A.shape[0], stride
    _, pw = jax.lax.scan(lambda P, _: (A @ P, P), jnp.eye(n), None, length=N)  # A^0..A^(N-1)
    S = jnp.concatenate([jnp.zeros((1, n, n)), jnp.cumsum(pw, axis=0)])  # S_0 .. S_N
    AN = A @ pw[-1]
    Abar = S[N] / N
    BbN = jnp.einsum("iab,bc->ac", pw, Bb)
    Bbar = jnp.einsum("iab,bc->ac", S[:N], Bb) / N
    Pr, Sr = pw[::-1], S[:N][::-1] / N  # A^(N-1-l), S_(N-1-l) / N
    Q11 = jnp.einsum("iab,bc,idc->ad", Pr, Q, Pr)
    Q12 = jnp.einsum("iab,bc,idc->ad", Pr, Q, Sr)
    Q22 = jnp.einsum("iab,bc,idc->ad", Sr, Q, Sr)
    nb = ys.shape[0] // N
    blocks = ys[: nb * N].reshape(nb, N, ys.shape[1])
    u = jnp.einsum("iab,bc,jic->ja", Pr, Bf, blocks)
    ubar = jnp.einsum("iab,bc,jic->ja", Sr, Bf, blocks)
    Z = jnp.zeros((n, n))
    A_aug = jnp.block([[AN, Z], [Abar, Z]])
    Bb_aug = jnp.concatenate([BbN, Bbar])
    Q_aug = jnp.block([[Q11, Q12], [Q12.T, Q22]])
    H_aug = jnp.concatenate([jnp.zeros_like(H), H], axis=1)
    X1 = jnp.concatenate([AN @ X0 + BbN, Abar @ X0 + Bbar])
    z1 = jnp.concatenate([u[0], ubar[0]])
    u_aug = jnp.concatenate([u[1:], ubar[1:]], axis=1)
    u_aug = jnp.concatenate([u_aug, jnp.zeros((1, 2 * n))])
    return (A_aug, Bb_aug, 0.5 * (Q_aug + Q_aug.T), H_aug, R / N, X1, z1, u_aug,
            blocks.mean(axis=1))  # fmt: skip


class FilterOutput(NamedTuple):
    """`run_filter`: eps_n (3,) [rad/s] and its covariance (3, 3), the log-likelihood of the
    innovations (up to a constant), and the normalised innovations (m, 5) (each channel
    divided by its predicted std; None unless asked for)."""

    eps_n: jax.Array
    cov_n: jax.Array
    loglik: jax.Array
    nis: jax.Array | None


_BLOCK = 64


def lti(M, u, z0):
    """z_0 .. z_{m-1} of the linear recurrence z_{k+1} = M z_k + u_k (z (n,) or (n, c), u
    (m, n) or (m, n, c)), exactly, in blocks of 64 samples: within a block a convolution
    with the powers of M (one batched product), across blocks a scan, so that the
    sequential depth is m / 64. On a CPU, which runs one sample after the other anyway, a
    plain scan (no convolution: ~5x less work, forward and backward)."""
    m, n = u.shape[0], M.shape[0]
    if jax.default_backend() == "cpu":
        step = lambda z, uk: (jnp.einsum("ab,b...->a...", M, z) + uk, z)  # noqa: E731
        return jax.lax.scan(step, z0, u)[1]
    nb = -(-m // _BLOCK)
    extra = u.shape[2:]
    u = jnp.concatenate([u, jnp.zeros((nb * _BLOCK - m,) + u.shape[1:])]).reshape(
        (nb, _BLOCK, n) + extra
    )
    _, pw = jax.lax.scan(lambda P, _: (M @ P, P), jnp.eye(n), None, length=_BLOCK + 1)
    # T[i, j] = M^(i-1-j) for j < i: part[b, i] = sum_j T[i, j] u[b, j]
    i, j = np.meshgrid(np.arange(_BLOCK), np.arange(_BLOCK), indexing="ij")
    T = jnp.where((j < i)[:, :, None, None], pw[np.clip(i - 1 - j, 0, _BLOCK)], 0.0)
    part = jnp.einsum("ijab,kjb...->kia...", T, u)
    end = jnp.einsum("ab,kb...->ka...", M, part[:, -1]) + u[:, -1]  # z_(b+1)L - M^L z_bL
    ML = pw[_BLOCK]

    def across(zb, e):
        return jnp.einsum("ab,b...->a...", ML, zb) + e, zb

    _, zb = jax.lax.scan(across, z0, end)
    z = jnp.einsum("iab,kb...->kia...", pw[:_BLOCK], zb) + part
    return z.reshape((nb * _BLOCK, n) + extra)[:m]


def lti_constant(M, b, z0, m):
    """z_0 .. z_{m-1} of z_{k+1} = M z_k + b with a constant b (n, c), z0 (n, c): within a
    block z_(bL+i) = M^i z_bL + (sum_{j<i} M^j) b, across blocks a scan (depth m / 64)."""
    n = M.shape[0]
    nb = -(-m // _BLOCK)
    _, pw = jax.lax.scan(lambda P, _: (M @ P, P), jnp.eye(n), None, length=_BLOCK + 1)
    sums = jnp.concatenate([jnp.zeros((1, n, n)), jnp.cumsum(pw[:_BLOCK], axis=0)])
    sb = sums @ b  # (L + 1, n, c)
    ML = pw[_BLOCK]
    _, zb = jax.lax.scan(lambda zk, _: (ML @ zk + sb[_BLOCK], zk), z0, None, length=nb)
    z = jnp.einsum("iab,kbc->kiac", pw[:_BLOCK], zb) + sb[None, :_BLOCK]
    return z.reshape((nb * _BLOCK,) + z0.shape)[:m]


def _regression_sums(M, Bb, X0, H, Linv, w0):
    """C = sum_k W_k^T W_k and b = sum_k W_k^T w0_k of `run_filter` for the regression
    effect W_k = -Linv H X_k, X_(k+1) = M X_k + Bb, without forming X_k: with
    T = [[M, Bb], [0, I]] and Y0 = [X0; I], X_k is the top block of T^k Y0, so
    C = Y0^T (sum_k T^kT G T^k) Y0 with G = H^T Linv^T Linv H on the top block (the sum by
    binary powering, `analytic.binary_power` of T^T: O(log m) products instead of m
    regressions of every sample), and b = -Y0^T sum_k T^kT d_k with d_k = H^T Linv^T w0_k
    (one backward recurrence of a vector, `lti`). Equal to the per-sample sums to rounding."""
    ns, nb = Bb.shape
    m = w0.shape[0]
    T = jnp.block([[M, Bb], [jnp.zeros((nb, ns)), jnp.eye(nb)]])
    Y0 = jnp.concatenate([X0, jnp.eye(nb)])
    LH = Linv @ H
    G = jnp.zeros((ns + nb, ns + nb)).at[:ns, :ns].set(LH.T @ LH)
    _, S = analytic.binary_power(T.T, m, _SUM_BITS, G)
    C = Y0.T @ S @ Y0
    d = jnp.concatenate([w0 @ LH, jnp.zeros((m, nb))], axis=1)  # (m, ns + nb)
    # r = sum_k (T^T)^k d_k: the recurrence r_(j+1) = T^T r_j + d_(m-1-j), to r_m
    r = lti(T.T, jnp.concatenate([d[::-1], jnp.zeros((1, ns + nb))]), jnp.zeros(ns + nb))[-1]
    return 0.5 * (C + C.T), -(Y0.T @ r)


# Records up to 2^30 samples (`_regression_sums`'s binary powering).
_SUM_BITS = 30


# Doubling steps of the Riccati solution: each doubles the horizon (2^40 samples).
_DOUBLING = 40


def _sda(A, Q, H, R, delta=0.0, newton=2):
    """The stabilising DARE solution by the structure-preserving doubling algorithm, on
    R + delta I, then `newton` of Hewer's steps on R itself."""
    n = A.shape[0]
    eye = jnp.eye(n)

    def body(c, _):
        Ak, Gk, Hk = c
        W = jnp.linalg.inv(eye + Gk @ Hk)
        return (Ak @ W @ Ak, Gk + Ak @ W @ Gk @ Ak.T, Hk + Ak.T @ Hk @ W @ Ak), None

    G0 = H.T @ jnp.linalg.solve(R + delta * jnp.eye(R.shape[0]), H)
    (_, _, P), _ = jax.lax.scan(body, (A.T, G0, Q), None, length=_DOUBLING)
    P = 0.5 * (P + P.T)
    # Hewer's Newton steps, P = M P M^T + Q + K R K^T at the gain K of the last P: the
    # doubling's inverses of I + G_k H_k lose digits when R is nearly singular (a DARE
    # residual of 1e-7 of |P| seen), which two steps bring to float64 rounding
    for _ in range(newton):
        S = H @ P @ H.T + R
        K = jnp.linalg.solve(S, H @ P @ A.T).T
        M = A - K @ H
        P = _stein(M, Q + K @ R @ K.T)
        P = 0.5 * (P + P.T)
    return P


# `steady_covariance_robust`: the doubling on R + 1e-10 max(diag R) I, whose solution's gain
# stabilises the loop for R itself too, then four Hewer steps (quadratic from a stabilising
# gain) on R. Where the measurement channels' floors and correlations put R's condition past
# 1e12 (seen on a tilting bench's fit: the velocity noise at its 1 nm/s floor, correlated
# with the attitude channels) the plain doubling left a gain whose closed loop had spectral
# radius 1.0036, and the Stein sums of the Hewer steps overflowed to NaN, next to the
# likelihood's maximum.
_ROBUST_DELTA = 1e-10
_ROBUST_NEWTON = 4


def steady_covariance_robust(A, Q, H, R):
    """`steady_covariance` on a nearly singular R too (`_ROBUST_DELTA`): the same solution
    to float64 rounding where that one is finite. For evaluations, not differentiated: the
    fit's likelihood keeps `steady_covariance` (its path, and so the maxima it finds, are
    the same with or without this), its final evaluation at the optimum uses this."""
    delta = _ROBUST_DELTA * jnp.max(jnp.diag(R))
    return _sda(A, Q, H, R, delta, _ROBUST_NEWTON)


def _stein(M, E):
    """X = sum_k M^k E M^kT (the solution of X = M X M^T + E, M stable) by doubling."""

    def body(c, _):
        Mk, X = c
        return (Mk @ Mk, X + Mk @ X @ Mk.T), None

    (_, X), _ = jax.lax.scan(body, (M, E), None, length=_DOUBLING)
    return X


@jax.custom_jvp
def steady_covariance(A, Q, H, R):
    """The filter's steady-state predicted covariance P (the stabilising solution of
    P = A P A^T + Q - A P H^T (H P H^T + R)^-1 H P A^T) by the structure-preserving doubling
    algorithm (a fixed number of steps, jit-compiled small), refined by two Newton (Hewer)
    steps to float64 rounding.

    Its derivative is implicit, not the doubling's own: with S = H P H^T + R,
    G = P H^T S^-1, J = I - G H, the filtered P_f = J P and the closed loop M = A J, the
    tangent solves the Stein equation dP = M dP M^T + E, E = dA P_f A^T + A P_f dA^T + dQ
    + A (G dR G^T - J P dH^T G^T - G dH P J^T) A^T (docs/modules.md). Differentiating the
    doubling steps instead goes through inverses of I + G_k H_k whose condition grows with
    the record's information (G_k) and a nearly singular R: exact in the value, which the
    iteration corrects, but not in the derivative, which it does not, and the
    likelihood's gradient then points away from the optimum (the fit stalls)."""
    return _sda(A, Q, H, R)


@steady_covariance.defjvp
def _steady_covariance_jvp(primals, tangents):
    A, Q, H, R = primals
    dA, dQ, dH, dR = tangents
    # itself, not `_sda`: a second derivative (the fit's Hessian) is then implicit too
    P = steady_covariance(A, Q, H, R)
    S = H @ P @ H.T + R
    G = jnp.linalg.solve(S, H @ P).T
    J = jnp.eye(A.shape[0]) - G @ H
    Pf = J @ P  # symmetric: P - P H^T S^-1 H P
    M = A @ J
    inner = G @ dR @ G.T - J @ P @ dH.T @ G.T - G @ dH @ P @ J.T
    E = dA @ Pf @ A.T + A @ Pf @ dA.T + dQ + A @ inner @ A.T
    dP = _stein(M, 0.5 * (E + E.T))
    return P, 0.5 * (dP + dP.T)


def run_filter(
    y,
    params: Params,
    lat,
    alt,
    gains,
    dt,
    c_nb,
    *,
    wander=None,
    with_innovations=False,
    stride=1,
    average=False,
    robust=False,
):
    """Exact Kalman filter of the model (module docstring) over y (m, 5) [m/s, rad] (`y_k`
    from the state at t = k dt), in the form of a steady-state filter with regression
    effects (de Jong 1991): the unknowns that do not vary (initial velocity and attitude
    errors, drifts, accelerometer errors, and the wander's initial value) form a vector beta
    with a flat prior (the wander's: its stationary std); the stochastic states (dV, Phi,
    theta, the wander) start at the filter's steady-state covariance, which a diffuse
    initial state makes exact. Innovations are e0_k + E_k beta; beta, its covariance and
    the (restricted) likelihood follow from the sums of E^T S^-1 E and E^T S^-1 e0.

    With `stride` N > 1 the model is measured every N-th sample only (y_0, y_N, ...): the
    same model over N steps (A^N, sum A^i Q A^iT, the known feedback of all N samples in
    between summed as an input), exact, not an approximation; a base motion faster than
    N dt then reaches the filter as white measurement noise (docs/modules.md). With
    `average` the measurement is each block's mean instead (`block_mean`), which does not
    alias a vibration line into the loops' band as a point sample does. `robust`: the
    steady state by `steady_covariance_robust` (evaluations, not gradients).

    **Returns:** `FilterOutput` (nis with `with_innovations`)."""
    Z, Bfb, Q, H, R = matrices(params, lat, alt, gains, dt, c_nb, wander)
    nw = n_states(wander) - N_STATES
    # stochastic states: dV, Phi (0-4), theta, w, rock (10-20), wander; beta: dV0, Phi0,
    # eps, da (the states 0-9 at k = 0 and the constants), wander b0
    st = np.r_[0:5, 10:N_STATES, N_STATES : N_STATES + nw]
    con = np.r_[5:10]
    A = Z[np.ix_(st, st)]
    Bb = jnp.zeros((st.size, 10 + nw)).at[:, 5:10].set(Z[np.ix_(st, con)])
    X0 = jnp.zeros((st.size, 10 + nw)).at[jnp.arange(5), jnp.arange(5)].set(1.0)
    if nw:
        iw = st.size - nw + jnp.arange(nw)
        X0 = X0.at[iw, jnp.arange(10, 10 + nw)].set(1.0)
    Qs, Hs, Bf = Q[np.ix_(st, st)], H[:, st], Bfb[st]
    sm = jnp.asarray(MEASUREMENT_SCALE)
    ys = y / sm[None, :]
    z0 = jnp.zeros(st.size)
    if stride > 1 and average:
        A, Bb, Qs, Hs, R, X0, z0, u, ys = block_mean(A, Bb, Qs, Bf, Hs, R, X0, ys, stride)
    elif stride > 1:
        A, Bb, Qs, u = coarse(A, Bb, Qs, Bf, ys, stride)
        ys = ys[::stride][: u.shape[0]]
    else:
        u = ys @ Bf.T
    P = (steady_covariance_robust if robust else steady_covariance)(A, Qs, Hs, R)
    S = Hs @ P @ Hs.T + R
    S = 0.5 * (S + S.T)
    L = jnp.linalg.cholesky(S)
    K = jax.scipy.linalg.cho_solve((L, True), Hs @ P).T  # filtered gain: z += K nu
    IKH = jnp.eye(A.shape[0]) - K @ Hs
    Linv = jax.scipy.linalg.solve_triangular(L, jnp.eye(5), lower=True)

    M = A @ IKH  # predicted state to predicted state
    z = lti(M, ys @ (A @ K).T + u, z0)  # (m, ns): z_{k+1} = M z_k + u_k
    w0 = (ys - z @ Hs.T) @ Linv.T
    m = ys.shape[0]
    if with_innovations:  # the regression effect at every sample, for the innovations
        X = lti_constant(M, Bb, X0, m)  # (m, ns, nb)
        W = -jnp.einsum("ij,jk,mkl->mil", Linv, Hs, X)
        C = jnp.einsum("kij,kil->jl", W, W)
        b = jnp.einsum("kij,ki->j", W, w0)
    else:
        C, b = _regression_sums(M, Bb, X0, Hs, Linv, w0)
    prior = jnp.zeros(10 + nw)
    if nw:  # the wander's initial value: N(0, sigma^2) (scaled)
        prior = prior.at[10:].set((1e-6 / wander_sigma(wander)) ** 2)
    C = C + jnp.diag(prior)
    C = 0.5 * (C + C.T)
    Lc = jnp.linalg.cholesky(C)
    beta = -jax.scipy.linalg.cho_solve((Lc, True), b)
    ll = -0.5 * (jnp.sum(w0 * w0) + b @ beta) - m * jnp.sum(jnp.log(jnp.diag(L)))
    ll = ll - jnp.sum(jnp.log(jnp.diag(Lc)))
    Cinv = jax.scipy.linalg.cho_solve((Lc, True), jnp.eye(10 + nw))
    s_eps = jnp.asarray(STATE_SCALE[EPS])
    eps = beta[5:8] * s_eps
    cov = Cinv[5:8, 5:8] * (s_eps[:, None] * s_eps[None, :])
    nis = None
    if with_innovations:
        e = w0 + jnp.einsum("kij,j->ki", W, beta)  # whitened innovations at beta
        nis = e
    return FilterOutput(eps, 0.5 * (cov + cov.T), ll, nis)


class Fit(NamedTuple):
    """`fit`: the fitted parameters, the filter at them (with innovations), whether the
    optimiser converged, the number of its steps, and the negative log-likelihood's
    Hessian in the fitted coordinates `u` at the optimum (the observed information; None
    where `fit` ran BFGS alone), u and the negative log-likelihood's gradient there (with
    BFGS alone: at BFGS's result, which its own test calls converged whatever this is)."""

    params: Params
    out: FilterOutput
    converged: bool
    steps: int
    hessian: jax.Array | None = None
    u: jax.Array | None = None
    gradient: jax.Array | None = None


# The fit (`_fit_jit`): BFGS (optimistix) from the start, then trust-region Newton steps
# with the exact Hessian until the gradient of the log-likelihood is below GRAD_TOL per
# unit of every fitted u (a 10 % change of any noise figure then moves the log-likelihood by
# < 1e-4, against a sampling scatter of order 1) and no direction has a negative curvature
# beyond CURV_TOL (a saddle or a ridge is not a maximum; a flat direction, a noise at its
# floor, is). BFGS alone stops on the size of its steps, which a flat direction makes small
# far from the optimum; the Newton steps and their test are what certify it. BFGS_STEPS is
# a cap, not a budget: a rocking base's fit takes ~1100 steps to its maximum (the RLG log's
# window at 1320 s), and a start stopped at 1000 is discarded as not converged, leaving a
# maximum ~3e4 log-likelihood units below it to win.
GRAD_TOL = 1e-3
CURV_TOL = 1e-2
BFGS_STEPS = 4000
NEWTON_STEPS = 50


def _tr_step(g, Hm, radius):
    """The trust-region step of the quadratic model f + g s + s H s / 2 (Moré and Sorensen
    1983, by the eigendecomposition of H): s = -(H + mu I)^-1 g with the smallest mu >= 0
    that makes H + mu I positive definite and |s| <= radius (bisection on log mu).

    **Returns:** the step and the model's predicted decrease."""
    lam, V = jnp.linalg.eigh(Hm)
    gv = V.T @ g
    lo = jnp.maximum(0.0, -lam[0]) * (1.0 + 1e-9) + 1e-12

    def norm(mu):
        return jnp.sqrt(jnp.sum((gv / (lam + mu)) ** 2))

    def body(_, b):
        a, c = b
        mid = jnp.sqrt(a * c)
        big = norm(mid) > radius
        return jnp.where(big, mid, a), jnp.where(big, c, mid)

    hi = lo + jnp.linalg.norm(g) / radius + jnp.abs(lam).max()
    _, mu = jax.lax.fori_loop(0, 80, body, (lo, hi))
    mu = jnp.where(norm(lo) <= radius, lo, mu)
    s = -V @ (gv / (lam + mu))
    return s, -(g @ s + 0.5 * s @ Hm @ s)


@eqx.filter_jit
def _fit_jit(y, p0, lat, alt, gains, dt, c_nb, wander, max_steps, stride, average, tie, bfgs_steps):
    import optimistix as optx

    idx = np.asarray(tie)
    first = np.array([np.flatnonzero(idx == i)[0] for i in range(idx.max() + 1)])
    # entries fitted as one start from their mean, so that they stay equal
    group = (idx[None, :] == np.arange(first.size)[:, None]).astype(float)
    group = jnp.asarray(group / group.sum(axis=1, keepdims=True))
    p0 = jnp.where(idx >= 0, (group @ p0)[np.clip(idx, 0, None)], p0)
    t_record = y.shape[0] * dt
    u0 = _to_u(p0, dt, t_record)

    def expand(zr):  # the fitted entries into the full vector; the others stay at p0
        return jnp.where(idx >= 0, zr[np.clip(idx, 0, None)], u0)

    def filt(p, with_innovations, robust=False):
        return run_filter(
            y, p, lat, alt, gains, dt, c_nb, wander=wander,
            with_innovations=with_innovations, stride=stride, average=average, robust=robust,
        )  # fmt: skip

    def nll(zr):
        p = Params.from_vector(_from_u(expand(zr), dt, t_record))
        out = filt(p, False)
        f = -out.loglik
        return jnp.where(jnp.isfinite(f), f, jnp.inf)

    f_start = nll(u0[first])

    def scaled(zr, _):  # BFGS on the log-likelihood against the start's, O(1) to O(100)
        return nll(zr) - f_start

    grad = jax.grad(nll)
    hess = jax.jacfwd(grad)

    def cond(c):
        z, f, g, Hm, radius, k, done = c
        return (k < max_steps) & ~done

    def body(c):
        z, f, g, Hm, radius, k, _ = c
        s, pred = _tr_step(g, Hm, radius)
        f_new = nll(z + s)
        rho = (f - f_new) / jnp.maximum(pred, 1e-300)
        ok = jnp.isfinite(f_new) & (rho > 0.1)
        at_edge = jnp.linalg.norm(s) > 0.99 * radius
        grow = jnp.where((rho > 0.75) & at_edge, 2.0 * radius, radius)
        radius = jnp.where(rho < 0.25, 0.25 * radius, grow)
        z = jnp.where(ok, z + s, z)
        f = jnp.where(ok, f_new, f)
        g, Hm = jax.lax.cond(ok, lambda zz: (grad(zz), hess(zz)), lambda zz: (g, Hm), z)
        Hm = 0.5 * (Hm + Hm.T)
        done = (jnp.max(jnp.abs(g)) < GRAD_TOL) & (jnp.linalg.eigvalsh(Hm)[0] > -CURV_TOL)
        # a step too small to change anything (the radius shrunk to nothing): stop
        done = done | (radius < 1e-10)
        return z, f, g, Hm, radius, k + 1, done

    # BFGS alone (the read-outs' fit) stops when a step moves every log-parameter by less
    # than 0.01 and the log-likelihood by less than 0.01 units: absolute, as the
    # likelihood's own scale is (one parameter's 1-sigma interval spans 0.5 units). A
    # relative test on a value 1e3-1e4 units from the start's passes at steps of ~10 units
    # along a ridge, hundreds of units short of a maximum (benchmarks/RESULTS.md)
    rtol, atol = (0.0, 1e-2) if max_steps == 0 else (1e-8, 1e-8)
    solver = optx.BFGS(rtol=rtol, atol=atol)
    sol = optx.minimise(scaled, solver, u0[first], max_steps=bfgs_steps, throw=False)
    if max_steps == 0:  # BFGS alone, its own convergence test (no gradient, no Hessian)
        # evaluated at BFGS's result by the plain Riccati solution, the one BFGS climbed,
        # or where that is not finite by the robust one (`run_filter`'s robust): each
        # returns NaN at some maxima where the other is finite (a tilting bench's most
        # likely start for the plain one, a quiet bench's moving start for the robust one:
        # benchmarks/RESULTS.md). A result neither evaluates is no maximum
        p = Params.from_vector(_from_u(expand(sol.value), dt, t_record))
        plain, robust = filt(p, True), filt(p, True, robust=True)
        out = jax.tree.map(lambda a, b: jnp.where(jnp.isfinite(plain.loglik), a, b), plain, robust)
        ok = jnp.isfinite(out.loglik) & (sol.result == optx.RESULTS.successful)
        return p, out, ok, sol.stats["num_steps"], None, sol.value, grad(sol.value)
    finite = jnp.isfinite(nll(sol.value))
    z0 = jnp.where(finite, sol.value, u0[first])
    f0, g0 = nll(z0), grad(z0)
    # a BFGS result that passes the gradient test is certified by it (no Hessian: at stride 1
    # one costs a filter pass per parameter, 5-10x the whole BFGS fit); BFGS only descends,
    # so it ends on a saddle only from that saddle's stable manifold
    by_gradient = jnp.isfinite(f0) & (jnp.max(jnp.abs(g0)) < GRAD_TOL)
    H0 = jax.lax.cond(
        by_gradient, lambda zz: jnp.zeros((zz.size, zz.size)), lambda zz: hess(zz), z0
    )
    H0 = 0.5 * (H0 + H0.T)
    c = (z0, f0, g0, H0, f64(1.0), 0, by_gradient)
    z, f, g, Hm, radius, k, _ = jax.lax.while_loop(cond, body, c)
    ok = (jnp.max(jnp.abs(g)) < GRAD_TOL) & (jnp.linalg.eigvalsh(Hm)[0] > -CURV_TOL)
    ok = ok | by_gradient
    p = Params.from_vector(_from_u(expand(z), dt, t_record))
    out = filt(p, True)
    return p, out, ok, sol.stats["num_steps"] + k, Hm, z, g


def fit(
    y,
    p0: Params,
    lat,
    alt,
    gains,
    dt,
    c_nb,
    *,
    wander=None,
    max_steps: int = NEWTON_STEPS,
    stride: int = 1,
    average: bool = False,
    tie: tuple[int, ...] | None = None,
    bfgs_steps: int = BFGS_STEPS,
) -> Fit:
    """Maximum-likelihood noise parameters of the model on the measurements y (m, 5) of one
    record, from the starting point p0 (`Params`): BFGS (optimistix), then trust-region
    Newton steps with the exact Hessian, on the innovations' negative log-likelihood in the
    coordinates of `_from_u` (log-parameters, the measurement correlations relative);
    gradients by jax.grad through the filter, the steady-state Riccati solution by its
    implicit derivative (`steady_covariance`). stride, average: how the record is measured
    (`run_filter`); tie: which parameters are fitted and which tied together (`AXES`,
    `SHARED`, the default).

    The result is a local maximum: the likelihood of a short record can have several
    (seen on the recorded RLG log, 180 s: maxima ~8 and ~25 log-likelihood units apart,
    whose drift 1-sigmas differ 6x), so a caller that wants the global one fits from
    several starts and keeps the most likely (`calibrate.fit_record_model`).

    **Arguments:** max_steps: the Newton steps at most, after at most bfgs_steps of BFGS,
    run only where the BFGS result fails the gradient test (one that passes it is certified
    by it: a stationary point that BFGS, which only descends, reached; a saddle would need a
    start on its stable manifold); 0: BFGS alone, no Hessian compiled.

    **Returns:** `Fit`; converged False unless the gradient test of `GRAD_TOL` (and with
    max_steps > 0 the curvature test of `CURV_TOL`) holds at the result (the caller says
    so); with max_steps 0 BFGS's own test (a step that changes u and the value little), the
    hessian None and the gradient at BFGS's result, the hessian zero where the gradient test
    certified BFGS."""
    wander = wander if has_wander(wander) else None
    p, out, ok, steps, hm, z, gr = _fit_jit(
        f64(y),
        f64(p0.to_vector()),
        f64(lat),
        f64(alt),
        gains,
        f64(dt),
        f64(c_nb),
        wander,
        max_steps,
        int(stride),
        bool(average),
        tuple(SHARED if tie is None else tie),
        int(bfgs_steps),
    )
    return Fit(p, out, bool(ok), int(steps), hm, z, gr)


def filter_at(
    y, params: Params, lat, alt, gains, dt, c_nb, *, wander=None, stride=1, average=False
) -> FilterOutput:
    """`run_filter` at given parameters (jit-compiled, innovations included, the robust
    steady state: an evaluation, as the fit's of its result)."""
    wander = wander if has_wander(wander) else None
    args = (f64(y), params, f64(lat), f64(alt), gains, f64(dt), f64(c_nb), wander)
    return _filter_jit(*args, int(stride), bool(average))


@eqx.filter_jit
def _filter_jit(y, params, lat, alt, gains, dt, c_nb, wander, stride, average):
    kw = dict(wander=wander, with_innovations=True, stride=stride, average=average, robust=True)
    return run_filter(y, params, lat, alt, gains, dt, c_nb, **kw)


def adequacy(nis) -> dict:
    """Adequacy of the fitted model from its normalised innovations (m, 5): per channel
    (V_E, V_N, Phi_E, Phi_N, Phi_U) the mean square (1 for a model that holds) and the
    lag-1 autocorrelation (0 for white innovations; its sampling std is 1/sqrt(m))."""
    v = np.asarray(nis)
    v = v[~np.any(~np.isfinite(v), axis=1)]
    ms = np.mean(v**2, axis=0)
    c = v - v.mean(axis=0)
    r1 = np.sum(c[1:] * c[:-1], axis=0) / np.maximum(np.sum(c * c, axis=0), 1e-300)
    return {
        "innovation_mean_square": [float(x) for x in ms],
        "innovation_lag1_autocorrelation": [float(x) for x in r1],
        "innovation_samples": int(v.shape[0]),
    }


def gm_mean_variance(sigma, tau, t):
    """Variance of the t-mean of a stationary first-order Gauss-Markov process of std sigma
    and correlation time tau [same units^2]: 2 sigma^2 (tau/t) (1 - (tau/t)(1 - e^{-t/tau})).
    0 when sigma or tau is 0 (no wander)."""
    sigma, tau, t = float(sigma), float(tau), float(t)
    if sigma <= 0.0 or tau <= 0.0:
        return 0.0
    r = tau / t
    return 2.0 * sigma**2 * r * (1.0 - r * (1.0 - np.exp(-1.0 / r)))


__all__ = [
    "Params",
    "Wander",
    "has_wander",
    "wander_sigma",
    "matrices",
    "run_filter",
    "fit",
    "filter_at",
    "Fit",
    "coarse",
    "block_mean",
    "AXES",
    "SHARED",
    "AXES_ONE_ARW",
    "AXES_ONE_ARW_WHITE",
    "adequacy",
    "gm_mean_variance",
    "floors",
]

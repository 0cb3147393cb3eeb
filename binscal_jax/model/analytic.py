"""Linearised error equations of a stationary SINS, eqs. (2)-(14) of [1], closed and sampled.

The mechanization (`nav.sins.run`) linearised about a bench at rest gives x_dot = F x + G u
(`error_model`; F(K) with the feedback of eq. (9)): eq. (2) of [1] plus the Coriolis
coupling, the latitude error and, optionally, the vertical channel. States (`state_names`,
SI): dv_e, dv_n, phi_e, phi_n, phi_u, [dlat, dlon], [dv_u, dh]; inputs (navigation frame):
eps_E, eps_N, eps_U [rad/s], da_E, da_N, da_U [m/s^2] (`nav_inputs` projects body biases).
The derivation, the conventions and where each closed form holds are on the documentation
page "The method and its uncertainty" (docs/method.md).

Contents:
- `error_model`, `response` (matrix exponential, vmap- and grad-able), and the same
  sampled as `sins.run` applies the feedback: `discrete_model`, `discrete_response`.
- The paper's closed forms: `schuler_response` (eq. (4)), `nav_to_body` (eqs. (5)-(8)),
  `damped_response` (eq. (10)), `steady_state` (eqs. (11)-(13)), `loop_parameters`,
  `mode_periods` (Schuler split by Foucault, the Earth-rate mode).
- Noise: `readout_covariance` (the window-averaged read-out of eq. (14) under white gyro and
  accelerometer noise, exact discrete covariance propagation), its long-window limit
  `readout_covariance_asymptotic`, `stationary_covariance` and `lyapunov`.

[1] The paper: control angular rates for SINS gyro-bias calibration on a BINS-TEK FOG INS.
Britting, *Inertial Navigation Systems Analysis* (1971), ch. 10; Titterton & Weston (2004),
ch. 12; discrete covariance: Van Loan (1978), IEEE TAC 23(3).
"""

from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .._types import Mat33, Scalar, Vec3, array_module, f64
from ..nav import earth
from ..nav.control import window_start

_BASE = ("dv_e", "dv_n", "phi_e", "phi_n", "phi_u")
_POS = ("dlat", "dlon")
_VERT = ("dv_u", "dh")


def state_names(position: bool = True, vertical: bool = False) -> tuple[str, ...]:
    """Names of the states of `error_model(..., position, vertical)`, in order."""
    return _BASE + (_POS if position else ()) + (_VERT if vertical else ())


@eqx.filter_jit  # one program a shape: called eagerly it ran ~20 kernels, each compiled
def error_model(
    lat,
    alt=0.0,
    gains=None,
    *,
    position: bool = True,
    vertical: bool = False,
) -> tuple[Float[Array, "n n"], Float[Array, "n 6"]]:
    """Linear error model x_dot = F x + G u of a SINS at rest (module docstring).

    **Arguments:**
    - lat: latitude [rad]; alt: height [m]
    - gains: optional `control.Gains` (k1 [1/s], k2 [rad/s per m/s], k3 [1/s]); with them F
      is F(K) of the loop closed by eq. (9): omega_c = (-K2 dV_N, K2 dV_E, -K3 Phi_U),
      a_c = (-K1 dV_E, -K1 dV_N, 0). None: the free INS.
    - position: include the position errors (dlat, dlon). dlat couples back through the
      Earth rate (needed beyond a few hundred seconds); dlon is decoupled.
    - vertical: include the vertical channel (dv_u, dh) with the 2 g/a gravity gradient
      (the mechanization's `vertical="free"`); False matches `vertical="hold"`.

    **Returns:** `(F, G)`, F (n, n) [SI], G (n, 6) mapping (eps_E, eps_N, eps_U [rad/s],
    da_E, da_N, da_U [m/s^2]) to the state derivative; n = len(state_names(...)).
    """
    return _error_model(jnp, lat, alt, gains, position, vertical)


def _error_model(xp, lat, alt, gains, position: bool, vertical: bool):
    """`error_model` in the array module `xp`: jax.numpy (as the jitted `error_model` traces
    it) or NumPy (host code: no eager kernel to compile), where the gains may hold a batch
    of sets (F then (..., n, n)). The vertical channel's gravity gradient is a `jax.grad`:
    jax.numpy only."""
    asf = lambda x: xp.asarray(x, dtype=xp.float64)
    lat, alt = asf(lat), asf(alt)
    names = state_names(position, vertical)
    n = len(names)
    ix = {k: i for i, k in enumerate(names)}
    r_m, r_n = earth.radii(lat)
    rm, rn = r_m + alt, r_n + alt
    g = earth.gravity(lat, alt)
    s, c = xp.sin(lat), xp.cos(lat)
    w = earth.RATE
    entries = [
        # velocity, eq. (2) plus Coriolis
        ("dv_e", "phi_n", -g),
        ("dv_e", "dv_n", 2 * w * s),
        ("dv_n", "phi_e", g),
        ("dv_n", "dv_e", -2 * w * s),
        # attitude: -w_ie x Phi + transport-rate error
        ("phi_e", "dv_n", -1.0 / rm),
        ("phi_e", "phi_n", w * s),
        ("phi_e", "phi_u", -w * c),
        ("phi_n", "dv_e", 1.0 / rn),
        ("phi_n", "phi_e", -w * s),
        ("phi_u", "dv_e", s / c / rn),
        ("phi_u", "phi_e", w * c),
    ]
    if position:  # Earth-rate error of the latitude error, and the position kinematics
        entries += [
            ("phi_n", "dlat", -w * s),
            ("phi_u", "dlat", w * c),
            ("dlat", "dv_n", 1.0 / rm),
            ("dlon", "dv_e", 1.0 / (rn * c)),
        ]
    if vertical:
        if xp is not jnp:
            raise ValueError("analytic: the vertical channel's model is computed with jax.numpy")
        dg_dlat, dg_dh = jax.grad(earth.gravity, argnums=(0, 1))(lat, alt)
        entries += [
            ("dv_e", "dv_u", -2 * w * c),
            ("dv_u", "dv_e", 2 * w * c),
            ("dv_u", "dh", -dg_dh),
            ("dh", "dv_u", 1.0),
        ]
        if position:
            entries += [("dv_u", "dlat", -dg_dlat)]
    if gains is not None:  # eq. (9)
        k1, k2, k3 = asf(gains.k1), asf(gains.k2), asf(gains.k3)
        entries += [
            ("dv_e", "dv_e", -k1),
            ("dv_n", "dv_n", -k1),
            ("phi_e", "dv_n", -k2),
            ("phi_n", "dv_e", k2),
            ("phi_u", "phi_u", -k3),
        ]
    F = _dense([(ix[i], ix[j], v) for i, j, v in entries], (n, n), xp)
    return F, _input_matrix(ix, n, xp)


def _dense(entries, shape, xp=jnp):
    """The matrix of `shape` with the sums of `entries` (row, column, value), in their
    order. In jax.numpy one stack of its elements: a chain of scatters would compile into a
    kernel each, and this model is compiled into many programs (vmapped over gain sets). In
    NumPy the values may share a batch shape, which leads: (..., rows, cols)."""
    cells = {}
    for i, j, v in entries:
        cells[i, j] = cells[i, j] + v if (i, j) in cells else v
    rows, cols = shape
    if xp is jnp:
        zero = jnp.zeros(())
        return jnp.stack(
            [jnp.stack([f64(cells.get((i, j), zero)) for j in range(cols)]) for i in range(rows)]
        )
    values = np.broadcast_arrays(*(np.asarray(v, dtype=np.float64) for v in cells.values()))
    out = np.zeros((values[0].shape if values else ()) + (rows, cols))
    for (i, j), v in zip(cells, values):
        out[..., i, j] = v
    return out


def _input_matrix(ix, n, xp=jnp):
    """G (n, 6): the drifts enter the attitude errors with a minus sign, the accelerometer
    errors the velocity errors (those of the state)."""
    G = np.zeros((n, 6))
    for k, name in enumerate(("phi_e", "phi_n", "phi_u")):
        G[ix[name], k] = -1.0
    for k, name in enumerate(("dv_e", "dv_n", "dv_u")):
        if name in ix:
            G[ix[name], 3 + k] = 1.0
    return xp.asarray(G)


def control_matrix(gains, *, position: bool = True, vertical: bool = False) -> Float[Array, "3 n"]:
    """H with omega_c_n = H x, eq. (9) [rad/s]: rows (-K2 dV_N, K2 dV_E, -K3 Phi_U). NumPy
    gains give a NumPy H (batched like them, (..., 3, n))."""
    xp = array_module(gains.k2, gains.k3)
    n = len(state_names(position, vertical))
    k2, k3 = xp.asarray(gains.k2, dtype=xp.float64), xp.asarray(gains.k3, dtype=xp.float64)
    return _dense([(0, 1, -k2), (1, 0, k2), (2, 4, -k3)], (3, n), xp)


def nav_inputs(c_nb: Mat33, gyro_bias_b: Vec3, accel_bias_b: Vec3) -> Float[Array, "6"]:
    """Input vector u of the model from body-axis biases: (C_nb b_g [rad/s], C_nb b_a [m/s^2])
    (eq. (5) read forwards)."""
    return jnp.concatenate([c_nb @ f64(gyro_bias_b), c_nb @ f64(accel_bias_b)])


@eqx.filter_jit
def response(
    F: Float[Array, "n n"],
    G: Float[Array, "n 6"],
    x0: Float[Array, " n"],
    u: Float[Array, "6"],
    t: Float[Array, " m"],
) -> Float[Array, "m n"]:
    """Solution of x_dot = F x + G u for constant u by matrix exponential.

    x(t) = e^{F t} x0 + int_0^t e^{F s} ds G u, both from one exponential of the augmented
    matrix [[F, G u], [0, 0]] (exact for any F, singular or not).

    **Arguments:**
    - F, G: from `error_model`
    - x0: initial errors (n,) [SI]; u: constant inputs (6,) [rad/s, m/s^2]
    - t: times (m,) [s]

    **Returns:** x(t), shape (m, n). Vectorised over t; vmap/grad-able in every argument.
    Continuous time: against `sins.run` with control rates (feedback held over each 10 ms
    step) the transients differ by ~K dt / 2 (< 0.2 % of the peak for the paper's gains);
    `discrete_model` is the sampled equivalent.
    """
    n = F.shape[0]
    top = jnp.concatenate([F, (G @ u)[:, None]], axis=1)
    M = jnp.concatenate([top, jnp.zeros((1, n + 1))], axis=0)
    z0 = jnp.concatenate([x0, jnp.ones(1)])
    return jax.vmap(lambda tk: (expm(M * tk) @ z0)[:n])(f64(t))


class Modes(NamedTuple):
    """Eigen-periods of the free-INS error model [s] (see `mode_periods`)."""

    schuler_fast_s: Scalar  # 2 pi / (w0 + W sinL)
    schuler_slow_s: Scalar  # 2 pi / (w0 - W sinL)
    schuler_s: Scalar  # 2 pi / mean of the two frequencies, 2 pi / w0 (~ 84.4 min)
    foucault_s: Scalar  # 2 pi / half their difference (~ 1 / (W sinL) turns of the plane)
    earth_s: Scalar  # the Earth-rate mode (~ 23.93 h)
    eigenvalues: Float[Array, " n"]  # complex, of F [1/s]


def mode_periods(lat, alt=0.0) -> Modes:
    """Mode periods of the free INS from the eigenvalues of F (with dlat, no vertical).

    The six coupled modes are +-i(w0 + W sinL), +-i(w0 - W sinL), +-i W, with
    w0 = sqrt(nu^2 + (W sinL)^2) (a Foucault pendulum; nu^2 the mean of g/(R_M+h) and
    g/(R_N+h)): two Schuler modes split by the Foucault rate, and the 24 h (sidereal)
    Earth-rate mode; dlon adds a zero eigenvalue. Nothing is typed in: the periods are read
    off `jnp.linalg.eig` (CPU).

    **Arguments:** lat [rad], alt [m].

    **Returns:** `Modes` [s].
    """
    F, _ = error_model(lat, alt, position=True, vertical=False)
    lam = jnp.linalg.eig(F)[0]
    im = jnp.sort(jnp.abs(jnp.imag(lam)))[::-1]  # 2 x fast, 2 x slow, 2 x earth, 0
    fast, slow, e = im[0], im[2], im[4]
    return Modes(
        schuler_fast_s=2 * jnp.pi / fast,
        schuler_slow_s=2 * jnp.pi / slow,
        schuler_s=2 * jnp.pi / (0.5 * (fast + slow)),
        foucault_s=2 * jnp.pi / (0.5 * (fast - slow)),
        earth_s=2 * jnp.pi / e,
        eigenvalues=lam,
    )


class LoopParameters(NamedTuple):
    """Closed-loop parameters of eq. (10) (see `loop_parameters`)."""

    omega_n: Scalar  # natural frequency sqrt(nu^2 + K2 g) [rad/s]
    zeta: Scalar  # damping K1 / (2 omega_n) [-]
    omega_d: Scalar  # damped frequency omega_n sqrt(1 - zeta^2) (0 if overdamped) [rad/s]
    decay_rate: Scalar  # slowest horizontal decay rate, Re of the slow pole [1/s]
    tau_horizontal_s: Scalar  # 1 / decay_rate [s]
    tau_azimuth_s: Scalar  # 1 / K3 [s]
    settling_s: Scalar  # ln(1/tol) / min(decay_rate, K3): envelope below tol [s]


@eqx.filter_jit  # one program, not a dozen eager kernels each compiled in a fresh process
def loop_parameters(gains, lat, alt=0.0, tol=0.02) -> LoopParameters:
    """Natural frequency, damping, time constants and settling time of the loops of eq. (10).

    Horizontal: s^2 + K1 s + omega_n^2, omega_n^2 = nu^2 + K2 g (nu^2 = g / R, geometric mean
    radius), zeta = K1 / (2 omega_n); its slowest decay rate is zeta omega_n when
    underdamped and omega_n (zeta - sqrt(zeta^2 - 1)) when overdamped. Azimuth: pole -K3.
    Settling time: the time for the slowest exponential envelope to fall to `tol` (the
    1/sqrt(1 - zeta^2) factor of an underdamped response is not included). Smooth in the
    gains (except at zeta = 1 exactly), so it can be differentiated in log K.

    **Arguments:**
    - gains: `control.Gains`; lat [rad]; alt [m]; tol: settling tolerance [-]

    **Returns:** `LoopParameters` [SI].
    """
    k1, k2, k3 = f64(gains.k1), f64(gains.k2), f64(gains.k3)
    g = earth.gravity(lat, alt)
    nu2 = earth.schuler_frequency(lat, alt) ** 2
    wn = jnp.sqrt(nu2 + k2 * g)
    zeta = k1 / (2.0 * wn)
    d = zeta**2 - 1.0
    over = d > 0.0
    sq = jnp.sqrt(jnp.where(over, d, 1.0))
    decay = jnp.where(over, wn * (zeta - sq), zeta * wn)
    wd = jnp.sqrt(jnp.where(over, 1.0, -d)) * wn
    wd = jnp.where(over, 0.0, wd)
    slowest = jnp.minimum(decay, k3)
    return LoopParameters(
        omega_n=wn,
        zeta=zeta,
        omega_d=wd,
        decay_rate=decay,
        tau_horizontal_s=1.0 / decay,
        tau_azimuth_s=1.0 / k3,
        settling_s=jnp.log(1.0 / tol) / slowest,
    )


class Errors(NamedTuple):
    """Time histories of the closed forms, each (m,) [m/s, rad]; omega_c (m, 3) [rad/s]."""

    dv_e: Array
    dv_n: Array
    phi_e: Array
    phi_n: Array
    phi_u: Array
    omega_c: Array | None = None

    def stack(self) -> Float[Array, "m 5"]:
        """(dv_e, dv_n, phi_e, phi_n, phi_u) as columns, the base states of `error_model`."""
        return jnp.stack([self.dv_e, self.dv_n, self.phi_e, self.phi_n, self.phi_u], axis=-1)


def _zero5(x0):
    return jnp.zeros(5) if x0 is None else f64(x0)[:5]


def schuler_response(lat, alt, t, u, x0=None) -> Errors:
    """Free-INS errors by the paper's eq. (4): undamped Schuler oscillations per channel.

    Each horizontal channel is dV_ddot = -nu^2 dV + g eps (R_N + h for East, R_M + h for
    North; all Earth-rate couplings dropped):
        dV_E = R eps_N (1 - cos nu t) + (da_E - g Phi_N0)/nu sin nu t + dV_E0 cos nu t,
        dV_N = -R eps_E (1 - cos nu t) + (da_N + g Phi_E0)/nu sin nu t + dV_N0 cos nu t,
    tilts from the velocity equations, and the heading error
        Phi_U = Phi_U0 - eps_U t + tanL/R int dV_E + W cosL int Phi_E.

    Regime: W t << 1. The Foucault rotation (W sinL t) and the azimuth coupling
    (W cosL t Phi_U into the tilt) grow linearly, so the relative error is a few times W t:
    a few % at 300 s, tens of % over the paper's 4250 s record.

    **Arguments:**
    - lat [rad], alt [m], t (m,) [s]
    - u: (eps_E, eps_N, eps_U [rad/s], da_E, da_N, da_U [m/s^2]); da_U is ignored
    - x0: optional initial (dv_e, dv_n, phi_e, phi_n, phi_u) [m/s, rad]

    **Returns:** `Errors` (omega_c None).
    """
    t, u, x = f64(t), f64(u), _zero5(x0)
    r_m, r_n = earth.radii(f64(lat))
    g = earth.gravity(lat, alt)
    s, c = jnp.sin(lat), jnp.cos(lat)

    def channel(r, a, b, y0):  # y = a (1 - cos) + b sin + y0 cos, its integral, derivative
        nu = jnp.sqrt(g / r)
        cs, sn = jnp.cos(nu * t), jnp.sin(nu * t)
        y = a * (1 - cs) + b * sn + y0 * cs
        yd = a * nu * sn + b * nu * cs - y0 * nu * sn
        yi = a * (t - sn / nu) + b * (1 - cs) / nu + y0 * sn / nu
        return y, yd, yi

    re, rn_ = r_n + alt, r_m + alt
    ve, ve_d, ve_i = channel(re, re * u[1], (u[3] - g * x[3]) / jnp.sqrt(g / re), x[0])
    vn, vn_d, _ = channel(rn_, -rn_ * u[0], (u[4] + g * x[2]) / jnp.sqrt(g / rn_), x[1])
    phi_n = (u[3] - ve_d) / g
    phi_e = (vn_d - u[4]) / g
    int_phi_e = (vn - x[1] - u[4] * t) / g
    phi_u = x[4] - u[2] * t + s / c / re * ve_i + earth.RATE * c * int_phi_e
    return Errors(ve, vn, phi_e, phi_n, phi_u)


def nav_to_body(eps_n: Vec3, roll, pitch, heading, small_angle: bool = False) -> Vec3:
    """Body-axis gyro biases from navigation-frame drifts, eqs. (5)-(8): b = C_bn eps.

    `small_angle=False`: the full DCM of eq. (6), C_nb = Rz(-heading) Rx(pitch) Ry(roll).
    `small_angle=True`: eqs. (7)-(8), C_bn ~ I - [a x] with a = (pitch, roll, -heading)
    (first order in the angles; error of order angle^2 |eps|).

    **Arguments:** eps_n (3,) [rad/s]; roll, pitch, heading [rad].

    **Returns:** b (3,) [rad/s], RFU body axes.
    """
    from ..nav.rotations import cross, dcm_from_euler

    eps_n = f64(eps_n)
    if small_angle:
        a = jnp.stack([f64(pitch), f64(roll), -f64(heading)])
        return eps_n - cross(a, eps_n)
    return dcm_from_euler(f64(roll), f64(pitch), f64(heading)).T @ eps_n


def _second_order(wn2, sigma, t, z0, zd0):
    """z with z'' + 2 sigma z' + wn2 z = 0, z(0) = z0, z'(0) = zd0, and z' (any damping)."""
    wd2 = wn2 - sigma**2
    small = jnp.abs(wd2) < 1e-30
    wd = jnp.sqrt(jnp.where(small, 1.0, wd2) + 0j)
    cs = jnp.where(small, 1.0, jnp.real(jnp.cos(wd * t)))
    sc = jnp.where(small, t, jnp.real(jnp.sin(wd * t) / wd))  # sin(wd t)/wd, entire in wd2
    e = jnp.exp(-sigma * t)
    a = zd0 + sigma * z0
    z = e * (z0 * cs + a * sc)
    zd = -sigma * z + e * (-z0 * wd2 * sc + a * cs)
    return z, zd


def damped_response(gains, lat, alt, t, u, x0=None) -> Errors:
    """Controlled errors by the paper's eq. (10): decoupled damped loops.

        dV_E'' + K1 dV_E' + omega_E^2 dV_E = g eps_N,   omega_E^2 = g/(R_N+h) + K2 g,
        dV_N'' + K1 dV_N' + omega_N^2 dV_N = -g eps_E,  omega_N^2 = g/(R_M+h) + K2 g,
        Phi_U' + K3 Phi_U = dV_E,ss tanL/(R_N+h) - eps_U,
    with constant accelerometer errors (they drop out of (10) and set the tilts) and the
    tilts from the velocity equations: Phi_N = (da_E - K1 dV_E - dV_E')/g,
    Phi_E = (dV_N' - da_N + K1 dV_N)/g. The tanL forcing is taken at its steady value
    (it is ~1e-5 of eps_U). Any damping (under-, critically or over-damped).

    Regime: the Earth-rate couplings dropped here (W sinL between the channels, W cosL between
    tilt and azimuth, W dlat) are small against the loop rates: K1, K3, omega_n >> W =
    7.3e-5 1/s. Paper gains: agreement with the full F(K) to ~1e-3 of the peak. With loops
    as slow as the Earth rate they fail.

    **Arguments:**
    - gains: `control.Gains`; lat [rad]; alt [m]; t (m,) [s]
    - u: (eps_E, eps_N, eps_U [rad/s], da_E, da_N, da_U [m/s^2])
    - x0: optional initial (dv_e, dv_n, phi_e, phi_n, phi_u)

    **Returns:** `Errors` with omega_c (m, 3) = (-K2 dV_N, K2 dV_E, -K3 Phi_U) [rad/s].
    """
    t, u, x = f64(t), f64(u), _zero5(x0)
    k1, k2, k3 = f64(gains.k1), f64(gains.k2), f64(gains.k3)
    r_m, r_n = earth.radii(f64(lat))
    re, rn_ = r_n + alt, r_m + alt
    g = earth.gravity(lat, alt)
    wn2_e, wn2_n = g / re + k2 * g, g / rn_ + k2 * g
    ss = steady_state(gains, lat, alt, u)
    ze, zed = _second_order(wn2_e, 0.5 * k1, t, x[0] - ss.dv_e, -g * x[3] + u[3] - k1 * x[0])
    zn, znd = _second_order(wn2_n, 0.5 * k1, t, x[1] - ss.dv_n, g * x[2] + u[4] - k1 * x[1])
    ve, vn = ss.dv_e + ze, ss.dv_n + zn
    phi_n = (u[3] - k1 * ve - zed) / g
    phi_e = (znd - u[4] + k1 * vn) / g
    phi_u = ss.phi_u + (x[4] - ss.phi_u) * jnp.exp(-k3 * t)
    omega_c = jnp.stack([-k2 * vn, k2 * ve, -k3 * phi_u], axis=-1)
    return Errors(ve, vn, phi_e, phi_n, phi_u, omega_c)


def steady_state(gains, lat, alt, u) -> Errors:
    """Steady state of the damped loops, eqs. (11)-(13) (scalars; omega_c shape (3,)).

        dV_E = g eps_N / omega_E^2 -> eps_N / K2,   dV_N = -g eps_E / omega_N^2 -> -eps_E / K2,
        Phi_N = (da_E - K1 dV_E) / g,   Phi_E = -(da_N - K1 dV_N) / g,
        Phi_U = (dV_E tanL/(R_N+h) - eps_U) / K3 -> -eps_U / K3,
        omega_c = (-K2 dV_N, K2 dV_E, -K3 Phi_U) -> (eps_E, eps_N, eps_U)   (eq. (11)),
    the arrows being the paper's limit K2 g >> nu^2 (then omega_c_N = eps_N K2 g/omega_E^2
    differs from eps_N by nu^2 / (K2 g): 1.2e-5 for the paper's K2, 14 % for K2 = 1e-6).
    Earth-rate couplings are dropped (relative effect ~ W / K and W Phi / eps, ~1e-4 for the
    paper's gains and biases). The largest of them on a bench is W cosL Phi_E in the azimuth
    loop: omega_c_U really settles to eps_U - W cosL Phi_E, with Phi_E ~ -da_N / g, i.e.
    8e-4 deg/h per 0.1 mg of North accelerometer error.

    **Arguments:** gains; lat [rad]; alt [m]; u (6,) [rad/s, m/s^2].

    **Returns:** `Errors` of scalars, omega_c (3,) [rad/s].
    """
    u = f64(u)
    k1, k2, k3 = f64(gains.k1), f64(gains.k2), f64(gains.k3)
    r_m, r_n = earth.radii(f64(lat))
    re, rn_ = r_n + alt, r_m + alt
    g = earth.gravity(lat, alt)
    ve = g * u[1] / (g / re + k2 * g)
    vn = -g * u[0] / (g / rn_ + k2 * g)
    phi_n = (u[3] - k1 * ve) / g
    phi_e = -(u[4] - k1 * vn) / g
    phi_u = (ve * jnp.tan(lat) / re - u[2]) / k3
    omega_c = jnp.stack([-k2 * vn, k2 * ve, -k3 * phi_u])
    return Errors(ve, vn, phi_e, phi_n, phi_u, omega_c)


def discrete_model(
    lat, alt, gains, dt: float, *, position: bool = True, vertical: bool = False
) -> tuple[Float[Array, "n n"], Float[Array, "n 6"]]:
    """Transition matrix of one sampling interval as `sins.run` steps it: the free error
    dynamics F0 exactly, the control terms of eq. (9) computed from the state at the start
    of the interval and held over it (zero-order hold):

        A = e^{F0 dt} + int_0^dt e^{F0 s} ds (F(K) - F0).

    This is what makes the sampled loop pass a constant drift to omega_c with gain exactly 1
    (the mechanization's explicit feedback), where expm(F(K) dt) would give
    K dt / (1 - e^{-K dt}) ~ 1 + K3 dt / 2 (0.5 % for K3 = 1, dt = 0.01 s).

    **Arguments:** lat [rad]; alt [m]; gains (`control.Gains` or None); dt [s]; position,
    vertical as in `error_model`.

    **Returns:** `(A, G)`: A (n, n), and G of `error_model` (the increment noise of one
    interval, w [rad, m/s], kicks the state by G w).
    """
    phi0, fb, _, G = sampled_blocks(lat, alt, gains, dt, position, vertical)
    return phi0 + fb, G


def discrete_input_model(
    lat, alt, gains, dt: float, *, position: bool = True, vertical: bool = False
) -> tuple[Float[Array, "n n"], Float[Array, "n 6"]]:
    """`discrete_model`'s A with the response to constant inputs over one interval:
    x_{k+1} = A x_k + B u, B = int_0^dt e^{F0 s} ds G (n, 6), u (6,) [rad/s, m/s^2]."""
    phi0, fb, B, _ = sampled_blocks(lat, alt, gains, dt, position, vertical)
    return phi0 + fb, B


_TAYLOR_DEGREE = 16
_MAX_SQUARINGS = 16


def _loop(xp, body, carry, xs):
    """carry = body(carry, x) for x in xs: one `lax.scan` in jax.numpy (a compiled loop,
    small whatever its length), a Python loop in NumPy."""
    if xp is jnp:
        return jax.lax.scan(lambda c, x: (body(c, x), None), carry, xs)[0]
    for x in xs:
        carry = body(carry, x)
    return carry


def _t(x):
    """Transpose of the last two axes (a matrix, or a batch of them)."""
    return x.swapaxes(-1, -2)


def expm(M: Float[Array, "n n"]) -> Float[Array, "n n"]:
    """Matrix exponential by scaling and squaring a degree-16 Taylor polynomial: M is scaled
    by 2^-s to a 1-norm <= 1/2 (truncation < 0.5^17 / 17! ~ 2e-20 relative), the polynomial
    is evaluated by Horner's rule, and the result squared s times (s <= 16: 1-norms up to
    32768, far beyond any sampled loop here). Both loops are `lax.scan`s of fixed length, so
    it is jit-compiled small and differentiable in M. A NumPy M (or a batch (..., n, n)) is
    exponentiated by the same steps in NumPy, with no compilation.

    Why not `jax.scipy.linalg.expm`: its Pade branches (several solves, a `cond` over the
    norm) are compiled into every program that holds one (the tuner's objective, the
    read-out covariance, the start response, the Kalman model); this is two short scans
    (the compile times are in benchmarks/RESULTS.md). Against it: equal to 4e-16 relative
    for 1-norms up to 0.1, 4e-15 at 1, 3e-13 at 200 (random 16 x 16 matrices;
    tests/test_analytic.py), gradients equal.
    """
    xp = array_module(M)
    M = xp.asarray(M, dtype=xp.float64)
    norm = xp.max(xp.sum(xp.abs(M), axis=-2), axis=-1)
    s = xp.clip(xp.ceil(xp.log2(xp.maximum(norm, 1e-300) / 0.5)), 0, _MAX_SQUARINGS)
    s = s[..., None, None]
    A = M / 2.0**s
    eye = xp.eye(M.shape[-1], dtype=M.dtype)
    horner = lambda E, k: eye + (A @ E) / k
    E = _loop(xp, horner, eye, xp.arange(_TAYLOR_DEGREE, 0, -1, dtype=M.dtype))
    square = lambda E, i: xp.where(i < s, E @ E, E)
    if xp is jnp:
        return _loop(xp, square, E, xp.arange(_MAX_SQUARINGS))
    # NumPy: no more squarings than the batch's largest s; the lanes a `where` discards may
    # overflow without harm
    with np.errstate(over="ignore", invalid="ignore"):
        return _loop(xp, square, E, range(int(np.max(s, initial=0))))


def sampled_blocks(lat, alt, gains, dt, position: bool, vertical: bool):
    """e^{F0 dt}, int_0^dt e^{F0 s} ds (F(K) - F0) (the held feedback's part of A),
    int_0^dt e^{F0 s} ds G, and G: all from one exponential of the augmented
    [[F0, F(K) - F0, G], 0] (Van Loan), the one construction behind `discrete_model`,
    `discrete_input_model` and the read-out covariance. NumPy numbers and gains (which may
    hold a batch of sets) compute it in NumPy, batch axes first."""
    xp = array_module(lat, alt, dt, *jax.tree.leaves(gains))
    if xp is jnp:
        F0, G = error_model(lat, alt, None, position=position, vertical=vertical)
        FK, _ = error_model(lat, alt, gains, position=position, vertical=vertical)
    else:
        F0, G = _error_model(np, lat, alt, None, position, vertical)
        FK, _ = _error_model(np, lat, alt, gains, position, vertical)
    n, batch = F0.shape[-1], FK.shape[:-2]
    top = [xp.broadcast_to(F0, FK.shape), FK - F0, xp.broadcast_to(G, batch + G.shape)]
    M = xp.concatenate(
        [xp.concatenate(top, axis=-1), xp.zeros(batch + (n + 6, 2 * n + 6))], axis=-2
    )
    E = expm(M * xp.asarray(dt, dtype=xp.float64))
    return E[..., :n, :n], E[..., :n, n : 2 * n], E[..., :n, 2 * n :], G


def binary_power(A, n, bits: int, Q=None):
    """(A^n, sum_{j<n} A^j Q A^j^T) for an integer n < 2^bits that may be traced: binary
    powering (square and multiply): about 4 bits matrix products instead of n steps. With
    Q None, only A^n (and None). NumPy A (or a batch (..., m, m), with n of the batch's
    shape) in NumPy.

    The pair composes as steps do: a steps then b steps of z -> A z + w (cov w = Q) from
    z_0 give z = F_b F_a z_0 + ..., cov F_b S_a F_b^T + S_b. The doubling (F, S) -> (F^2,
    S + F S F^T) is exact, so the result equals the step-by-step propagation to rounding
    (tested against it in tests/test_analytic.py)."""
    xp = array_module(A, n, Q)
    A = xp.asarray(A, dtype=xp.float64)
    n = xp.asarray(n).astype(xp.int32)[..., None, None]
    eye = xp.eye(A.shape[-1])

    def body(carry, i):
        Fp, Sp, Fa, Sa = carry  # a block of 2^i steps; the steps taken so far
        take = xp.bitwise_and(xp.right_shift(n, i), 1) == 1
        Fa = xp.where(take, Fp @ Fa, Fa)
        if Q is not None:
            Sa = xp.where(take, Fp @ Sa @ _t(Fp) + Sp, Sa)
            Sp = Sp + Fp @ Sp @ _t(Fp)
        return Fp @ Fp, Sp, Fa, Sa

    S0 = None if Q is None else xp.asarray(Q, dtype=xp.float64)
    carry = (A, S0, eye, None if Q is None else xp.zeros_like(A))
    if xp is not jnp:  # NumPy: no more bits than the largest n has
        bits = min(bits, int(np.max(n, initial=0)).bit_length())
    _, _, F, S = _loop(xp, body, carry, xp.arange(bits, dtype=xp.int32))
    return F, S


def window_mean_response(
    lat, alt, gains, dt, x0, u, *, k0, n_ctrl, position: bool = False
) -> Float[Array, "c 3"]:
    """Mean of omega_c_n = H x_k over the samples k0 <= k < n_ctrl of the sampled loop
    (`discrete_input_model`, as `sins.run` steps it) started at x0 with constant inputs u,
    for c cases at once: x0 (c, n), u (c, 6); k0, n_ctrl and dt may be traced (n_ctrl < 2^26).
    With every argument a NumPy array or number it is computed in NumPy, with no compilation,
    for a batch of gain sets at once if the gains (and k0) hold one: (..., c, 3).

    What `discrete_response` rows k0 .. n_ctrl-1 through H average to, by binary powering of
    the augmented transition z = (x, sum of H x, u): O(log n_ctrl) products instead of
    n_ctrl steps.
    """
    xp = array_module(lat, alt, dt, x0, u, k0, n_ctrl, *jax.tree.leaves(gains))
    A, B = discrete_input_model(lat, alt, gains, dt, position=position)
    H = control_matrix(gains, position=position)
    n, batch = A.shape[-1], A.shape[:-2]
    zero = lambda rows, cols: xp.zeros(batch + (rows, cols))
    eye = lambda a, b: xp.broadcast_to(xp.eye(9)[a:b], batch + (b - a, 9))  # rows a..b-1 of I
    row = lambda *blocks: xp.concatenate(blocks, axis=-1)
    top = row(A, zero(n, 3), B)
    T1 = xp.concatenate([top, row(zero(9, n), eye(0, 9))], axis=-2)
    T2 = xp.concatenate(
        [top, row(xp.broadcast_to(H, batch + H.shape[-2:]), eye(0, 3)), row(zero(6, n), eye(3, 9))],
        axis=-2,
    )
    k0 = xp.asarray(k0).astype(xp.int32)
    F1, _ = binary_power(T1, k0, MAX_WINDOW_BITS)
    F2, _ = binary_power(T2, n_ctrl - k0, MAX_WINDOW_BITS)
    x0, u = xp.asarray(x0, dtype=xp.float64), xp.asarray(u, dtype=xp.float64)
    z0 = xp.concatenate([x0, xp.zeros((x0.shape[0], 3)), u], axis=1)
    zk = z0 @ _t(F2 @ F1)
    return zk[..., n : n + 3] / xp.asarray(n_ctrl - k0)[..., None, None]


def start_cases(lat, alt, align_s):
    """Initial states (dV_E, dV_N, Phi_E, Phi_N, Phi_U) of the control run (6, 5) that the
    start of a real base leaves, per unit source: a tilt Phi_E, Phi_N of the base between
    leveling and control (2), and a vibration velocity (4): w_c, the base's velocity when
    control starts (East, North), is a velocity error -w_c, and with w_0 the one when
    leveling started (East, North) it tilts the leveling, which levels the mean specific
    force (w_c - w_0) / T_al: Phi_N = +dF_E / g, Phi_E = -dF_N / g."""
    gt = earth.gravity(lat, alt) * align_s
    unit = np.zeros((6, 5))  # the parts that do not scale with 1 / (g T_al)
    unit[0, 2], unit[1, 3] = 1.0, 1.0  # tilt E, N
    unit[2, 0], unit[3, 1] = -1.0, -1.0  # w_c East, North as velocity errors
    tilt = np.zeros((6, 5))  # the leveling's tilt per unit specific force x g T_al
    tilt[2, 3], tilt[3, 2] = 1.0, -1.0  # w_c East, North
    tilt[4, 3], tilt[5, 2] = -1.0, 1.0  # w_0 East, North
    xp = array_module(lat, alt, align_s)
    return xp.asarray(unit) + xp.asarray(tilt) / gt


def start_response(lat, alt, gains, dt, *, k0, n_ctrl, align_s) -> Float[Array, "3 6"]:
    """The window read-out's response (mean of omega_c_n over samples k0 <= k < n_ctrl, nav
    axes) to each unit source of `start_cases`: columns tilt E, N, then w_c E, N, w_0 E,
    N. For sources of RMS a (tilt) and w (vibration) per axis the read-out's covariance is
    a^2 R[:, :2] R[:, :2]^T + w^2 R[:, 2:] R[:, 2:]^T. NumPy arguments compute it in NumPy
    (no compilation); JAX ones trace it (call it under `jax.jit`)."""
    xp = array_module(lat, alt, dt, k0, n_ctrl, align_s, *jax.tree.leaves(gains))
    x0 = start_cases(lat, alt, align_s)
    u = xp.zeros((6, 6))
    return _t(window_mean_response(lat, alt, gains, dt, x0, u, k0=k0, n_ctrl=n_ctrl))


@eqx.filter_jit
def discrete_response(
    lat,
    alt,
    gains,
    dt: float,
    x0: Float[Array, " n"],
    u: Float[Array, "6"],
    *,
    n_steps: int,
    position: bool = True,
    vertical: bool = False,
) -> Float[Array, "n_steps+1 n"]:
    """Sampled solution for constant inputs, stepped as `sins.run` steps the SINS.

    x_{k+1} = A x_k + b, A of `discrete_model` (feedback from the state at the start of
    each interval, held over it) and b = int_0^dt e^{F0 s} ds G u; by `lax.scan`.

    **Arguments:** lat [rad]; alt [m]; gains or None; dt [s]; x0 (n,); u (6,)
    [rad/s, m/s^2]; n_steps; position, vertical as in `error_model`.

    **Returns:** x_0 .. x_n_steps, shape (n_steps + 1, n): x_k is the error at t = k dt, the
    state from which `sins.run(...).omega_c_n[k]` is computed.
    """
    A, B = discrete_input_model(lat, alt, gains, dt, position=position, vertical=vertical)
    b = B @ f64(u)

    def step(x, _):
        x = A @ x + b
        return x, x

    _, xs = jax.lax.scan(step, f64(x0), None, length=n_steps)
    return jnp.concatenate([f64(x0)[None], xs])


def lyapunov(F: Float[Array, "n n"], Q: Float[Array, "n n"]) -> Float[Array, "n n"]:
    """Solve F P + P F^T + Q = 0 (continuous Lyapunov; F must be stable) by the Kronecker
    form (I x F + F x I) vec P = -vec Q. For the small models here (n <= 9)."""
    n = F.shape[0]
    eye = jnp.eye(n)
    A = jnp.kron(eye, F) + jnp.kron(F, eye)
    p = jnp.linalg.solve(A, -Q.reshape(-1))
    P = p.reshape(n, n)
    return 0.5 * (P + P.T)


def _noise_q(arw, vrw):
    return jnp.concatenate([jnp.full(3, f64(arw) ** 2), jnp.full(3, f64(vrw) ** 2)])


def readout_covariance(
    gains,
    lat,
    arw,
    vrw,
    *,
    settle_s: float,
    control_s: float,
    dt: float,
    alt=0.0,
    c_nb: Mat33 | None = None,
    position: bool = True,
    vel_jitter=0.0,
    wander_sigma=0.0,
    wander_tau_s=1.0,
) -> Mat33:
    """Covariance of the eq. (14) read-out averaged over a window, under white sensor noise
    and an optional Gauss-Markov drift wander.

    The read-out is the mean of omega_c over the samples k0 <= k < n_ctrl,
    k0 = `control.window_start(settle_s, dt)`, n_ctrl = round(control_s/dt) (the samples
    `sins.run(...).omega_c_n[k0:n_ctrl]`, computed from the state at the start of each
    interval), rotated to body axes: b = C_bn mean(omega_c).
    The run starts from known initial errors (they only shift the mean), and each interval
    adds independent increment noise of std ARW sqrt(dt) [rad] per gyro axis and VRW sqrt(dt)
    [m/s] per accelerometer axis, as `imu.apply_errors` does; it kicks the state by G w. So

        x_{k+1} = A x_k + G w_k,  A = `discrete_model` (feedback held over each interval,
                                       as `sins.run` applies it),  cov w_k = diag(ARW^2, VRW^2) dt,

    propagated exactly with the running sum s of H x_k (an augmented state), by binary
    powering of the two time-invariant segments (before and after k0; `binary_power`).
    Differentiable in the gains (for tuning in log K) and in ARW, VRW.

    **Arguments:**
    - gains: `control.Gains`; lat [rad]; alt [m]
    - arw [rad/sqrt(s)], vrw [m/s/sqrt(s)]: one figure or three (per navigation axis)
    - settle_s: start of the averaging [s] (may be traced); control_s: end [s] and run
      length; dt: sampling interval [s] (both concrete)
    - c_nb: bench attitude (body-axis output); default identity (level, North)
    - position: include dlat, dlon (negligible over a minute)
    - vel_jitter [m/s]: a horizontal velocity of the base that is white from sample to
      sample, one figure or two (East, North) (vibration of a parked vehicle: real motion,
      bounded, which the loop takes for a velocity error; it kicks the state through the
      feedback and adds H E w_k to each read-out sample, see `readout_covariance_arrays`)
    - wander_sigma [rad/s], wander_tau_s [s]: a first-order Gauss-Markov drift b_k per
      navigation axis (one figure or three: E, N, U), stationary when control starts and
      held over each interval as `imu.gauss_markov` draws it: b_{k+1} = a b_k + w_k,
      a = e^{-dt/tau}. It enters the loop as a drift does (x_{k+1} = A x_k + B_g b_k), so
      this is the window mean's spread *against the constant bias*, the loop's filtering
      included (0: none)

    **Returns:** (3, 3) covariance of the body-axis read-out [(rad/s)^2].
    """
    n_ctrl = int(round(control_s / dt))
    if not 0 < n_ctrl < 2**MAX_WINDOW_BITS:
        raise ValueError(f"control_s / dt = {n_ctrl} samples: need 1 to 2^{MAX_WINDOW_BITS} - 1")
    c = jnp.eye(3) if c_nb is None else f64(c_nb)
    n_ctrl = jnp.asarray(n_ctrl, dtype=jnp.int32)  # traced: every window length, one compilation
    window = dict(settle_s=f64(settle_s), dt=f64(dt), c=c, n_ctrl=n_ctrl)
    return _readout_covariance_jit(
        f64(lat), f64(alt), gains, f64(arw), f64(vrw), **window, vel_jitter=f64(vel_jitter),
        wander_sigma=jnp.broadcast_to(f64(wander_sigma), (3,)), wander_tau_s=f64(wander_tau_s),
        position=position,
    )  # fmt: skip


# Windows up to 2^26 samples (an hour at 18 kHz): `binary_power` runs over this many binary
# digits whatever the length, so that windows of every length share one compilation.
MAX_WINDOW_BITS = 26


def readout_covariance_arrays(
    lat, alt, gains, arw, vrw, *, settle_s, dt, c, n_ctrl, vel_jitter=0.0, position,
    wander_sigma=0.0, wander_tau_s=1.0,
):  # fmt: skip
    """`readout_covariance` on arrays, n_ctrl (the window's sample count) included: traceable,
    so that a tuner over windows, latitudes and noise compiles once."""
    phi0, fb, Bu, G = sampled_blocks(lat, alt, gains, dt, position, False)
    A = phi0 + fb  # `discrete_model`
    H = control_matrix(gains, position=position)
    n = A.shape[0]
    Qd = G @ jnp.diag(_noise_q(arw, vrw) * dt) @ G.T
    k0 = window_start(settle_s, dt)
    # augmented state (x, s, b): x the loop's errors, s the running sum of H x_k over the
    # window, b the wander drift per navigation axis (a Gauss-Markov AR(1) at the sampling
    # rate, held over each interval: B_g = the gyro columns of the constant-input response)
    m, ib = n + 6, slice(n + 3, n + 6)
    a = jnp.exp(-dt / wander_tau_s)
    wvar = jnp.broadcast_to(f64(wander_sigma) ** 2, (3,))
    Qa = jnp.zeros((m, m)).at[:n, :n].set(Qd).at[ib, ib].set(jnp.diag(wvar * (1.0 - a * a)))
    base = jnp.zeros((m, m)).at[:n, :n].set(A).at[n : n + 3, n : n + 3].set(jnp.eye(3))
    base = base.at[ib, ib].set(a * jnp.eye(3)).at[:n, ib].set(Bu[:, :3])
    Hs = jnp.zeros((m, m)).at[n : n + 3, :n].set(H)
    # velocity jitter w_k (white, per horizontal axis): the loop reads dV + w_k, so the
    # feedback of interval k kicks the state by (A - e^{F0 dt}) E w_k and the read-out
    # sample is H (x_k + E w_k), E putting w on dV_E, dV_N (states 0, 1)
    E = jnp.zeros((n, 2)).at[0, 0].set(1.0).at[1, 1].set(1.0)
    kick = fb @ E
    g1 = jnp.zeros((m, 2)).at[:n].set(kick)
    g2 = g1.at[n : n + 3].set(H @ E)
    vj2 = jnp.broadcast_to(f64(vel_jitter) ** 2, (2,))[None, :]  # per horizontal axis
    Q1, Q2 = Qa + (g1 * vj2) @ g1.T, Qa + (g2 * vj2) @ g2.T

    # k0 steps without summing, then n_ctrl - k0 summing H x_k: binary powering of each
    # time-invariant segment (`binary_power`; exact, O(log n_ctrl) products), from P_0: the
    # errors at rest, the wander at its steady state (it runs through leveling, which uses
    # the accelerometers alone)
    k0i = k0.astype(jnp.int32)
    F1, S1 = binary_power(base, k0i, MAX_WINDOW_BITS, Q1)
    F2, S2 = binary_power(base + Hs, n_ctrl - k0i, MAX_WINDOW_BITS, Q2)
    P0 = jnp.zeros((m, m)).at[ib, ib].set(jnp.diag(wvar))
    F = F2 @ F1
    P = F @ P0 @ F.T + F2 @ S1 @ F2.T + S2
    cnt = n_ctrl - k0
    S = P[n : n + 3, n : n + 3] / (cnt * cnt)
    return c.T @ S @ c


_readout_covariance_jit = eqx.filter_jit(readout_covariance_arrays)


def readout_covariance_asymptotic(gains, lat, arw, vrw, averaging_s, alt=0.0) -> Mat33:
    """Long-window limit of `readout_covariance`: S(0) / T in navigation axes [(rad/s)^2].

    For a window T much longer than the loop time constants, the mean of omega_c = H x has
    the variance of its spectral density at zero frequency over T:
    H F^-1 G Q G^T F^-T H^T / T, F = F(K) without position states (stable). The loop passes
    gyro noise at DC with unit gain and blocks accelerometer noise, so this tends to
    ARW^2 / T per axis, the averaging limit N / sqrt(T) of SUMMARY.md.

    **Arguments:** gains; lat [rad]; arw [rad/sqrt(s)]; vrw [m/s/sqrt(s)];
    averaging_s [s]; alt [m].
    """
    F, G = error_model(lat, alt, gains, position=False)
    H = control_matrix(gains, position=False)
    D = H @ jnp.linalg.solve(F, G)
    return D @ jnp.diag(_noise_q(arw, vrw)) @ D.T / f64(averaging_s)


def stationary_covariance(gains, lat, arw, vrw, alt=0.0) -> Float[Array, "5 5"]:
    """Steady-state covariance of the 5 controlled states under white noise, from the
    continuous Lyapunov equation F P + P F^T + G Q G^T = 0 (F = F(K), no position states)
    [SI^2]. The instantaneous read-out has covariance H P H^T (`control_matrix`)."""
    F, G = error_model(lat, alt, gains, position=False)
    return lyapunov(F, G @ jnp.diag(_noise_q(arw, vrw)) @ G.T)


__all__ = [
    "state_names",
    "error_model",
    "control_matrix",
    "nav_inputs",
    "response",
    "mode_periods",
    "loop_parameters",
    "schuler_response",
    "nav_to_body",
    "damped_response",
    "steady_state",
    "discrete_model",
    "discrete_input_model",
    "discrete_response",
    "binary_power",
    "window_mean_response",
    "lyapunov",
    "readout_covariance",
    "readout_covariance_asymptotic",
    "stationary_covariance",
]

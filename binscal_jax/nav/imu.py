"""Sensor error model, eq. (1) of the paper, applied to clean IMU increments.

    omega~ = (I + S_g + Gamma_g) omega + b_g + n_g,   f~ = (I + S_a + Gamma_a) f + b_a + n_a

`ImuErrors` holds everything in SI. The white noises are angle and velocity random walks
(ARW [rad/sqrt(s)], VRW [m/s/sqrt(s)]): over an interval dt the increment noise has standard
deviation ARW*sqrt(dt). Bias instability is a first-order Gauss-Markov process per axis with
standard deviation `*_bi_sigma` and correlation time `*_bi_tau`, sampled exactly in discrete
time. All randomness comes from an explicit `jax.random` key; the noise is pre-sampled.

Increments are integrals over each interval, so a constant bias b adds b*dt and the
scale-factor/cross-coupling matrix multiplies the clean increment.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .. import units
from .frames import body_to_rfu


class ImuErrors(eqx.Module):
    """Gyro and accelerometer errors of eq. (1), SI units, body axes of the record.

    **Fields:**
    - gyro_bias: constant gyro bias b_g [rad/s]
    - gyro_scale: scale-factor errors, diagonal of S_g [-]
    - gyro_cross: cross-coupling Gamma_g, 3x3 with zero diagonal [-]
    - accel_bias: b_a [m/s^2]; accel_scale, accel_cross likewise
    - arw: angle random walk [rad/sqrt(s)]; vrw: velocity random walk [m/s/sqrt(s)]
    - gyro_bi_sigma [rad/s], gyro_bi_tau [s]; accel_bi_sigma [m/s^2], accel_bi_tau [s]:
      Gauss-Markov bias instability, sigma one figure or one per axis (0 disables it)
    """

    gyro_bias: Float[Array, "3"]
    gyro_scale: Float[Array, "3"]
    gyro_cross: Float[Array, "3 3"]
    accel_bias: Float[Array, "3"]
    accel_scale: Float[Array, "3"]
    accel_cross: Float[Array, "3 3"]
    arw: Float[Array, ""]
    vrw: Float[Array, ""]
    gyro_bi_sigma: Float[Array, ""]
    gyro_bi_tau: Float[Array, ""]
    accel_bi_sigma: Float[Array, ""]
    accel_bi_tau: Float[Array, ""]

    def __check_init__(self):
        for name in ("gyro_bias", "gyro_scale", "accel_bias", "accel_scale"):
            if jnp.shape(getattr(self, name)) != (3,):
                raise ValueError(f"ImuErrors.{name} must have shape (3,)")
        for name in ("gyro_cross", "accel_cross"):
            if jnp.shape(getattr(self, name)) != (3, 3):
                raise ValueError(f"ImuErrors.{name} must have shape (3, 3)")

    @property
    def gyro_matrix(self) -> Float[Array, "3 3"]:
        """I + S_g + Gamma_g (diagonal of Gamma ignored)."""
        return _error_matrix(self.gyro_scale, self.gyro_cross)

    @property
    def accel_matrix(self) -> Float[Array, "3 3"]:
        return _error_matrix(self.accel_scale, self.accel_cross)


def _error_matrix(scale, cross):
    off = cross * (1.0 - jnp.eye(3))
    return jnp.eye(3) + jnp.diag(scale) + off


def _vec3(x):
    return jnp.broadcast_to(jnp.asarray(x, dtype=float), (3,))


def _cross_matrix(x):
    x = jnp.asarray(x, dtype=float)
    if x.shape == (6,):  # (xy, xz, yx, yz, zx, zy)
        m = jnp.zeros((3, 3))
        idx = ((0, 1), (0, 2), (1, 0), (1, 2), (2, 0), (2, 1))
        for k, (i, j) in enumerate(idx):
            m = m.at[i, j].set(x[k])
        return m
    return jnp.broadcast_to(x, (3, 3)) * (1.0 - jnp.eye(3))


def errors(
    *,
    gyro_bias_deg_h=0.0,
    gyro_scale_ppm=0.0,
    gyro_cross_arcsec=0.0,
    accel_bias_mg=0.0,
    accel_scale_ppm=0.0,
    accel_cross_arcsec=0.0,
    arw_deg_sqrt_h=0.0,
    vrw_m_s_sqrt_h=0.0,
    gyro_bi_deg_h=0.0,
    gyro_bi_tau_s=3600.0,
    accel_bi_mg=0.0,
    accel_bi_tau_s=3600.0,
) -> ImuErrors:
    """Build `ImuErrors` from display units (the form a datasheet uses).

    Biases, scales: a scalar (all axes) or 3 values. Cross-couplings: a scalar (every
    off-diagonal element), 6 values (xy, xz, yx, yz, zx, zy) or a 3x3 matrix [arcsec].
    """
    return ImuErrors(
        gyro_bias=_vec3(gyro_bias_deg_h) * units.DEG_PER_H,
        gyro_scale=_vec3(gyro_scale_ppm) * units.PPM,
        gyro_cross=_cross_matrix(gyro_cross_arcsec) * units.ARCSEC,
        accel_bias=_vec3(accel_bias_mg) * units.MG,
        accel_scale=_vec3(accel_scale_ppm) * units.PPM,
        accel_cross=_cross_matrix(accel_cross_arcsec) * units.ARCSEC,
        arw=jnp.asarray(arw_deg_sqrt_h * units.DEG_PER_SQRT_H, dtype=float),
        vrw=jnp.asarray(vrw_m_s_sqrt_h * units.M_S_PER_SQRT_H, dtype=float),
        gyro_bi_sigma=jnp.asarray(gyro_bi_deg_h * units.DEG_PER_H, dtype=float),
        gyro_bi_tau=jnp.asarray(gyro_bi_tau_s, dtype=float),
        accel_bi_sigma=jnp.asarray(accel_bi_mg * units.MG, dtype=float),
        accel_bi_tau=jnp.asarray(accel_bi_tau_s, dtype=float),
    )


def no_errors() -> ImuErrors:
    """A perfect IMU."""
    return errors()


def gauss_markov(key, n: int, dt: float, sigma, tau) -> Float[Array, "n 3"]:
    """Exact discrete first-order Gauss-Markov sequence, stationary from the first sample.

    x[k+1] = a x[k] + sigma sqrt(1 - a^2) w[k], a = exp(-dt/tau), x[0] ~ N(0, sigma^2);
    sigma one figure or one per axis (3,).
    """
    k0, k1 = jax.random.split(key)
    a = jnp.exp(-dt / tau)
    sigma = jnp.broadcast_to(jnp.asarray(sigma, dtype=float), (3,))
    x0 = sigma * jax.random.normal(k0, (3,))
    w = sigma[None, :] * jnp.sqrt(1.0 - a * a) * jax.random.normal(k1, (n - 1, 3))

    def body(x, wk):
        x = a * x + wk
        return x, x

    _, xs = jax.lax.scan(body, x0, w)
    return jnp.concatenate([x0[None], xs])


def apply_errors(
    errs: ImuErrors,
    dtheta: Float[Array, "n 3"],
    dv: Float[Array, "n 3"],
    dt: float,
    key=None,
) -> tuple[Float[Array, "n 3"], Float[Array, "n 3"]]:
    """Corrupt clean increments [rad, m/s] over intervals of dt [s] with eq. (1).

    `key` is required when any noise or bias instability is non-zero (an explicit PRNG key,
    never a hidden global seed): without one such `errs` raise ValueError rather than drop
    the noise silently (checked when the noise levels are concrete; traced ones, under jit
    or vmap, cannot be checked and need the key in any case). With `key=None` and no noise
    only the deterministic errors are applied.
    """
    dtheta_out = dtheta @ errs.gyro_matrix.T + errs.gyro_bias[None, :] * dt
    dv_out = dv @ errs.accel_matrix.T + errs.accel_bias[None, :] * dt
    if key is None:
        levels = (errs.arw, errs.vrw, errs.gyro_bi_sigma, errs.accel_bi_sigma)
        try:
            noisy = any(float(np.max(np.abs(np.asarray(x)))) > 0.0 for x in levels)
        except jax.errors.TracerArrayConversionError:
            noisy = False
        if noisy:
            raise ValueError(
                "apply_errors: the errors have noise or bias instability but no key was "
                "given; pass key=jax.random.key(SEED) (or zero the noise terms)"
            )
        return dtheta_out, dv_out
    n = dtheta.shape[0]
    kg, ka, kbg, kba = jax.random.split(key, 4)
    sqdt = jnp.sqrt(dt)
    row = lambda x: jnp.reshape(x, (1, -1))  # one figure or one per axis, as a (1, .) row
    dtheta_out = dtheta_out + row(errs.arw) * sqdt * jax.random.normal(kg, (n, 3))
    dv_out = dv_out + row(errs.vrw) * sqdt * jax.random.normal(ka, (n, 3))
    dtheta_out = dtheta_out + dt * gauss_markov(kbg, n, dt, errs.gyro_bi_sigma, errs.gyro_bi_tau)
    dv_out = dv_out + dt * gauss_markov(kba, n, dt, errs.accel_bi_sigma, errs.accel_bi_tau)
    return dtheta_out, dv_out


def apply_errors_in_frame(
    errs: ImuErrors,
    dtheta_rfu: Float[Array, "n 3"],
    dv_rfu: Float[Array, "n 3"],
    dt: float,
    key=None,
    *,
    frame: str = "RFU",
) -> tuple[Float[Array, "n 3"], Float[Array, "n 3"]]:
    """`apply_errors` with `errs` in the axes of `frame` (`frames.BODY_FRAMES`): a sensor's
    biases, scale factors and cross-couplings act on its own axes, so clean RFU increments
    are taken to that frame, corrupted there and brought back to RFU.

    **Arguments:** as `apply_errors`, the increments in RFU body axes [rad], [m/s]; frame:
    the axes `errs` are given in (those of the log a simulation writes).

    **Returns:** the corrupted (dtheta, dv) in RFU body axes.
    """
    m = body_to_rfu(frame)
    th_f, dv_f = apply_errors(errs, jnp.asarray(dtheta_rfu) @ m, jnp.asarray(dv_rfu) @ m, dt, key)
    return th_f @ m.T, dv_f @ m.T


def allan_variance(rate, dt: float, m: int):
    """Overlapping Allan variance per column of `rate` (n, k) at tau = m dt [(rate unit)^2].

    From the integrated signal theta: AVAR = <(theta[i+2m] - 2 theta[i+m] + theta[i])^2> /
    (2 tau^2). White rate noise N gives N^2/tau; a constant rate cancels. NumPy in and out.
    Kept beside allantools (`noise.allan`, the curve `binscal allan` plots) because the
    calibration's noise fits need the variance at a few chosen m on three columns at once,
    in the log reader's path: one cumulative sum, no tau grid of its own; the two agree to
    1e-9 (`tests/test_noise.py`).
    """
    rate = np.asarray(rate)
    theta = np.concatenate([np.zeros((1, rate.shape[1])), np.cumsum(rate * dt, axis=0)])
    if theta.shape[0] <= 2 * m:
        raise ValueError(f"{rate.shape[0]} samples are too few for tau = {m * dt:g} s")
    d = theta[2 * m :] - 2.0 * theta[m:-m] + theta[: -2 * m]
    return np.mean(d * d, axis=0) / (2.0 * (m * dt) ** 2)

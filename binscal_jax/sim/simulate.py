"""Clean IMU increments of a stationary bench, and a simulated (erroneous) bench record.

A bench fixed to the Earth at (lat, lon, h) with attitude C_nb senses the constant body rate
omega_ib^b = C_bn omega_ie^n and the constant specific force f^b = C_bn (0, 0, g). Over an
interval dt the exact raw increments (integrals of the body-axis sensor outputs) are

    dtheta = omega_ib^b dt,   dv = f^b dt.

The mechanization's rotation compensation (1/2 dtheta x dv + 1/6 dtheta x (dtheta x dv))
turns dv into the integral in the axes at the start of the interval (f dt + 1/2 omega x f dt^2
+ 1/6 omega x (omega x f) dt^3 for constant omega and f), and the frame-rotation term
-1/2 zeta x C dv cancels the first order of it in the navigation frame; what is left is
~1e-15 relative. So a clean bench must navigate without drift to float64 rounding.
"""

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .._types import f64
from ..nav import earth, rotations
from ..nav.imu import ImuErrors, apply_errors
from ..nav.rotations import dcm_from_euler, quat_from_dcm
from ..nav.sins import NavState


class Bench(eqx.Module):
    """A stationary bench: site and attitude in SI (lat, lon [rad], alt [m], Euler [rad])."""

    lat: Float[Array, ""]
    lon: Float[Array, ""]
    alt: Float[Array, ""]
    roll: Float[Array, ""]
    pitch: Float[Array, ""]
    heading: Float[Array, ""]

    @property
    def c_nb(self):
        return dcm_from_euler(self.roll, self.pitch, self.heading)

    @property
    def llh(self):
        return jnp.stack([self.lat, self.lon, self.alt])

    def true_state(self) -> NavState:
        return NavState(q_nb=quat_from_dcm(self.c_nb), v_n=jnp.zeros(3), llh=self.llh)


def bench(lat_deg, lon_deg=0.0, alt_m=0.0, roll_deg=0.0, pitch_deg=0.0, heading_deg=0.0):
    """A `Bench` from degrees and metres."""
    d = jnp.pi / 180.0
    return Bench(
        lat=f64(lat_deg) * d,
        lon=f64(lon_deg) * d,
        alt=f64(alt_m),
        roll=f64(roll_deg) * d,
        pitch=f64(pitch_deg) * d,
        heading=f64(heading_deg) * d,
    )


def bench_rates(b: Bench) -> tuple[Float[Array, "3"], Float[Array, "3"]]:
    """True body rate [rad/s] and specific force [m/s^2] of a stationary bench (RFU)."""
    c_bn = b.c_nb.T
    omega_b = c_bn @ earth.omega_ie_n(b.lat)
    f_b = c_bn @ (-earth.gravity_n(b.lat, b.alt))
    return omega_b, f_b


def bench_increments(b: Bench, n: int, dt: float):
    """Exact clean increments (n, 3) [rad], [m/s] of a stationary bench."""
    omega_b, f_b = bench_rates(b)
    dtheta = omega_b * dt
    dv = f_b * dt
    return jnp.broadcast_to(dtheta, (n, 3)), jnp.broadcast_to(dv, (n, 3))


def _time_axis(n: int, dt: float):
    """The end of each of n intervals of dt [s], computed in NumPy (no compilation)."""
    return jnp.asarray(dt * np.arange(1, n + 1, dtype=np.float64))


def bench_record(b: Bench, duration_s: float, rate_hz: float, errs: ImuErrors, key=None):
    """Simulated bench record: time [s] (end of each interval), dtheta, dv with eq. (1)
    errors applied. `key` is needed when `errs` has noise or bias instability. A duration
    or rate that is not a positive finite number, or a record of no sample, is refused
    (`ValueError`)."""
    for name, v in (("duration_s", duration_s), ("rate_hz", rate_hz)):
        if not (isinstance(v, int | float) or jnp.ndim(v) == 0) or not float(v) > 0:
            raise ValueError(f"bench_record: {name} must be a positive number, got {v!r}")
        if not math.isfinite(float(v)):  # concrete Python numbers even under an outer jit
            raise ValueError(f"bench_record: {name} must be finite, got {v!r}")
    n = int(round(duration_s * rate_hz))
    if n < 1:
        raise ValueError(
            f"bench_record: {duration_s:g} s at {rate_hz:g} Hz holds no sample; give more"
        )
    dt = 1.0 / rate_hz
    dtheta, dv = bench_increments(b, n, dt)
    dtheta, dv = apply_errors(errs, dtheta, dv, dt, key)
    return _time_axis(n, dt), dtheta, dv


def bins_tek_errors(key, gyro_bias_deg_h: float = 10.0) -> ImuErrors:
    """A BINS-TEK-class sensor as in the paper's bench experiment: gyro biases of
    `gyro_bias_deg_h` with random signs (and +-20 % random magnitudes), ARW 0.01 deg/sqrt(h),
    accelerometer biases ~0.1 mg, scale factors ~100 ppm, cross-couplings ~20 arcsec,
    VRW 0.005 m/s/sqrt(h). Deterministic for a given key."""
    from ..nav.imu import errors

    k = jax.random.split(key, 7)
    sign = lambda kk, n: jnp.where(jax.random.bernoulli(kk, 0.5, (n,)), 1.0, -1.0)
    mag = 1.0 + 0.2 * jax.random.uniform(k[1], (3,), minval=-1.0, maxval=1.0)
    return errors(
        gyro_bias_deg_h=gyro_bias_deg_h * sign(k[0], 3) * mag,
        gyro_scale_ppm=100.0 * sign(k[2], 3),
        gyro_cross_arcsec=20.0 * sign(k[3], 6),
        accel_bias_mg=0.1 * sign(k[4], 3),
        accel_scale_ppm=100.0 * sign(k[5], 3),
        accel_cross_arcsec=20.0 * sign(k[6], 6),
        arw_deg_sqrt_h=0.01,
        vrw_m_s_sqrt_h=0.005,
    )


def base_wander_increments(b: Bench, key, n: int, dt: float, *, tilt_rad, yaw_rad, tau_s):
    """Clean increments (n, 3) [rad], [m/s] of a bench whose base wanders: a small rotation
    theta(t) of the base (navigation axes: tilt about East and North, yaw about Up) is a
    first-order Gauss-Markov process per axis (std `tilt_rad`, `tilt_rad`, `yaw_rad`,
    correlation time `tau_s`, `imu.gauss_markov`), C_nb(t) = C(theta(t)) C_nb_ref. What a
    parked vehicle or a bench people walk past does: gyros and accelerometers sense the same
    motion (no lever arm, so no translation).

    Over interval k the gyro increment is C_bn(t_mid) omega_ie dt + C_bn(t_mid) (theta_k -
    theta_{k-1}) and the velocity increment C_bn(t_mid) (-g_n) dt, theta_mid the mean of the
    end points: first order in theta; the neglected terms (theta x dtheta / 2, of order
    sigma^2 ~ 1e-8 rad for 20 arcsec) are far below any gyro noise this is used with.
    """
    from ..nav.imu import gauss_markov

    sig = jnp.stack([jnp.asarray(tilt_rad, float)] * 2 + [jnp.asarray(yaw_rad, float)])
    theta = gauss_markov(key, n + 1, dt, 1.0, tau_s) * sig[None, :]
    return base_motion_increments(b, theta, dt)


def base_motion_increments(b: Bench, theta, dt: float):
    """Clean increments (n, 3) [rad], [m/s] of a bench whose base turns by the small
    rotation theta (n + 1, 3) [rad] (navigation axes: tilt about East and North, yaw about
    Up; one row a sample instant) about its reference attitude, C_nb(t) = C(theta(t))
    C_nb_ref, without translation (`base_wander_increments` for the first-order terms)."""
    theta = jnp.asarray(theta, float)
    mid = 0.5 * (theta[1:] + theta[:-1])
    c_nb = jax.vmap(lambda t: rotations.dcm_from_rotvec(t) @ b.c_nb)(mid)
    w_n = earth.omega_ie_n(b.lat)[None, :] * dt + (theta[1:] - theta[:-1])
    f_n = -earth.gravity_n(b.lat, b.alt)
    dtheta = jnp.einsum("kji,kj->ki", c_nb, w_n)
    dv = jnp.einsum("kji,j->ki", c_nb, f_n) * dt
    return dtheta, dv


def disturbed_bench_record(
    b: Bench,
    duration_s: float,
    rate_hz: float,
    errs: ImuErrors,
    key,
    *,
    tilt_arcsec: float = 20.0,
    yaw_arcsec: float = 20.0,
    tau_s: float = 30.0,
):
    """`bench_record` of a base that wanders (`base_wander_increments`, angles in arcsec):
    time [s], dtheta, dv with eq. (1) errors applied."""
    n = int(round(duration_s * rate_hz))
    dt = 1.0 / rate_hz
    k_base, k_imu = jax.random.split(key)
    arcsec = jnp.pi / 180.0 / 3600.0
    dtheta, dv = base_wander_increments(
        b, k_base, n, dt, tilt_rad=tilt_arcsec * arcsec, yaw_rad=yaw_arcsec * arcsec, tau_s=tau_s
    )
    dtheta, dv = apply_errors(errs, dtheta, dv, dt, k_imu)
    return _time_axis(n, dt), dtheta, dv

"""Strapdown mechanization in the local-level ENU frame, scanned over a record of increments.

One step (time t_{k-1} -> t_k, interval dt) with raw increments dtheta_k [rad], dv_k [m/s]
(integrals of body rate and specific force over the interval, no precompensation):

1. Body rotation vector with the two-sample coning correction (previous interval):
   phi_b = dtheta_k + (1/12) dtheta_{k-1} x dtheta_k.
2. Specific-force increment with rotation compensation (to second order) and two-sample
   sculling:
   dv_b = dv_k + 1/2 dtheta_k x dv_k + 1/6 dtheta_k x (dtheta_k x dv_k)
          + (1/12)(dtheta_{k-1} x dv_k + dv_{k-1} x dtheta_k).
3. Mid-interval Earth terms: height predicted half a step ahead, velocity predicted from
   the specific force of this interval, then omega_ie, omega_en, g at the midpoint (the
   latitude of the start point: its half-step change is invisible, see the code).
   zeta = (omega_ie + omega_en + omega_c) dt, omega_c the optional control rate.
4. Velocity: v_k = v_{k-1} + (I - 1/2 [zeta x]) C_nb dv_b
                 + (g - (2 omega_ie + omega_en) x v_mid + a_c) dt.
5. Position: trapezoidal in velocity on the WGS84 radii at mid-interval height.
6. Attitude: q_nb,k = q(-zeta) * q_nb,{k-1} * q(phi_b), renormalised.

The vertical channel is free (pure inertial, unstable with the 2g/R gravity gradient) or held:
altitude clamped to the reference altitude and vertical speed to zero.

The control-rate feedback of eq. (9) of the paper enters as a `Feedback`: a module that maps
the computed state to an extra rotation rate omega_c of the computed navigation frame and an
extra acceleration a_c. Without one the step is the ordinary free-inertial SINS.

References: Savage, *Strapdown Analytics* (2000), ch. 7; Titterton & Weston (2004), ch. 11.
"""

from typing import Literal

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

from . import earth
from ._types import Quat, Vec3
from .io import InputError
from .rotations import (
    cross,
    dcm_from_quat,
    matvec,
    quat_from_step_rotvec,
    quat_multiply,
    quat_normalize,
)

Vertical = Literal["free", "hold"]


class NavState(eqx.Module):
    """Navigation state: attitude, velocity and geodetic position.

    - q_nb: unit quaternion (wxyz) of C_nb, RFU body -> ENU
    - v_n: ENU velocity over the Earth [m/s]
    - llh: latitude [rad], longitude [rad], height above the ellipsoid [m]
    """

    q_nb: Quat
    v_n: Vec3
    llh: Vec3


class Feedback(eqx.Module):
    """An extra rate and acceleration injected into the mechanization (eq. (9) plugs in here).

    Subclasses implement `__call__(state) -> (omega_c_n [rad/s], a_c_n [m/s^2])`.
    """

    def __call__(self, state: NavState) -> tuple[Vec3, Vec3]:
        raise NotImplementedError


class NoFeedback(Feedback):
    """The ordinary free-inertial SINS."""

    def __call__(self, state: NavState) -> tuple[Vec3, Vec3]:
        z = jnp.zeros(3, dtype=state.v_n.dtype)
        return z, z


class NavOutput(eqx.Module):
    """What `run` returns: states at every sample time (initial state first) and the
    feedback rate applied during each interval."""

    states: NavState  # leaves with leading axis n + 1
    omega_c_n: Float[Array, "n 3"]  # [rad/s], zeros without feedback


# The scan carries one flat float64 vector and reads one (n, 6) array: on CPU every separate
# buffer in a while loop costs a copy or a slice per step, and the step is ~1 us in all.
# Layout: q_nb, v_n, llh, previous dtheta, previous dv, omega_c of the last step (output only).
_Q, _V, _LLH, _THP, _DVP = slice(0, 4), slice(4, 7), slice(7, 10), slice(10, 13), slice(13, 16)
_WC = slice(16, 19)
_CARRY = 19


def _pack(state: NavState, dtheta_prev: Vec3, dv_prev: Vec3):
    z = jnp.zeros(3, dtype=state.v_n.dtype)
    return jnp.concatenate([state.q_nb, state.v_n, state.llh, dtheta_prev, dv_prev, z])


def _unpack(c) -> NavState:
    return NavState(q_nb=c[..., _Q], v_n=c[..., _V], llh=c[..., _LLH])


def body_rotation(dtheta_prev: Vec3, dtheta: Vec3, coning: bool = True) -> Vec3:
    """Rotation vector of the body over one interval from raw angle increments, with the
    two-sample coning correction dtheta_{k-1} x dtheta_k / 12 (`coning=False` drops it;
    only for showing what it does)."""
    if not coning:
        return dtheta
    return dtheta + cross(dtheta_prev, dtheta) / 12.0


def step(
    carry: Float[Array, "19"],
    x: Float[Array, "6"],
    dt,
    *,
    vertical: Vertical,
    alt_ref,
    feedback: Feedback,
) -> tuple[Float[Array, "19"], Float[Array, "19"]]:
    """One mechanization step on the flat carry (state, previous increments) and the flat
    sample (dtheta, dv). Pure; the algorithm is in the module docstring.

    **Returns:** the new carry, twice (it is also the output row; see `_CARRY`).
    """
    s = _unpack(carry)
    dtheta_prev, dv_prev = carry[_THP], carry[_DVP]
    dtheta, dv = x[0:3], x[3:6]
    lat, alt = s.llh[0], s.llh[2]

    # 1-2: body-frame increments with coning, rotation and sculling compensation
    phi_b = body_rotation(dtheta_prev, dtheta)
    dv_b = dv + 0.5 * cross(dtheta, dv) + (cross(dtheta_prev, dv) + cross(dv_prev, dtheta)) / 12.0
    # second-order rotation compensation: for constant rates the velocity increment in the
    # start axes is f h + (h^2/2) w x f + (h^3/6) w x (w x f) + O(h^4); without the last term
    # a turning vehicle drifts by O(dt^2) (9 mm in 600 s of the acceptance trajectory at
    # 100 Hz; with it 0.1 mm; see tests/test_trajectory.py)
    dv_b = dv_b + cross(dtheta, cross(dtheta, dv)) / 6.0

    # 3a: every transcendental function and division of the step, evaluated once: the Earth
    # terms at the start latitude and the mid-interval height. Over half a step the latitude
    # moves < 1e-7 rad, which changes radii, gravity and the Earth rate by < 1e-11 relative.
    alt_mid = alt + 0.5 * dt * s.v_n[2]
    e = earth.terms(jnp.sin(lat), jnp.cos(lat), alt_mid)
    q_b = quat_from_step_rotvec(phi_b)

    # 3b: Earth rate, transport rate and gravity at mid-interval
    dv_sf = matvec(dcm_from_quat(s.q_nb), dv_b)
    w_ie = earth.omega_ie_from(e)
    g_n = jnp.stack([0.0 * e.g, 0.0 * e.g, -e.g])
    # predictor of the mid-interval velocity; leaving out the transport rate here changes
    # v_mid by dt/2 |w_en x v| ~ 3e-7 m/s at 20 m/s, and the Coriolis term by ~1e-11 m/s^2
    v_mid = s.v_n + 0.5 * (dv_sf + (g_n - cross(2.0 * w_ie, s.v_n)) * dt)
    w_en = earth.omega_en_from(e, v_mid)
    omega_c, a_c = feedback(s)
    zeta = (w_ie + w_en + omega_c) * dt

    # 4: velocity
    dv_n = dv_sf - 0.5 * cross(zeta, dv_sf)
    v_new = s.v_n + dv_n + (g_n - cross(2.0 * w_ie + w_en, v_mid) + a_c) * dt
    if vertical == "hold":
        v_new = v_new * jnp.array([1.0, 1.0, 0.0])

    # 5: position (trapezoid in velocity, radii at mid-interval)
    llh_new = s.llh + dt * earth.llh_rate_from(e, 0.5 * (s.v_n + v_new))
    if vertical == "hold":
        llh_new = jnp.stack([llh_new[0], llh_new[1], alt_ref])

    # 6: attitude (both exponentials by their series: exact for these per-step angles)
    q_new = quat_multiply(quat_from_step_rotvec(-zeta), quat_multiply(s.q_nb, q_b))
    # One Newton step towards |q| = 1: the norm leaves 1 by ~1e-16 per step, so the first
    # order 1/|q| ~ (3 - |q|^2)/2 is exact to ~1e-32 and needs no square root.
    n2 = q_new[0] ** 2 + q_new[1] ** 2 + q_new[2] ** 2 + q_new[3] ** 2
    q_new = q_new * (1.5 - 0.5 * n2)

    # The output row is the carry itself: a separate output expression would make XLA
    # re-evaluate the whole step in a second fused kernel (measured: 3x slower).
    new_carry = jnp.concatenate([q_new, v_new, llh_new, dtheta, dv, omega_c])
    return new_carry, new_carry


class PrecisionError(InputError, TypeError):
    """An array in single precision where navigation needs float64 (a `ValueError`, as every
    bad input of the package, and a `TypeError`, as before)."""


def _check_float64(name, x):
    if jnp.asarray(x).dtype != jnp.float64:
        raise PrecisionError(
            f"{name} has dtype {jnp.asarray(x).dtype}; navigation needs float64 "
            "(import binscal_jax first, which enables jax_enable_x64, and pass float64 arrays)"
        )


@eqx.filter_jit
def run(
    state0: NavState,
    dtheta: Float[Array, "n 3"],
    dv: Float[Array, "n 3"],
    dt,
    *,
    vertical: Vertical = "free",
    feedback: Feedback | None = None,
) -> NavOutput:
    """Navigate a record of increments from `state0` with `jax.lax.scan`.

    **Arguments:**
    - state0: the state at the start of the first interval
    - dtheta, dv: raw increments, shape (n, 3) [rad], [m/s], RFU body axes
    - dt: sampling interval [s]
    - vertical: "free" or "hold" (altitude and vertical speed held at state0's)
    - feedback: optional control feedback (e.g. `binscal_jax.control.ControlRates`)

    **Returns:** `NavOutput` with n + 1 states (state0 first) and the feedback rates.
    Pure and jit-compiled; vmap it over records or feedback gains, differentiate it in any
    array input. float32 inputs are refused (Earth rate 7e-5 rad/s, biases 1e-7 rad/s).
    The previous-interval increments of the first step are taken equal to the first ones
    (constant-rate start: the coning and sculling terms are then zero).
    """
    if vertical not in ("free", "hold"):
        raise ValueError(f"vertical must be 'free' or 'hold', got {vertical!r}")
    state_leaves = (
        ("state0.q_nb", state0.q_nb),
        ("state0.v_n", state0.v_n),
        ("state0.llh", state0.llh),
    )
    for name, x in (("dtheta", dtheta), ("dv", dv), *state_leaves):
        _check_float64(name, x)
    for name, x in (("dtheta", dtheta), ("dv", dv)):  # shapes are static: jit-safe checks
        if jnp.ndim(x) != 2 or jnp.shape(x)[1] != 3 or jnp.shape(x)[0] < 1:
            raise InputError(f"{name} must have shape (n >= 1, 3), got {jnp.shape(x)}")
    if jnp.shape(dtheta) != jnp.shape(dv):
        raise InputError(f"dtheta {jnp.shape(dtheta)} and dv {jnp.shape(dv)} differ in shape")
    feedback = NoFeedback() if feedback is None else feedback
    dt = jnp.asarray(dt, dtype=jnp.float64)
    state0 = eqx.tree_at(lambda s: s.q_nb, state0, quat_normalize(state0.q_nb))
    carry0 = _pack(state0, dtheta[0], dv[0])
    alt_ref = state0.llh[2]

    def body(carry, x):
        return step(carry, x, dt, vertical=vertical, alt_ref=alt_ref, feedback=feedback)

    _, rows = jax.lax.scan(body, carry0, jnp.concatenate([dtheta, dv], axis=1))
    states = _unpack(jnp.concatenate([carry0[None, :], rows]))  # one copy, state0 first
    return NavOutput(states=states, omega_c_n=rows[:, _WC])

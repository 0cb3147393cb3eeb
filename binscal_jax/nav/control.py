"""Control angular rates of eq. (9) of the paper, as a feedback term of the mechanization.

On a stationary bench the true velocity is zero and the true attitude is the bench
reference, so the computed velocity and attitude are the errors. The feedback is

    omega_c_E = -K2 dV_N,   omega_c_N = +K2 dV_E,   omega_c_U = -K3 Phi_U,     (9)
    dV_dot   <- dV_dot - K1 dV   (horizontal channels),

where omega_c is added to the rotation rate of the computed navigation frame and Phi_U is
the azimuth error of the computed attitude against the reference (C = (I - [Phi x]) C_ref).
With the attitude error equation Phi_dot = ... - eps + omega_c, every channel becomes a
damped loop whose steady state is omega_c = eps = C_nb delta_omega_b: the control rates read
out the gyro drifts (eqs. (10)-(14)).

Loop parameters (eq. (10)): omega_n = sqrt(nu^2 + K2 g), zeta = K1 / (2 omega_n), azimuth time
constant 1/K3. The paper's gains K1 = 0.5 1/s, K2 = 0.0127 rad/s per m/s, K3 = 1.0 1/s give
omega_n ~ 0.353 rad/s and zeta ~ 0.71.

Gains are array leaves, so a run is differentiable in them and vmap-able over them.
"""

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float

from .._types import Mat33, array_module, f64
from . import sins
from .rotations import dcm_from_quat_t, dot3
from .sins import Feedback, NavState


class Gains(eqx.Module):
    """Control gains: k1 velocity damping [1/s], k2 leveling [rad/s per m/s], k3 azimuth
    [1/s]. Scalars (or batched leaves under vmap)."""

    k1: Float[Array, ""]
    k2: Float[Array, ""]
    k3: Float[Array, ""]


def gains(k1, k2, k3) -> Gains:
    return Gains(f64(k1), f64(k2), f64(k3))


# The paper's experiment: K1 = 0.5 1/s, K2 = 0.0127 rad/s per m/s, K3 = 1.0 1/s.
PAPER_GAINS = {"k1": 0.5, "k2": 0.0127, "k3": 1.0}


def paper_gains() -> Gains:
    """The gains of the paper's experiment (`PAPER_GAINS`)."""
    return gains(**PAPER_GAINS)


def azimuth_error(c_nb: Mat33, c_nb_ref: Mat33):
    """Phi_U [rad] of C = (I - [Phi x]) C_ref: half the antisymmetric (0, 1) part of
    C C_ref^T. Valid for any bench attitude (tilted, any heading). Rows indexable: arrays
    or the row tuples of `rotations.dcm_from_quat_t`."""
    m01 = dot3(c_nb[0], c_nb_ref[1])
    m10 = dot3(c_nb[1], c_nb_ref[0])
    return 0.5 * (m01 - m10)


class ControlRates(Feedback):
    """Eq. (9) against a stationary bench reference (zero velocity, attitude `c_nb_ref`)."""

    gains: Gains
    c_nb_ref: Float[Array, "3 3"]

    def __call__(self, state: NavState):
        v = state.v_n
        k = self.gains
        phi_u = azimuth_error(dcm_from_quat_t(state.q_nb), self.c_nb_ref)
        omega_c = jnp.stack([-k.k2 * v[1], k.k2 * v[0], -k.k3 * phi_u])
        a_c = jnp.stack([-k.k1 * v[0], -k.k1 * v[1], 0.0 * v[2]])
        return omega_c, a_c


def run(state0: NavState, dtheta, dv, dt: float, gains: Gains, c_nb_ref: Mat33):
    """The control-rate run of the paper: the mechanization over a record of increments with
    the feedback of eq. (9) against the reference attitude, vertical channel held.

    What every calibration, tuner, sweep and notebook runs on a bench: `sins.run` with
    `ControlRates(gains, c_nb_ref)`. Differentiable in the gains and vmap-able over them.

    **Arguments:**
    - state0: the state the run starts from (the levelled state, or the truth)
    - dtheta [rad], dv [m/s]: increments (n, 3), body axes; dt [s]
    - gains: K1-K3 (`Gains`); c_nb_ref: the bench reference attitude (b -> n)

    **Returns:** `sins.run`'s output: `states` (n + 1 states) and `omega_c_n` (n, 3), the
    control rates applied over each interval [rad/s].
    """
    return sins.run(state0, dtheta, dv, dt, vertical="hold", feedback=ControlRates(gains, c_nb_ref))


# --- the window read-out ------------------------------------------------------------------
# The paper's read-out (eq. (14)) is the mean of b_k = C_bn omega_c over the samples
# k0 <= k < n of the control run, k0 the first sample at or after the settle time. Every
# read-out, model and sweep uses these three, so that they average the same samples.


def window_start(settle_s, dt):
    """First sample k0 of the window average: k0 = ceil(settle_s / dt - 1e-9), so that the
    samples k >= k0 start at the settle time, and a settle time on the sample grid (15 s at
    0.01 s) starts on it whatever the rounding of the division (1e-9 of a sample).

    **Arguments:** settle_s [s]; dt [s]. NumPy or Python numbers give a NumPy float (no JAX
    kernel: the sweep's host code), JAX arrays or tracers a JAX one.

    **Returns:** k0 as a float array (cast it to int where an index is needed).
    """
    xp = array_module(settle_s, dt)
    return xp.ceil(xp.asarray(settle_s, dtype=float) / dt - 1e-9)


def in_window(k, k0):
    """1.0 for the samples k >= k0 of the window average, 0.0 before: the weights of
    `window_mean`, which an accumulator inside the scan (the sweep's) sums with."""
    return jnp.where(k >= k0, 1.0, 0.0)


def window_mean(series: Float[Array, "n m"], k0) -> Float[Array, " m"]:
    """The window average of a read-out series: the mean of series[k] over k0 <= k < n
    (`in_window`). k0 may be traced (one compilation for every settle time).

    **Arguments:** series (n, m) [any unit, e.g. rad/s]; k0: first sample (`window_start`).

    **Returns:** (m,) the mean [unit of the series].
    """
    w = in_window(jnp.arange(series.shape[0]), k0)
    return jnp.sum(w[:, None] * series, axis=0) / jnp.sum(w)

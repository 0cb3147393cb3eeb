"""Alignment on a stationary bench: leveling from the accelerometers, heading from the bench.

Leveling: the mean specific force over the first N samples is f^b = C_bn (0, 0, g), i.e.
g (-cos(pitch) sin(roll), sin(pitch), cos(pitch) cos(roll)) in RFU, so
pitch = atan2(f_y, sqrt(f_x^2 + f_z^2)) and roll = atan2(-f_x, f_z). An accelerometer bias
b_a tilts the result by ~b_a/g; that is the residual level error every method starts from.

Heading comes from the bench reference (the fixture points the longitudinal axis, e.g. to
North). No gyrocompassing: with ~10 deg/h gyro biases it cannot work, because the heading
error of a gyrocompass is ~eps_E / (Omega cos(lat)), tens of degrees at 10 deg/h.

What leveling can check of its window: the magnitude of the mean specific force against
normal gravity (`force_level`). At rest it differs from g by the accelerometers' error along
the vertical; a horizontal error, which tilts the levelled attitude, changes it only to
second order and cannot be seen.
"""

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .._types import f64
from .earth import gravity
from .rotations import dcm_from_euler, dcm_from_quat, quat_from_dcm
from .sins import NavState


def level(dv: Float[Array, "n 3"]) -> tuple[Float[Array, ""], Float[Array, ""]]:
    """(roll, pitch) [rad] from velocity increments of a stationary window."""
    f = jnp.mean(dv, axis=0)
    pitch = jnp.arctan2(f[1], jnp.sqrt(f[0] ** 2 + f[2] ** 2))
    roll = jnp.arctan2(-f[0], f[2])
    return roll, pitch


class ForceLevel(NamedTuple):
    """The mean specific force of a window against normal gravity at the site (`force_level`).

    **Fields:**
    - force_m_s2: |mean specific force| over the window [m/s^2]
    - gravity_m_s2: normal gravity at the site [m/s^2] (`earth.gravity`)
    """

    force_m_s2: float
    gravity_m_s2: float

    @property
    def error_m_s2(self) -> float:
        """| |f| - g | [m/s^2]: at rest, the accelerometers' error along the vertical."""
        return abs(self.force_m_s2 - self.gravity_m_s2)


def force_level(dv_window, dt: float, lat_rad, alt_m) -> ForceLevel:
    """|mean specific force| of a window of velocity increments and normal gravity at the
    site: what tells a window at rest in m/s^2 from one in other units or accelerating
    along the vertical, and what shows of the accelerometers' grade (module docstring).

    **Arguments:**
    - dv_window: (n, 3) velocity increments [m/s], any body axes
    - dt: sample interval [s]
    - lat_rad: latitude [rad]; alt_m: height [m]

    **Returns:** `ForceLevel` (Python floats). NumPy: no JAX kernel runs.
    """
    dv = np.asarray(dv_window)
    f = float(np.linalg.norm(dv.sum(axis=0))) / (dv.shape[0] * dt)
    return ForceLevel(force_m_s2=f, gravity_m_s2=float(gravity(lat_rad, alt_m)))


@jax.jit  # one program: eagerly, ~30 small kernels each compiled in a fresh process
def align(dv_window, heading, llh) -> NavState:
    """Initial `NavState` at rest: levelled from `dv_window` (n, 3), heading [rad] given,
    position `llh` (lat, lon [rad], h [m]). An empty window is refused (`ValueError`)."""
    if jnp.shape(dv_window)[0] < 1:
        raise ValueError("align: the leveling window holds no samples; give a longer one")
    roll, pitch = level(dv_window)
    q = quat_from_dcm(dcm_from_euler(roll, pitch, jnp.asarray(heading, dtype=jnp.float64)))
    return NavState(q_nb=q, v_n=jnp.zeros(3), llh=jnp.asarray(llh, dtype=jnp.float64))


def align_reference(dv_window, heading, llh) -> tuple[NavState, Float[Array, "3 3"]]:
    """`align` and its C_nb (the bench reference of the control loops) in one program (the
    arguments as float64 arrays: a Python float and a NumPy one would compile twice)."""
    return _align_reference(f64(dv_window), f64(heading), f64(llh))


@jax.jit
def _align_reference(dv_window, heading, llh):
    state0 = align(dv_window, heading, llh)
    return state0, dcm_from_quat(state0.q_nb)

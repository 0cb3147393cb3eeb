"""Rotations: DCMs, quaternions (scalar first, wxyz), rotation vectors, Euler angles.

Conventions (the project's, see the package docstring):
- `C_nb` maps body (RFU: x right, y forward, z up) to navigation (ENU) coordinates.
- Euler angles are (roll, pitch, heading) with C_nb = Rz(-heading) Rx(pitch) Ry(roll):
  roll about the forward axis (right wing down positive), pitch about the right axis
  (nose up positive), heading clockwise from North to the forward axis. Level and pointing
  North means C_nb = I. The same numbers describe the vehicle whatever body axes a log
  uses: FRD and FLU data are converted to RFU at the edges with `body_to_rfu`.
- A quaternion q_nb = (w, x, y, z) rotates body vectors into the navigation frame.

The rotation-vector exponential is finite in value and gradient at exactly zero rotation
(a floor under the squared angle, see `_ANGLE_SQ_FLOOR`); the logarithm uses a Taylor branch
behind `jnp.where` (the jaxlie pattern).

The functions the 100 Hz scan body uses come also in a component form (suffix `_t`): the
same formula on indexable components (arrays or tuples of scalars), returning a tuple
instead of one stacked array. The array forms are `jnp.stack` of them. A vector that the
mechanization builds with `stack` and takes apart again in the next line becomes, in a
vmapped scan body, a materialized (3, n) buffer per vector; written on components, the
vmapped step fuses into a few wide kernels instead (`sins.run`'s `batched`).
"""

import math
import operator

import jax
import jax.numpy as jnp

from .._types import Mat33, Quat, Vec3
from .frames import BODY_FRAMES as BODY_FRAMES  # the edges' body axes (NumPy only)
from .frames import body_to_rfu as body_to_rfu

_SMALL_ANGLE_SQ = 1e-6  # |v|^2 below which `rotvec_from_quat` uses its Taylor series


def skew(v: Vec3) -> Mat33:
    """Cross-product matrix: skew(a) @ b == cross(a, b)."""
    z = jnp.zeros_like(v[0])
    return jnp.stack(
        [
            jnp.stack([z, -v[2], v[1]]),
            jnp.stack([v[2], z, -v[0]]),
            jnp.stack([-v[1], v[0], z]),
        ]
    )


class Parts(tuple):
    """A small vector as a tuple of its components, with elementwise +, - and * (by a scalar,
    or by a Parts / array / sequence of the same length): the component form in which
    `sins.step` runs vmapped (see the module docstring). NumPy and JAX arrays defer to it."""

    __array_ufunc__ = None  # `np.float64 * Parts` -> Parts.__rmul__, not an object array

    def __neg__(self):
        return Parts(-x for x in self)


def _parts_op(op, reflected: bool = False):
    """Parts <op> o (or o <op> Parts), elementwise; o a scalar or a vector of equal length."""

    def f(self, o):
        if isinstance(o, (tuple, list)) or getattr(o, "ndim", 0) >= 1:
            pairs = zip(self, (o[i] for i in range(len(self))))
        else:
            pairs = ((x, o) for x in self)
        return Parts(op(y, x) if reflected else op(x, y) for x, y in pairs)

    return f


for _name, _op in (("add", operator.add), ("sub", operator.sub), ("mul", operator.mul)):
    setattr(Parts, f"__{_name}__", _parts_op(_op))
    setattr(Parts, f"__r{_name}__", _parts_op(_op, reflected=True))


def cross_t(a, b) -> tuple:
    """Cross product of two 3-vectors, as a tuple of its components."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def cross(a: Vec3, b: Vec3) -> Vec3:
    """Cross product of two 3-vectors, written out so XLA fuses it."""
    return jnp.stack(cross_t(a, b))


def matvec_t(m, v) -> tuple:
    """3x3 matrix (indexable rows `m[i][j]`) times a 3-vector, as a tuple of components."""
    return tuple(m[i][0] * v[0] + m[i][1] * v[1] + m[i][2] * v[2] for i in range(3))


def matvec(m: Mat33, v: Vec3) -> Vec3:
    """3x3 matrix times vector written out (no dot, no reduce), so XLA fuses it into the
    surrounding elementwise work; inside a 100 Hz scan body this matters on CPU."""
    return m[:, 0] * v[0] + m[:, 1] * v[1] + m[:, 2] * v[2]


def dot3(a: Vec3, b: Vec3):
    """Dot product of 3-vectors written out (no reduce)."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def quat_multiply_t(p, q) -> tuple:
    """Hamilton product p * q (wxyz) as a tuple of components."""
    pw, px, py, pz = p[0], p[1], p[2], p[3]
    qw, qx, qy, qz = q[0], q[1], q[2], q[3]
    return (
        pw * qw - px * qx - py * qy - pz * qz,
        pw * qx + px * qw + py * qz - pz * qy,
        pw * qy - px * qz + py * qw + pz * qx,
        pw * qz + px * qy - py * qx + pz * qw,
    )


def quat_multiply(p: Quat, q: Quat) -> Quat:
    """Hamilton product p * q (wxyz): rotate by q, then by p."""
    return jnp.stack(quat_multiply_t(p, q))


def quat_normalize(q: Quat) -> Quat:
    return q * jax.lax.rsqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])


# Added under the square root of |phi|^2: the angle is then never exactly zero, so
# sin(t/2)/t and the gradient of sqrt stay finite at phi = 0, while for any angle above
# 1e-14 rad the relative change of t is below 1e-18 (invisible in float64). No branch: inside
# the 100 Hz scan a `where` would split the fused kernel.
_ANGLE_SQ_FLOOR = 1e-30


def quat_from_rotvec(phi: Vec3) -> Quat:
    """exp of a rotation vector [rad] as a unit quaternion; values and gradients are finite
    at exactly zero rotation (see `_ANGLE_SQ_FLOOR`)."""
    t = jnp.sqrt(dot3(phi, phi) + _ANGLE_SQ_FLOOR)
    s = jnp.sin(0.5 * t) / t
    return jnp.stack([jnp.cos(0.5 * t), s * phi[0], s * phi[1], s * phi[2]])


# Taylor coefficients in t^2 of cos(t/2) and sin(t/2)/t up to t^14.
_COS_HALF = tuple((-1) ** k / (4**k * math.factorial(2 * k)) for k in range(8))
_SINC_HALF = tuple((-1) ** k / (2 * 4**k * math.factorial(2 * k + 1)) for k in range(8))


def horner(coeffs, x):
    acc = coeffs[-1]
    for c in coeffs[-2::-1]:
        acc = acc * x + c
    return acc


def quat_from_step_rotvec(phi: Vec3) -> Quat:
    """exp of a per-sample rotation vector by its Taylor series in |phi|^2 (to |phi|^14).

    Polynomial only (no sqrt, sin, cos, division, branch): inside the 100 Hz scan this
    lets XLA fuse the attitude update with its neighbours, and the gradient is smooth at
    zero. Truncation error below 1e-18 for |phi| <= 1 rad, i.e. for any body rate under
    57 deg per sample (5700 deg/s at 100 Hz); beyond that use `quat_from_rotvec`.
    """
    return jnp.stack(quat_from_step_rotvec_t(phi))


def quat_from_step_rotvec_t(phi) -> tuple:
    """`quat_from_step_rotvec` as a tuple of components."""
    t2 = dot3(phi, phi)
    s = horner(_SINC_HALF, t2)
    return (horner(_COS_HALF, t2), s * phi[0], s * phi[1], s * phi[2])


def rotvec_from_quat(q: Quat) -> Vec3:
    """log of a unit quaternion: rotation vector [rad] with angle in [0, pi]."""
    q = jnp.where(q[0] < 0.0, -q, q)
    v = q[1:]
    s2 = jnp.sum(v * v)
    small = s2 < _SMALL_ANGLE_SQ
    s = jnp.sqrt(jnp.where(small, 1.0, s2))
    angle = 2.0 * jnp.arctan2(s, q[0])
    # near zero: angle/s ~ 2/w * (1 + s^2/(3 w^2)) from atan(s/w) = s/w - (s/w)^3/3
    w = q[0]
    factor = jnp.where(small, 2.0 / w * (1.0 - s2 / (3.0 * w * w)), angle / s)
    return factor * v


def dcm_from_quat_t(q) -> tuple:
    """C_nb of a unit quaternion as a tuple of its three row tuples."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    return (
        (1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
        (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
        (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)),
    )


def dcm_from_quat(q: Quat) -> Mat33:
    return jnp.stack([jnp.stack(row) for row in dcm_from_quat_t(q)])


def quat_from_dcm(c: Mat33) -> Quat:
    """Unit quaternion (w >= 0) of a rotation matrix, stable for any rotation."""
    tr = c[0, 0] + c[1, 1] + c[2, 2]
    cands = jnp.stack(
        [
            jnp.stack([1 + tr, c[2, 1] - c[1, 2], c[0, 2] - c[2, 0], c[1, 0] - c[0, 1]]),
            jnp.stack(
                [c[2, 1] - c[1, 2], 1 + 2 * c[0, 0] - tr, c[0, 1] + c[1, 0], c[0, 2] + c[2, 0]]
            ),
            jnp.stack(
                [c[0, 2] - c[2, 0], c[0, 1] + c[1, 0], 1 + 2 * c[1, 1] - tr, c[1, 2] + c[2, 1]]
            ),
            jnp.stack(
                [c[1, 0] - c[0, 1], c[0, 2] + c[2, 0], c[1, 2] + c[2, 1], 1 + 2 * c[2, 2] - tr]
            ),
        ]
    )
    i = jnp.argmax(jnp.stack([tr, c[0, 0], c[1, 1], c[2, 2]]))
    q = cands[i]
    q = q / jnp.sqrt(jnp.sum(q * q))
    return jnp.where(q[0] < 0.0, -q, q)


def dcm_from_rotvec(phi: Vec3) -> Mat33:
    return dcm_from_quat(quat_from_rotvec(phi))


def rot_x(a):
    c, s = jnp.cos(a), jnp.sin(a)
    o, z = jnp.ones_like(a), jnp.zeros_like(a)
    return jnp.stack([jnp.stack([o, z, z]), jnp.stack([z, c, -s]), jnp.stack([z, s, c])])


def rot_y(a):
    c, s = jnp.cos(a), jnp.sin(a)
    o, z = jnp.ones_like(a), jnp.zeros_like(a)
    return jnp.stack([jnp.stack([c, z, s]), jnp.stack([z, o, z]), jnp.stack([-s, z, c])])


def rot_z(a):
    c, s = jnp.cos(a), jnp.sin(a)
    o, z = jnp.ones_like(a), jnp.zeros_like(a)
    return jnp.stack([jnp.stack([c, -s, z]), jnp.stack([s, c, z]), jnp.stack([z, z, o])])


def dcm_from_euler(roll, pitch, heading) -> Mat33:
    """C_nb (RFU body -> ENU) from roll, pitch, heading [rad]."""
    return rot_z(-heading) @ rot_x(pitch) @ rot_y(roll)


def euler_from_dcm(c: Mat33) -> Vec3:
    """(roll, pitch, heading) [rad] of C_nb; heading in (-pi, pi], pitch in [-pi/2, pi/2]."""
    pitch = jnp.arcsin(jnp.clip(c[2, 1], -1.0, 1.0))
    roll = jnp.arctan2(-c[2, 0], c[2, 2])
    heading = jnp.arctan2(c[0, 1], c[1, 1])
    return jnp.stack([roll, pitch, heading])


def quat_from_euler(roll, pitch, heading) -> Quat:
    return quat_from_dcm(dcm_from_euler(roll, pitch, heading))


def euler_from_quat(q: Quat) -> Vec3:
    return euler_from_dcm(dcm_from_quat(q))


def small_angle_error(c_est: Mat33, c_true: Mat33) -> Vec3:
    """Attitude error Phi [rad, ENU] with C_est = (I - [Phi x]) C_true (small-angle convention
    of the paper's eq. (2)); computed exactly as minus the rotation vector of C_est C_true^T."""
    return -rotvec_from_quat(quat_from_dcm(c_est @ c_true.T))

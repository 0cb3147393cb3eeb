"""A heading nobody knows, or knows roughly: what it does to a static estimate of the gyro
biases.

On a static base the gyro mean is C_bn omega_ie^n + eps. Levelling gives roll and pitch;
the heading psi is the one angle it cannot give, and it decides how the horizontal Earth
rate Omega cos(lat) splits between the body's horizontal axes. A heading error and the
horizontal biases cannot be separated on a static base (the east drift and the heading
error excite the same mode), so nothing is gyrocompassed: the unknown projection widens the
horizontal 1-sigma instead (ESTIMATION.md).

- **Unknown heading** (uniform on [0, 2 pi)): the horizontal Earth rate in the levelled
  frame is Omega cos(lat) (sin psi, cos psi), of mean zero and covariance
  Omega^2 cos^2(lat) / 2 per horizontal axis. The estimate subtracts its mean (zero), i.e.
  adds back what a calibration at an assumed heading subtracted, and its covariance is
  C_bn diag(Omega^2 cos^2(lat) / 2, same, 0) C_nb: Omega cos(lat) / sqrt(2) per horizontal
  axis of a level bench.
- **A rough heading** psi0 + e, e ~ N(0, S^2): the estimate subtracts the Earth rate at psi0;
  its error Omega cos(lat) (sin e, cos e - 1) along the levelled (east, north) has the
  second moments Omega^2 cos^2(lat) (1 - exp(-2 S^2)) / 2 and
  Omega^2 cos^2(lat) ((1 + exp(-2 S^2)) / 2 - 2 exp(-S^2 / 2) + 1) (mean square, so its
  small bias counts too), mapped to body axes by C_bn.
"""

import numpy as np

from .. import units
from ..nav.wgs84 import RATE as EARTH_RATE  # rad/s


def _c_nb(c_nb):
    c = np.asarray(c_nb, dtype=float)
    if c.shape != (3, 3):
        raise ValueError(f"c_nb must be a (3, 3) matrix, got shape {c.shape}")
    return c


def horizontal_earth_rate_b(c_nb, lat: float) -> np.ndarray:
    """The horizontal Earth rate in body axes at the attitude c_nb (body -> ENU) [rad/s]:
    what a calibration at that attitude's heading subtracts besides the vertical part.

    **Arguments:** c_nb (3, 3) body -> ENU; lat [rad].
    """
    return _c_nb(c_nb).T @ np.array([0.0, EARTH_RATE * np.cos(lat), 0.0])


def heading_std_b(c_nb, lat: float, heading_std_rad: float | None = None) -> np.ndarray:
    """1-sigma [rad/s] per body axis of the Earth rate's projection that a heading of
    1-sigma `heading_std_rad` (None: unknown, uniform) leaves in a static bias estimate
    (module docstring).

    **Arguments:**
    - c_nb: (3, 3) levelled attitude (body -> ENU) at the heading used
    - lat: latitude [rad]
    - heading_std_rad: the heading's 1-sigma [rad], or None for a heading nobody knows

    **Returns:** (3,) [rad/s].
    """
    c = _c_nb(c_nb)
    h2 = (EARTH_RATE * np.cos(lat)) ** 2
    if heading_std_rad is None:
        east = north = 0.5 * h2
    else:
        s2 = float(heading_std_rad) ** 2
        east = h2 * 0.5 * (1.0 - np.exp(-2.0 * s2))
        north = h2 * (0.5 * (1.0 + np.exp(-2.0 * s2)) - 2.0 * np.exp(-0.5 * s2) + 1.0)
    cov_b = c.T @ np.diag([east, north, 0.0]) @ c
    return np.sqrt(np.clip(np.diag(cov_b), 0.0, None))


def apply_heading(bias_b, std_b, c_nb, lat: float, heading_std_rad: float | None = None):
    """A static estimate made at an assumed heading, corrected for how well the heading is
    known: for an unknown heading the horizontal Earth rate subtracted at the assumed one is
    added back (its mean over headings is zero); in every case the projection's 1-sigma is
    added in quadrature.

    **Arguments:**
    - bias_b, std_b: (3,) estimate and its 1-sigma [rad/s], body axes, made at c_nb
    - c_nb: (3, 3) levelled attitude (body -> ENU) at the assumed heading
    - lat: latitude [rad]
    - heading_std_rad: the heading's 1-sigma [rad]; None: unknown

    **Returns:** (bias (3,), std (3,)) [rad/s].
    """
    bias = np.asarray(bias_b, dtype=float)
    if heading_std_rad is None:
        bias = bias + horizontal_earth_rate_b(c_nb, lat)
    extra = heading_std_b(c_nb, lat, heading_std_rad)
    return bias, np.hypot(np.asarray(std_b, dtype=float), extra)


def heading_matters(bias_b, lat: float) -> tuple[bool, float]:
    """Whether the heading matters for a gyro of these biases: the most a heading error
    moves between the horizontal axes is Omega cos(lat); returns (it is above 10 % of the
    largest bias, that fraction)."""
    frac = EARTH_RATE * abs(np.cos(lat)) / max(float(np.max(np.abs(bias_b))), 1e-300)
    return bool(frac > 0.1), float(frac)


def account_heading(
    bias_rad_s, std_rad_s, dv_align, lat_rad, alt_m=0.0, *, heading_rad=None,
    heading_std_rad=None,
):  # fmt: skip
    """A static estimate made at the bench heading, or at heading 0 where none is known,
    with what the heading leaves uncertain taken into it (`apply_heading` at the attitude
    levelled from `dv_align`, `align.align_reference`).

    **Arguments:**
    - bias_rad_s, std_rad_s: (3,) the estimate and its 1-sigma [rad/s], RFU body axes
    - dv_align: (n, 3) velocity increments of the leveling window [m/s]
    - lat_rad: latitude [rad]; alt_m: height [m]
    - heading_rad: the heading the estimate was made at [rad]; None: nobody knows it (the
      estimate was made at 0; uniform over [0, 2 pi), whatever `heading_std_rad` says)
    - heading_std_rad: the heading's 1-sigma [rad]; None with a heading: known exactly, and
      the estimate is returned as it is

    **Returns:** (bias (3,), std (3,)) [rad/s], RFU body axes.
    """
    bias = np.asarray(bias_rad_s, dtype=float)
    std = np.asarray(std_rad_s, dtype=float)
    if heading_rad is not None and heading_std_rad is None:
        return bias, std
    from ..nav import align  # JAX: only when a heading is to be accounted for

    h0 = 0.0 if heading_rad is None else heading_rad
    llh = np.array([lat_rad, 0.0, alt_m])
    _, c_nb = align.align_reference(dv_align, h0, llh)
    s_rad = None if heading_rad is None else heading_std_rad
    return apply_heading(bias, std, np.asarray(c_nb), lat_rad, s_rad)


def heading_note(bias_rad_s, lat_rad) -> str | None:
    """One line for a report where the heading hardly matters for gyros of these biases
    (`heading_matters`: the most a heading error moves, Omega cos(lat), below 10 % of the
    largest bias); None where it does.

    **Arguments:** bias_rad_s: (3,) biases [rad/s]; lat_rad: latitude [rad].
    """
    matters, frac = heading_matters(bias_rad_s, lat_rad)
    if matters:
        return None
    big = float(np.max(np.abs(bias_rad_s))) / units.DEG_PER_H
    return (
        f"biases up to {big:.4g} deg/h: a heading error moves at most Omega cos(lat) = "
        f"{EARTH_RATE * np.cos(lat_rad) / units.DEG_PER_H:.3g} deg/h between the horizontal "
        f"axes ({100 * frac:.2g} % of the largest bias): the heading hardly matters"
    )

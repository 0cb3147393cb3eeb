"""WGS84 Earth model in the local-level ENU navigation frame.

Conventions of DESIGN.md: a = 6378137 m, e^2 = 6.69437999014e-3, Omega = 7.292115e-5 rad/s,
normal gravity by Somigliana's closed form times (1 - 2h/a) along the ellipsoid normal, no
deflection of the vertical. Positions are geodetic (lat, lon [rad], h [m]).

References: NIMA TR8350.2 (WGS84); Titterton & Weston, *Strapdown Inertial Navigation
Technology*, ch. 3.
"""

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp

from .._types import Scalar, Vec3, array_module
from .rotations import horner  # Horner's rule, as for the attitude series
from .wgs84 import E2 as E2
from .wgs84 import GE as GE
from .wgs84 import K_SOMIGLIANA as K_SOMIGLIANA
from .wgs84 import RATE as RATE
from .wgs84 import A as A


class Site(NamedTuple):
    """Where a bench stands, as the static physics needs it: geodetic latitude [rad] and
    height [m] (the longitude enters nothing a bench sees). A pytree of two leaves."""

    lat_rad: float
    alt_m: float = 0.0


def radii(lat: Scalar) -> tuple[Scalar, Scalar]:
    """Meridian and prime-vertical radii of curvature.

    **Arguments:**
    - lat: geodetic latitude [rad]

    **Returns:** `(R_M, R_N)` [m]: north-south (meridian) and east-west (prime vertical).
    """
    xp = array_module(lat)
    s2 = xp.sin(lat) ** 2
    w = 1.0 - E2 * s2
    r_n = A / xp.sqrt(w)
    r_m = r_n * (1.0 - E2) / w
    return r_m, r_n


def gravity(lat: Scalar, alt: Scalar) -> Scalar:
    """Magnitude of normal gravity [m/s^2] (Somigliana times (1 - 2h/a))."""
    xp = array_module(lat, alt)
    s2 = xp.sin(lat) ** 2
    g0 = GE * (1.0 + K_SOMIGLIANA * s2) / xp.sqrt(1.0 - E2 * s2)
    return g0 * (1.0 - 2.0 * alt / A)


def gravity_n(lat: Scalar, alt: Scalar) -> Vec3:
    """Normal gravity vector in ENU [m/s^2]: (0, 0, -g)."""
    g = gravity(lat, alt)
    return jnp.stack([jnp.zeros_like(g), jnp.zeros_like(g), -g])


def omega_ie_n(lat: Scalar) -> Vec3:
    """Earth rate in ENU [rad/s]: (0, Omega cos(lat), Omega sin(lat))."""
    xp = array_module(lat)
    return xp.stack([xp.zeros_like(lat), RATE * xp.cos(lat), RATE * xp.sin(lat)])


def omega_en_n(lat: Scalar, alt: Scalar, v_n: Vec3) -> Vec3:
    """Transport rate in ENU [rad/s]: the rotation of ENU over the ellipsoid at velocity v_n."""
    r_m, r_n = radii(lat)
    return jnp.stack(
        [
            -v_n[1] / (r_m + alt),
            v_n[0] / (r_n + alt),
            v_n[0] * jnp.tan(lat) / (r_n + alt),
        ]
    )


def llh_rate(llh: Vec3, v_n: Vec3) -> Vec3:
    """Time derivative of (lat, lon, alt) for ENU velocity v_n [rad/s, rad/s, m/s]."""
    lat, alt = llh[0], llh[2]
    r_m, r_n = radii(lat)
    return jnp.stack([v_n[1] / (r_m + alt), v_n[0] / ((r_n + alt) * jnp.cos(lat)), v_n[2]])


class EarthTerms(NamedTuple):
    """What the mechanization needs from the Earth model at one point (see `terms`)."""

    inv_r_m: Scalar  # 1 / (R_M + h) [1/m]
    inv_r_n: Scalar  # 1 / (R_N + h) [1/m]
    sin_lat: Scalar
    cos_lat: Scalar
    inv_cos_lat: Scalar
    g: Scalar  # normal gravity magnitude [m/s^2]


def _inv_plus_h(inv_r, h):
    """1 / (R + h) from 1/R by the series in h/R to (h/R)^6 (error (h/R)^7 < 1e-19 for
    |h| < 10 km), so that the scan body has no division."""
    x = -h * inv_r
    return inv_r * (1.0 + x * (1.0 + x * (1.0 + x * (1.0 + x * (1.0 + x * (1.0 + x))))))


# Taylor coefficients of sin x / x and cos x in x^2, to x^22 and x^24: truncation below
# (pi/2)^24 / 24! = 8e-20 for |x| <= pi/2.
_SIN_SERIES = tuple((-1) ** k / math.factorial(2 * k + 1) for k in range(12))
_COS_SERIES = tuple((-1) ** k / math.factorial(2 * k) for k in range(13))


def sin_cos_lat(lat: Scalar) -> tuple[Scalar, Scalar]:
    """sin and cos of a latitude |lat| <= pi/2 [rad] by their Taylor series (multiplies and
    adds only). In the scan body XLA's float64 sin and cos on the CPU are calls per element,
    which do not fuse with the step's arithmetic; the series does (benchmarks/RESULTS.md).
    Against jnp.sin / jnp.cos on
    2e6 points of [-pi/2, pi/2]: largest difference 2.2e-16 (sin), 1.7e-16 (cos), one unit
    in the last place of 1; the relative error of cos stays below 7e-16 up to 80 deg."""
    x2 = lat * lat
    return lat * horner(_SIN_SERIES, x2), horner(_COS_SERIES, x2)


def terms(sin_lat: Scalar, cos_lat: Scalar, alt: Scalar) -> EarthTerms:
    """Reciprocal radii (+ h), gravity and latitude trigonometry from sin and cos of the
    latitude. Same formulas as `radii` and `gravity`, arranged so that one reciprocal square
    root and one division serve all of them (this runs 100 times per simulated second).
    Valid for |h| < 10 km (see `_inv_plus_h`)."""
    s2 = sin_lat * sin_lat
    w = 1.0 - E2 * s2
    rw = jax.lax.rsqrt(w)
    inv_r_n = w * rw / A  # 1/R_N = sqrt(w)/a
    inv_r_m = inv_r_n * w / (1.0 - E2)  # R_M = R_N (1 - e^2) / w
    g = GE * (1.0 + K_SOMIGLIANA * s2) * rw * (1.0 - 2.0 * alt / A)
    return EarthTerms(
        _inv_plus_h(inv_r_m, alt), _inv_plus_h(inv_r_n, alt), sin_lat, cos_lat, 1.0 / cos_lat, g
    )


# The three below feed the scan body of `sins.step`: components (tuples), not stacked
# vectors (see `rotations` on the component form).


def omega_ie_from(t: EarthTerms) -> tuple:
    """`omega_ie_n` from precomputed terms, as a tuple of its ENU components."""
    return (0.0 * t.g, RATE * t.cos_lat, RATE * t.sin_lat)


def omega_en_from(t: EarthTerms, v_n) -> tuple:
    """`omega_en_n` from precomputed terms (v_n: indexable ENU velocity), as a tuple."""
    tan_lat = t.sin_lat * t.inv_cos_lat
    return (-v_n[1] * t.inv_r_m, v_n[0] * t.inv_r_n, v_n[0] * tan_lat * t.inv_r_n)


def llh_rate_from(t: EarthTerms, v_n) -> tuple:
    """`llh_rate` from precomputed terms (v_n: indexable ENU velocity), as a tuple."""
    return (v_n[1] * t.inv_r_m, v_n[0] * t.inv_r_n * t.inv_cos_lat, v_n[2])


def schuler_frequency(lat, alt=0.0):
    """Schuler angular frequency sqrt(g / R) [rad/s], R the geometric mean radius + h."""
    r_m, r_n = radii(jnp.asarray(lat, dtype=float))
    return jnp.sqrt(gravity(lat, alt) / (jnp.sqrt(r_m * r_n) + alt))

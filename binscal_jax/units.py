"""Display units -> SI factors. Multiply a display value by the factor to get SI.

The core of the package is SI only (rad, rad/s, m/s^2, s). Degrees, degrees per hour,
mg and deg/sqrt(h) appear at the edges (command line, passports, plots) through these.
"""

import math

DEG = math.pi / 180.0  # rad per degree
ARCSEC = DEG / 3600.0  # rad per arcsecond
HOUR = 3600.0  # s per hour
DEG_PER_H = DEG / HOUR  # rad/s per deg/h
DEG_PER_SQRT_H = DEG / 60.0  # rad/sqrt(s) per deg/sqrt(h)   (sqrt(3600 s) = 60)
M_S_PER_SQRT_H = 1.0 / 60.0  # m/s/sqrt(s) per m/s/sqrt(h)
G0 = 9.80665  # standard gravity, only for mg / ug conversions [m/s^2]
MG = 1e-3 * G0  # m/s^2 per milli-g
UG = 1e-6 * G0  # m/s^2 per micro-g
PPM = 1e-6

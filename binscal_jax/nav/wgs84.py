"""The WGS84 constants (NIMA TR8350.2), as plain numbers: `earth` computes with them, and the
log reader (`io`), which imports no JAX, checks units against the Earth rate."""

A = 6378137.0  # semi-major axis [m]
E2 = 6.69437999014e-3  # first eccentricity squared
RATE = 7.292115e-5  # Earth rotation rate [rad/s]
GE = 9.7803253359  # normal gravity at the equator [m/s^2]
K_SOMIGLIANA = 0.00193185265241  # Somigliana constant k = (b*gp)/(a*ge) - 1

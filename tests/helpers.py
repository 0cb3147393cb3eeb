"""Shared test helpers."""

import numpy as np


def central_difference(f, x, eps):
    """Central finite difference of a scalar function f at x (array), step eps."""
    x = np.asarray(x, dtype=float)
    g = np.zeros_like(x)
    for i in np.ndindex(x.shape):
        e = np.zeros_like(x)
        e[i] = eps
        g[i] = (float(f(x + e)) - float(f(x - e))) / (2 * eps)
    return g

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


def count_with_carry(x, q):
    """Increments (n, k) counted with carry at step q, as a logger writes them: each the
    difference of two running totals q round(integral / q), so the integral is rounded, not
    each sample (the total's float rounding stays in every increment)."""
    c = np.cumsum(np.asarray(x), axis=0)
    total = q * np.round(c / q)
    return np.diff(np.concatenate([np.zeros((1, c.shape[1])), total]), axis=0)

"""jaxtyping aliases shared by the package, and `f64`, the one float64 conversion."""

import jax.numpy as jnp
from jaxtyping import Array, Float

Scalar = Float[Array, ""]
Vec3 = Float[Array, "3"]
Mat33 = Float[Array, "3 3"]
Quat = Float[Array, "4"]  # scalar first: w, x, y, z


def f64(x) -> Array:
    """`x` as a float64 JAX array: what every entry point that takes physical numbers
    (sites, gains, figures) converts them to, so that Python floats, NumPy arrays and traced
    values all compute in double precision."""
    return jnp.asarray(x, dtype=jnp.float64)

"""jaxtyping aliases shared by the package, `f64`, the one float64 conversion, and
`array_module`, the one choice between NumPy and jax.numpy."""

import jax
import jax.numpy as jnp
import numpy as np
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


def host_f64(tree):
    """The leaves of a pytree (gains, a site) as float64 NumPy arrays: host-side models
    (`model.analytic` on NumPy arguments) then run without compiling."""
    return jax.tree.map(lambda k: np.asarray(k, dtype=np.float64), tree)


def array_module(*xs):
    """NumPy when every one of `xs` is a plain number or a NumPy array, jax.numpy once one
    is a JAX array or tracer: host code (a log's checks, the sweep's set-up) then runs no
    eager JAX kernel, each of which costs a compilation in a fresh process, and traced
    code stays traceable."""
    return jnp if any(isinstance(x, jax.Array) for x in xs) else np

"""jaxtyping aliases shared by the package."""

from jaxtyping import Array, Float

Scalar = Float[Array, ""]
Vec3 = Float[Array, "3"]
Mat33 = Float[Array, "3 3"]
Quat = Float[Array, "4"]  # scalar first: w, x, y, z

"""binscal-jax: a strapdown INS in JAX and gyro-bias calibration by control angular rates.

Conventions (once, for the whole package):
- Navigation frame n: local level ENU (x East, y North, z Up).
- Body frame b: RFU (x right, y forward/longitudinal, z up). FRD and FLU logs are converted
  to RFU at the edges (`nav.frames.body_to_rfu`).
- Attitude: C_nb (b -> n), quaternion q_nb scalar first (wxyz); Euler (roll, pitch,
  heading) with C_nb = Rz(-heading) Rx(pitch) Ry(roll), heading clockwise from North.
- Attitude error Phi: C_computed = (I - [Phi x]) C_true (the paper's eq. (2)).
- SI inside: rad, rad/s, m/s, m/s^2, s. Display units (deg, deg/h, mg, deg/sqrt(h)) only at
  the edges, with a suffix in the name (`gyro_bias_deg_h`); factors in `units`.
- Earth: WGS84, Somigliana normal gravity times (1 - 2h/a) (`nav.earth`).

Importing the package enables float64 in JAX (`jax_enable_x64`): navigation with the Earth
rate at 7e-5 rad/s and biases at 1e-7 rad/s is meaningless in float32, and the public entry
points refuse float32 arrays with a one-line fix.
"""

import os
import sys

# float64 before JAX computes anything: JAX reads JAX_ENABLE_X64 when it is first imported;
# if the caller imported it already, its configuration is updated instead.
if "jax" in sys.modules:
    sys.modules["jax"].config.update("jax_enable_x64", True)
else:
    os.environ["JAX_ENABLE_X64"] = "1"

__version__ = "0.1.0"

# The layers load on first use (`lazy`): `binscal --help` and the log reader (`io`) need no
# JAX, whose import is a large part of a command's start-up.
from .lazy import attach  # noqa: E402

__getattr__, __dir__, __all__ = attach(
    __name__,
    ["calib", "cli", "errors", "io", "model", "nav", "noise", "plots", "sim", "tuning", "units"],
    {"ImuErrors": "nav.imu", "NavState": "nav.sins"},
)

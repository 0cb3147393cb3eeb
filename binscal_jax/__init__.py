"""binscal-jax: a strapdown INS in JAX and gyro-bias calibration by control angular rates.

Conventions (once, for the whole package):
- Navigation frame n: local level ENU (x East, y North, z Up).
- Body frame b: RFU (x right, y forward/longitudinal, z up). FRD and FLU logs are converted
  to RFU at the edges (`rotations.body_to_rfu`).
- Attitude: C_nb (b -> n), quaternion q_nb scalar first (wxyz); Euler (roll, pitch,
  heading) with C_nb = Rz(-heading) Rx(pitch) Ry(roll), heading clockwise from North.
- Attitude error Phi: C_computed = (I - [Phi x]) C_true (the paper's eq. (2)).
- SI inside: rad, rad/s, m/s, m/s^2, s. Display units (deg, deg/h, mg, deg/sqrt(h)) only at
  the edges, with a suffix in the name (`gyro_bias_deg_h`); factors in `units`.
- Earth: WGS84, Somigliana normal gravity times (1 - 2h/a) (`earth`).

Importing the package enables float64 in JAX (`jax_enable_x64`): navigation with the Earth
rate at 7e-5 rad/s and biases at 1e-7 rad/s is meaningless in float32, and the public entry
points refuse float32 arrays with a one-line fix.
"""

import importlib
import os
import sys

# float64 before JAX computes anything: JAX reads JAX_ENABLE_X64 when it is first imported;
# if the caller imported it already, its configuration is updated instead.
if "jax" in sys.modules:
    sys.modules["jax"].config.update("jax_enable_x64", True)
else:
    os.environ["JAX_ENABLE_X64"] = "1"

__version__ = "0.1.0"

# Submodules load on first use (PEP 562): `binscal --help` and the log reader (`io`) need
# no JAX, whose import is ~1.3 s of a command's start-up.
_SUBMODULES = (
    "align",
    "analytic",
    "average",
    "base",
    "calibrate",
    "control",
    "earth",
    "frames",
    "imu",
    "io",
    "noise",
    "passport",
    "plots",
    "rotations",
    "simulate",
    "sins",
    "sweep",
    "traditional",
    "trajectory",
    "tune",
    "units",
)
_NAMES = {"ImuErrors": "imu", "NavState": "sins"}


def __getattr__(name):
    if name in _SUBMODULES:
        return importlib.import_module(f".{name}", __name__)
    if name in _NAMES:
        return getattr(importlib.import_module(f".{_NAMES[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted([*globals(), *_SUBMODULES, *_NAMES])


# what `from binscal_jax import *` gives (plots, which needs matplotlib, only by name)
__all__ = [m for m in _SUBMODULES if m not in ("frames", "io", "noise", "passport", "plots")]

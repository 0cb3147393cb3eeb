"""Body-axis conventions of the logs the package reads and writes: each frame's constant
rotation to the package's RFU body axes, and the ranges a site's angles are written in.
NumPy only: `io` and `passport` use it, and `binscal --help` imports them without JAX."""

import numpy as np

# Each matrix maps a vector in that frame to RFU.
BODY_FRAMES = ("RFU", "FRD", "FLU")
_TO_RFU = {
    "RFU": np.eye(3),
    # FRD: x forward, y right, z down -> RFU x = y_frd, y = x_frd, z = -z_frd
    "FRD": np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]),
    # FLU: x forward, y left, z up -> RFU x = -y_flu, y = x_flu, z = z_flu
    "FLU": np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]),
}


def body_to_rfu(frame: str) -> np.ndarray:
    """The constant proper rotation that maps vectors in `frame` axes to RFU axes."""
    try:
        return _TO_RFU[frame.upper()].copy()
    except KeyError:
        raise ValueError(
            f"unknown body frame {frame!r}: use one of {', '.join(BODY_FRAMES)}"
        ) from None


def rfu_to_frame(v_rfu, frame: str) -> np.ndarray:
    """RFU vector(s) `v_rfu` (..., 3) in the axes of `frame`, the inverse of `body_to_rfu`:
    an estimate made in the package's RFU axes, reported in the axes of the log it came from
    (a proper rotation, so its inverse is its transpose; rows @ m is m.T @ each row)."""
    return np.asarray(v_rfu) @ body_to_rfu(frame)


def wrap_deg_180(angle_deg: float) -> float:
    """The angle in (-180, 180] [deg]: a longitude or a roll as a sidecar holds it (any
    value names a position or an attitude; one range makes two files of the same one
    alike)."""
    return float(-(np.mod(-angle_deg + 180.0, 360.0) - 180.0))


def wrap_deg_360(angle_deg: float) -> float:
    """The angle in [0, 360) [deg]: a heading as a sidecar holds it."""
    out = float(np.mod(angle_deg, 360.0))
    return 0.0 if out >= 360.0 else out  # np.mod of a tiny negative number rounds up to 360


# The ENU navigation frame is singular at the poles (heading and the transport rate tan(L)
# undefined): logs and sites are accepted within this latitude. At 89.9 deg a bench
# calibration's z estimate is already off by 0.014 deg/h, at 89.5 deg by 0.003 deg/h.
MAX_LATITUDE_DEG = 89.5

__all__ = [
    "BODY_FRAMES",
    "MAX_LATITUDE_DEG",
    "body_to_rfu",
    "rfu_to_frame",
    "wrap_deg_180",
    "wrap_deg_360",
]

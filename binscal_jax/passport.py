"""Passports: the calibration result as JSON (DESIGN.md contract), and reading it back.

Contract keys: `gyro_bias_deg_h` (3, body axes of the input log), `gyro_bias_std_deg_h` (3),
`body_frame`, `method`, `gains`, `window_s`. Extra keys document the run. On a static bench
the bias is the effective one, b + (S + Gamma) omega_ie^b (see `calibrate`); it is what a
navigation run on the same bench must subtract.
"""

import json
from pathlib import Path

import numpy as np

from . import __version__, units
from .io import InputError
from .rotations import BODY_FRAMES, body_to_rfu

REQUIRED = ("gyro_bias_deg_h", "gyro_bias_std_deg_h", "body_frame", "method", "gains", "window_s")


def make_passport(
    bias_rfu_rad_s, std_rfu_rad_s, *, body_frame, method, gains, window_s, **extra
) -> dict:
    """Passport dict from RFU estimates [rad/s]; biases are written in `body_frame` axes."""
    m = body_to_rfu(body_frame)  # frame -> RFU; RFU -> frame is m.T
    bias = m.T @ np.asarray(bias_rfu_rad_s) / units.DEG_PER_H
    std = np.abs(m.T) @ np.asarray(std_rfu_rad_s) / units.DEG_PER_H  # signed permutation
    p = {
        "gyro_bias_deg_h": [round(float(x), 6) for x in bias],
        "gyro_bias_std_deg_h": [round(float(x), 6) for x in std],
        "body_frame": body_frame.upper(),
        "method": method,
        "gains": gains,
        "window_s": [round(float(w), 6) for w in window_s],
    }
    p.update(extra)
    p["binscal_version"] = __version__
    return p


def read_passport(path) -> dict:
    """Load and check a passport; adds `gyro_bias_rfu_rad_s` (np.ndarray, RFU axes)."""
    path = Path(path)
    try:
        p = json.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(f"{path}: passport not found; give the file written by binscal calibrate")
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise InputError(f"{path}: passport is not valid JSON ({e}); regenerate it") from None
    if not isinstance(p, dict):
        raise InputError(f"{path}: passport must be a JSON object with {', '.join(REQUIRED)}")
    missing = [k for k in ("gyro_bias_deg_h", "body_frame") if k not in p]
    if missing:
        raise InputError(f"{path}: passport lacks {', '.join(missing)}; regenerate it")
    b = p["gyro_bias_deg_h"]
    if not (isinstance(b, list) and len(b) == 3 and all(isinstance(x, int | float) for x in b)):
        raise InputError(f"{path}: gyro_bias_deg_h must be 3 numbers [deg/h]")
    if not np.all(np.isfinite(b)):
        raise InputError(f"{path}: gyro_bias_deg_h holds NaN or inf")
    if str(p["body_frame"]).upper() not in BODY_FRAMES:
        raise InputError(
            f"{path}: unknown body_frame {p['body_frame']!r}; use one of {', '.join(BODY_FRAMES)}"
        )
    p["gyro_bias_rfu_rad_s"] = body_to_rfu(p["body_frame"]) @ np.asarray(b) * units.DEG_PER_H
    return p

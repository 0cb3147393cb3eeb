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


def read_passport(path, default_frame: str | None = None) -> dict:
    """Load and check a passport (one-line `InputError` on anything wrong).

    **Arguments:**
    - path: the JSON file
    - default_frame: body frame to assume when the passport has no `body_frame` (the log's
      own); None makes `body_frame` required

    **Returns:** the passport dict plus `gyro_bias_rfu_rad_s` (np.ndarray (3,), RFU axes).
    """
    path = Path(path)
    name = path.name
    try:
        p = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"{name}: no such file; check the --passport path") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise InputError(
            f"{name}: the passport is not valid JSON ({e}); give the file written by "
            "binscal calibrate"
        ) from None
    if not isinstance(p, dict):
        raise InputError(f"{name}: a passport is a JSON object with gyro_bias_deg_h; fix it")
    b = p.get("gyro_bias_deg_h")
    if (
        not isinstance(b, list)
        or len(b) != 3
        or not all(isinstance(x, int | float) and not isinstance(x, bool) for x in b)
        or not np.all(np.isfinite(b))
    ):
        raise InputError(
            f"{name}: gyro_bias_deg_h must be a list of 3 finite numbers [deg/h], got {b!r}"
        )
    frame = p.get("body_frame", default_frame)
    if frame is None:
        raise InputError(f"{name}: the passport lacks body_frame; add RFU, FRD or FLU")
    if not isinstance(frame, str) or frame.upper() not in BODY_FRAMES:
        raise InputError(
            f"{name}: unknown body_frame {frame!r}; use one of {', '.join(BODY_FRAMES)}"
        )
    p["gyro_bias_rfu_rad_s"] = body_to_rfu(frame) @ np.asarray(b, dtype=float) * units.DEG_PER_H
    return p

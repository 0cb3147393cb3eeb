"""Passports: the calibration result as JSON (DESIGN.md contract), and reading it back.

Contract keys: `gyro_bias_deg_h` (3, body axes of the input log), `gyro_bias_std_deg_h` (3),
`body_frame`, `method`, `gains`, `window_s`. Extra keys document the run. On a static bench
the bias is the effective one, b + (S + Gamma) omega_ie^b (see `calibrate`); it is what a
navigation run on the same bench must subtract.
"""

import json
from pathlib import Path

import numpy as np

from .. import __version__, units
from ..errors import InputError
from ..nav.frames import BODY_FRAMES, body_to_rfu

# A bias above 100 deg/s is no gyro's (the log reader's limit on rates is 10 rad/s).
MAX_BIAS_DEG_H = 3.6e5


def _sigma_in_frame(std_rfu, frame: str) -> np.ndarray:
    """1-sigma per axis (RFU) in the axes of `frame` (a signed permutation: |m.T| @ std)."""
    return np.abs(body_to_rfu(frame).T) @ np.asarray(std_rfu)


def figures_deg_h(bias_rfu_rad_s, std_rfu_rad_s, body_frame: str) -> dict:
    """A passport's `gyro_bias_deg_h` and `gyro_bias_std_deg_h` from RFU estimates [rad/s]:
    in `body_frame` axes, in deg/h, rounded to 1e-6 deg/h (far below any gyro's 1-sigma).
    `ValueError` when a value is not finite (JSON cannot hold it)."""
    bias = body_to_rfu(body_frame).T @ np.asarray(bias_rfu_rad_s) / units.DEG_PER_H
    std = _sigma_in_frame(std_rfu_rad_s, body_frame) / units.DEG_PER_H
    if not (np.all(np.isfinite(bias)) and np.all(np.isfinite(std))):
        raise ValueError(f"passport: the biases {bias} or their 1-sigma {std} are not finite")
    return {
        "gyro_bias_deg_h": [round(float(x), 6) + 0.0 for x in bias],  # + 0.0: no "-0.0"
        "gyro_bias_std_deg_h": [round(float(x), 6) + 0.0 for x in std],
    }


def figures_rfu(passport: dict) -> tuple[np.ndarray, np.ndarray]:
    """A passport's biases and their 1-sigma back in RFU axes [rad/s] (from its
    `body_frame` axes and deg/h): the inverse of `figures_deg_h`, to its rounding."""
    m = body_to_rfu(passport["body_frame"])
    bias = m @ np.asarray(passport["gyro_bias_deg_h"]) * units.DEG_PER_H
    std = np.abs(m) @ np.asarray(passport["gyro_bias_std_deg_h"]) * units.DEG_PER_H
    return bias, std


def make_passport(
    bias_rfu_rad_s, std_rfu_rad_s, *, body_frame, method, gains, window_s, **extra
) -> dict:
    """Passport dict from RFU estimates [rad/s]; biases are written in `body_frame` axes
    (`figures_deg_h`)."""
    p = {
        **figures_deg_h(bias_rfu_rad_s, std_rfu_rad_s, body_frame),
        "body_frame": body_frame.upper(),
        "method": method,
        "gains": gains,
        "window_s": [round(float(w), 6) for w in window_s],
    }
    p.update(extra)
    p["binscal_version"] = __version__
    return p


# The accelerometer floor is reported where it exceeds this fraction of a reported 1-sigma
# on some axis: below it, added in quadrature, it would change that 1-sigma by < 0.5 %.
ACCEL_FLOOR_FRACTION = 0.1


def add_accel_floor(passport: dict, floor_rfu_rad_s, accel_error_m_s2: float) -> dict:
    """Add `accel_tilt_floor_deg_h` (the passport's axes, deg/h) and a note where the
    accelerometer floor under a static estimate (`calibrate.leveling_accel_floor`) exceeds
    `ACCEL_FLOOR_FRACTION` of the passport's 1-sigma on some axis; the passport unchanged
    otherwise. Returns the passport (updated in place).

    **Arguments:**
    - passport: from `make_passport`
    - floor_rfu_rad_s: (3,) the floor per RFU body axis [rad/s]
    - accel_error_m_s2: the accelerometer error it was computed for [m/s^2]
    """
    floor = _sigma_in_frame(floor_rfu_rad_s, passport["body_frame"]) / units.DEG_PER_H
    std = np.asarray(passport["gyro_bias_std_deg_h"])
    if np.any(floor > ACCEL_FLOOR_FRACTION * std):
        passport["accel_tilt_floor_deg_h"] = [round(float(x), 6) for x in floor]
        passport["accel_tilt_floor_note"] = (
            f"accelerometer error ~{accel_error_m_s2 / units.MG:.3g} mg (|mean f| against "
            "normal gravity) tilts the levelling and mis-projects the Earth rate: a floor "
            "under the 1-sigma that no static record reveals (calibrate.effective_bias)"
        )
    return passport


def _explain_json_lines(name: str, text: str, log) -> None:
    """Raise a precise `InputError` when `text` is JSON Lines of passports (one per log, as
    `binscal calibrate A.csv B.csv --out P.json` writes); return quietly otherwise."""
    lines = [ln for ln in text.splitlines() if ln.strip()]
    if len(lines) < 2:
        return
    logs = []
    for ln in lines:
        try:
            obj = json.loads(ln)
        except json.JSONDecodeError:
            return
        if not isinstance(obj, dict) or "gyro_bias_deg_h" not in obj:
            return
        logs.append(str(obj.get("log", "?")))
    hits = []
    if log is not None:
        hits = [i + 1 for i, g in enumerate(logs) if Path(g).name == Path(log).name]
    k = hits[0] if hits else 1
    which = f"line {k} is the one of {Path(log).name}" if hits else "pick the line of this log"
    listing = ", ".join(f"line {i + 1}: {Path(g).name}" for i, g in enumerate(logs[:5]))
    more = ", ..." if len(logs) > 5 else ""
    raise InputError(
        f"{name}: holds {len(logs)} passports, one per log (JSON Lines: {listing}{more}); "
        f"{which}: save it in its own file (sed -n {k}p {name} > p{k}.json) and give that "
        "to --passport"
    )


def read_passport(path, default_frame: str | None = None, log=None) -> dict:
    """Load and check a passport (one-line `InputError` on anything wrong).

    **Arguments:**
    - path: the JSON file
    - default_frame: body frame to assume when the passport has no `body_frame` (the log's
      own); None makes `body_frame` required
    - log: the log it is for (a path, optional): when the file holds several passports (the
      JSON Lines `binscal calibrate` writes for several logs) the message names the line of
      this log

    **Returns:** the passport dict plus `gyro_bias_rfu_rad_s` (np.ndarray (3,), RFU axes:
    the biases converted from the passport's `body_frame`, whatever the log's frame).
    """
    path = Path(path)
    name = path.name
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{name}: no such file; check the --passport path") from None
    except IsADirectoryError:
        raise InputError(f"{name}: a folder, not a passport file; check --passport") from None
    except UnicodeDecodeError:
        raise InputError(
            f"{name}: the passport is not UTF-8 JSON text; give the file written by "
            "binscal calibrate"
        ) from None
    except OSError as e:
        raise InputError(f"{name}: cannot read the passport ({e.strerror})") from None
    try:
        p = json.loads(text)
    except json.JSONDecodeError as e:
        _explain_json_lines(name, text, log)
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
    if np.max(np.abs(b)) > MAX_BIAS_DEG_H:
        raise InputError(
            f"{name}: gyro_bias_deg_h {b!r} is beyond any gyro (more than "
            f"{MAX_BIAS_DEG_H:g} deg/h = 100 deg/s); check the passport's units"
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

"""The tuning file `binscal tune --out` writes and `binscal calibrate --tuning` reads: JSON
with at least the numbers `k1`, `k2`, `k3` (gains [1/s, rad/s per m/s, 1/s]), `settle_s`
[s] and `readout` ("window" or "optimal"). NumPy-free and JAX-free, like the log reader."""

import json
from pathlib import Path

from ..errors import InputError

NUMBERS = ("k1", "k2", "k3", "settle_s")
READOUTS = ("window", "optimal")


def read_tuning(path) -> dict:
    """The tuning file at `path`, checked: the four numbers and the read-out present and of
    the right kind (other keys, such as the tuner's predictions, are kept as they are).
    One-line `InputError` naming the file and the fix otherwise."""
    path = Path(path)
    try:
        tuned = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"{path.name}: no such file; check the --tuning path") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise InputError(
            f"{path.name}: not valid JSON ({e}); give the file written by binscal tune --out"
        ) from None
    ok = isinstance(tuned, dict) and all(
        isinstance(tuned.get(k), int | float) and not isinstance(tuned.get(k), bool)
        for k in NUMBERS
    )
    if not ok or tuned.get("readout") not in READOUTS:
        raise InputError(
            f"{path.name}: a tuning file needs numbers k1, k2, k3, settle_s and readout "
            "window|optimal; write it with binscal tune --out"
        )
    return tuned

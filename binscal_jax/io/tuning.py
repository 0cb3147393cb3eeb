"""The tuning file `binscal tune --out` writes and `binscal calibrate --tuning` reads: JSON
with at least the numbers `k1`, `k2`, `k3` (gains [1/s, rad/s per m/s, 1/s]), `settle_s`
[s] and `readout` ("window" or "optimal"). NumPy-free and JAX-free, like the log reader."""

from pathlib import Path

from ..errors import InputError
from ..jsonfile import read_json

NUMBERS = ("k1", "k2", "k3", "settle_s")
READOUTS = ("window", "optimal")


def read_tuning(path) -> dict:
    """The tuning file at `path`, checked: the four numbers and the read-out present and of
    the right kind (other keys, such as the tuner's predictions, are kept as they are).
    One-line `InputError` naming the file and the fix otherwise."""
    path = Path(path)
    tuned = read_json(path, "give the file written by binscal tune --out", flag="--tuning")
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

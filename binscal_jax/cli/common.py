"""Pieces the commands share: the log flags and their mapping to sidecar keys, the checks
of the sidecar values and windows, and `check_outputs`, the one check of every output path
(call it before computing anything)."""

import argparse
import os
from pathlib import Path

from ..errors import InputError
from ..io.logs import ACCEL_UNITS, BODY_FRAMES, GYRO_UNITS, ImuLog, sidecar_path

# flag destination -> sidecar key (DESIGN.md contract); flags override the sidecar
_FLAG_KEYS = {
    "lat": "latitude_deg",
    "lon": "longitude_deg",
    "alt": "altitude_m",
    "roll": "roll_deg",
    "pitch": "pitch_deg",
    "heading": "heading_deg",
    "rate": "sample_rate_hz",
    "body_frame": "body_frame",
    "gyro_unit": "gyro_unit",
    "accel_unit": "accel_unit",
    "columns": "columns",
    "allow_gaps": "allow_gaps",
}


def add_log_flags(parser: argparse.ArgumentParser) -> None:
    """Add --lat --lon --alt --roll --pitch --heading --rate --body-frame --gyro-unit
    --accel-unit --columns --allow-gaps: values that override the log's sidecar (all
    optional; None means "take the sidecar's")."""
    g = parser.add_argument_group("log settings (override the sidecar <log>.json)")
    g.add_argument("--lat", type=float, metavar="DEG", help="latitude [deg, north positive]")
    g.add_argument("--lon", type=float, metavar="DEG", help="longitude [deg, east positive]")
    g.add_argument("--alt", type=float, metavar="M", help="height above the WGS84 ellipsoid [m]")
    g.add_argument(
        "--roll", type=float, metavar="DEG", help="initial roll [deg, right side down positive]"
    )
    g.add_argument("--pitch", type=float, metavar="DEG", help="initial pitch [deg, nose up]")
    g.add_argument(
        "--heading",
        type=float,
        metavar="DEG",
        help="initial heading of the forward axis [deg, clockwise from North]",
    )
    g.add_argument("--rate", type=float, metavar="HZ", help="sampling rate [Hz]")
    g.add_argument(
        "--body-frame",
        metavar="FRAME",
        help=f"body axes of the log: {', '.join(BODY_FRAMES)} (default RFU: right, forward, up)",
    )
    g.add_argument(
        "--gyro-unit",
        metavar="UNIT",
        help=f"unit of the gyro columns: rates {', '.join(GYRO_UNITS['rates'])}; increments "
        f"{', '.join(GYRO_UNITS['increments'])} (default rad/s, rad)",
    )
    g.add_argument(
        "--accel-unit",
        metavar="UNIT",
        help=f"unit of the accelerometer columns: rates {', '.join(ACCEL_UNITS['rates'])} "
        "(g = 9.80665 m/s^2); increments m/s (default m/s2, m/s)",
    )
    g.add_argument(
        "--columns",
        metavar="MAP",
        help="the file's column names, contract=file pairs, e.g. time=t,gyro_x=wx,gyro_y=wy "
        "(unmapped contract names keep their own; the file's other columns are ignored)",
    )
    g.add_argument(
        "--allow-gaps",
        action="store_true",
        default=None,
        help="repair irregular sampling instead of refusing it: drop duplicated rows, fill "
        "gaps by linear interpolation, take jittered steps as nominal (a note says what)",
    )


def log_overrides(args: argparse.Namespace) -> dict:
    """The log flags of `args` as sidecar keys (None where a flag was not given), for
    `io.read_imu_log(path, overrides)`."""
    return {key: getattr(args, dest, None) for dest, key in _FLAG_KEYS.items()}


def require_duration(log: ImuLog, need_s: float, what: str) -> None:
    """Raise `InputError` when the log is shorter than `need_s` [s] (`what` names the
    window(s), e.g. "--align-s 60")."""
    if log.duration_s < need_s - 0.5 * log.dt:
        raise InputError(
            f"{log.path.name}: the record is {log.duration_s:.6g} s long, shorter than {what} "
            f"({need_s:.6g} s); use shorter windows or a longer log"
        )


# ImuLog attribute -> sidecar key, for messages
_SIDECAR_KEY = {
    "lat_deg": "latitude_deg",
    "lon_deg": "longitude_deg",
    "alt_m": "altitude_m",
    "roll_deg": "roll_deg",
    "pitch_deg": "pitch_deg",
    "heading_deg": "heading_deg",
}


def require(log: ImuLog, keys: list[tuple[str, str]]) -> None:
    """Raise `InputError` when any of `keys` ((ImuLog attribute, flag) pairs, e.g.
    ("lat_deg", "--lat")) is neither in the sidecar nor on the command line."""
    missing = [(k, f) for k, f in keys if getattr(log, k) is None]
    if missing:
        names = ", ".join(_SIDECAR_KEY.get(k, k) for k, _ in missing)
        flags = " ".join(f for _, f in missing)
        raise InputError(
            f"{log.path.name}: {names} unknown (no sidecar value); add it to the sidecar "
            f"{sidecar_path(log.path).name} or pass {flags}"
        )


# --------------------------------------------------------------------------------------------
# Output paths: one check for every command, run before any computation


def _same_file(a: Path, b: Path) -> bool:
    """True when `a` and `b` name one file: the same resolved path (symlinks, `..`), the
    same inode when both exist (hard links, a case-insensitive file system), or names that
    differ only in case in one folder (on a case-insensitive file system `X.JSON` is the
    sidecar `X.json` even before it exists; refused everywhere to be safe)."""
    try:
        ra, rb = a.resolve(), b.resolve()
    except (OSError, RuntimeError):  # a symlink loop: compare the paths as written
        ra, rb = a.absolute(), b.absolute()
    if ra == rb or (ra.parent == rb.parent and ra.name.casefold() == rb.name.casefold()):
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:  # one of them does not exist (yet)
        return False


def check_outputs(inputs=(), outputs=()) -> None:
    """Refuse output paths that would destroy an input, clash, or fail only after the work.

    Every command calls this before it computes anything, with every file it reads and
    every file it will write (a log's sidecar, a figure per log, a truth's `.json`: all of
    them). Raises `InputError` (one line naming the flag, the path and the fix) when an
    output

    - is the same file as an input (resolved path, symlink, hard link or case), e.g.
      `calibrate X.csv --out X.json` where X.json is the log's sidecar (pass the sidecar
      among the inputs whether it exists or not: writing it would create one);
    - is the same file as another output of the same command;
    - exists and is a directory or not a regular file (a device such as /dev/null, which an
      atomic rename would replace);
    - lies in a folder that does not exist, is not a folder, or is not writable.

    **Arguments:**
    - inputs: iterable of (flag or role, path) pairs, e.g. ("LOG", "a.csv"),
      ("sidecar of LOG", "a.json"), ("--passport", "p.json"); None paths are skipped
    - outputs: iterable of (flag, path) pairs, e.g. ("--out", "p.json")
    """
    ins = [(what, Path(p)) for what, p in inputs if p is not None]
    outs = [(what, Path(p)) for what, p in outputs if p is not None]
    for i, (flag, out) in enumerate(outs):
        for what, path in ins:
            if _same_file(out, path):
                same = "" if out == path else f" (the same file as {path})"
                raise InputError(
                    f"{flag} {out} is the input {what}{same}: writing it would destroy the "
                    f"input; choose another {flag} name"
                )
        for flag2, other in outs[:i]:
            if _same_file(out, other):
                raise InputError(
                    f"{flag} {out} and {flag2} {other} are the same file: one would "
                    "overwrite the other; give them different names"
                )
        if out.is_dir():
            raise InputError(f"{flag} {out} is a folder; give a file name inside it")
        if out.exists() and not out.is_file():
            raise InputError(f"{flag} {out} is not a regular file; give a file name")
        parent = out.parent if str(out.parent) else Path(".")
        if not parent.exists():
            raise InputError(f"{flag} {out}: the folder {parent} does not exist; create it first")
        if not parent.is_dir():
            raise InputError(f"{flag} {out}: {parent} is not a folder; check the path")
        if not os.access(parent, os.W_OK | os.X_OK):
            raise InputError(
                f"{flag} {out}: the folder {parent} is not writable; choose another place"
            )
        if out.exists() and not os.access(out, os.W_OK):
            raise InputError(f"{flag} {out} is read-only; choose another name")


def log_inputs(paths, role: str = "LOG") -> list[tuple[str, Path]]:
    """(role, path) pairs of log files and their sidecars (existing or not), for
    `check_outputs(inputs=...)`."""
    out = []
    for p in paths:
        out.append((f"{role} {Path(p).name}", Path(p)))
        out.append((f"sidecar of {Path(p).name}", sidecar_path(p)))
    return out


def one_or_three(figures):
    """A `nargs="+"` flag's figures as the package takes them: one number (every axis) or a
    tuple (E, N, U); any other count is left for the checker (`calibrate.check_wander`) to
    refuse."""
    return figures[0] if len(figures) == 1 else tuple(figures)


def add_wander_flags(parser: argparse.ArgumentParser, effect: str) -> None:
    """Add --bias-instability-deg-h (one figure or three: E, N, U) and --corr-time-s, the
    Gauss-Markov gyro bias wander `binscal calibrate` and `binscal tune` take alike;
    `effect` ends the first flag's help (what the command does with it)."""
    parser.add_argument(
        "--bias-instability-deg-h",
        type=float,
        nargs="+",
        default=[0.0],
        metavar="X",
        help="gyro bias wander (Gauss-Markov std [deg/h], with --corr-time-s): one figure for "
        f"every axis, or three for E, N, U (a slow yaw creep of the base: 0 0 X); {effect} "
        "(default 0: none)",
    )
    parser.add_argument(
        "--corr-time-s",
        type=float,
        default=0.0,
        metavar="TAU",
        help="correlation time of the bias wander [s] (with --bias-instability-deg-h)",
    )

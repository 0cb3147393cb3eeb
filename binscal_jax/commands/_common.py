"""Pieces the log-reading commands share: the log flags and their mapping to sidecar keys."""

import argparse

from ..io import ACCEL_UNITS, BODY_FRAMES, GYRO_UNITS, ImuLog, InputError, sidecar_path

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

"""Files in and out: IMU logs, passports, navigation results, figure paths.

Every problem with a user's file raises `InputError` with one line that names the file, the
row or column, and the fix; the command line prints that line and exits non-zero.

IMU logs follow the contract of DESIGN.md: a CSV with a header, either increments
`time,theta_x,theta_y,theta_z,dv_x,dv_y,dv_z` [s, rad, m/s] or rates
`time,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z` [s, rad/s, m/s^2], `time` at the end of
each interval, optionally gzip-compressed, with an optional sidecar `<same name>.json`
(`latitude_deg, longitude_deg, altitude_m, roll_deg, pitch_deg, heading_deg,
sample_rate_hz, body_frame`; other keys are ignored). Data are converted to RFU body axes
when read and from RFU when written.

**Rates to increments.** A rates log is turned into increments as rate * dt, i.e. each row
is taken as the mean rate over the interval that ends at `time`. That is exact for a sensor
that averages over the interval. For point samples it is not: a sample at the middle of the
interval misses the mean by omega'' dt^2 / 24 (an increment error omega'' dt^3 / 24 per
sample), and a sample at the end of the interval by omega' dt / 2, which amounts to a delay
of half a sample (dt / 2) of the whole record. The same holds for the specific force.
"""

import gzip
import json
import math
import os
import tempfile
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .rotations import BODY_FRAMES, body_to_rfu

INCREMENT_COLUMNS = ("time", "theta_x", "theta_y", "theta_z", "dv_x", "dv_y", "dv_z")
RATE_COLUMNS = ("time", "gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z")
NAVIGATION_COLUMNS = (
    "time",
    "lat_deg",
    "lon_deg",
    "alt_m",
    "v_east",
    "v_north",
    "v_up",
    "roll_deg",
    "pitch_deg",
    "heading_deg",
)
SIDECAR_KEYS = (
    "latitude_deg",
    "longitude_deg",
    "altitude_m",
    "roll_deg",
    "pitch_deg",
    "heading_deg",
    "sample_rate_hz",
    "body_frame",
)

# Sampling is regular when every time step is within this fraction of the mean step (plus the
# resolution the time column is printed with): 1 % passes clock jitter of real loggers and
# rejects a dropped sample (a 100 % step) or a changed rate.
_DT_RTOL = 0.01
# Magnitudes no vehicle or bench can have (the log is then in other units than the contract):
# a median body rate above 10 rad/s (570 deg/s, sustained: typically deg/s read as rad/s), a
# median specific force above 200 m/s^2 (20 g sustained: typically rates written under an
# increments header, or cm/s^2), or more than 1 rad in one sample (the mechanization's
# per-sample series is valid up to 1 rad, see `rotations.quat_from_step_rotvec`).
_MAX_MEDIAN_RATE = 10.0  # rad/s
_MAX_MEDIAN_FORCE = 200.0  # m/s^2
_MAX_STEP_ANGLE = 1.0  # rad


class InputError(ValueError):
    """Bad user input: the message is one line, printed as is by the command line."""


def project_root(start: Path | None = None) -> Path | None:
    """The folder holding pyproject.toml above `start` (default: this file), or None."""
    p = (start or Path(__file__)).resolve()
    for d in [p, *p.parents]:
        if (d / "pyproject.toml").is_file():
            return d
    return None


def figure_path(name: str) -> Path:
    """`figures/<name>` of the project (found by walking up to pyproject.toml), so notebooks
    and the command line write to the same place whatever the working directory; falls back
    to ./figures outside a checkout. The environment variable BINSCAL_FIGURES_DIR, when set,
    replaces the folder (the test target uses it so that quick runs never overwrite the
    committed figures)."""
    override = os.environ.get("BINSCAL_FIGURES_DIR")
    if override:
        d = Path(override)
    else:
        root = project_root(Path.cwd()) or project_root() or Path.cwd()
        d = root / "figures"
    d.mkdir(parents=True, exist_ok=True)
    return d / name


# --------------------------------------------------------------------------------------------
# IMU logs


@dataclass(frozen=True)
class ImuLog:
    """An IMU log as read from a file, in SI and RFU body axes.

    **Fields:**
    - path: the file
    - time: (n,) end of each interval [s], as in the file (need not start at 0)
    - dtheta: (n, 3) angle increments [rad], RFU body axes
    - dv: (n, 3) velocity increments [m/s], RFU body axes
    - dt: the (regular) sampling interval [s]
    - body_frame: body axes of the file ("RFU", "FRD" or "FLU")
    - lat_deg, lon_deg [deg], alt_m [m]: the site, or None when neither sidecar nor flags
      give it
    - roll_deg, pitch_deg, heading_deg [deg]: the initial attitude, or None
    - kind: "increments" or "rates" (what the file held; rates are converted, see the
      module docstring)
    """

    path: Path
    time: np.ndarray
    dtheta: np.ndarray
    dv: np.ndarray
    dt: float
    body_frame: str
    lat_deg: float | None
    lon_deg: float | None
    alt_m: float | None
    roll_deg: float | None
    pitch_deg: float | None
    heading_deg: float | None
    kind: str

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.time.shape[0])

    @property
    def duration_s(self) -> float:
        """n * dt [s]: the time the increments cover."""
        return self.n * self.dt

    @property
    def start_time(self) -> float:
        """Start of the first interval, time[0] - dt [s]."""
        return float(self.time[0]) - self.dt


def sidecar_path(path) -> Path:
    """`<same name>.json` of a log: `a.csv` and `a.csv.gz` both map to `a.json`."""
    p = Path(path)
    name = p.name
    for suffix in (".gz", ".csv"):
        if name.lower().endswith(suffix):
            name = name[: -len(suffix)]
    return p.with_name(name + ".json")


def _read_text(path: Path) -> str:
    """The text of a (possibly gzip-compressed) file, or InputError."""
    name = path.name
    if not path.exists():
        raise InputError(f"{name}: no such file; check the path")
    if not path.is_file():
        raise InputError(f"{name}: not a regular file; give the path of a CSV log")
    try:
        raw = path.read_bytes()
    except OSError as e:
        raise InputError(f"{name}: cannot read ({e.strerror}); check the permissions") from None
    if raw[:2] == b"\x1f\x8b":
        try:
            raw = gzip.decompress(raw)
        except (EOFError, OSError, zlib.error):
            raise InputError(
                f"{name}: the gzip stream is damaged or truncated; copy the file again"
            ) from None
    if not raw.strip():
        raise InputError(
            f"{name}: empty file; expected a CSV log with header {','.join(INCREMENT_COLUMNS)}"
        )
    if b"\x00" in raw[:65536]:
        raise InputError(
            f"{name}: binary file, not a CSV text log; export it as CSV with header "
            f"{','.join(INCREMENT_COLUMNS)}"
        )
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise InputError(
            f"{name}: byte {e.start} is not text (binary file?); export the log as a CSV text "
            f"file with header {','.join(INCREMENT_COLUMNS)}"
        ) from None


def _is_number(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


def _header(name: str, line: str) -> tuple[str, list[int]]:
    """Kind of log and the column order (indices of the contract columns in the file)."""
    cols = [c.strip().lower() for c in line.split(",")]
    if all(_is_number(c) for c in cols):
        raise InputError(
            f"{name}: line 1: no header, the file starts with numbers; add the header line "
            f"{','.join(INCREMENT_COLUMNS)} (or {','.join(RATE_COLUMNS)})"
        )
    kind, want = None, None
    for k, w in (("increments", INCREMENT_COLUMNS), ("rates", RATE_COLUMNS)):
        if any(c in cols for c in w[1:]):
            kind, want = k, w
            break
    if want is None:
        raise InputError(
            f"{name}: line 1: unknown columns {','.join(cols)}; the header must be "
            f"{','.join(INCREMENT_COLUMNS)} (increments) or {','.join(RATE_COLUMNS)} (rates)"
        )
    dup = sorted({c for c in cols if cols.count(c) > 1})
    if dup:
        raise InputError(f"{name}: line 1: column {dup[0]} appears twice; keep one")
    missing = [c for c in want if c not in cols]
    if missing:
        raise InputError(
            f"{name}: line 1: missing column{'s' if len(missing) > 1 else ''} "
            f"{','.join(missing)}; the {kind} header is {','.join(want)}"
        )
    unknown = [c for c in cols if c not in want]
    if unknown:
        raise InputError(
            f"{name}: line 1: unknown column {unknown[0]!r}; the {kind} header is "
            f"{','.join(want)} (remove the other columns)"
        )
    return kind, [cols.index(c) for c in want]


def _diagnose_rows(name: str, lines: list[str], cols: list[str]) -> None:
    """Find the first malformed data row (after the fast parser failed) and raise."""
    ncol = len(cols)
    for i, line in enumerate(lines):
        row, lineno = i + 1, i + 2
        fields = line.split(",")
        if len(fields) != ncol:
            if i == len(lines) - 1 and len(fields) < ncol:
                raise InputError(
                    f"{name}: row {row} (line {lineno}, the last): {len(fields)} of {ncol} "
                    "values, the row is truncated; delete the incomplete last line"
                )
            raise InputError(
                f"{name}: row {row} (line {lineno}): {len(fields)} values, expected {ncol} "
                f"({','.join(cols)}); repair or delete the row"
            )
        for j, f in enumerate(fields):
            try:
                float(f)
            except ValueError:
                raise InputError(
                    f"{name}: row {row} (line {lineno}), column {cols[j]}: {f.strip()!r} is "
                    "not a number; repair or delete the row"
                ) from None
    raise InputError(f"{name}: cannot parse the numbers; check the CSV format")  # pragma: no cover


def _parse_table(name: str, text: str) -> tuple[str, np.ndarray, str]:
    """(kind, (n, 7) array in contract column order, first time field as written)."""
    lines = text.splitlines()
    while lines and not lines[-1].strip():
        lines.pop()
    kind, order = _header(name, lines[0])
    file_cols = [c.strip().lower() for c in lines[0].split(",")]
    body = lines[1:]
    if not body:
        raise InputError(f"{name}: header only, no data rows; the log is empty")
    for i, line in enumerate(body):
        if not line.strip():
            raise InputError(f"{name}: row {i + 1} (line {i + 2}) is blank; delete the blank line")
    try:
        data = np.loadtxt(body, delimiter=",", dtype=np.float64, ndmin=2, comments=None)
    except ValueError:
        _diagnose_rows(name, body, file_cols)
        raise  # pragma: no cover
    if data.shape[1] != len(file_cols):
        _diagnose_rows(name, body, file_cols)
    bad = ~np.isfinite(data)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise InputError(
            f"{name}: row {i + 1} (line {i + 2}), column {file_cols[j]}: {data[i, j]} is not "
            "a finite number; repair the row or cut the log before it"
        )
    first_time = body[0].split(",")[order[0]].strip()
    return kind, data[:, order], first_time


def _time_resolution(field: str) -> float:
    """The step of the last printed digit of a time field ('12.34' -> 0.01, '7' -> 1), 0 when
    it has an exponent (resolution unknown, assume full precision)."""
    if "e" in field.lower():
        return 0.0
    if "." not in field:
        return 1.0
    return 10.0 ** -(len(field) - field.index(".") - 1)


def _check_time(name: str, time: np.ndarray, first_field: str, rate_hz: float | None) -> float:
    """Check that time increases regularly; return dt [s]."""
    n = time.shape[0]
    if n < 2:
        if rate_hz is None:
            raise InputError(
                f"{name}: only 1 data row, the sampling interval is unknown; "
                "give a longer log (or sample_rate_hz in the sidecar / --rate)"
            )
        return 1.0 / rate_hz
    step = np.diff(time)
    nonpos = np.nonzero(step <= 0.0)[0]
    if nonpos.size:
        k = int(nonpos[0]) + 1  # index of the offending sample
        raise InputError(
            f"{name}: row {k + 1} (line {k + 2}): time does not increase ({time[k]:.10g} after "
            f"{time[k - 1]:.10g}); sort the log or cut it there"
        )
    dt_mean = float(time[-1] - time[0]) / (n - 1)
    # Times printed with resolution r differ from the true ones by < r/2 each, so a step can
    # be off by up to (not including) r; never accept half a step, which is a real gap.
    tol = max(_DT_RTOL * dt_mean, min(0.99 * _time_resolution(first_field), 0.5 * dt_mean))
    off = np.nonzero(np.abs(step - dt_mean) > tol)[0]
    if off.size:
        k = int(off[0]) + 1
        raise InputError(
            f"{name}: row {k + 1} (line {k + 2}): irregular sampling, time step "
            f"{step[k - 1]:.6g} s where the log's mean is {dt_mean:.6g} s (gap, repeated or "
            "dropped samples); cut the log there or resample it to a regular rate"
        )
    if rate_hz is not None:
        dt = 1.0 / rate_hz
        if abs(dt - dt_mean) > _DT_RTOL * dt:
            raise InputError(
                f"{name}: sample_rate_hz {rate_hz:g} disagrees with the time column "
                f"({1.0 / dt_mean:.6g} Hz); correct sample_rate_hz in the sidecar or --rate"
            )
        return dt
    return dt_mean


def _read_sidecar(path: Path) -> dict:
    """The sidecar of a log as a dict ({} when there is none), or InputError."""
    sp = sidecar_path(path)
    if not sp.exists():
        return {}
    try:
        obj = json.loads(sp.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise InputError(
            f"{sp.name}: sidecar is not UTF-8 JSON text; fix it or delete it and pass the "
            "values as flags"
        ) from None
    except json.JSONDecodeError as e:
        raise InputError(
            f"{sp.name}: sidecar is not valid JSON (line {e.lineno} column {e.colno}: {e.msg}); "
            "fix it or delete it and pass the values as flags"
        ) from None
    except OSError as e:
        raise InputError(f"{sp.name}: cannot read the sidecar ({e.strerror})") from None
    if not isinstance(obj, dict):
        raise InputError(
            f'{sp.name}: sidecar must be a JSON object {{"latitude_deg": ..., ...}}, '
            f"not a {type(obj).__name__}; fix it or delete it and pass the values as flags"
        )
    return obj


def _number(where: str, key: str, value, lo=-math.inf, hi=math.inf) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InputError(f"{where}: {key} must be a number, got {value!r}; fix it")
    x = float(value)
    if not math.isfinite(x) or not lo <= x <= hi:
        raise InputError(f"{where}: {key} = {value!r} is out of range [{lo:g}, {hi:g}]; fix it")
    return x


_RANGES = {
    "latitude_deg": (-90.0, 90.0),
    "longitude_deg": (-360.0, 360.0),
    "altitude_m": (-1.0e4, 1.0e5),
    "roll_deg": (-180.0, 180.0),
    "pitch_deg": (-90.0, 90.0),
    "heading_deg": (-360.0, 360.0),
    "sample_rate_hz": (1e-6, 1e7),
}


def _settings(path: Path, overrides: dict | None) -> dict:
    """Sidecar values, overridden by the non-None flags, validated."""
    side = _read_sidecar(path)
    where_side = sidecar_path(path).name
    out, where = {}, {}
    for key in SIDECAR_KEYS:
        if side.get(key) is not None:
            out[key], where[key] = side[key], where_side
    for key, value in (overrides or {}).items():
        if value is not None:
            if key not in SIDECAR_KEYS:
                raise ValueError(f"unknown override {key!r}")  # a programming error
            out[key], where[key] = value, "command line"
    for key, (lo, hi) in _RANGES.items():
        if key in out:
            out[key] = _number(where[key], key, out[key], lo, hi)
    frame = out.get("body_frame", "RFU")
    if not isinstance(frame, str) or frame.strip().upper() not in BODY_FRAMES:
        w = where.get("body_frame", where_side)
        raise InputError(f"{w}: unknown body_frame {frame!r}; use one of {', '.join(BODY_FRAMES)}")
    out["body_frame"] = frame.strip().upper()
    return out


def _check_units(name: str, kind: str, dtheta: np.ndarray, dv: np.ndarray, dt: float) -> None:
    rate = np.linalg.norm(dtheta, axis=1) / dt
    force = np.linalg.norm(dv, axis=1) / dt
    gyro, accel = ("gyro_*", "accel_*") if kind == "rates" else ("theta_*", "dv_*")
    med_rate = float(np.median(rate))
    if med_rate > _MAX_MEDIAN_RATE:
        hint = "rad/s" if kind == "rates" else "rad per sample"
        raise InputError(
            f"{name}: columns {gyro}: median body rate {med_rate:.3g} rad/s "
            f"({np.degrees(med_rate):.3g} deg/s) is impossible; the values look like degrees, "
            f"convert them to {hint}"
        )
    worst = int(np.argmax(rate))
    if rate[worst] * dt > _MAX_STEP_ANGLE:
        raise InputError(
            f"{name}: row {worst + 1}, columns {gyro}: {rate[worst] * dt:.3g} rad in one sample "
            "is beyond any gyro; check the units (rad, rad/s) or the sampling rate"
        )
    med_force = float(np.median(force))
    if med_force > _MAX_MEDIAN_FORCE:
        if kind == "rates":
            fix = "convert them to m/s^2"
        else:
            fix = "if they are accelerations [m/s^2] use the header accel_x,accel_y,accel_z"
        raise InputError(
            f"{name}: columns {accel}: median specific force {med_force:.3g} m/s^2 "
            f"({med_force / 9.80665:.3g} g) is impossible; {fix}"
        )


def read_imu_log(path, overrides: dict | None = None) -> ImuLog:
    """Read an IMU log (CSV or CSV.gz, increments or rates) and its sidecar.

    **Arguments:**
    - path: the log file
    - overrides: sidecar keys (`latitude_deg`, ..., `sample_rate_hz`, `body_frame`) given
      on the command line; None values are ignored, the others replace the sidecar's

    **Returns:** an `ImuLog` in SI and RFU axes; rates are converted to increments
    (rate * dt, see the module docstring for the error of that).

    **Raises:** `InputError` with one line naming the file, row or column, and the fix.
    """
    path = Path(path)
    name = path.name
    settings = _settings(path, overrides)
    kind, data, first_time = _parse_table(name, _read_text(path))
    time = data[:, 0].copy()
    dt = _check_time(name, time, first_time, settings.get("sample_rate_hz"))
    frame = settings["body_frame"]
    m = body_to_rfu(frame)
    a, b = data[:, 1:4] @ m.T, data[:, 4:7] @ m.T
    if kind == "rates":
        a, b = a * dt, b * dt
    _check_units(name, kind, a, b, dt)
    return ImuLog(
        path=path,
        time=time,
        dtheta=np.ascontiguousarray(a),
        dv=np.ascontiguousarray(b),
        dt=float(dt),
        body_frame=frame,
        lat_deg=settings.get("latitude_deg"),
        lon_deg=settings.get("longitude_deg"),
        alt_m=settings.get("altitude_m"),
        roll_deg=settings.get("roll_deg"),
        pitch_deg=settings.get("pitch_deg"),
        heading_deg=settings.get("heading_deg"),
        kind=kind,
    )


# --------------------------------------------------------------------------------------------
# Writing


def _current_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_UMASK = _current_umask()


def write_bytes_atomic(path, data: bytes) -> None:
    """Write `data` to a temporary file beside `path`, then rename it into place, so that a
    reader (or a crash) never sees a partly written file."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent or Path("."), prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.chmod(tmp, 0o666 & ~_UMASK)  # as an ordinary open() would (mkstemp makes 0600)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def _fixed_point_rows(table: np.ndarray, decimals: list[int]) -> bytes | None:
    """CSV rows of `table` with column j printed as "%.{decimals[j]}f", vectorised: ~10x
    faster than `np.savetxt` (425 000 x 10 navigation rows: ~0.3 s against ~3 s, measured).

    Digits come from integer arithmetic on floor(|x|) and round((|x| - floor|x|) 10^d): the
    fraction is exact and its scaling errs by < 1e-3 of the last digit, so the text equals
    printf's except, at an exact-looking tie, by one unit in the last place. None (use
    savetxt) for non-finite values or |x| >= 1e15.
    """
    n = table.shape[0]
    a = np.abs(table)
    if n == 0 or not np.all(np.isfinite(table)) or a.max() >= 1e15:
        return None
    blocks = []
    for j, d in enumerate(decimals):
        ip = np.floor(a[:, j])
        frac = np.rint((a[:, j] - ip) * 10.0**d).astype(np.int64)
        ip = ip.astype(np.int64)
        up = frac >= 10**d  # the fraction rounded up to a whole unit
        ip[up] += 1
        frac[up] -= 10**d
        width = len(str(int(ip.max())))
        block = np.zeros((n, width + d + 3), dtype=np.uint8)  # 0 bytes are dropped below
        block[:, 0] = np.where(np.signbit(table[:, j]), ord("-"), 0)
        v = ip
        n_digits = np.ones(n, dtype=np.int64)
        for i in range(width - 1, -1, -1):
            v, r = np.divmod(v, 10)
            block[:, 1 + i] = r + 48
        for k in range(1, width):
            n_digits += ip >= 10**k
        lead = np.arange(width)[None, :] < (width - n_digits)[:, None]
        block[:, 1 : 1 + width][lead] = 0
        block[:, 1 + width] = ord(".")
        v = frac
        for i in range(d - 1, -1, -1):
            v, r = np.divmod(v, 10)
            block[:, 2 + width + i] = r + 48
        block[:, -1] = ord("\n") if j == len(decimals) - 1 else ord(",")
        blocks.append(block)
    buf = np.concatenate(blocks, axis=1).ravel()
    return buf[buf != 0].tobytes()


def _csv_bytes(path: Path, header: tuple[str, ...], cols: list[np.ndarray], fmts) -> bytes:
    table = np.column_stack(cols)
    import io as _io
    import re

    fixed = [re.fullmatch(r"%\.(\d+)f", f) for f in fmts]
    rows = None
    if all(fixed):
        rows = _fixed_point_rows(table, [int(m.group(1)) for m in fixed])
    if rows is not None:
        data = (",".join(header) + "\n").encode("ascii") + rows
    else:
        buf = _io.StringIO()
        np.savetxt(buf, table, delimiter=",", fmt=fmts, header=",".join(header), comments="")
        data = buf.getvalue().encode("ascii")
    if path.name.lower().endswith(".gz"):
        data = gzip.compress(data, compresslevel=6, mtime=0)
    return data


def _check_writable(path: Path) -> None:
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(f"{path}: the folder {parent} does not exist; create it first")


def write_json_atomic(path, obj) -> None:
    """Write `obj` as indented JSON (UTF-8, newline at the end), atomically."""
    path = Path(path)
    _check_writable(path)
    write_bytes_atomic(path, (json.dumps(obj, indent=1, allow_nan=False) + "\n").encode())


# Increments and rates are written with 17 significant digits: float64 round-trips exactly,
# so a written log navigates exactly as the arrays it came from.
_VALUE_FMT = "%.16e"
_TIME_FMT = "%.9f"  # ns: exact for any rate up to 1 GHz and any clock up to 1e7 s


def write_imu_log(
    path,
    time,
    dtheta_rfu,
    dv_rfu,
    meta: dict,
    *,
    body_frame: str = "RFU",
    kind: str = "increments",
) -> None:
    """Write an IMU log in the contract format plus its sidecar `<same name>.json`.

    **Arguments:**
    - path: `*.csv` or `*.csv.gz` (gzip-compressed)
    - time: (n,) end of each interval [s]
    - dtheta_rfu, dv_rfu: (n, 3) increments [rad], [m/s] in RFU body axes
    - meta: the sidecar (`latitude_deg`, ... and any other keys); `body_frame` and
      `sample_rate_hz` are filled in from the arguments and the time column
    - body_frame: axes of the written file ("RFU", "FRD", "FLU"); the data are rotated
    - kind: "increments" or "rates" (rates written as increment / dt, exact for a sensor
      that averages over the interval)

    Both files are written atomically (temporary file, then rename).
    """
    path = Path(path)
    _check_writable(path)
    time = np.asarray(time, dtype=np.float64)
    dtheta_rfu = np.asarray(dtheta_rfu, dtype=np.float64)
    dv_rfu = np.asarray(dv_rfu, dtype=np.float64)
    frame = body_frame.upper()
    if frame not in BODY_FRAMES:
        raise ValueError(f"unknown body frame {body_frame!r}: use one of {BODY_FRAMES}")
    if kind not in ("increments", "rates"):
        raise ValueError(f"kind must be 'increments' or 'rates', got {kind!r}")
    meta = dict(meta)
    if meta.get("sample_rate_hz") is not None:
        dt = 1.0 / float(meta["sample_rate_hz"])
    elif time.shape[0] > 1:
        dt = float(time[-1] - time[0]) / (time.shape[0] - 1)
        meta["sample_rate_hz"] = 1.0 / dt
    else:
        raise ValueError("a one-row log needs meta['sample_rate_hz']")
    meta["body_frame"] = frame
    m = body_to_rfu(frame)  # frame -> RFU; RFU -> frame is m^T, i.e. rows @ m
    a, b = dtheta_rfu @ m, dv_rfu @ m
    header = INCREMENT_COLUMNS
    if kind == "rates":
        a, b, header = a / dt, b / dt, RATE_COLUMNS
    data = _csv_bytes(path, header, [time, a, b], [_TIME_FMT] + [_VALUE_FMT] * 6)
    side = (json.dumps(meta, indent=1, allow_nan=False) + "\n").encode()
    sp = sidecar_path(path)
    write_bytes_atomic(sp, side)
    write_bytes_atomic(path, data)


def navigation_table(time, states, euler_rad=None) -> np.ndarray:
    """(n, 10) array in the navigation-output column order from `NavState`s with a leading
    axis (degrees, metres, m/s; heading in [0, 360)). `euler_rad`: the (n, 3) Euler angles
    of `states.q_nb` if the caller has them (computed here otherwise)."""
    llh = np.asarray(states.llh)
    v = np.asarray(states.v_n)
    if euler_rad is None:
        import jax

        from .rotations import euler_from_quat

        euler_rad = jax.jit(jax.vmap(euler_from_quat))(states.q_nb)
    eul = np.degrees(np.asarray(euler_rad))
    eul[:, 2] = np.mod(eul[:, 2], 360.0)
    return np.column_stack(
        [np.asarray(time, dtype=np.float64), np.degrees(llh[:, 0]), np.degrees(llh[:, 1]),
         llh[:, 2], v, eul]
    )  # fmt: skip


def write_navigation(path, time, states, euler_rad=None) -> None:
    """Write navigation results (CSV or CSV.gz) with the contract header
    `time,lat_deg,lon_deg,alt_m,v_east,v_north,v_up,roll_deg,pitch_deg,heading_deg`.

    **Arguments:**
    - path: output file (written atomically)
    - time: (n,) times [s]; the first row is the initial state
    - states: `binscal_jax.sins.NavState` with leading axis n
    - euler_rad: optional (n, 3) roll, pitch, heading of the states [rad] (see
      `navigation_table`)
    """
    path = Path(path)
    _check_writable(path)
    table = navigation_table(time, states, euler_rad)
    # lat/lon to 1e-13 deg (0.01 um), height to 1 nm, the rest to 1e-12 in its unit; all
    # fixed-point, so that the vectorised writer applies
    fmts = [_TIME_FMT, "%.13f", "%.13f", "%.9f"] + ["%.12f"] * 6
    write_bytes_atomic(path, _csv_bytes(path, NAVIGATION_COLUMNS, list(table.T), fmts))


def read_navigation(path) -> np.ndarray:
    """Read a navigation-output CSV (ours or an independent tool's truth file) as an
    (n, 10) array in the contract column order [s, deg, deg, m, m/s x3, deg x3]."""
    path = Path(path)
    name = path.name
    text = _read_text(path)
    lines = [line for line in text.splitlines() if line.strip()]
    cols = [c.strip().lower() for c in lines[0].split(",")]
    missing = [c for c in NAVIGATION_COLUMNS if c not in cols]
    if missing:
        raise InputError(
            f"{name}: line 1: missing column(s) {','.join(missing)}; a navigation file has "
            f"the header {','.join(NAVIGATION_COLUMNS)}"
        )
    try:
        data = np.loadtxt(lines[1:], delimiter=",", dtype=np.float64, ndmin=2, comments=None)
    except ValueError:
        _diagnose_rows(name, lines[1:], cols)
        raise  # pragma: no cover
    if not np.all(np.isfinite(data)):
        i, j = np.argwhere(~np.isfinite(data))[0]
        raise InputError(f"{name}: row {i + 1}, column {cols[j]}: not a finite number")
    return data[:, [cols.index(c) for c in NAVIGATION_COLUMNS]]

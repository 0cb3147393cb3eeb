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

**Logs as they come** (all optional, a file without them means what it meant before):
- `gyro_unit` (rates: rad/s, deg/s, deg/h; increments: rad, deg, arcsec) and `accel_unit`
  (rates: m/s2, g, mg, with g = 9.80665 m/s^2; increments: m/s), sidecar keys or
  `--gyro-unit/--accel-unit`;
- `columns`: contract name -> the file's column name (sidecar object, or
  `--columns time=t,gyro_x=wx,...`); the contract names not mapped keep their own name,
  and the file's other columns are then ignored (named in one note on stderr);
- lines starting with `#` are comments, anywhere in the file;
- implausible units are refused with the flag that fixes them: magnitudes no IMU gives, a
  specific force of ~1 (g) or ~1000 (mg) m/s^2, and, on a record the motion detector
  (`calib.stationarity`) calls at rest, a gyro unit error the log's own figures show (a
  mean rate 57x the Earth rate beyond the bias of the class its accelerometer noise shows,
  the Earth rate when read as deg/s or deg); a mean rate far above the Earth rate that the
  class allows (a MEMS gyro's bias) is accepted with one note naming the declaration
  (`--gyro-unit rad/s`) that silences it;
- irregular sampling (gaps, duplicated rows, time jitter beyond 1 % of the step, a time
  column that disagrees with the declared rate) is refused with one message that names every
  problem. `--allow-gaps` (`allow_gaps` override) repairs it by this rule, with a note on
  stderr: rows whose time repeats the previous row's are dropped (the first kept); a step
  of k nominal steps (k >= 2, nominal = the median step) is filled with k - 1 rows linearly
  interpolated between the means of 1 s of rows either side (a static bench: the rate does
  not change across a gap, and a fill at one sample's noise would read as motion); the
  other steps (jitter) are taken as nominal, since each row is one interval's increment
  whatever its time stamp. A time column whose step is 1000x (1e6x) the declared
  rate's is read as milliseconds (microseconds), with a note; without a declared rate a step
  above 0.5 s (below 2 Hz, no IMU log) is refused: a clock in ms must not navigate as 0.1 Hz.

**Rates to increments.** A rates log is turned into increments as rate * dt, i.e. each row
is taken as the mean rate over the interval that ends at `time`. That is exact for a sensor
that averages over the interval. For point samples it is not: a sample at the middle of the
interval misses the mean by omega'' dt^2 / 24 (an increment error omega'' dt^3 / 24 per
sample), and a sample at the end of the interval by omega' dt / 2, which amounts to a delay
of half a sample (dt / 2) of the whole record. The same holds for the specific force.
"""

import contextlib
import gzip
import json
import math
import os
import sys
import tempfile
import zlib
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .. import units
from ..errors import InputError
from ..jsonfile import read_json
from ..nav.frames import BODY_FRAMES, MAX_LATITUDE_DEG, body_to_rfu
from ..nav.wgs84 import RATE as _EARTH_RATE  # for the unit checks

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
# Optional keys of logs as they come from other tools (DESIGN.md): a file without them means
# what it meant before.
FORMAT_KEYS = ("gyro_unit", "accel_unit", "columns")
# units -> SI factor, per kind of log (rates, increments)
GYRO_UNITS = {
    "rates": {"rad/s": 1.0, "deg/s": units.DEG, "deg/h": units.DEG_PER_H},
    "increments": {"rad": 1.0, "deg": units.DEG, "arcsec": units.ARCSEC},
}
ACCEL_UNITS = {
    "rates": {"m/s2": 1.0, "m/s^2": 1.0, "g": units.G0, "mg": units.MG},
    "increments": {"m/s": 1.0},
}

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
# ... and a median specific force below 0.5 m/s^2 (0.05 g): anything on the ground or in a
# vehicle senses gravity, so this is a clock in other units than seconds (ms turns a 100 Hz
# log into a 0.1 Hz one and its specific force 1000x too small) or a free-falling sensor.
_MIN_MEDIAN_FORCE = 0.5  # m/s^2 (below the 0.8-1.2 of an accel in g, which has its message)


# The slowest sampling accepted without a declared rate: no IMU logs below 2 Hz, and a clock
# in milliseconds at 100 Hz would otherwise read as 0.1 Hz.
_MAX_DT_UNDECLARED = 0.5  # s


def project_root(start: Path | None = None) -> Path | None:
    """The folder holding pyproject.toml above `start` (default: this file), or None."""
    p = (start or Path(__file__)).resolve()
    for d in [p, *p.parents]:
        if (d / "pyproject.toml").is_file():
            return d
    return None


def _binscal_root(start: Path) -> Path | None:
    """The binscal-jax checkout holding `start` (a folder with pyproject.toml and the
    binscal_jax package), or None: another project's pyproject.toml does not count."""
    p = start.resolve()
    for d in [p, *p.parents]:
        if (d / "pyproject.toml").is_file() and (d / "binscal_jax").is_dir():
            return d
    return None


def figures_dir(out_dir=None) -> Path:
    """The folder figures are written to: `out_dir` when given; else the environment
    variable BINSCAL_FIGURES_DIR (the test target uses it so that quick runs never
    overwrite the committed figures); else `figures/` of the binscal-jax checkout the
    current directory lies in (notebooks and the command line then write to the same place
    from any of its folders); else ./figures. Never the source tree of an installed package
    seen from outside it. Not created here (see `figure_path`)."""
    if out_dir is not None:
        return Path(out_dir)
    override = os.environ.get("BINSCAL_FIGURES_DIR")
    if override:
        return Path(override)
    root = _binscal_root(Path.cwd())
    return (root if root is not None else Path.cwd()) / "figures"


def figure_path(name: str, out_dir=None) -> Path:
    """`<figures_dir(out_dir)>/<name>`, creating the folder."""
    d = figures_dir(out_dir)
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
    - notes: what was done that the user should know (columns ignored, gaps repaired,
      time read as ms); each was also printed on stderr as one line
    - motion: the motion detector's verdict on the whole record (`calib.stationarity.Motion`)
      when the reader ran it for its unit check, else None
    - units_pending: the unit check by the log's own evidence is still to run
      (`read_imu_log(..., evidence=False)`; `confirm_units` runs it)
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
    notes: tuple[str, ...] = ()
    motion: object = None
    units_pending: bool = False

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
    if raw[:2] in (b"\xff\xfe", b"\xfe\xff") or (
        len(raw) >= 4 and (raw[1:4:2] == b"\x00\x00" or raw[0:4:2] == b"\x00\x00")
    ):
        raise InputError(
            f"{name}: the text is UTF-16 (2 bytes a character, as some Windows tools save "
            "it), not UTF-8; save or convert it as UTF-8 (e.g. iconv -f UTF-16 -t UTF-8)"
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


def _header(name: str, line: str, mapping: dict | None = None) -> tuple[str, list[int], list[str]]:
    """Kind of log, the column order (indices of the contract columns in the file) and the
    file's columns left unused (only with a `columns` mapping; without one they are refused).
    """
    cols = [c.strip().lower() for c in line.split(",")]
    if all(_is_number(c) for c in cols):
        raise InputError(
            f"{name}: line 1: no header, the file starts with numbers; add the header line "
            f"{','.join(INCREMENT_COLUMNS)} (or {','.join(RATE_COLUMNS)})"
        )
    mapping = {k: v.strip().lower() for k, v in (mapping or {}).items()}
    named = [mapping.get(c, c) for c in INCREMENT_COLUMNS[1:] + RATE_COLUMNS[1:]]
    kind, want = None, None
    for k, w in (("increments", INCREMENT_COLUMNS), ("rates", RATE_COLUMNS)):
        if any(c in mapping for c in w[1:]) or any(mapping.get(c, c) in cols for c in w[1:]):
            kind, want = k, w
            break
    if want is None:
        how = " (after the columns mapping)" if mapping else ""
        raise InputError(
            f"{name}: line 1: unknown columns {','.join(cols)}{how}; the header must be "
            f"{','.join(INCREMENT_COLUMNS)} (increments) or {','.join(RATE_COLUMNS)} (rates), "
            "or map yours with --columns time=t,gyro_x=wx,... (sidecar columns)"
        )
    if "" in cols:
        k = cols.index("")
        where = "ends with a comma" if k == len(cols) - 1 else f"has an empty column {k + 1}"
        raise InputError(
            f"{name}: line 1 {where} (a column without a name); remove the extra comma"
            + ("s at the ends of the lines" if k == len(cols) - 1 else "")
        )
    del named
    dup = sorted({c for c in cols if cols.count(c) > 1})
    if dup and (not mapping or any(mapping.get(c, c) in dup for c in want)):
        raise InputError(f"{name}: line 1: column {dup[0]} appears twice; keep one")
    file_names = [mapping.get(c, c) for c in want]
    missing = [(c, f) for c, f in zip(want, file_names) if f not in cols]
    if missing:
        if mapping and any(c in mapping for c, _ in missing):
            c, f = next((c, f) for c, f in missing if c in mapping)
            raise InputError(
                f"{name}: line 1: no column {f!r} (mapped to {c} by the columns mapping); "
                f"the file has {','.join(cols)}; fix --columns or the sidecar columns"
            )
        miss = [c for c, _ in missing]
        raise InputError(
            f"{name}: line 1: missing column{'s' if len(miss) > 1 else ''} "
            f"{','.join(miss)}; the {kind} header is {','.join(want)}"
            + (" (or map it with --columns)" if not mapping else "")
        )
    unknown = [c for c in cols if c not in file_names]
    if unknown and not mapping:
        raise InputError(
            f"{name}: line 1: unknown column {unknown[0]!r}; the {kind} header is "
            f"{','.join(want)} (remove the other columns, or name yours with --columns, "
            "which ignores the rest)"
        )
    return kind, [cols.index(f) for f in file_names], unknown


def _diagnose_rows(
    name: str, lines: list[str], cols: list[str], linenos=None, usecols=None
) -> None:
    """Find the first malformed data row (after the fast parser failed) and raise."""
    ncol = len(cols)
    for i, line in enumerate(lines):
        row, lineno = i + 1, (i + 2 if linenos is None else linenos[i])
        fields = line.split(",")
        if len(fields) > ncol and not "".join(fields[ncol:]).strip():
            raise InputError(
                f"{name}: row {row} (line {lineno}) ends with a comma ({len(fields)} fields, "
                f"the header has {ncol}); remove the trailing commas"
            )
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
            if usecols is not None and j not in usecols:
                continue
            try:
                float(f)
            except ValueError:
                raise InputError(
                    f"{name}: row {row} (line {lineno}), column {cols[j]}: {f.strip()!r} is "
                    "not a number; repair or delete the row"
                ) from None
    raise InputError(f"{name}: cannot parse the numbers; check the CSV format")  # pragma: no cover


def _parse_table(
    name: str, text: str, mapping: dict | None = None
) -> tuple[str, np.ndarray, str, np.ndarray, list[str]]:
    """(kind, (n, 7) array in contract column order, first time field as written, the line
    number of each row, the file's unused columns). Lines starting with '#' are comments."""
    lines = text.splitlines()
    while lines and not lines[-1].strip():
        lines.pop()
    if "#" in text:  # comment lines: dropped, each row keeps its line number
        numbered = [(i + 1, ln) for i, ln in enumerate(lines) if not ln.lstrip().startswith("#")]
        if not numbered:
            raise InputError(f"{name}: only comment lines; expected a CSV log with a header")
        header_line = numbered[0][1]
        body = [ln for _, ln in numbered[1:]]
        linenos = np.array([k for k, _ in numbered[1:]], dtype=np.int64)
    else:  # the usual log: row i on line i + 2 (the same, without a loop over the rows)
        header_line = lines[0] if lines else ""
        body = lines[1:]
        linenos = np.arange(2, len(lines) + 1, dtype=np.int64)
    kind, order, unused = _header(name, header_line, mapping)
    file_cols = [c.strip().lower() for c in header_line.split(",")]
    if not body:
        raise InputError(f"{name}: header only, no data rows; the log is empty")
    if "" in body or any(map(str.isspace, body)):
        i = next(i for i, line in enumerate(body) if not line.strip())
        raise InputError(f"{name}: row {i + 1} (line {linenos[i]}) is blank; delete the blank line")
    usecols = sorted(order) if unused else None
    try:
        data = np.loadtxt(
            body, delimiter=",", dtype=np.float64, ndmin=2, comments=None, usecols=usecols
        )
    except ValueError:
        _diagnose_rows(name, body, file_cols, linenos, usecols)
        raise  # pragma: no cover
    ncols = len(file_cols) if usecols is None else len(usecols)
    if data.shape[1] != ncols:
        _diagnose_rows(name, body, file_cols, linenos, usecols)
    used = list(range(len(file_cols))) if usecols is None else usecols
    bad = ~np.isfinite(data)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise InputError(
            f"{name}: row {i + 1} (line {linenos[i]}), column {file_cols[used[j]]}: "
            f"{data[i, j]} is not a finite number; repair the row or cut the log before it"
        )
    first_time = body[0].split(",")[order[0]].strip()
    return kind, data[:, [used.index(k) for k in order]], first_time, linenos, unused


def _time_resolution(field: str) -> float:
    """The step of the last printed digit of a time field ('12.34' -> 0.01, '7' -> 1), 0 when
    it has an exponent (resolution unknown, assume full precision)."""
    if "e" in field.lower():
        return 0.0
    if "." not in field:
        return 1.0
    return 10.0 ** -(len(field) - field.index(".") - 1)


def _sampling(
    name: str,
    time: np.ndarray,
    data: np.ndarray,
    first_field: str,
    linenos: np.ndarray,
    *,
    rate_hz: float | None,
    allow_gaps: bool,
) -> tuple[np.ndarray, np.ndarray, float, list[str]]:
    """Check that time increases regularly (module docstring); return (time, data, dt [s],
    notes), repaired by the documented rule when `allow_gaps`."""
    n = time.shape[0]
    notes: list[str] = []
    if n < 2:
        if rate_hz is None:
            raise InputError(
                f"{name}: only 1 data row, the sampling interval is unknown; "
                "give a longer log (or sample_rate_hz in the sidecar / --rate)"
            )
        return time, data, 1.0 / rate_hz, notes
    step = np.diff(time)
    back = np.nonzero(step < 0.0)[0]
    if back.size:
        k = int(back[0]) + 1  # index of the offending sample
        raise InputError(
            f"{name}: row {k + 1} (line {linenos[k]}): time does not increase ({time[k]:.10g} "
            f"after {time[k - 1]:.10g}); sort the log or cut it there"
        )
    pos = step[step > 0.0]
    if pos.size == 0:
        raise InputError(f"{name}: every row has the same time; the time column is broken")
    med = float(np.median(pos))
    # the nominal step: the mean of the steps near the median (gaps and repeats left out;
    # the mean, not the median, since times printed coarsely alternate between two steps)
    dt_nom = float(np.mean(pos[(pos > 0.5 * med) & (pos < 1.5 * med)]))
    resolution = _time_resolution(first_field)
    if rate_hz is not None:
        dt_decl = 1.0 / rate_hz
        for factor, unit in ((1e3, "milliseconds"), (1e6, "microseconds")):
            if abs(dt_nom / factor - dt_decl) <= _DT_RTOL * dt_decl:
                time, step, dt_nom, resolution = (
                    time / factor, step / factor, dt_nom / factor, resolution / factor
                )  # fmt: skip
                notes.append(
                    f"{name}: note: the time column steps by {dt_nom * factor:.6g} where "
                    f"sample_rate_hz {rate_hz:g} gives {dt_decl:.6g} s: read as {unit}"
                )
                break
        if abs(dt_nom - dt_decl) > _DT_RTOL * dt_decl:
            raise InputError(
                f"{name}: sample_rate_hz {rate_hz:g} disagrees with the time column "
                f"({1.0 / dt_nom:.6g} Hz); correct sample_rate_hz in the sidecar or --rate"
            )
    elif dt_nom > _MAX_DT_UNDECLARED:
        raise InputError(
            f"{name}: the time column steps by {dt_nom:.6g} ({1.0 / dt_nom:.3g} Hz if in "
            "seconds), far below any IMU rate; if the clock counts milliseconds (or another "
            "unit), declare the rate with --rate HZ (sidecar sample_rate_hz)"
        )
    dt_mean = float(time[-1] - time[0]) / (n - 1)
    dt_ref = dt_nom if rate_hz is None else 1.0 / rate_hz
    # Times printed with resolution r differ from the true ones by < r/2 each, so a step can
    # be off by up to (not including) r; never accept half a step, which is a real gap.
    tol = max(_DT_RTOL * dt_ref, min(0.99 * resolution, 0.5 * dt_ref))
    dup = step == 0.0
    gap = step > 1.5 * dt_ref
    jit = ~dup & ~gap & (np.abs(step - dt_ref) > tol)
    if not (dup.any() or gap.any() or jit.any()):
        return time, data, (dt_mean if rate_hz is None else 1.0 / rate_hz), notes
    first = int(np.nonzero(dup | gap | jit)[0][0]) + 1
    parts = []
    if gap.any():
        k = int(np.argmax(np.where(gap, step, 0.0)))
        missing = int(np.sum(np.round(step[gap] / dt_ref) - 1))
        parts.append(
            f"{int(gap.sum())} gap{'s' if gap.sum() > 1 else ''} ({missing} missing samples, "
            f"the longest {step[k]:.6g} s after row {k + 1})"
        )
    if dup.any():
        k = int(np.nonzero(dup)[0][0]) + 1
        same = bool(np.all(data[1:][dup] == data[:-1][dup]))
        what = "duplicated rows" if same else "rows repeating the previous time"
        parts.append(f"{int(dup.sum())} {what} (first row {k + 1})")
    if jit.any():
        worst = float(np.max(np.abs(step[jit] - dt_ref)) / dt_ref)
        parts.append(f"time jitter up to {100 * worst:.3g} % of the step in {int(jit.sum())} steps")
    problem = "; ".join(parts)
    if not allow_gaps:
        raise InputError(
            f"{name}: row {first + 1} (line {linenos[first]}): irregular sampling (step "
            f"{dt_ref:.6g} s): {problem}; cut the log, or pass --allow-gaps to repair it "
            "(duplicates dropped, gaps interpolated, jitter taken as nominal)"
        )
    keep = np.concatenate([[True], ~dup])
    time, data = time[keep], data[keep]
    step = np.diff(time)
    fill = np.maximum(np.round(step / dt_ref).astype(np.int64), 1)  # nominal steps per step
    pos_new = np.concatenate([[0], np.cumsum(fill)])  # nominal index of each kept row
    grid = np.arange(pos_new[-1] + 1)
    filled = np.empty((grid.shape[0], data.shape[1]))
    filled[pos_new] = data
    m = max(1, int(round(1.0 / dt_ref)))  # the means of 1 s either side: a sample's noise
    for i in np.nonzero(fill > 1)[0]:  # would read as motion against the means'
        before = data[max(0, i - m + 1) : i + 1].mean(axis=0)
        after = data[i + 1 : i + 1 + m].mean(axis=0)
        u = np.arange(1, fill[i])[:, None] / fill[i]
        filled[pos_new[i] + 1 : pos_new[i + 1]] = before + u * (after - before)
    data = filled
    time = time[0] + dt_ref * grid
    notes.append(f"{name}: note: repaired by --allow-gaps: {problem}")
    return time, data, dt_ref, notes


def _read_sidecar(path: Path) -> dict:
    """The sidecar of a log as a dict ({} when there is none), or InputError."""
    sp = sidecar_path(path)
    if not sp.exists():
        return {}
    obj = read_json(sp, "fix it or delete it and pass the values as flags", noun="sidecar")
    if not isinstance(obj, dict):
        raise InputError(
            f'{sp.name}: sidecar must be a JSON object {{"latitude_deg": ..., ...}}, '
            f"not a {type(obj).__name__}; fix it or delete it and pass the values as flags"
        )
    return obj


# the command-line flag of each sidecar key (for messages about a value given as a flag)
_FLAGS = {
    "latitude_deg": "--lat",
    "longitude_deg": "--lon",
    "altitude_m": "--alt",
    "roll_deg": "--roll",
    "pitch_deg": "--pitch",
    "heading_deg": "--heading",
    "sample_rate_hz": "--rate",
    "body_frame": "--body-frame",
}


def _number(where: str, key: str, value, lo=-math.inf, hi=math.inf) -> float | None:
    if value is None:
        return None
    name = f"{_FLAGS.get(key, key)} {value!r}" if where == "command line" else f"{key} = {value!r}"
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InputError(f"{where}: {key} must be a number, got {value!r}; fix it")
    x = float(value)
    if key == "latitude_deg" and math.isfinite(x) and abs(x) > MAX_LATITUDE_DEG and abs(x) <= 90:
        raise InputError(
            f"{where}: {name}: the ENU navigation frame is singular at the poles (heading "
            f"undefined); binscal works within +-{MAX_LATITUDE_DEG:g} deg latitude"
        )
    if not math.isfinite(x) or not lo <= x <= hi:
        raise InputError(f"{where}: {name} is out of range [{lo:g}, {hi:g}]; fix it")
    return x


ALTITUDE_RANGE_M = (-1.0e4, 1.0e5)
PITCH_RANGE_DEG = (-90.0, 90.0)  # beyond: not an angle of the same attitude
_RANGES = {
    "latitude_deg": (-MAX_LATITUDE_DEG, MAX_LATITUDE_DEG),
    "longitude_deg": (-360.0, 360.0),
    "altitude_m": ALTITUDE_RANGE_M,
    "roll_deg": (-180.0, 180.0),
    "pitch_deg": PITCH_RANGE_DEG,
    "heading_deg": (-360.0, 360.0),
    "sample_rate_hz": (1e-6, 1e7),
}


_OVERRIDES = SIDECAR_KEYS + FORMAT_KEYS + ("allow_gaps",)  # allow_gaps is a flag only


def parse_columns(text: str, where: str = "--columns") -> dict:
    """`time=t,gyro_x=wx,...` -> {"time": "t", "gyro_x": "wx", ...} (contract name -> the
    file's column name), or InputError."""
    out = {}
    for item in text.split(","):
        if not item.strip():
            continue
        key, sep, value = item.partition("=")
        if not sep or not key.strip() or not value.strip():
            raise InputError(
                f"{where}: {item.strip()!r} is not CONTRACT=FILE; write e.g. "
                "--columns time=t,gyro_x=wx,gyro_y=wy"
            )
        out[key.strip().lower()] = value.strip()
    return out


def _check_columns(where: str, value) -> dict:
    if isinstance(value, str):
        value = parse_columns(value, where)
    if not isinstance(value, dict) or not all(
        isinstance(k, str) and isinstance(v, str) and v.strip() for k, v in value.items()
    ):
        raise InputError(
            f'{where}: columns must map contract names to the file\'s, e.g. {{"time": "t", '
            f'"gyro_x": "wx"}}, got {value!r}; fix it'
        )
    value = {k.strip().lower(): v for k, v in value.items()}
    known = set(INCREMENT_COLUMNS) | set(RATE_COLUMNS)
    bad = [k for k in value if k not in known]
    if bad:
        raise InputError(
            f"{where}: columns: {bad[0]!r} is not a contract column; use time, theta_x.., "
            "dv_x.. (increments) or gyro_x.., accel_x.. (rates)"
        )
    if any(k in INCREMENT_COLUMNS[1:] for k in value) and any(k in RATE_COLUMNS[1:] for k in value):
        raise InputError(
            f"{where}: columns mixes increment (theta_*, dv_*) and rate (gyro_*, accel_*) "
            "names; a log holds one kind"
        )
    return value


def _settings(path: Path, overrides: dict | None) -> dict:
    """Sidecar values, overridden by the non-None flags, validated."""
    side = _read_sidecar(path)
    where_side = sidecar_path(path).name
    out, where = {}, {}
    for key in SIDECAR_KEYS + FORMAT_KEYS:
        if side.get(key) is not None:
            out[key], where[key] = side[key], where_side
    for key, value in (overrides or {}).items():
        if value is not None:
            if key not in _OVERRIDES:
                raise ValueError(f"unknown override {key!r}")  # a programming error
            out[key], where[key] = value, "command line"
    for key, (lo, hi) in _RANGES.items():
        if key in out:
            out[key] = _number(where[key], key, out[key], lo, hi)
    frame = out.get("body_frame", "RFU")
    if not isinstance(frame, str) or frame.strip().upper() not in BODY_FRAMES:
        w = where.get("body_frame", where_side)
        flag = " (--body-frame)" if w == "command line" else ""
        raise InputError(
            f"{w}: unknown body_frame {frame!r}{flag}; use one of {', '.join(BODY_FRAMES)}"
        )
    out["body_frame"] = frame.strip().upper()
    for key in ("gyro_unit", "accel_unit"):
        if key in out:
            v = out[key]
            if not isinstance(v, str):
                raise InputError(f"{where[key]}: {key} must be a string, got {v!r}; fix it")
            out[key] = v.strip().lower().replace("²", "2")
    if "columns" in out:
        out["columns"] = _check_columns(where["columns"], out["columns"])
    out["_where"] = where
    return out


def _unit_factors(name: str, kind: str, settings: dict) -> tuple[float, float]:
    """SI factors of the gyro and accelerometer columns from gyro_unit, accel_unit."""
    where = settings["_where"]
    factors = []
    for key, table, flag in (
        ("gyro_unit", GYRO_UNITS, "--gyro-unit"),
        ("accel_unit", ACCEL_UNITS, "--accel-unit"),
    ):
        unit = settings.get(key)
        if unit is None:
            factors.append(1.0)
            continue
        if unit not in table[kind]:
            other = "rates" if kind == "increments" else "increments"
            hint = (
                f" ({unit} is a unit of {other}; the file holds {kind})"
                if unit in table[other]
                else ""
            )
            raise InputError(
                f"{where[key]}: {key} {unit!r} is not a unit of {kind}{hint}; use one of "
                f"{', '.join(table[kind])} ({flag} or sidecar {key}) for {name}"
            )
        factors.append(table[kind][unit])
    return factors[0], factors[1]


def _check_units(
    name: str,
    kind: str,
    dtheta: np.ndarray,
    dv: np.ndarray,
    dt: float,
    settings: dict,
    static: bool = True,
) -> tuple[list[str], object]:
    """Refuse magnitudes no IMU gives and units the log's own evidence shows to be wrong
    (the latter only with `static`); returns the notes and the motion detector's verdict
    (see `_check_static_units`)."""
    rate = np.linalg.norm(dtheta, axis=1) / dt
    force = np.linalg.norm(dv, axis=1) / dt
    gyro, accel = ("gyro_*", "accel_*") if kind == "rates" else ("theta_*", "dv_*")
    med_rate = float(np.median(rate))
    if med_rate > _MAX_MEDIAN_RATE:
        hint = "rad/s" if kind == "rates" else "rad per sample"
        unit = "deg/s" if kind == "rates" else "deg"
        raise InputError(
            f"{name}: columns {gyro}: median body rate {med_rate:.3g} rad/s "
            f"({np.degrees(med_rate):.3g} deg/s) is impossible; the values look like degrees, "
            f"convert them to {hint} or declare --gyro-unit {unit} (sidecar gyro_unit)"
        )
    worst = int(np.argmax(rate))
    if rate[worst] * dt > _MAX_STEP_ANGLE:
        raise InputError(
            f"{name}: row {worst + 1}, columns {gyro}: {rate[worst] * dt:.3g} rad in one sample "
            "is beyond any gyro; check the units (rad, rad/s; --gyro-unit) or the sampling rate"
        )
    med_force = float(np.median(force))
    if med_force < _MIN_MEDIAN_FORCE:
        raise InputError(
            f"{name}: columns {accel}: median specific force {med_force:.3g} m/s^2 at the "
            f"log's {dt:.6g} s sample interval, where an IMU on Earth senses about 9.8 "
            "(gravity): the time column is probably not in seconds (milliseconds?) or the "
            "accelerations are in other units; convert time to seconds, or give the true "
            "sample_rate_hz (--rate)"
        )
    if med_force > _MAX_MEDIAN_FORCE:
        if kind == "rates":
            if (
                0.8 * units.G0 * 1e3 < med_force < 1.2 * units.G0 * 1e3
                and "accel_unit" not in settings
            ):
                fix = "the values look like mg: declare --accel-unit mg (sidecar accel_unit)"
            else:
                fix = "convert them to m/s^2 or declare --accel-unit (sidecar accel_unit)"
        else:
            fix = "if they are accelerations [m/s^2] use the header accel_x,accel_y,accel_z"
        raise InputError(
            f"{name}: columns {accel}: median specific force {med_force:.3g} m/s^2 "
            f"({med_force / 9.80665:.3g} g) is impossible; {fix}"
        )
    if kind == "rates" and "accel_unit" not in settings and 0.8 < med_force < 1.2:
        raise InputError(
            f"{name}: median specific force {med_force:.3g} m/s^2 where anything on the "
            "ground senses gravity, ~9.8: the accel columns look like g; declare "
            "--accel-unit g (sidecar accel_unit)"
        )
    if not static:
        return [], None
    return _check_static_units(name, kind, dtheta, dv, dt, settings)


def check_log_values(name: str, kind: str, dtheta, dv, dt: float) -> None:
    """Raise the reader's `InputError` for increments (RFU, [rad], [m/s]) it would refuse:
    not finite, or magnitudes in other units than the contract's (see `_check_units`). For
    writers (`binscal simulate`) that must not write what binscal cannot read back."""
    dtheta, dv = np.asarray(dtheta), np.asarray(dv)
    if not (np.all(np.isfinite(dtheta)) and np.all(np.isfinite(dv))):
        raise InputError(f"{name}: the increments are not all finite numbers")
    _check_units(name, kind, dtheta, dv, dt, {})


def _evidence_applies(settings: dict, n: int) -> bool:
    """Whether the unit check by the log's own evidence runs: no declared gyro unit (taken
    as it is) and at least two samples."""
    return "gyro_unit" not in settings and n >= 2


def _check_static_units(name, kind, dtheta, dv, dt, settings) -> tuple[list[str], object]:
    """Units by the log's own evidence (`calib.stationarity`), on a record the motion
    detector calls at rest (never on a moving one): refuse a gyro unit error that the
    sensor's class and the Earth rate's direction show (a navigation-grade bench in deg/s
    read as rad/s: a bias of 57x the Earth rate, beyond its class, while read as deg/s its
    mean is the Earth rate), and note a mean rate far above the Earth rate that the class
    allows as a bias (a MEMS gyro) with the declaration that silences the note. A declared
    gyro unit is taken as it is. Returns the notes and the detector's `Motion` of the whole
    record (None where it was not run), which the log keeps so that no command runs it
    again."""
    if not _evidence_applies(settings, dtheta.shape[0]):
        return [], None
    from ..calib import stationarity

    motion = stationarity.detect_motion(dtheta, dv, dt)
    if not motion.stationary:
        return [], motion
    lat = settings.get("latitude_deg")
    ev = stationarity.gyro_unit_evidence(
        dtheta, dv, dt, None if lat is None else math.radians(lat),
        angle_factor=units.DEG, densities=motion.sample_noise,
    )  # fmt: skip
    unit, si = ("deg/s", "rad/s") if kind == "rates" else ("deg", "rad")
    dens = ev.accel_density / units.UG
    if ev.verdict == "degrees":
        raise InputError(
            f"{name}: static record with a mean gyro rate of {ev.ratio:.3g}x the Earth rate "
            f"({np.degrees(ev.ratio * _EARTH_RATE) * 3600:.3g} deg/h), a bias beyond a "
            f"{ev.grade}-grade IMU (accelerometer noise {dens:.3g} ug/sqrt(Hz)), while read "
            f"as {unit} it is the Earth rate: the gyro columns look like {unit}, not {si}; "
            f"declare --gyro-unit {unit} (sidecar gyro_unit), or --gyro-unit {si} if that "
            "really is the gyro's bias"
        )
    if ev.verdict == "large bias":
        bias = np.degrees(ev.bias_rad)
        return [
            f"{name}: note: mean gyro rate {ev.ratio:.3g}x the Earth rate, taken as a gyro "
            f"bias of ~{bias:.3g} deg/s ({ev.grade}-grade accelerometer noise {dens:.3g} "
            f"ug/sqrt(Hz)); declare --gyro-unit {si} (sidecar gyro_unit) to silence this "
            f"note, or --gyro-unit {unit} if the columns are {unit}"
        ], motion
    return [], motion


# The reader's notes go to stderr at once, or, inside `deferred_notes()` (what `binscal` runs
# a command in), once the command has finished: a refusal is then the only line on stderr,
# as the contract asks, even after a note ("read as milliseconds") of the same log.
_DEFERRED: list[list[str]] = []


def _note(text: str) -> None:
    if _DEFERRED:
        _DEFERRED[-1].append(text)
    else:
        print(text, file=sys.stderr)


@contextlib.contextmanager
def deferred_notes():
    """Collect the notes `read_imu_log` prints; yields the list they go to."""
    notes: list[str] = []
    _DEFERRED.append(notes)
    try:
        yield notes
    finally:
        _DEFERRED.pop()


def declared_dt(path, overrides: dict | None = None) -> float | None:
    """The sampling interval [s] that a log's sidecar or `overrides` declare (1 /
    sample_rate_hz), read without the log itself: the `dt` that `read_imu_log` returns for
    that log whenever it reads it. None where no rate is declared, or the sidecar or the
    overrides are invalid (`read_imu_log` then says why). For work a caller can start before
    the log is read (`tuning.sweep.compile_early`)."""
    try:
        rate = _settings(Path(path), overrides).get("sample_rate_hz")
    except (InputError, OSError, ValueError):
        return None
    return None if rate is None else 1.0 / rate


def read_imu_log(
    path, overrides: dict | None = None, *, quiet: bool = False, evidence: bool = True
) -> ImuLog:
    """Read an IMU log (CSV or CSV.gz, increments or rates) and its sidecar.

    **Arguments:**
    - path: the log file
    - overrides: sidecar keys (`latitude_deg`, ..., `sample_rate_hz`, `body_frame`,
      `gyro_unit`, `accel_unit`, `columns`) given on the command line, and `allow_gaps`;
      None values are ignored, the others replace the sidecar's
    - quiet: do not print the notes (they are in `ImuLog.notes` either way)
    - evidence: run the unit check by the log's own evidence (the motion detector on the
      whole record, `_check_static_units`) now; False leaves it to `confirm_units`, which a
      caller runs before it uses or writes anything (`binscal navigate` runs it while the
      navigation computes)

    **Returns:** an `ImuLog` in SI and RFU axes; rates are converted to increments
    (rate * dt, see the module docstring for the error of that).

    **Raises:** `InputError` with one line naming the file, row or column, and the fix.
    """
    path = Path(path)
    name = path.name
    settings = _settings(path, overrides)
    kind, data, first_time, linenos, unused = _parse_table(
        name, _read_text(path), settings.get("columns")
    )
    k_gyro, k_accel = _unit_factors(name, kind, settings)
    notes = []
    if unused:
        notes.append(
            f"{name}: note: columns {','.join(unused)} ignored (not in the columns mapping)"
        )
    time, values, dt, more = _sampling(
        name, data[:, 0].copy(), data[:, 1:], first_time, linenos,
        rate_hz=settings.get("sample_rate_hz"), allow_gaps=bool(settings.get("allow_gaps")),
    )  # fmt: skip
    notes += more
    frame = settings["body_frame"]
    m = body_to_rfu(frame)
    a, b = values[:, 0:3] @ m.T, values[:, 3:6] @ m.T
    if k_gyro != 1.0:
        a = a * k_gyro
    if k_accel != 1.0:
        b = b * k_accel
    if kind == "rates":
        a, b = a * dt, b * dt
    pending = not evidence and _evidence_applies(settings, a.shape[0])
    unit_notes, motion = _check_units(name, kind, a, b, dt, settings, static=not pending)
    notes += unit_notes
    if not quiet:
        for note in notes:
            _note(note)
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
        notes=tuple(notes),
        motion=motion,
        units_pending=pending,
    )


def confirm_units(log: ImuLog, *, quiet: bool = False) -> ImuLog:
    """The unit check by the log's own evidence that `read_imu_log(..., evidence=False)`
    left to run: the same refusal (`InputError`) or note as the reader's, and the log with
    its `motion` verdict. A log whose check has run is returned as it is."""
    if not log.units_pending:
        return log
    settings = {} if log.lat_deg is None else {"latitude_deg": log.lat_deg}
    notes, motion = _check_static_units(
        log.path.name, log.kind, log.dtheta, log.dv, log.dt, settings
    )
    if not quiet:
        for note in notes:
            _note(note)
    return replace(log, notes=log.notes + tuple(notes), motion=motion, units_pending=False)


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


def write_files_atomic(files) -> None:
    """Write several files as one step: every temporary file first (beside its target),
    then the renames, so that a failure while writing (disk full, a folder gone) leaves none
    of them changed. `files`: iterable of (path, bytes)."""
    staged = []
    try:
        for path, data in files:
            path = Path(path)
            fd, tmp = tempfile.mkstemp(
                dir=path.parent or Path("."), prefix=f".{path.name}.", suffix=".tmp"
            )
            staged.append((tmp, path))
            with os.fdopen(fd, "wb") as f:
                f.write(data)
            os.chmod(tmp, 0o666 & ~_UMASK)
    except BaseException:
        for tmp, _ in staged:
            try:
                os.unlink(tmp)
            except FileNotFoundError:
                pass
        raise
    for tmp, path in staged:
        os.replace(tmp, path)


_ROWS_PER_CHUNK = 4096


def _fixed_point_rows(table: np.ndarray, decimals: list[int]) -> bytes | None:
    """CSV rows of `table` with column j printed as "%.{decimals[j]}f", vectorised in NumPy
    where `np.savetxt` formats each number through Python (the two timed:
    benchmarks/bench_csv.py, benchmarks/RESULTS.md). Rows are formatted 4096 at a time, so
    that the temporaries stay in cache.

    Digits come from integer arithmetic on floor(|x|) and round((|x| - floor|x|) 10^d): the
    fraction is exact and its scaling errs by < 1e-3 of the last digit, so the text equals
    printf's except, at an exact-looking tie, by one unit in the last place. None (use
    savetxt) for non-finite values or |x| >= 1e15.
    """
    n = table.shape[0]
    a = np.abs(table)
    if n == 0 or not np.all(np.isfinite(table)) or a.max() >= 1e15:
        return None
    if n > _ROWS_PER_CHUNK:  # small temporaries stay in cache
        parts = [
            _fixed_point_rows(table[i : i + _ROWS_PER_CHUNK], decimals)
            for i in range(0, n, _ROWS_PER_CHUNK)
        ]
        return b"".join(parts)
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


def _csv_bytes(path: Path, header: tuple[str, ...], table: np.ndarray, fmts) -> bytes:
    """The CSV bytes of `table` (n, k) under `header`, column j in format fmts[j] (gzip
    for a .gz path)."""
    if not np.all(np.isfinite(table)):  # never write NaN or inf (no reader takes them back)
        i, j = np.argwhere(~np.isfinite(table))[0]
        raise ValueError(
            f"{path.name}: row {i + 1}, column {header[j]} is {table[i, j]}; not written"
        )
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
TIME_FMT = "%.9f"  # ns: exact for any rate up to 1 GHz and any clock up to 1e7 s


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

    Both files are written together and atomically (`write_files_atomic`).
    """
    write_files_atomic(imu_log_files(path, time, dtheta_rfu, dv_rfu, meta, body_frame=body_frame,
                                     kind=kind))  # fmt: skip


def imu_log_files(
    path, time, dtheta_rfu, dv_rfu, meta: dict, *, body_frame: str = "RFU", kind="increments"
) -> list[tuple[Path, bytes]]:
    """The (path, bytes) of a log and its sidecar as `write_imu_log` writes them (same
    arguments), for writers that write them with other files in one `write_files_atomic`."""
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
    data = _csv_bytes(path, header, np.column_stack([time, a, b]), [TIME_FMT] + [_VALUE_FMT] * 6)
    side = (json.dumps(meta, indent=1, allow_nan=False) + "\n").encode()
    return [(path, data), (sidecar_path(path), side)]


def navigation_table(time, states, euler_rad=None) -> np.ndarray:
    """(n, 10) array in the navigation-output column order from `NavState`s with a leading
    axis (degrees, metres, m/s; heading in [0, 360)). `euler_rad`: the (n, 3) Euler angles
    of `states.q_nb` if the caller has them (computed here otherwise)."""
    llh = np.asarray(states.llh)
    v = np.asarray(states.v_n)
    if euler_rad is None:
        import jax

        from ..nav.rotations import euler_from_quat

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
    - states: `binscal_jax.nav.sins.NavState` with leading axis n
    - euler_rad: optional (n, 3) roll, pitch, heading of the states [rad] (see
      `navigation_table`)
    """
    write_bytes_atomic(path, navigation_bytes(path, time, states, euler_rad))


def navigation_bytes(path, time, states, euler_rad=None) -> bytes:
    """The bytes `write_navigation` writes to `path` (gzip-compressed for .gz)."""
    path = Path(path)
    _check_writable(path)
    table = navigation_table(time, states, euler_rad)
    # lat/lon to 1e-13 deg (0.01 um), height to 1 nm, the rest to 1e-12 in its unit; all
    # fixed-point, so that the vectorised writer applies
    fmts = [TIME_FMT, "%.13f", "%.13f", "%.9f"] + ["%.12f"] * 6
    return _csv_bytes(path, NAVIGATION_COLUMNS, table, fmts)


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
    if len(lines) < 2:
        raise InputError(f"{name}: header only, no data rows; give a navigation file with data")
    try:
        data = np.loadtxt(lines[1:], delimiter=",", dtype=np.float64, ndmin=2, comments=None)
    except ValueError:
        _diagnose_rows(name, lines[1:], cols)
        raise  # pragma: no cover
    if data.shape[1] != len(cols):
        _diagnose_rows(name, lines[1:], cols)
    if not np.all(np.isfinite(data)):
        i, j = np.argwhere(~np.isfinite(data))[0]
        raise InputError(f"{name}: row {i + 1}, column {cols[j]}: not a finite number")
    data = data[:, [cols.index(c) for c in NAVIGATION_COLUMNS]]
    step = np.diff(data[:, 0])
    if step.size and not np.all(step > 0):
        k = int(np.argmin(step > 0)) + 1
        raise InputError(
            f"{name}: row {k + 1}: time does not increase ({data[k, 0]:.10g} after "
            f"{data[k - 1, 0]:.10g}); sort the file or cut it there"
        )
    return data

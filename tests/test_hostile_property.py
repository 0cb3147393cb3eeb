"""Property test: random malformed logs, sidecars and flags thrown at `calibrate`
and `navigate` (in-process, `cli.main`). Whatever comes in, either

- a refusal: exit code 2, exactly one line on stderr, no traceback, no input changed and
  nothing written; or
- an answer: exit 0, strict JSON / a navigation file of finite numbers, only the declared
  outputs written, no input changed.

The example counts are modest (the suite must stay fast); every example is a fresh folder.
"""

import contextlib
import gzip
import hashlib
import io as _pyio
import json
import math
import os
import tempfile
from pathlib import Path

import jax
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from binscal_jax import io
from binscal_jax.cli import main as cli
from binscal_jax.nav import imu
from binscal_jax.sim import simulate

RATE = 20.0
# HOSTILE_EXAMPLES=500 HOSTILE_LOG=/tmp/h.log for a local hunt (the log lists every run)
EXAMPLES = int(os.environ.get("HOSTILE_EXAMPLES", 30))
N = 800  # 40 s


@pytest.fixture(scope="module")
def base():
    b = simulate.bench(55.75, 37.6, 150.0)
    errs = imu.errors(gyro_bias_deg_h=[1.0, -2.0, 3.0], arw_deg_sqrt_h=0.01)
    _, dth, dv = simulate.bench_record(b, N / RATE, RATE, errs, jax.random.key(3))
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "log.csv"
        side = dict(latitude_deg=55.75, longitude_deg=37.6, altitude_m=150.0, roll_deg=0.0,
                    pitch_deg=0.0, heading_deg=0.0)  # fmt: skip
        io.write_imu_log(p, np.arange(1, N + 1) / RATE, np.asarray(dth), np.asarray(dv), side)
        text = p.read_text()
        sidecar = json.loads((Path(d) / "log.json").read_text())
    # a short float format keeps the mutations readable; 10 digits suffice here
    lines = text.splitlines()
    return lines, sidecar


# --------------------------------------------------------------------------------------------
# mutations

LOG_MUTATIONS = [
    "none", "drop_column", "rename_column", "trailing_comma", "duplicate_column",
    "extra_column", "bad_field", "short_row", "truncated_last", "repeat_time", "swap_rows",
    "blank_line", "time_ms", "deg_not_rad", "utf16", "gzip_truncated", "garbage", "empty",
    "header_only", "one_row", "semicolons", "crlf_bom", "gzip",
]  # fmt: skip
BAD_FIELDS = ["nan", "inf", "-inf", "abc", "", "1e309", "0x10", "1,5", " "]


def mutate_log(lines, how, rnd) -> bytes:
    header, rows = lines[0], list(lines[1:])
    k = rnd.randrange(len(rows))
    if how == "drop_column":
        cols = header.split(",")
        j = rnd.randrange(len(cols))
        header = ",".join(c for i, c in enumerate(cols) if i != j)
        rows = [",".join(f for i, f in enumerate(r.split(",")) if i != j) for r in rows]
    elif how == "rename_column":
        cols = header.split(",")
        cols[rnd.randrange(len(cols))] = rnd.choice(["wx", "Time", "theta x", "gyro_x"])
        header = ",".join(cols)
    elif how == "trailing_comma":
        header, rows = header + ",", [r + "," for r in rows]
    elif how == "duplicate_column":
        header = header + ",theta_x"
        rows = [r + "," + r.split(",")[1] for r in rows]
    elif how == "extra_column":
        header, rows = header + ",temp_c", [r + ",25.0" for r in rows]
    elif how == "bad_field":
        f = rows[k].split(",")
        f[rnd.randrange(len(f))] = rnd.choice(BAD_FIELDS)
        rows[k] = ",".join(f)
    elif how == "short_row":
        rows[k] = ",".join(rows[k].split(",")[:-2])
    elif how == "truncated_last":
        rows[-1] = rows[-1][: len(rows[-1]) // 2]
    elif how == "repeat_time" and k > 0:
        f = rows[k].split(",")
        f[0] = rows[k - 1].split(",")[0]
        rows[k] = ",".join(f)
    elif how == "swap_rows" and k > 0:
        rows[k - 1], rows[k] = rows[k], rows[k - 1]
    elif how == "blank_line":
        rows.insert(k, "")
    elif how == "time_ms":
        rows = [",".join([f"{float(r.split(',')[0]) * 1000:.3f}", *r.split(",")[1:]]) for r in rows]
    elif how == "deg_not_rad":
        rows = [",".join([r.split(",")[0], *(f"{float(x) * 57.3:.12e}" for x in r.split(",")[1:4]),
                          *r.split(",")[4:]]) for r in rows]  # fmt: skip
    text = "\n".join([header, *rows]) + "\n"
    if how == "utf16":
        return text.encode("utf-16")
    if how == "gzip_truncated":
        return gzip.compress(text.encode())[:500]
    if how == "gzip":
        return gzip.compress(text.encode())
    if how == "garbage":
        return bytes(rnd.randrange(256) for _ in range(300))
    if how == "empty":
        return b""
    if how == "header_only":
        return (header + "\n").encode()
    if how == "one_row":
        return (header + "\n" + rows[0] + "\n").encode()
    if how == "semicolons":
        return text.replace(",", ";").encode()
    if how == "crlf_bom":
        return b"\xef\xbb\xbf" + text.replace("\n", "\r\n").encode()
    return text.encode()


SIDECAR_MUTATIONS = [
    ("none", None), ("absent", None), ("invalid", None), ("list", None),
    ("latitude_deg", 90), ("latitude_deg", -91), ("latitude_deg", "55"), ("latitude_deg", None),
    ("sample_rate_hz", 0), ("sample_rate_hz", 21.0), ("sample_rate_hz", 1e9),
    ("body_frame", "XYZ"), ("body_frame", "frd"), ("body_frame", 3),
    ("heading_deg", 1e9), ("heading_deg", None), ("altitude_m", math.inf),
]  # fmt: skip


def write_sidecar(path: Path, sidecar: dict, how) -> None:
    key, value = how
    if key == "absent":
        return
    if key == "invalid":
        path.write_text('{"latitude_deg": 55.75,')
        return
    if key == "list":
        path.write_text("[1, 2]")
        return
    s = dict(sidecar)
    if key != "none":
        if value is None:
            s.pop(key, None)
        else:
            s[key] = value
    path.write_text(json.dumps(s))  # inf is written as Infinity: the reader must refuse it


def snapshot(d: Path) -> dict:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(d.iterdir())
            if p.is_file()}  # fmt: skip


def run_main(argv, cwd: Path):
    out, err = _pyio.StringIO(), _pyio.StringIO()
    old = Path.cwd()
    os.chdir(cwd)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                rc = cli.main([str(a) for a in argv])
            except SystemExit as e:  # argparse
                rc = e.code
    finally:
        os.chdir(old)
    return rc, out.getvalue(), err.getvalue()


def check_guarantees(argv, d: Path, outputs: list[str], inputs: list[str]):
    """Run argv in d. `inputs`: the files the command reads (the log, its sidecar, a
    passport, a truth), whose bytes must never change, whatever the outcome: an output that
    names one of them must be refused."""
    before = snapshot(d)
    rc, out, err = run_main(argv, d)
    after = snapshot(d)
    assert "Traceback" not in err, (argv, err)
    for name in inputs:  # no input changed, outputs included
        assert after.get(name) == before.get(name), (argv, name, err)
    if any(Path(o).name in inputs and Path(o).parent == Path(".") for o in outputs):
        assert rc != 0, (argv, "an output that names an input was not refused")
    for name, digest in before.items():  # nothing else changed but the declared outputs
        if name not in outputs:
            assert after.get(name) == digest, (argv, name, err)
    if rc != 0:
        assert rc == 2, (argv, rc, err)
        assert len(err.strip().splitlines()) == 1, (argv, err)
        assert after == before, (argv, "written on a refusal", err)
    else:
        assert set(after) - set(before) <= set(outputs), (argv, set(after) - set(before))
    if os.environ.get("HOSTILE_LOG"):
        with open(os.environ["HOSTILE_LOG"], "a") as f:
            print(argv[0][:3].upper(), rc, argv, err.strip()[:300], file=f)
    return rc, out


def strict_json(text: str):
    def bad(c):
        raise AssertionError(f"non-JSON constant {c}")

    return json.loads(text, parse_constant=bad)


FLAG_VALUES = ["nan", "inf", "-inf", "-1", "0", "1e-9", "1e9", "1e308", "abc"]


def _flags(draw, choices: dict) -> list[str]:
    argv = []
    for flag, values in choices.items():
        if draw(st.integers(0, 3)) == 1:  # a few flags at a time (none when shrunk)
            v = draw(st.sampled_from(values + FLAG_VALUES))
            argv += [flag, *([v] if not isinstance(v, tuple) else v)]
    return argv


CAL_FLAGS = {
    "--align-s": ["20", "10"],
    "--control-s": ["15"],
    "--settle-s": ["5", "14.99"],
    "--k1": ["0.5"],
    "--k3": ["1", "100"],
    "--start-s": ["0", "5"],
    "--lat": ["55.75", "90", "89.5"],
    "--heading": ["0", "1e9"],
    "--rate": ["20", "1000"],
    "--body-frame": ["FRD", "xyz"],
    "--method": ["traditional"],
    "--out": ["p.json", "log.csv", "log.json", ".", "nodir/p.json"],
    "--plot": ["f.png", "f.xyz", "log.csv", "f.pdf"],
}

NAV_FLAGS = {
    "--align-s": ["5", "0.001"],
    "--velocity": [("0", "0", "0"), ("1e308", "0", "0"), ("nan", "1", "2")],
    "--passport": ["p.json", "pp.json", "log.csv", "missing.json"],
    "--truth": ["truth.csv", "empty_truth.csv", "log.csv"],
    "--vertical": ["hold"],
    "--lat": ["55.75", "-90"],
    "--roll": ["1e9", "10"],
    "--rate": ["0", "20"],
}


def _prepare(d: Path, base, draw, rnd):
    """Write the (mutated) log and sidecar; returns the log's name and whether both are
    unharmed."""
    lines, sidecar = base
    how = draw(st.sampled_from(["none"] * 12 + LOG_MUTATIONS))  # about a third unharmed
    name = "log.csv.gz" if how.startswith("gzip") else "log.csv"
    (d / name).write_bytes(mutate_log(lines, how, rnd))
    side = draw(st.sampled_from([("none", None)] * 8 + SIDECAR_MUTATIONS))
    write_sidecar(d / "log.json", sidecar, side)
    return name, how in ("none", "gzip", "crlf_bom", "blank_line") and side[0] == "none"


# the true biases of `base` [deg/h] (RFU), no scale errors: the effective bias is the bias
TRUE_BIAS_DEG_H = np.array([1.0, -2.0, 3.0])
# flags after which the answer on an unharmed log is no longer the truth's (another site,
# axes or rate)
_CHANGES_THE_ANSWER = ("--lat", "--heading", "--rate", "--body-frame", "--start-s")


@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow,
          HealthCheck.function_scoped_fixture])  # fmt: skip
@given(data=st.data())
def test_calibrate_survives_hostile_input(base, data):
    import random

    rnd = random.Random(data.draw(st.integers(0, 2**32 - 1)))
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        name, unharmed = _prepare(d, base, data.draw, rnd)
        flags = _flags(data.draw, CAL_FLAGS)
        if "--align-s" not in flags:
            flags += ["--align-s", "20", "--control-s", "15", "--settle-s", "5"]
        argv = ["calibrate", name, *flags]
        outs = [v for f, v in zip(flags, flags[1:]) if f in ("--out", "--plot")]
        rc, out = check_guarantees(argv, d, outs, inputs=[name, "log.json"])
        if rc == 0:
            text = (d / outs[0]).read_text() if "--out" in flags else out
            p = strict_json(text)
            assert len(p["gyro_bias_deg_h"]) == 3
            assert all(math.isfinite(x) for x in p["gyro_bias_deg_h"] + p["gyro_bias_std_deg_h"])
            if unharmed and not any(f in flags for f in _CHANGES_THE_ANSWER):
                # an unharmed log: the truth within 5 sigma (a sane answer, not only a
                # finite one; 5 sigma: ~1e-6 per axis for an honest sigma)
                err = np.abs(np.array(p["gyro_bias_deg_h"]) - TRUE_BIAS_DEG_H)
                assert np.all(err < 5.0 * np.array(p["gyro_bias_std_deg_h"]) + 1e-3), (argv, p)


@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow,
          HealthCheck.function_scoped_fixture])  # fmt: skip
@given(data=st.data())
def test_navigate_survives_hostile_input(base, data):
    import random

    rnd = random.Random(data.draw(st.integers(0, 2**32 - 1)))
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        name, unharmed = _prepare(d, base, data.draw, rnd)
        pp = dict(gyro_bias_deg_h=[1, -2, 3], gyro_bias_std_deg_h=[0, 0, 0], body_frame="FRD",
                  method="control", gains=None, window_s=[0, 1], log="log.csv")  # fmt: skip
        (d / "p.json").write_text(json.dumps(pp))
        (d / "pp.json").write_text(json.dumps(pp) + "\n" + json.dumps(pp) + "\n")
        t = np.arange(N + 1) / RATE
        nav = np.zeros((N + 1, 10))
        nav[:, 0], nav[:, 1], nav[:, 2], nav[:, 3] = t, 55.75, 37.6, 150.0
        np.savetxt(d / "truth.csv", nav, delimiter=",", header=",".join(io.NAVIGATION_COLUMNS),
                   comments="")  # fmt: skip
        (d / "empty_truth.csv").write_text(",".join(io.NAVIGATION_COLUMNS) + "\n")
        out = data.draw(st.sampled_from(["n.csv", "n.csv.gz", "log.csv", "log.json", "truth.csv",
                                         ".", "nodir/n.csv"]))  # fmt: skip
        flags = _flags(data.draw, NAV_FLAGS)
        argv = ["navigate", name, "--out", out, *flags]
        # what the command reads: the log, its sidecar, and the files --passport/--truth name
        read = [v for f, v in zip(flags, flags[1:]) if f in ("--passport", "--truth")]
        inputs = [name, "log.json", *(v for v in read if (d / v).is_file())]
        rc, _ = check_guarantees(argv, d, [out], inputs=inputs)
        if rc == 0:
            table = io.read_navigation(d / out)  # binscal reads back what it wrote
            assert np.all(np.isfinite(table))
            if unharmed and not any(f in flags for f in ("--rate", "--align-s")):
                # an unharmed log: every sample navigated, from the log's first time
                assert table.shape[0] == N + 1 and table[0, 0] == pytest.approx(0.0), argv

"""IMU log reading and writing: the DESIGN.md contract, frames, rates, sidecar, bad input."""

import gzip
import json

import numpy as np
import pytest

from binscal_jax import io
from binscal_jax.errors import InputError
from binscal_jax.io import logs
from binscal_jax.nav import rotations

DT = 0.01
META = dict(latitude_deg=55.75, longitude_deg=37.62, altitude_m=150.0, roll_deg=1.0,
            pitch_deg=-2.0, heading_deg=30.0)  # fmt: skip


def _motion(n=200, t0=0.0, seed=0):
    """Some RFU increments (not physical, just distinct per axis and row) and times."""
    rng = np.random.default_rng(seed)
    time = t0 + DT * np.arange(1, n + 1)
    dtheta = 1e-3 * rng.standard_normal((n, 3)) + np.array([1e-4, 2e-4, 3e-4])[None, :]
    dv = 1e-2 * rng.standard_normal((n, 3)) + np.array([0.0, 0.0, 9.81 * DT])[None, :]
    return time, dtheta, dv


@pytest.mark.parametrize("frame", ["RFU", "FRD", "FLU"])
@pytest.mark.parametrize("suffix", [".csv", ".csv.gz"])
def test_written_increment_log_reads_back_exactly_in_rfu(tmp_path, frame, suffix):
    time, dtheta, dv = _motion()
    path = tmp_path / f"log{suffix}"
    io.write_imu_log(path, time, dtheta, dv, META, body_frame=frame)
    log = io.read_imu_log(path)
    # 17 significant digits round-trip float64 exactly; the frame rotation is a signed
    # permutation, exact too
    np.testing.assert_array_equal(log.dtheta, dtheta)
    np.testing.assert_array_equal(log.dv, dv)
    np.testing.assert_allclose(log.time, time, rtol=0, atol=5e-10)  # time printed to 1 ns
    assert log.body_frame == frame and log.kind == "increments"
    assert log.lat_deg == 55.75 and log.heading_deg == 30.0
    assert log.dt == pytest.approx(DT, rel=1e-12)
    if suffix == ".csv.gz":
        assert path.read_bytes()[:2] == b"\x1f\x8b"
    assert io.sidecar_path(path) == tmp_path / "log.json"


def test_frd_file_holds_the_frd_components_of_the_motion(tmp_path):
    # A level FRD accelerometer at rest reads -g on z (z down); RFU reads +g on z.
    time, dtheta, dv = _motion()
    io.write_imu_log(tmp_path / "frd.csv", time, dtheta, dv, META, body_frame="FRD")
    raw = np.loadtxt(tmp_path / "frd.csv", delimiter=",", skiprows=1)
    np.testing.assert_array_equal(raw[:, 4], dv[:, 1])  # FRD x = forward = RFU y
    np.testing.assert_array_equal(raw[:, 5], dv[:, 0])  # FRD y = right = RFU x
    np.testing.assert_array_equal(raw[:, 6], -dv[:, 2])  # FRD z = down = -RFU z
    assert np.all(raw[:, 6] < 0)


def test_rates_log_is_read_as_rate_times_dt(tmp_path):
    time, dtheta, dv = _motion()
    io.write_imu_log(tmp_path / "r.csv", time, dtheta, dv, META, kind="rates")
    header = (tmp_path / "r.csv").read_text().splitlines()[0]
    assert header == ",".join(io.RATE_COLUMNS)
    log = io.read_imu_log(tmp_path / "r.csv")
    assert log.kind == "rates"
    # (x / dt) * dt differs from x by a few roundings (the dt written and the dt read from
    # the sidecar rate can differ by an ulp): 4.5e-16 is 2 ulp relative
    np.testing.assert_allclose(log.dtheta, dtheta, rtol=4.5e-16, atol=0)
    np.testing.assert_allclose(log.dv, dv, rtol=4.5e-16, atol=0)


def test_time_need_not_start_at_zero_and_columns_may_be_in_any_order(tmp_path):
    time, dtheta, dv = _motion(n=50, t0=12345.67)
    cols = ["dv_z", "time", "theta_y", "dv_x", "theta_x", "dv_y", "theta_z"]
    values = dict(zip(io.INCREMENT_COLUMNS, [time, *dtheta.T, *dv.T], strict=True))
    table = np.column_stack([values[c] for c in cols])
    np.savetxt(tmp_path / "p.csv", table, delimiter=",", header=",".join(cols), comments="",
               fmt="%.17g")  # fmt: skip
    log = io.read_imu_log(tmp_path / "p.csv", {"latitude_deg": 10.0})
    np.testing.assert_array_equal(log.time, time)
    np.testing.assert_array_equal(log.dtheta, dtheta)
    np.testing.assert_array_equal(log.dv, dv)
    assert log.start_time == pytest.approx(12345.67, abs=1e-9)


def test_quantized_increments_with_exact_zeros_are_data(tmp_path):
    # A ring-laser gyro counts 0.1 arcsec: at rest most increments are 0 or 1 count.
    q = 0.1 * np.pi / 180 / 3600
    n = 300
    rng = np.random.default_rng(1)
    dtheta = q * rng.integers(0, 2, (n, 3)).astype(float)
    dtheta[:100] = 0.0  # whole rows of exact zeros
    dv = np.zeros((n, 3))
    dv[:, 2] = 1.2225e-3 * 80  # 80 counts of an accelerometer quantum
    text = "time,theta_x,theta_y,theta_z,dv_x,dv_y,dv_z\n" + "".join(
        f"{0.01 * (k + 1):.2f},{a[0]:.10e},{a[1]:.10e},{a[2]:.10e},0,0,{b[2]:.10e}\n"
        for k, (a, b) in enumerate(zip(dtheta, dv, strict=True))
    )
    (tmp_path / "q.csv").write_text(text)
    log = io.read_imu_log(tmp_path / "q.csv", {"latitude_deg": 34.0})
    # %.10e keeps 11 significant digits of each quantum multiple
    np.testing.assert_allclose(log.dtheta, dtheta, rtol=1e-10, atol=0)
    assert np.count_nonzero(log.dtheta[:100]) == 0


def test_extra_sidecar_keys_are_ignored_and_flags_override_the_sidecar(tmp_path):
    time, dtheta, dv = _motion()
    meta = dict(META, true_gyro_bias_deg_h=[1, 2, 3], note={"any": "thing"})
    io.write_imu_log(tmp_path / "s.csv", time, dtheta, dv, meta)
    log = io.read_imu_log(tmp_path / "s.csv", {"latitude_deg": 10.0, "heading_deg": None})
    assert log.lat_deg == 10.0  # flag wins
    assert log.heading_deg == 30.0  # None flag: the sidecar's stays
    assert log.lon_deg == 37.62


def test_missing_sidecar_is_fine_and_leaves_the_settings_unknown(tmp_path):
    time, dtheta, dv = _motion()
    io.write_imu_log(tmp_path / "m.csv", time, dtheta, dv, META)
    io.sidecar_path(tmp_path / "m.csv").unlink()
    log = io.read_imu_log(tmp_path / "m.csv")
    assert log.lat_deg is None and log.roll_deg is None and log.body_frame == "RFU"
    log = io.read_imu_log(tmp_path / "m.csv", {"body_frame": "frd", "sample_rate_hz": 100.0})
    assert log.body_frame == "FRD" and log.dt == 0.01


def test_declared_dt_is_the_dt_the_reader_returns_where_a_rate_is_declared(tmp_path):
    time, dtheta, dv = _motion()
    io.write_imu_log(tmp_path / "d.csv", time, dtheta, dv, {**META, "sample_rate_hz": 100.0})
    assert io.declared_dt(tmp_path / "d.csv") == io.read_imu_log(tmp_path / "d.csv").dt
    assert io.declared_dt(tmp_path / "d.csv", {"sample_rate_hz": 50.0}) == 1.0 / 50.0
    io.sidecar_path(tmp_path / "d.csv").write_text("{not json")
    assert io.declared_dt(tmp_path / "d.csv") is None  # the reader says what is wrong
    io.sidecar_path(tmp_path / "d.csv").unlink()
    assert io.declared_dt(tmp_path / "d.csv") is None
    assert io.declared_dt(tmp_path / "none.csv", {"sample_rate_hz": 200.0}) == 1.0 / 200.0


def _write(tmp_path, text, name="bad.csv", sidecar=None):
    p = tmp_path / name
    p.write_text(text) if isinstance(text, str) else p.write_bytes(text)
    if sidecar is not None:
        io.sidecar_path(p).write_text(sidecar)
    return p


_HEAD = "time,theta_x,theta_y,theta_z,dv_x,dv_y,dv_z\n"


def _rows(n, t0=0.0, dt=DT):
    return "".join(f"{t0 + dt * (k + 1):.2f},1e-6,2e-6,3e-6,0,0,0.098\n" for k in range(n))


@pytest.mark.parametrize(
    "text, match",
    [
        ("", "empty file"),
        (_HEAD, "no data rows"),
        ("time,theta_x,theta_y,theta_z,dv_x,dv_y\n" + _rows(3), "missing column dv_z"),
        (_HEAD.replace("dv_z", "dv_z,temp") + _rows(3), "unknown column 'temp'"),
        ("t,a,b,c,d,e,f\n" + _rows(3), "unknown columns"),
        (_rows(3), "no header"),
        (_HEAD + _rows(3) + "0.04,nan,0,0,0,0,0.098\n", r"row 4 \(line 5\), column theta_x.*fin"),
        (_HEAD + _rows(3) + "0.04,0,0,inf,0,0,0.098\n", r"row 4.*column theta_z"),
        (_HEAD + _rows(5) + "0.06,1e-6,2e-6\n", r"row 6.*the last.*truncated"),
        (_HEAD + _rows(2) + "0.03,x,0,0,0,0,0.098\n" + _rows(2, 0.03), r"row 3.*'x' is not a"),
        (_HEAD + _rows(4) + _rows(3), r"row 5 \(line 6\): time does not increase"),
        (_HEAD + _rows(4) + _rows(3, 0.05), r"row 5.*irregular sampling"),
        (_HEAD + _rows(3) + "\n" + _rows(3, 0.03), r"row 4 \(line 5\) is blank"),
    ],
)  # fmt: skip
def test_bad_log_raises_one_line_naming_the_place(tmp_path, text, match):
    p = _write(tmp_path, text)
    with pytest.raises(InputError, match=match) as e:
        io.read_imu_log(p, {"latitude_deg": 10.0})
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith("bad.csv")


def test_binary_and_broken_gzip_files_are_refused(tmp_path):
    p = _write(tmp_path, bytes(range(256)) * 4, name="b.csv")
    with pytest.raises(InputError, match="b.csv: binary file"):
        io.read_imu_log(p)
    good = gzip.compress((_HEAD + _rows(1000)).encode())
    p = _write(tmp_path, good[: len(good) // 2], name="t.csv.gz")
    with pytest.raises(InputError, match="t.csv.gz: the gzip stream is damaged"):
        io.read_imu_log(p)


@pytest.mark.parametrize(
    "sidecar, match",
    [
        ('{"latitude_deg": 55.7,', r"bad.json: sidecar is not valid JSON \(line 1"),
        ("[1, 2]", "must be a JSON object"),
        ('{"latitude_deg": "north"}', "latitude_deg must be a number"),
        ('{"latitude_deg": 95}', "out of range"),
        ('{"body_frame": "NED"}', "unknown body_frame 'NED'; use one of RFU, FRD, FLU"),
        ('{"sample_rate_hz": 200}', "sample_rate_hz 200 disagrees with the time column"),
    ],
)
def test_malformed_sidecar_is_refused(tmp_path, sidecar, match):
    p = _write(tmp_path, _HEAD + _rows(10), sidecar=sidecar)
    with pytest.raises(InputError, match=match):
        io.read_imu_log(p)


@pytest.mark.parametrize("reader", ["route", "tuning"])
@pytest.mark.parametrize(
    "content, match",
    [
        (None, r"^f\.json: no such file; check the --(route|tuning) path$"),
        ("[1, ", r"^f\.json: is not valid JSON \(line 1 column 5: Expecting value\); "),
        (b"\xff\xfe", r"^f\.json: is not UTF-8 JSON text; "),
        ("folder", r"^f\.json: cannot read it \("),
    ],
    ids=["missing", "not-json", "not-utf8", "a-folder"],
)
def test_route_and_tuning_files_that_cannot_be_used_are_refused_in_one_line(
    tmp_path, reader, content, match
):
    # both readers go through `jsonfile.read_json`: the same refusals, each naming the file
    # and its own flag (a folder given as the file was a traceback before)
    from binscal_jax.io.tuning import read_tuning
    from binscal_jax.sim.trajectory import read_route

    f = tmp_path / "f.json"
    if content == "folder":
        f.mkdir()
    elif isinstance(content, bytes):
        f.write_bytes(content)
    elif content is not None:
        f.write_text(content)
    with pytest.raises(InputError, match=match) as e:
        (read_route if reader == "route" else read_tuning)(f)
    assert "\n" not in str(e.value)


def test_unknown_body_frame_flag_is_refused(tmp_path):
    p = _write(tmp_path, _HEAD + _rows(10))
    with pytest.raises(InputError, match="command line: unknown body_frame 'XYZ'"):
        io.read_imu_log(p, {"body_frame": "XYZ"})


def test_degrees_where_radians_are_expected_are_refused(tmp_path):
    # A vehicle turning at 20 deg/s written in deg/s reads as 20 rad/s (1150 deg/s) median.
    rows = "".join(f"{0.01 * (k + 1):.2f},0,0,20.0,0,0,9.81\n" for k in range(100))
    p = _write(tmp_path, "time,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z\n" + rows)
    with pytest.raises(InputError, match="look like degrees"):
        io.read_imu_log(p)
    # accelerations (9.81 m/s^2) under an increments header: 981 m/s^2 at 100 Hz
    rows = "".join(f"{0.01 * (k + 1):.2f},0,0,1e-6,0,0,9.81\n" for k in range(100))
    p = _write(tmp_path, _HEAD + rows, name="acc.csv")
    with pytest.raises(InputError, match="use the header accel_x"):
        io.read_imu_log(p)


def test_a_moving_vehicle_with_large_but_real_rates_is_accepted(tmp_path):
    # 3 rad/s (170 deg/s) and 3 g are hard but real manoeuvres, not unit errors.
    rows = "".join(f"{0.01 * (k + 1):.2f},0,0,3.0,0,29.4,9.81\n" for k in range(100))
    p = _write(tmp_path, "time,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z\n" + rows)
    log = io.read_imu_log(p)
    assert log.dtheta[0, 2] == pytest.approx(0.03, rel=1e-12)


def test_time_printed_with_coarse_resolution_is_regular(tmp_path):
    # 400 Hz printed as %.3f: steps alternate 0.002 / 0.003 s, rounding, not a gap
    rows = "".join(f"{0.0025 * (k + 1):.3f},0,0,1e-6,0,0,0.0245\n" for k in range(400))
    p = _write(tmp_path, _HEAD + rows)
    assert io.read_imu_log(p).dt == pytest.approx(0.0025, rel=1e-3)


def test_navigation_file_and_json_are_written_atomically(tmp_path):
    import jax.numpy as jnp

    from binscal_jax.nav.sins import NavState

    n = 5
    q = jnp.tile(rotations.quat_from_euler(0.01, -0.02, np.radians(350.0)), (n, 1))
    states = NavState(
        q_nb=q, v_n=jnp.ones((n, 3)), llh=jnp.tile(jnp.array([1.0, 0.5, 7.0]), (n, 1))
    )
    io.write_navigation(tmp_path / "nav.csv", np.arange(n) * 0.1, states)
    nav = io.read_navigation(tmp_path / "nav.csv")
    assert nav.shape == (n, 10)
    np.testing.assert_allclose(nav[0, 1:4], [np.degrees(1.0), np.degrees(0.5), 7.0], atol=1e-12)
    np.testing.assert_allclose(nav[0, 7:], [np.degrees(0.01), -np.degrees(0.02), 350.0], atol=1e-9)
    io.write_json_atomic(tmp_path / "p.json", {"a": [1, 2]})
    assert json.loads((tmp_path / "p.json").read_text()) == {"a": [1, 2]}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["nav.csv", "p.json"]  # no temp files
    with pytest.raises(InputError, match="does not exist"):
        io.write_json_atomic(tmp_path / "nope" / "p.json", {})


# --------------------------------------------------------------------------------------------
# Logs as they come: units, column mapping, comments, irregular sampling

_SITE = dict(latitude_deg=34.0, longitude_deg=108.0, altitude_m=380.0, heading_deg=90.6)


def _bench(seconds=180.0, seed=3):
    import jax

    from binscal_jax.sim import simulate

    b = simulate.bench(34.0, 108.0, 380.0, roll_deg=0.4, pitch_deg=0.9, heading_deg=90.6)
    errs = simulate.bins_tek_errors(jax.random.key(seed))
    t, th, dv = simulate.bench_record(b, seconds, 100.0, errs, jax.random.key(seed + 1))
    return b, np.asarray(t), np.asarray(th), np.asarray(dv)


def _write_foreign(path, t, th, dv, *, sidecar=None, comment=True):
    """The record as rates in deg/s and g, columns renamed and one extra, a comment line."""
    w = np.degrees(th / DT)
    f = dv / DT / 9.80665
    lines = ["# exported by some logger, rates in deg/s and g"] if comment else []
    lines.append("temp_c,t,wx,wy,wz,ax,ay,az")
    lines += [f"21.5,{t[k]:.9f}," + ",".join(f"{x:.17e}" for x in (*w[k], *f[k]))
              for k in range(t.shape[0])]  # fmt: skip
    path.write_text("\n".join(lines) + "\n")
    if sidecar is not None:
        io.sidecar_path(path).write_text(json.dumps(sidecar))


_MAP = dict(time="t", gyro_x="wx", gyro_y="wy", gyro_z="wz", accel_x="ax", accel_y="ay",
            accel_z="az")  # fmt: skip


def test_rates_in_deg_s_and_g_with_renamed_columns_calibrate_as_the_increments(tmp_path, capsys):
    import jax.numpy as jnp

    from binscal_jax.calib import calibrate

    b, t, th, dv = _bench()
    io.write_imu_log(tmp_path / "inc.csv", t, th, dv, dict(_SITE, sample_rate_hz=100.0))
    side = dict(_SITE, sample_rate_hz=100.0, gyro_unit="deg/s", accel_unit="g", columns=_MAP)
    _write_foreign(tmp_path / "rates.csv", t, th, dv, sidecar=side)
    ref = io.read_imu_log(tmp_path / "inc.csv")
    got = io.read_imu_log(tmp_path / "rates.csv")
    assert got.kind == "rates" and "temp_c" in capsys.readouterr().err  # the ignored column
    # deg/s -> rad/s -> x dt: a few float64 roundings, ~1e-15 relative
    np.testing.assert_allclose(got.dtheta, ref.dtheta, rtol=1e-12, atol=0)
    np.testing.assert_allclose(got.dv, ref.dv, rtol=1e-12, atol=0)
    kw = dict(llh=b.llh, heading_ref_rad=b.heading, align_s=120.0, control_s=60.0)
    r_ref = calibrate.calibrate_control(jnp.asarray(ref.dtheta), jnp.asarray(ref.dv), ref.dt, **kw)
    r_got = calibrate.calibrate_control(jnp.asarray(got.dtheta), jnp.asarray(got.dv), got.dt, **kw)
    np.testing.assert_allclose(r_got.bias_rad_s, r_ref.bias_rad_s, rtol=1e-9)
    # the same through the flags instead of the sidecar
    (tmp_path / "rates.json").write_text(json.dumps(_SITE))
    flags = {"gyro_unit": "deg/s", "accel_unit": "g", "sample_rate_hz": 100.0,
             "columns": ",".join(f"{k}={v}" for k, v in _MAP.items())}  # fmt: skip
    again = io.read_imu_log(tmp_path / "rates.csv", flags, quiet=True)
    np.testing.assert_array_equal(again.dtheta, got.dtheta)


def _run_cli(argv, capsys):
    from binscal_jax.cli import main as cli

    rc = cli.main([str(a) for a in argv])
    out = capsys.readouterr()
    return rc, out.out, out.err


def _bad_bench_log(tmp_path, case):
    """A 180 s bench log with one defect, written as increments (time printed to 1 ns)."""
    _, t, th, dv = _bench()
    if case == "gap":
        keep = np.ones(t.shape[0], bool)
        keep[5000:5200] = False  # 2 s missing
        t, th, dv = t[keep], th[keep], dv[keep]
    elif case == "duplicated rows":
        idx = np.insert(np.arange(t.shape[0]), [300, 301, 9000], [300, 301, 9000])
        t, th, dv = t[idx], th[idx], dv[idx]
    elif case == "jitter":
        rng = np.random.default_rng(0)
        t = t + 0.015 * DT * rng.uniform(-1, 1, t.shape[0])  # steps jitter by up to 3 %
    path = tmp_path / "bench.csv"
    io.write_imu_log(path, t, th, dv, dict(_SITE))
    meta = json.loads(io.sidecar_path(path).read_text())
    del meta["sample_rate_hz"]  # the logger wrote no rate
    io.sidecar_path(path).write_text(json.dumps(meta))
    return path


@pytest.mark.parametrize(
    "case, match",
    [
        ("gap", r"row 5001 \(line 5002\): irregular sampling.*1 gap \(200 missing samples, the "
                r"longest 2.01 s.*--allow-gaps"),
        ("duplicated rows", r"row 302 \(line 303\): irregular sampling.*3 duplicated rows "
                            r"\(first row 302\).*--allow-gaps"),
        ("jitter", r"irregular sampling.*time jitter up to [23]\.\d+ % .*--allow-gaps"),
    ],
)  # fmt: skip
def test_irregular_sampling_is_refused_in_one_line_naming_the_flag(tmp_path, capsys, case, match):
    import re

    path = _bad_bench_log(tmp_path, case)
    out = tmp_path / "p.json"
    rc, _, err = _run_cli(["calibrate", path, "--align-s", 120, "--out", out], capsys)
    lines = err.strip().splitlines()
    assert rc == 2 and len(lines) == 1, err
    assert re.search(match, lines[0]), lines[0]
    problem = lines[0].split("; cut the log")[0]
    if case == "jitter":
        assert "gap" not in problem and "duplicated" not in problem
    else:
        assert "jitter" not in problem
    assert not out.exists()


@pytest.mark.parametrize("case", ["gap", "duplicated rows", "jitter"])
def test_allow_gaps_repairs_by_the_documented_rule_and_says_so(tmp_path, capsys, case):
    _, t, th, dv = _bench()
    path = _bad_bench_log(tmp_path, case)
    log = io.read_imu_log(path, {"allow_gaps": True})
    err = capsys.readouterr().err
    assert "repaired by --allow-gaps" in err and len(err.strip().splitlines()) == 1
    # the nominal step is the mean of the regular steps: exact to the printed 1 ns, or to
    # 2 x jitter / (n - 1) ~ 2e-6 relative with the jittered clock
    assert log.n == t.shape[0] and log.dt == pytest.approx(DT, rel=1e-5)
    np.testing.assert_allclose(np.diff(log.time), log.dt, rtol=1e-9)
    if case != "gap":  # dropped duplicates and nominal steps give the record back exactly
        np.testing.assert_array_equal(log.dtheta, th)
    else:  # the documented rule, row by row: rows 5000-5199 (2 s) were cut
        lost = slice(5000, 5200)
        for got, ref in ((log.dtheta, th), (log.dv, dv)):
            kept = np.ones(t.shape[0], bool)
            kept[lost] = False
            np.testing.assert_array_equal(got[kept], ref[kept])  # the rows read are kept
            # the 200 missing rows: the straight line between the means of 1 s of rows either
            # side (rows 4900-4999 and 5200-5299 at 100 Hz), j / 201 of the way; float64
            # rounding is ~1e-16 of the values
            m = int(round(1.0 / DT))
            before, after = ref[5000 - m : 5000].mean(axis=0), ref[5200 : 5200 + m].mean(axis=0)
            frac = (np.arange(1, 201) / 201.0)[:, None]
            line = before + frac * (after - before)
            np.testing.assert_allclose(got[lost], line, rtol=0, atol=1e-12 * np.abs(ref).max())


def test_units_that_no_bench_gives_are_refused_with_the_flag(tmp_path, capsys):
    _, t, th, dv = _bench(60.0)
    # deg/s declared (by default) rad/s: the static mean is 57x the Earth rate
    _write_foreign(tmp_path / "r.csv", t, th, dv,
                   sidecar=dict(_SITE, accel_unit="g", columns=_MAP))  # fmt: skip
    out = tmp_path / "p.json"
    rc, _, err = _run_cli(["calibrate", tmp_path / "r.csv", "--align-s", 20, "--control-s", 40,
                           "--out", out], capsys)  # fmt: skip
    assert rc == 2 and len(err.strip().splitlines()) == 1
    assert "look like deg/s" in err and "--gyro-unit deg/s" in err and not out.exists()
    # g declared (by default) m/s^2
    p = _refile(tmp_path, "r.csv", dict(_SITE, gyro_unit="deg/s", columns=_MAP))
    with pytest.raises(InputError, match=r"look like g; declare --accel-unit g"):
        io.read_imu_log(p, quiet=True)
    # a rate unit on an increments file
    io.write_imu_log(tmp_path / "i.csv", t, th, dv, dict(_SITE))
    with pytest.raises(InputError, match=r"gyro_unit 'deg/s' is not a unit of increments"):
        io.read_imu_log(tmp_path / "i.csv", {"gyro_unit": "deg/s"})
    # increments in deg declared rad
    io.write_imu_log(tmp_path / "d.csv", t, np.degrees(th), dv, dict(_SITE))
    with pytest.raises(InputError, match=r"look like deg, not rad; declare --gyro-unit deg"):
        io.read_imu_log(tmp_path / "d.csv")
    assert io.read_imu_log(tmp_path / "d.csv", {"gyro_unit": "deg"}).dtheta == pytest.approx(th)


def _refile(tmp_path, name, sidecar):
    io.sidecar_path(tmp_path / name).write_text(json.dumps(sidecar))
    return tmp_path / name


def test_a_millisecond_clock_is_not_taken_for_0_1_hz(tmp_path, capsys):
    _, t, th, dv = _bench(30.0)
    io.write_imu_log(tmp_path / "ms.csv", t * 1000.0, th, dv, dict(_SITE))
    (tmp_path / "ms.json").write_text(json.dumps(_SITE))
    with pytest.raises(InputError, match=r"steps by 10 .*declare the rate with --rate"):
        io.read_imu_log(tmp_path / "ms.csv")
    log = io.read_imu_log(tmp_path / "ms.csv", {"sample_rate_hz": 100.0})
    assert log.dt == pytest.approx(DT) and "read as milliseconds" in capsys.readouterr().err
    np.testing.assert_allclose(log.time, t, rtol=1e-12)


def test_comment_lines_are_skipped_and_row_numbers_keep_the_file_lines(tmp_path):
    text = "# a comment\n" + _HEAD + _rows(3) + "# another\n" + _rows(2, 0.03)
    p = _write(tmp_path, text)
    assert io.read_imu_log(p).n == 5
    p = _write(tmp_path, "# c\n" + _HEAD + _rows(2) + "# c\n0.03,x,0,0,0,0,0.098\n")
    with pytest.raises(InputError, match=r"row 3 \(line 6\), column theta_x: 'x'"):
        io.read_imu_log(p)


def test_a_bad_columns_mapping_is_refused(tmp_path):
    p = _write(tmp_path, "t,a,b,c,d,e,f\n" + _rows(3))
    with pytest.raises(InputError, match=r"no column 'wx' \(mapped to theta_x"):
        io.read_imu_log(p, {"columns": "time=t,theta_x=wx"})
    with pytest.raises(InputError, match=r"'speed' is not a contract column"):
        io.read_imu_log(p, {"columns": "speed=a"})
    with pytest.raises(InputError, match=r"is not CONTRACT=FILE"):
        io.read_imu_log(p, {"columns": "time"})
    m = "time=t,theta_x=a,theta_y=b,theta_z=c,dv_x=d,dv_y=e,dv_z=f"
    assert io.read_imu_log(p, {"columns": m}).n == 3


def test_vectorised_fixed_point_writer_prints_what_printf_prints():
    # Independent reference: Python's own "%.*f" of each value. The vectorised digits may
    # differ from printf's correctly rounded ones only at a near-tie, by one unit in the last
    # place; values that are not near a tie (here: random) must match character by
    # character, and everything must read back within half a last-digit unit (+ 2% for the
    # scaling error, + the float spacing of the value and of its read-back).
    rng = np.random.default_rng(3)
    n = 10_000  # more than one chunk of rows (logs._ROWS_PER_CHUNK)
    table = np.column_stack([
        np.cumsum(rng.uniform(0.001, 0.02, n)),  # time
        rng.uniform(-90.0, 90.0, n),
        rng.standard_normal(n) * 10.0 ** rng.integers(-14, 4, n),  # any magnitude, sign
        rng.uniform(0.0, 360.0, n),
    ])  # fmt: skip
    table[:4, 2] = [-0.0, -4e-15, 0.99999999999999, 9.9999999999999995]  # sign, round up
    decimals = [9, 13, 12, 12]
    got = logs._fixed_point_rows(table, decimals).decode().splitlines()
    want = [",".join(f"{x:.{d}f}" for x, d in zip(row, decimals)) for row in table]
    mismatched = [i for i, (g, w) in enumerate(zip(got, want)) if g != w]
    assert len(got) == n and len(mismatched) <= n // 100  # near-ties only
    back = np.array([[float(x) for x in line.split(",")] for line in got])
    unit = 10.0 ** -np.array(decimals, dtype=float)
    assert np.all(np.abs(back - table) <= 0.51 * unit + 2 * np.spacing(np.abs(table)))
    assert got[0].split(",")[2] == "-0.000000000000" and got[2].split(",")[2] == "1.000000000000"
    # not finite or too large: the writer declines (savetxt prints those)
    assert logs._fixed_point_rows(np.array([[np.nan]]), [3]) is None
    assert logs._fixed_point_rows(np.array([[1e16]]), [3]) is None


@pytest.mark.parametrize(
    "frame, file_values, rfu",
    [
        # FLU: x forward, y left, z up -> RFU (right, forward, up) = (-left, forward, up)
        ("FLU", (1e-6, 2e-6, 3e-6, 0.01, 0.02, 0.098), (-2e-6, 1e-6, 3e-6, -0.02, 0.01, 0.098)),
        # FRD: x forward, y right, z down -> RFU = (right, forward, -down)
        ("FRD", (1e-6, 2e-6, 3e-6, 0.01, 0.02, -0.098), (2e-6, 1e-6, -3e-6, 0.02, 0.01, 0.098)),
    ],
)
def test_a_hand_written_log_in_another_frame_reads_as_the_rfu_values(
    tmp_path, frame, file_values, rfu
):
    # Known forward/left(right)/up(down) values typed into a file by hand: what read_imu_log
    # returns is checked against the frame definitions themselves, not against the package's
    # conversion matrix (a transposed FLU matrix maps (f, l, u) to (l, -f, u): caught here).
    row = ",".join(f"{x:g}" for x in file_values)
    text = "time,theta_x,theta_y,theta_z,dv_x,dv_y,dv_z\n" + "".join(
        f"{DT * (k + 1):.2f},{row}\n" for k in range(10)
    )
    (tmp_path / "log.csv").write_text(text)
    (tmp_path / "log.json").write_text(json.dumps({**META, "body_frame": frame}))
    log = io.read_imu_log(tmp_path / "log.csv")
    np.testing.assert_allclose(log.dtheta, np.tile(rfu[:3], (10, 1)), rtol=1e-15)
    np.testing.assert_allclose(log.dv, np.tile(rfu[3:], (10, 1)), rtol=1e-15)


# --------------------------------------------------------------------------------------------
# passport figures: RFU estimates <-> the passport's axes and deg/h


def test_passport_figures_are_in_the_logs_axes_and_read_back_to_rfu():
    from binscal_jax import units
    from binscal_jax.io import passport

    d = units.DEG_PER_H
    bias, std = np.array([1.25, -2.5, 3.0]) * d, np.array([0.1, 0.2, 0.3]) * d
    # FRD: x forward (RFU y), y right (RFU x), z down (-RFU z); a 1-sigma has no sign
    fig = passport.figures_deg_h(bias, std, "frd")
    assert fig == {"gyro_bias_deg_h": [-2.5, 1.25, -3.0], "gyro_bias_std_deg_h": [0.2, 0.1, 0.3]}
    p = passport.make_passport(bias, std, body_frame="frd", method="control", gains=None,
                               window_s=[0.0, 1.0])  # fmt: skip
    assert p["body_frame"] == "FRD" and p["gyro_bias_deg_h"] == fig["gyro_bias_deg_h"]
    b2, s2 = passport.figures_rfu(p)
    np.testing.assert_allclose(b2, bias, rtol=1e-15)
    np.testing.assert_allclose(s2, std, rtol=1e-15)
    with pytest.raises(ValueError, match="not finite"):
        passport.figures_deg_h([np.nan, 0.0, 0.0], std, "RFU")


def test_the_accel_floor_is_added_only_above_a_tenth_of_a_reported_sigma():
    from binscal_jax import units
    from binscal_jax.io import passport

    d = units.DEG_PER_H
    std = np.array([0.1, 0.2, 0.3]) * d
    make = lambda: passport.make_passport(np.zeros(3), std, body_frame="FLU", method="average",
                                          gains=None, window_s=[0.0, 1.0])  # fmt: skip
    # 0.009 deg/h everywhere: under 10 % of every 1-sigma, so nothing is said
    quiet = passport.add_accel_floor(make(), np.full(3, 0.009 * d), 2.9e-3)
    assert "accel_tilt_floor_deg_h" not in quiet
    # FLU: x forward (RFU y), y left (-RFU x): the passport's 1-sigma is [0.2, 0.1, 0.3].
    # 0.015 deg/h on RFU y is 7.5 % of FLU x's 0.2: under
    floor = np.array([0.0, 0.015, 0.0]) * d
    assert "accel_tilt_floor_deg_h" not in passport.add_accel_floor(make(), floor, 2.9e-3)
    # on RFU x it is 15 % of FLU y's 0.1: reported, in FLU axes
    floor = np.array([0.015, 0.0, 0.0]) * d
    p = passport.add_accel_floor(make(), floor, 3.0 * units.MG)
    assert p["accel_tilt_floor_deg_h"] == [0.0, 0.015, 0.0]
    assert p["accel_tilt_floor_note"].startswith("accelerometer error ~3 mg")

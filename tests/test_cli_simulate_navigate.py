"""`binscal simulate` and `binscal navigate`: round trips, passports, alignment, bad input."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from binscal_jax import io
from binscal_jax.cli import main as cli
from binscal_jax.sim import simulate

ROUTE = [
    {"duration_s": 5.0},
    {"duration_s": 10.0, "speed_m_s": 12.0, "turn_deg": 30.0},
    {"duration_s": 15.0, "turn_deg": -180.0, "slope_deg": 4.0},
    {"duration_s": 10.0, "speed_m_s": 0.0, "slope_deg": 0.0},
]


def _horizontal(a, b):
    """Horizontal distance [m] between rows of two navigation tables (small differences)."""
    d = np.radians(a[:, 1:3] - b[:, 1:3])
    return np.hypot(d[:, 0] * 6.36e6, d[:, 1] * 6.39e6 * np.cos(np.radians(b[:, 1])))


def test_simulate_then_navigate_from_the_shell_reproduces_the_truth(tmp_path):
    route = tmp_path / "route.json"
    route.write_text(json.dumps(ROUTE))
    log, nav = tmp_path / "drive.csv.gz", tmp_path / "nav.csv"
    exe = [sys.executable, "-m", "binscal_jax.cli"]
    env = dict(os.environ, JAX_PLATFORMS="cpu")
    sim = [*exe, "simulate", "--kind", "trajectory", "--route", str(route), "--out", str(log),
           "--body-frame", "FRD", "--start-time", "1000", "--heading", "250",
           "--lat", "-33.9"]  # fmt: skip
    r = subprocess.run(sim, capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    truth = tmp_path / "drive_truth.csv.gz"
    assert truth.is_file() and (tmp_path / "drive.json").is_file()
    side = json.loads((tmp_path / "drive.json").read_text())
    assert "gyro_bias_deg_h" not in side and side["body_frame"] == "FRD"  # no truth in it
    r = subprocess.run([*exe, "navigate", str(log), "--out", str(nav)], capture_output=True,
                       text=True, env=env, timeout=300)  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert len(r.stdout.strip().splitlines()) == 1 and "moving" in r.stdout
    got, want = io.read_navigation(nav), io.read_navigation(truth)
    assert got.shape == want.shape and got[0, 0] == pytest.approx(1000.0)
    np.testing.assert_allclose(got[:, 0], want[:, 0], atol=1e-9)
    # 40 s of the trajectory simulator + mechanization: errors like the 600 s test's
    # (~1e-4 m, ~1e-7 m/s); bars 10x above that, far below the 5 cm
    assert _horizontal(got, want).max() < 1e-3
    assert np.abs(got[:, 3] - want[:, 3]).max() < 1e-3
    assert np.abs(got[:, 4:7] - want[:, 4:7]).max() < 1e-5
    d_att = got[:, 7:10] - want[:, 7:10]
    d_att[:, 2] = (d_att[:, 2] + 180.0) % 360.0 - 180.0
    assert np.abs(d_att).max() < 1e-6  # deg


def _run(argv, capsys):
    rc = cli.main([str(a) for a in argv])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def test_passport_removes_the_gyro_biases_of_a_bench(tmp_path, capsys):
    # The same bench, once biased (3, -5, 7 deg/h in FRD axes), once clean. Subtracting the
    # true biases through a passport must give the clean navigation (to rounding of
    # b dt ~ 1e-9 rad added and removed: 1e-25 rad a step, 1e-9 m/s is far above it);
    # without the passport the biased bench drifts.
    common = ["--duration", "120", "--lat", "45", "--heading", "20", "--body-frame", "FRD"]
    biased, clean = tmp_path / "b.csv", tmp_path / "c.csv"
    assert (
        _run(["simulate", "--out", biased, *common, "--gyro-bias-deg-h", 3, -5, 7], capsys)[0] == 0
    )
    assert _run(["simulate", "--out", clean, *common], capsys)[0] == 0
    truth = json.loads((tmp_path / "b_truth.json").read_text())
    assert truth["gyro_bias_deg_h"] == pytest.approx([3.0, -5.0, 7.0])
    passport = tmp_path / "p.json"
    passport.write_text(json.dumps(dict(gyro_bias_deg_h=[3.0, -5.0, 7.0], body_frame="FRD",
                                        gyro_bias_std_deg_h=[0.1] * 3, method="control",
                                        gains={}, window_s=300)))  # fmt: skip
    nav = {}
    for tag, log, extra in (("fixed", biased, ["--passport", passport]), ("clean", clean, []),
                            ("raw", biased, [])):  # fmt: skip
        rc, out, err = _run(["navigate", log, "--out", tmp_path / f"{tag}.csv", "--vertical",
                             "hold", *extra], capsys)  # fmt: skip
        assert rc == 0, err
        assert "bench: final position error" in out
        nav[tag] = io.read_navigation(tmp_path / f"{tag}.csv")
    np.testing.assert_allclose(nav["fixed"][:, 4:7], nav["clean"][:, 4:7], atol=1e-9)
    assert np.abs(nav["clean"][:, 4:7]).max() < 1e-6  # a clean bench stays at rest
    # 5 deg/h of level drift tilts the platform by eps t: dV ~ g eps t^2 / 2 ~ 1.7 m/s at 120 s
    assert np.abs(nav["raw"][-1, 4:6]).max() > 1.0


def test_align_levels_a_tilted_bench_and_starts_after_the_window(tmp_path, capsys):
    log = tmp_path / "t.csv"
    argv = ["simulate", "--out", log, "--duration", "90", "--roll", "2.5", "--pitch", "-1.5",
            "--heading", "80", "--start-time", "500", "--accel-bias-mg", 0.2, 0, 0]  # fmt: skip
    assert _run(argv, capsys)[0] == 0
    side = json.loads((tmp_path / "t.json").read_text())
    side.pop("roll_deg"), side.pop("pitch_deg")  # --align-s does not need them
    (tmp_path / "t.json").write_text(json.dumps(side))
    rc, out, err = _run(["navigate", log, "--align-s", 60, "--out", tmp_path / "n.csv"], capsys)
    assert rc == 0, err
    nav = io.read_navigation(tmp_path / "n.csv")
    assert nav[0, 0] == pytest.approx(560.0)  # the end of the 60 s window on the log's clock
    assert nav.shape[0] == 30 * 100 + 1
    # the x accelerometer bias b tilts the leveled roll by -b/g (align's docstring): 0.2 mg
    # -> -0.0117 deg (2e-4 deg: the b^2 and roll-pitch coupling terms are ~1e-5 deg)
    assert nav[0, 7] == pytest.approx(2.5 - np.degrees(0.2e-3 * 9.80665 / 9.806), abs=2e-4)
    # pitch: the bias enters only through sqrt(f_x^2 + f_z^2), i.e. by ~b sin(roll) tan(pitch)
    # / g = 1.3e-5 deg here; 5e-5 deg bounds it, a wrong axis would be ~0.01 deg off
    assert nav[0, 8] == pytest.approx(-1.5, abs=5e-5)


def test_rates_and_increments_logs_of_a_trajectory_navigate_alike(tmp_path, capsys):
    # Written rates are increment / dt, read back as rate * dt: the same navigation to a few
    # ulp of each increment (1e-16 relative) over 4000 steps.
    route = tmp_path / "route.json"
    route.write_text(json.dumps(ROUTE))
    for kind in ("inc", "rate"):
        argv = ["simulate", "--kind", "trajectory", "--route", route, "--out",
                tmp_path / f"{kind}.csv", "--arw-deg-sqrt-h", 0.01, "--seed", 7]  # fmt: skip
        argv += ["--rates"] if kind == "rate" else []
        assert _run(argv, capsys)[0] == 0
        assert _run(["navigate", tmp_path / f"{kind}.csv", "--out", tmp_path / f"n{kind}.csv"],
                    capsys)[0] == 0  # fmt: skip
    assert "gyro_x" in (tmp_path / "rate.csv").read_text()[:80]
    a, b = io.read_navigation(tmp_path / "ninc.csv"), io.read_navigation(tmp_path / "nrate.csv")
    np.testing.assert_allclose(a[:, 4:7], b[:, 4:7], atol=1e-9)
    assert _horizontal(a, b).max() < 1e-7


# ---------------------------------------------------------------------------------------------
# Bad input (issue item 5): one line on stderr naming file, row/column and fix; non-zero exit;
# no traceback; no output file.

_HEAD = "time,theta_x,theta_y,theta_z,dv_x,dv_y,dv_z"


def _good_rows(n=300):
    b = simulate.bench(45.0)
    th, dv = (np.asarray(x) for x in simulate.bench_increments(b, n, 0.01))
    return [f"{0.01 * (k + 1):.2f}," + ",".join(f"{x:.10e}" for x in (*th[k], *dv[k]))
            for k in range(n)]  # fmt: skip


_SIDE = json.dumps(dict(latitude_deg=45.0, longitude_deg=0.0, altitude_m=0.0, roll_deg=0.0,
                        pitch_deg=0.0, heading_deg=0.0, sample_rate_hz=100))  # fmt: skip


def _case(name):
    rows = _good_rows()
    text = None
    side = _SIDE
    flags = []
    if name == "missing column":
        text = "\n".join([_HEAD.replace(",dv_z", "")] + [r.rsplit(",", 1)[0] for r in rows])
    elif name == "unknown column":
        text = "\n".join([_HEAD + ",temp_c"] + [r + ",21.5" for r in rows])
    elif name == "nan":
        rows[100] = rows[100].replace(rows[100].split(",")[2], "nan", 1)
    elif name == "inf":
        rows[7] = ",".join(rows[7].split(",")[:6] + ["inf"])
    elif name == "truncated last row":
        text = "\n".join([_HEAD] + rows)[:-25]
    elif name == "time not increasing":
        rows[150], rows[151] = rows[151], rows[150]
    elif name == "irregular sampling":
        del rows[200]
    elif name == "unknown body frame":
        side = json.dumps(dict(json.loads(_SIDE), body_frame="NED"))
    elif name == "unknown body frame flag":
        flags = ["--body-frame", "XYZ"]
    elif name == "too short for the window":
        flags = ["--align-s", "60"]
    elif name == "binary file":
        text = b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR" + bytes(range(256))
    elif name == "empty file":
        text = ""
    elif name == "missing sidecar":
        side = None
    elif name == "malformed sidecar":
        side = _SIDE[:-10]
    elif name == "degrees for radians":
        text = "\n".join(
            ["time,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z"]
            + [f"{0.01 * (k + 1):.2f},0,0,25.0,0,0,9.8" for k in range(300)]
        )
    elif name == "window not at rest":
        # accelerometers in g instead of m/s^2: |f| = 1 in a window that should read 9.8
        text = "\n".join([_HEAD] + [r.rsplit(",", 1)[0] + ",0.01" for r in rows])
        flags = ["--align-s", "2"]
    elif name == "bad passport":
        flags = ["--passport", "PASSPORT"]
    if text is None:
        text = "\n".join([_HEAD] + rows) + "\n"
    return text, side, flags


_EXPECT = {
    "missing column": r"log\.csv: line 1: missing column dv_z",
    "unknown column": r"log\.csv: line 1: unknown column 'temp_c'",
    "nan": r"log\.csv: row 101 \(line 102\), column theta_y: nan is not a finite",
    "inf": r"log\.csv: row 8 \(line 9\), column dv_z: inf is not a finite",
    "truncated last row": r"log\.csv: row 300 \(line 301, the last\).*truncated",
    "time not increasing": r"log\.csv: row 152 \(line 153\): time does not increase",
    "irregular sampling": r"log\.csv: row 201 \(line 202\): irregular sampling",
    "unknown body frame": r"log\.json: unknown body_frame 'NED'; use one of RFU, FRD, FLU",
    "unknown body frame flag": r"command line: unknown body_frame 'XYZ'",
    "too short for the window": r"log\.csv: the record is 3 s long, shorter than --align-s 60",
    "binary file": r"log\.csv: binary file",
    "empty file": r"log\.csv: empty file",
    "missing sidecar": r"log\.csv: latitude_deg, longitude_deg, altitude_m, heading_deg, roll_deg,"
    r" pitch_deg unknown .*pass --lat --lon --alt --heading --roll --pitch",
    "malformed sidecar": r"log\.json: sidecar is not valid JSON \(line 1 column",
    "degrees for radians": r"log\.csv: columns gyro_\*: median body rate 25 rad/s .* degrees",
    "bad passport": r"p\.json: gyro_bias_deg_h must be a list of 3 finite numbers",
    "window not at rest": r"log\.csv: the --align-s window \(0 to 2 s\) is not at rest",
}


@pytest.mark.parametrize("case", sorted(_EXPECT))
def test_bad_input_is_refused_with_one_line_and_no_output(tmp_path, capsys, case):
    text, side, flags = _case(case)
    log = tmp_path / "log.csv"
    log.write_bytes(text if isinstance(text, bytes) else text.encode())
    if side is not None:
        (tmp_path / "log.json").write_text(side)
    (tmp_path / "p.json").write_text(json.dumps({"gyro_bias_deg_h": [1.0, 2.0]}))
    flags = [str(tmp_path / "p.json") if f == "PASSPORT" else f for f in flags]
    out = tmp_path / "nav.csv"
    rc, stdout, err = _run(["navigate", log, "--out", out, *flags], capsys)
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith("binscal navigate: error: ")
    import re

    assert re.search(_EXPECT[case], lines[0]), lines[0]
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["log.csv", "p.json"] + (["log.json"] if side is not None else [])
    )  # no partial or temporary file left


def test_simulate_refuses_a_missing_output_folder_and_bad_vectors(tmp_path, capsys):
    rc, _, err = _run(["simulate", "--out", tmp_path / "no" / "x.csv"], capsys)
    assert rc == 2 and "does not exist" in err and len(err.strip().splitlines()) == 1
    rc, _, err = _run(["simulate", "--out", tmp_path / "x.csv", "--gyro-bias-deg-h", 1, 2],
                      capsys)  # fmt: skip
    assert rc == 2 and "--gyro-bias-deg-h: 2 values given; give 1 or 3" in err
    assert list(tmp_path.iterdir()) == []


def test_navigate_help_lists_the_log_flags(capsys):
    with pytest.raises(SystemExit):
        cli.main(["navigate", "--help"])
    out = capsys.readouterr().out
    for flag in ("--align-s", "--passport", "--vertical", "--lat", "--body-frame", "--rate"):
        assert flag in out


def test_a_log_that_starts_moving_navigates_with_the_initial_velocity_given(tmp_path, capsys):
    from binscal_jax.sim import trajectory as tj

    tr = tj.trajectory([tj.Segment(20.0, turn_deg=90.0)], lat_deg=50.0, heading_deg=10.0,
                       speed_m_s=12.0)  # fmt: skip
    meta = dict(latitude_deg=50.0, longitude_deg=0.0, altitude_m=0.0, roll_deg=0.0,
                pitch_deg=0.0, heading_deg=10.0)  # fmt: skip
    io.write_imu_log(tmp_path / "m.csv", tr.time[1:], tr.dtheta, tr.dv, meta)
    v0 = np.asarray(tr.states.v_n[0])
    rc, out, err = _run(["navigate", tmp_path / "m.csv", "--out", tmp_path / "n.csv",
                         "--velocity", *v0], capsys)  # fmt: skip
    assert rc == 0, err
    nav = io.read_navigation(tmp_path / "n.csv")
    # as the 600 s test: ~1e-7 m/s; 1e-5 bounds it, while a zero start would be off by 12 m/s
    np.testing.assert_allclose(nav[:, 4:7], np.asarray(tr.states.v_n), atol=1e-5)
    rc, _, err = _run(["navigate", tmp_path / "m.csv", "--out", tmp_path / "n2.csv",
                       "--velocity", 1, 2, 3, "--align-s", 5], capsys)  # fmt: skip
    assert rc == 2 and "leveling needs the vehicle at rest" in err


def test_simulate_applies_the_error_model_in_the_log_axes_reproducibly(tmp_path, capsys):
    common = ["--duration", "20", "--lat", "30", "--body-frame", "FRD"]
    errs = ["--gyro-bias-deg-h", 36, 0, 0, "--accel-bias-mg", 0, 0, 2, "--gyro-scale-ppm", 1000]
    for name, seed in (("a", 1), ("b", 1), ("c", 2), ("clean", 1)):
        noise = ["--arw-deg-sqrt-h", 0.1, "--vrw-m-s-sqrt-h", 0.01] if name != "clean" else []
        extra = errs if name != "clean" else []
        argv = ["simulate", "--out", tmp_path / f"{name}.csv", "--seed", seed, *common]
        assert _run([*argv, *extra, *noise], capsys)[0] == 0
    raw = {k: np.loadtxt(tmp_path / f"{k}.csv", delimiter=",", skiprows=1) for k in "abc"}
    clean = np.loadtxt(tmp_path / "clean.csv", delimiter=",", skiprows=1)
    np.testing.assert_array_equal(raw["a"], raw["b"])  # same seed, same log
    assert np.abs(raw["a"][:, 1:] - raw["c"][:, 1:]).max() > 0  # another seed, other noise
    dt = 0.01
    # mean over 2000 samples: the noise averages to ARW / sqrt(T) = 0.1 deg/sqrt(h) /
    # sqrt(20 s) = 0.37 deg/h, so 36 deg/h on FRD x (forward) shows within 2 deg/h
    bias_dph = np.degrees((raw["a"][:, 1:4] - clean[:, 1:4]).mean(axis=0) / dt) * 3600
    np.testing.assert_allclose(bias_dph, [36.0, 0.0, 0.0], atol=2.0)
    # (the 1000 ppm gyro scale error adds 1e-3 x 15 deg/h of Earth rate: 0.015 deg/h)
    # FRD z (down) accelerometer: +2 mg; VRW 0.01 m/s/sqrt(h) / sqrt(20 s) ~ 4e-5 m/s^2 of
    # averaged noise, so 1e-4 m/s^2 (0.01 mg) bounds it and a wrong axis would be 2e-2 off
    acc = (raw["a"][:, 4:7] - clean[:, 4:7]).mean(axis=0) / dt
    np.testing.assert_allclose(acc, [0.0, 0.0, 2e-3 * 9.80665], atol=1e-4)
    truth = json.loads((tmp_path / "a_truth.json").read_text())
    assert truth["gyro_bias_deg_h"] == pytest.approx([36.0, 0.0, 0.0])
    assert truth["seed"] == 1 and truth["body_frame"] == "FRD"
    side = json.loads((tmp_path / "a.json").read_text())
    assert set(side) == set(io.SIDECAR_KEYS)  # nothing but the contract in the sidecar


def test_flags_stand_in_for_a_missing_sidecar_and_override_it(tmp_path, capsys):
    log = tmp_path / "log.csv"
    log.write_text("\n".join([_HEAD, *_good_rows()]) + "\n")
    site = ["--lat", 45, "--lon", 0, "--alt", 0, "--roll", 0, "--pitch", 0, "--heading", 0]
    rc, out, err = _run(["navigate", log, "--out", tmp_path / "n.csv", *site], capsys)
    assert rc == 0, err
    assert "bench: final position error" in out
    # the log is a clean bench at 45 deg: navigated there it stays at rest (1e-9 m/s: the
    # %.10e of the file rounds dv = 0.098 m/s by < 5e-12 m/s; 300 steps stay far below)
    assert np.abs(io.read_navigation(tmp_path / "n.csv")[:, 4:7]).max() < 1e-9
    # a flag overrides the sidecar: the wrong sidecar latitude is replaced by --lat
    (tmp_path / "log.json").write_text(json.dumps(dict(latitude_deg=10.0)))
    rc, _, err = _run(["navigate", log, "--out", tmp_path / "m.csv", *site], capsys)
    assert rc == 0, err
    np.testing.assert_allclose(io.read_navigation(tmp_path / "m.csv")[:, 1], 45.0, atol=1e-12)


def test_output_rate_writes_every_kth_state_of_the_full_rate_navigation(tmp_path, capsys):
    log = tmp_path / "b.csv"
    argv = ["simulate", "--out", log, "--duration", "12.34", "--heading", "40",
            "--gyro-bias-deg-h", 10, -5, 3, "--start-time", "100"]  # fmt: skip
    assert _run(argv, capsys)[0] == 0
    full, dec = tmp_path / "full.csv", tmp_path / "dec.csv"
    assert _run(["navigate", log, "--out", full], capsys)[0] == 0
    rc, out, err = _run(["navigate", log, "--out", dec, "--output-rate", 10], capsys)
    assert rc == 0, err
    assert "every 10th state" in out
    a, b = io.read_navigation(full), io.read_navigation(dec)
    # 1234 samples: rows 0, 10, ..., 1230 and the last one, 1234 (times on the log's clock)
    idx = list(range(0, 1234, 10)) + [1234]
    assert b.shape == (len(idx), 10)
    np.testing.assert_array_equal(b, a[idx])  # the same states, printed the same
    assert b[0, 0] == pytest.approx(100.0) and b[-1, 0] == pytest.approx(112.34)
    for bad, why in ((30, "not a whole multiple"), (0, "above 0"), (200, "at most")):
        rc, _, err = _run(["navigate", log, "--out", tmp_path / "x.csv", "--output-rate", bad],
                          capsys)  # fmt: skip
        assert rc == 2 and why in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "x.csv").exists()


def test_a_command_imports_only_its_own_module_but_help_lists_them_all():
    # matplotlib costs ~1 s at start-up; navigate never draws. A fresh interpreter, so that
    # what this test process has imported does not count.
    code = (
        "import sys\n"
        "from binscal_jax.cli import main as cli\n"
        "cli.build_parser(['navigate', 'x.csv', '--out', 'y.csv'])\n"
        "print('matplotlib' in sys.modules, 'binscal_jax.cli.demo' in sys.modules,"
        " 'binscal_jax.cli.navigate' in sys.modules)\n"
        "h = cli.build_parser().format_help()\n"
        "print(all(c in h for c in cli.COMMANDS))\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       env=dict(os.environ, JAX_PLATFORMS="cpu"), timeout=120)  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["False", "False", "True", "True"]


def test_the_600_s_ground_vehicle_drive_navigates_to_its_truth(tmp_path, capsys):
    # turns, slopes and stops (sim.trajectory.ground_vehicle_600s): a moving log, which no
    # static unit test may judge (its net turn reads as 47x the Earth rate). The bar:
    # 0.05 m horizontal and 5e-4 m/s from the truth (the mechanization makes ~1e-4 m).
    log, nav, truth = tmp_path / "drive.csv", tmp_path / "nav.csv", tmp_path / "truth.csv"
    assert cli.main(["simulate", "--kind", "trajectory", "--out", str(log), "--truth",
                     str(truth)]) == 0  # fmt: skip
    capsys.readouterr()
    assert cli.main(["navigate", str(log), "--out", str(nav)]) == 0
    cap = capsys.readouterr()
    assert cap.err == "" and "moving" in cap.out
    got, want = io.read_navigation(nav), io.read_navigation(truth)
    assert _horizontal(got, want).max() < 0.05
    assert np.abs(got[:, 4:7] - want[:, 4:7]).max() < 5e-4

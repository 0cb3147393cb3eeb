"""Hostile input at the command line: nothing a user can type destroys a file,
crashes with a traceback, or exits 0 with nonsense.

Every refusal is checked for the same four guarantees (`refused`): exit code 2, one line on
stderr that names the cause, no traceback, no input changed and nothing written. The
commands run in-process (`cli.main`) to keep the suite fast; two subprocess runs check the
real stderr (warnings, the last-resort guard).
"""

import gzip
import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import jax
import numpy as np
import pytest

from binscal_jax import io, units
from binscal_jax.cli import main as cli
from binscal_jax.nav import imu
from binscal_jax.sim import simulate

BIAS_DEG_H = (1.0, -2.0, 3.0)


def _write_bench(path: Path, duration_s: float, rate_hz: float, *, arw=0.0, lat=55.75, **meta):
    b = simulate.bench(lat, 37.6, 150.0)
    errs = imu.errors(gyro_bias_deg_h=list(BIAS_DEG_H), arw_deg_sqrt_h=arw)
    t, dth, dv = simulate.bench_record(b, duration_s, rate_hz, errs, jax.random.key(1))
    side = dict(latitude_deg=lat, longitude_deg=37.6, altitude_m=150.0, roll_deg=0.0,
                pitch_deg=0.0, heading_deg=0.0, **meta)  # fmt: skip
    n = dth.shape[0]
    time = np.arange(1, n + 1) / rate_hz
    io.write_imu_log(path, time, np.asarray(dth), np.asarray(dv), side)


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    """bench.csv: 400 s at 100 Hz, biases BIAS_DEG_H, no noise; nav.csv: 30 s; slow.csv:
    2000 s at 0.3 Hz; s10.csv: 2000 s at 0.1 Hz; passports and a truth file."""
    d = tmp_path_factory.mktemp("hostile")
    _write_bench(d / "bench.csv", 400.0, 100.0)
    _write_bench(d / "nav.csv", 30.0, 100.0)
    _write_bench(d / "slow.csv", 2001.0, 0.3)
    _write_bench(d / "s10.csv", 2000.0, 0.1)
    p = dict(gyro_bias_deg_h=list(BIAS_DEG_H), gyro_bias_std_deg_h=[0.1] * 3,
             body_frame="RFU", method="control", gains=None, window_s=[0, 1])  # fmt: skip
    (d / "p.json").write_text(json.dumps(p))
    (d / "truth.csv").write_text(",".join(io.NAVIGATION_COLUMNS) + "\n")  # header only
    return d


def snapshot(d: Path) -> dict:
    return {
        p.name: hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(d.rglob("*"))
        if p.is_file() and not p.is_symlink()
    }


def run(argv, capsys, cwd: Path):
    old = Path.cwd()
    os.chdir(cwd)
    try:
        rc = cli.main([str(a) for a in argv])
    finally:
        os.chdir(old)
    out, err = capsys.readouterr()
    return rc, out, err


def refused(argv, capsys, cwd: Path, *needles):
    """Run `argv` in `cwd`; assert the four guarantees of a refusal and that the one line
    contains every needle. Returns the line."""
    before = snapshot(cwd)
    rc, out, err = run(argv, capsys, cwd)
    assert rc == 2, (argv, rc, out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    for n in needles:
        assert n.lower() in lines[0].lower(), (n, lines[0])
    assert snapshot(cwd) == before, "an input was changed or something was written"
    return lines[0]


# --------------------------------------------------------------------------------------------
# 1. Outputs that would destroy inputs


@pytest.mark.parametrize(
    "argv, needles",
    [
        (["calibrate", "bench.csv", "--out", "bench.json"], ["sidecar", "bench.json"]),
        (["calibrate", "bench.csv", "--out", "bench.csv"], ["--out", "input"]),
        (["calibrate", "bench.csv", "--out", "./sub/../bench.csv"], ["input"]),
        (["calibrate", "bench.csv", "--out", "x.png", "--plot", "x.png"], ["same file"]),
        (["calibrate", "bench.csv", "--plot", "bench.json"], ["format"]),
        (["calibrate", "bench.csv", "nav.csv", "--out", "nav.json"], ["sidecar of nav.csv"]),
        (["calibrate", "bench.csv", "--out", "sub"], ["folder"]),
        (["calibrate", "bench.csv", "--out", "nowhere/p.json"], ["does not exist"]),
        (["calibrate", "bench.csv", "--out", "/dev/null"], ["not a regular file"]),
        (["calibrate", "bench.csv", "bench.csv", "--plot", "f.png"], ["same file"]),
        (["navigate", "nav.csv", "--out", "p.json", "--passport", "p.json"], ["--passport"]),
        (["navigate", "nav.csv", "--out", "truth.csv", "--truth", "truth.csv"], ["--truth"]),
        (["navigate", "nav.csv", "--out", "nav.json"], ["sidecar"]),
        (["navigate", "nav.csv", "--out", "nav.csv"], ["input"]),
        (["simulate", "--out", "s.csv", "--truth", "s.csv"], ["same file"]),
        (["simulate", "--out", "s.csv", "--truth", "s.csv.gz"], ["same file", "s.json"]),
        (["simulate", "--out", "p.csv", "--kind", "trajectory", "--route", "p.json"], ["--route"]),
        (["simulate", "--out", "sub"], [".csv"]),
        (["simulate", "--out", "s.csv", "--truth", "dir.csv"], ["--truth", "folder"]),
    ],
)
def test_output_that_would_destroy_an_input_is_refused(logs, capsys, argv, needles):
    (logs / "sub").mkdir(exist_ok=True)
    (logs / "dir.csv").mkdir(exist_ok=True)
    refused(argv, capsys, logs, *needles)


def test_symlink_and_hard_link_to_an_input_are_refused(logs, capsys):
    (logs / "link.json").unlink(missing_ok=True)
    (logs / "hard.json").unlink(missing_ok=True)
    (logs / "link.json").symlink_to(logs / "bench.json")
    os.link(logs / "bench.csv", logs / "hard.json")
    try:
        refused(["calibrate", "bench.csv", "--out", "link.json"], capsys, logs, "same file")
        refused(["calibrate", "bench.csv", "--out", "hard.json"], capsys, logs, "same file")
    finally:
        (logs / "link.json").unlink()
        (logs / "hard.json").unlink()


def test_gz_log_sidecar_is_protected_even_when_absent(tmp_path, capsys):
    _write_bench(tmp_path / "a.csv.gz", 30.0, 100.0)
    (tmp_path / "a.json").unlink()  # no sidecar: writing a.json would create one
    refused(["calibrate", "a.csv.gz", "--lat", "55", "--heading", "0", "--out", "a.json"],
            capsys, tmp_path, "sidecar")  # fmt: skip


@pytest.mark.skipif(os.geteuid() == 0, reason="root can write into a read-only folder")
def test_unwritable_folder_is_found_before_the_work(logs, capsys, tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        refused(["calibrate", str(logs / "bench.csv"), "--out", str(ro / "p.json")], capsys,
                tmp_path, "not writable")  # fmt: skip
    finally:
        ro.chmod(0o700)


def test_demo_refuses_a_file_as_its_figures_folder(tmp_path, capsys):
    (tmp_path / "figs").write_text("x")
    refused(["demo", "--out-dir", "figs"], capsys, tmp_path, "--out-dir", "not a folder")


def test_demo_outside_a_checkout_writes_under_the_current_directory(tmp_path, monkeypatch):
    monkeypatch.delenv("BINSCAL_FIGURES_DIR", raising=False)
    monkeypatch.chdir(tmp_path)
    assert io.figures_dir() == tmp_path / "figures"
    assert io.figures_dir("elsewhere") == Path("elsewhere")
    # inside the checkout (this test file's repository): its figures/
    root = Path(__file__).resolve().parents[1]
    monkeypatch.chdir(root / "tests")
    assert io.figures_dir() == root / "figures"
    # a foreign project with its own pyproject.toml is not ours
    (tmp_path / "pyproject.toml").write_text("[project]\nname='other'\n")
    (tmp_path / "src").mkdir()
    monkeypatch.chdir(tmp_path / "src")
    assert io.figures_dir() == tmp_path / "src" / "figures"


def test_a_note_of_the_log_reader_does_not_make_a_refusal_two_lines(tmp_path, capsys):
    # A millisecond clock declared by --rate is read with a note ("read as milliseconds");
    # a refusal that follows must still be the only line on stderr (found by the hostile
    # property test: note + error), and a run that succeeds still prints the note.
    _write_bench(tmp_path / "ms.csv", 100.0, 100.0)
    log = io.read_imu_log(tmp_path / "ms.csv", quiet=True)
    io.write_imu_log(tmp_path / "ms.csv", 1000.0 * log.time, log.dtheta, log.dv,
                     json.loads((tmp_path / "ms.json").read_text()))  # fmt: skip
    args = ["calibrate", "ms.csv", "--rate", "100", "--heading", "0"]
    refused([*args, "--align-s", "90", "--control-s", "60"], capsys, tmp_path, "--align-s")
    rc, _, err = run([*args, "--align-s", "60", "--control-s", "30", "--settle-s", "10"],
                     capsys, tmp_path)  # fmt: skip
    assert rc == 0 and "read as milliseconds" in err, err


# --------------------------------------------------------------------------------------------
# 2. Exit 0 with nonsense


def test_gains_unstable_at_the_log_rate_are_refused_with_the_limit(logs, capsys):
    # The azimuth loop steps Phi_U by (1 - K3 dt) each sample: stable only for K3 < 2/dt,
    # 200 1/s at 100 Hz, 0.6 1/s at 0.3 Hz (the horizontal loops are stable there).
    line = refused(["calibrate", "bench.csv", "--k3", "1000"], capsys, logs, "unstable")
    assert "K3 < 200 " in line, line
    line = refused(["calibrate", "slow.csv"], capsys, logs, "unstable", "0.3 Hz")
    assert "K3 < 0.6 " in line, line


def test_windows_that_round_to_nothing_are_refused(logs, capsys):
    refused(["calibrate", "bench.csv", "--align-s", "0.001"], capsys, logs, "--align-s", "sample")
    refused(["calibrate", "bench.csv", "--control-s", "0.004"], capsys, logs, "--control-s")
    refused(["calibrate", "bench.csv", "--settle-s", "59.995"], capsys, logs, "10")


def test_pole_is_refused_and_89_5_calibrates(logs, capsys, tmp_path):
    refused(["calibrate", "bench.csv", "--lat", "90"], capsys, logs, "--lat", "89.5", "pole")
    refused(["calibrate", "bench.csv", "--lat", "-90"], capsys, logs, "pole")
    _write_bench(tmp_path / "p.csv", 360.0, 100.0, lat=89.5)
    rc, out, err = run(["calibrate", "p.csv"], capsys, tmp_path)
    assert rc == 0, err
    est = np.array(json.loads(out)["gyro_bias_deg_h"])
    # Noise-free log: the only error is the method's own at 89.5 deg (measured 0.003 deg/h
    # in z, from tan(L) couplings); 0.02 deg/h is far below the 5000 deg/h at the pole.
    np.testing.assert_allclose(est, BIAS_DEG_H, atol=0.02)


def test_perfect_imu_from_simulate_defaults_calibrates_to_zero(tmp_path, capsys):
    rc, _, err = run(["simulate", "--out", "p.csv", "--duration", "370"], capsys, tmp_path)
    assert rc == 0, err
    rc, out, err = run(["calibrate", "p.csv"], capsys, tmp_path)
    assert rc == 0, err
    pp = json.loads(out)
    # A perfect IMU has zero effective bias; float64 rounding of the increments leaves
    # ~1e-9 deg/h, below the passport's 1e-6 rounding. Its noise is exactly zero.
    assert pp["gyro_bias_deg_h"] == [0.0, 0.0, 0.0]
    assert pp["gyro_bias_std_deg_h"] == [0.0, 0.0, 0.0]


def test_passport_in_another_body_frame_is_converted(logs, capsys, tmp_path):
    # The same biases written in FRD axes (x fwd = RFU y, y right = RFU x, z down = -RFU z)
    # must navigate exactly as the RFU passport does.
    shutil.copy(logs / "nav.csv", tmp_path / "nav.csv")
    shutil.copy(logs / "nav.json", tmp_path / "nav.json")
    b = BIAS_DEG_H
    for name, bias, frame in (("rfu", b, "RFU"), ("frd", (b[1], b[0], -b[2]), "FRD")):
        p = dict(gyro_bias_deg_h=list(bias), gyro_bias_std_deg_h=[0.1] * 3, body_frame=frame,
                 method="control", gains=None, window_s=[0, 1])  # fmt: skip
        (tmp_path / f"{name}.json").write_text(json.dumps(p))
        rc, _, err = run(["navigate", "nav.csv", "--passport", f"{name}.json", "--out",
                          f"{name}_nav.csv"], capsys, tmp_path)  # fmt: skip
        assert rc == 0, err
    a = io.read_navigation(tmp_path / "rfu_nav.csv")
    c = io.read_navigation(tmp_path / "frd_nav.csv")
    np.testing.assert_array_equal(a, c)
    # and with the biases removed the bench stays put (a wrong axis would leave 1-3 deg/h)
    rc, _, err = run(["navigate", "nav.csv", "--out", "raw.csv"], capsys, tmp_path)
    raw = io.read_navigation(tmp_path / "raw.csv")
    assert np.abs(a[-1, 7:9]).max() < 0.1 * np.abs(raw[-1, 7:9]).max()


def test_absurd_velocity_and_ms_clock_are_refused(logs, capsys, tmp_path):
    refused(["navigate", "nav.csv", "--velocity", "1e308", "0", "0", "--out", "n.csv"],
            capsys, logs, "--velocity")  # fmt: skip
    # a millisecond clock without a declared rate reads as a 0.1 Hz log
    lines = (logs / "nav.csv").read_text().splitlines()
    rows = [lines[0]]
    for ln in lines[1:]:
        f = ln.split(",")
        rows.append(",".join([f"{float(f[0]) * 1000:.6f}", *f[1:]]))
    (tmp_path / "ms.csv").write_text("\n".join(rows) + "\n")
    side = json.loads((logs / "nav.json").read_text())
    side.pop("sample_rate_hz")
    (tmp_path / "ms.json").write_text(json.dumps(side))
    refused(["navigate", "ms.csv", "--out", "n.csv"], capsys, tmp_path, "millisecond", "--rate")


def test_simulate_wraps_a_huge_heading_into_what_the_reader_accepts(tmp_path, capsys):
    rc, _, err = run(["simulate", "--out", "h.csv", "--duration", "2", "--heading", "1e9",
                      "--roll", "190"], capsys, tmp_path)  # fmt: skip
    assert rc == 0, err
    log = io.read_imu_log(tmp_path / "h.csv")
    assert log.heading_deg == pytest.approx(1e9 % 360.0)
    assert log.roll_deg == pytest.approx(-170.0)


# --------------------------------------------------------------------------------------------
# 3. Tracebacks


@pytest.mark.parametrize(
    "argv, needles",
    [
        (["simulate", "--out", "s.csv", "--duration", "nan"], ["--duration"]),
        (["simulate", "--out", "s.csv", "--duration", "inf"], ["--duration"]),
        (["simulate", "--out", "s.csv", "--duration", "1e12"], ["--duration", "samples"]),
        (["simulate", "--out", "s.csv", "--heading", "nan"], ["--heading"]),
        (["simulate", "--out", "s.csv", "--start-time", "1e300"], ["--start-time"]),
        (["simulate", "--out", "s.csv", "--seed", "-1"], ["--seed"]),
        (["simulate", "--out", "s.csv", "--arw-deg-sqrt-h", "inf"], ["--arw"]),
        (["simulate", "--out", "s.csv", "--gyro-bias-deg-h", "1e300"], ["reader"]),
        (["simulate", "--out", "s.csv", "--pitch", "100"], ["--pitch"]),
        (["navigate", "nav.csv", "--align-s", "0.001", "--out", "n.csv"], ["--align-s"]),
        (["navigate", "nav.csv", "--align-s", "nan", "--out", "n.csv"], ["--align-s"]),
        (["navigate", "nav.csv", "--truth", "truth.csv", "--out", "n.csv"], ["header only"]),
        (["navigate", "nav.csv", "--passport", "sub", "--out", "n.csv"], ["folder"]),
        (["calibrate", "bench.csv", "--settle-s", "nan"], ["--settle-s"]),
    ],
)
def test_no_traceback(logs, capsys, argv, needles):
    (logs / "sub").mkdir(exist_ok=True)
    refused(argv, capsys, logs, *needles)


def test_usage_error_is_one_line(logs, capsys):
    before = snapshot(logs)
    with pytest.raises(SystemExit) as e:
        run(["calibrate", "bench.csv", "--k3", "x"], capsys, logs)
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "--k3" in err and "--help" in err, err
    assert snapshot(logs) == before


def test_route_with_bad_values_is_refused(tmp_path, capsys):
    (tmp_path / "r.json").write_text(json.dumps([{"duration_s": "ten"}]))
    refused(["simulate", "--kind", "trajectory", "--route", "r.json", "--out", "t.csv"],
            capsys, tmp_path, "duration_s")  # fmt: skip
    (tmp_path / "r.json").write_text(json.dumps([{"duration_s": 10, "speed_m_s": float("nan")}]))
    refused(["simulate", "--kind", "trajectory", "--route", "r.json", "--out", "t.csv"],
            capsys, tmp_path, "speed_m_s")  # fmt: skip


def test_unexpected_exception_is_one_line_and_debug_shows_it(logs, capsys, monkeypatch):
    from binscal_jax.cli import calibrate as cmd

    def boom(*a, **k):
        raise RuntimeError("simulated bug")

    monkeypatch.setattr(cmd, "_calibrate_one", boom)
    monkeypatch.delenv("BINSCAL_DEBUG", raising=False)
    rc, _, err = run(["calibrate", "bench.csv"], capsys, logs)
    assert rc not in (0, 2)
    assert len(err.strip().splitlines()) == 1 and "bug" in err and "calibrate" in err
    assert "Traceback" not in err
    monkeypatch.setenv("BINSCAL_DEBUG", "1")
    with pytest.raises(RuntimeError, match="simulated bug"):
        run(["calibrate", "bench.csv"], capsys, logs)


def test_real_stderr_is_one_line_in_a_subprocess(logs):
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1]))
    env.pop("BINSCAL_DEBUG", None)
    r = subprocess.run(
        [sys.executable, "-m", "binscal_jax.cli", "navigate", "nav.csv", "--velocity", "1e308",
         "1e308", "0", "--out", "n.csv"],
        cwd=logs, capture_output=True, text=True, env=env, timeout=120,
    )  # fmt: skip
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr  # no RuntimeWarning lines


# --------------------------------------------------------------------------------------------
# 4. Misleading messages


def test_messages_name_the_real_cause(logs, capsys, tmp_path):
    text = (logs / "nav.csv").read_text()
    (tmp_path / "u16.csv").write_bytes(text.encode("utf-16"))
    refused(["navigate", "u16.csv", "--out", "n.csv"], capsys, tmp_path, "UTF-16")
    (tmp_path / "tc.csv").write_text("\n".join(ln + "," for ln in text.splitlines()) + "\n")
    line = refused(["navigate", "tc.csv", "--out", "n.csv"], capsys, tmp_path, "comma")
    assert "''" not in line
    for name in ("u16.json", "tc.json"):
        shutil.copy(logs / "nav.json", tmp_path / name)
    refused(["navigate", "tc.csv", "--out", "n.csv"], capsys, tmp_path, "comma")
    refused(["calibrate", "bench.csv", "--rate", "0"], capsys, logs, "--rate")
    # traditional on what --start-s leaves
    refused(["calibrate", "bench.csv", "--method", "traditional", "--start-s", "100"],
            capsys, logs, "--start-s")  # fmt: skip


def test_ten_second_samples_are_named_as_the_cause(logs, capsys):
    # paper gains at 0.1 Hz: unstable (K3 dt = 10)
    refused(["calibrate", "s10.csv"], capsys, logs, "unstable", "10 s")
    # stable slow gains, explicit settle: the 60 s window holds 6 samples
    line = refused(["calibrate", "s10.csv", "--k1", "0.01", "--k2", "1e-4", "--k3", "0.01",
                    "--settle-s", "0"], capsys, logs, "sample interval of 10 s")  # fmt: skip
    assert "--control-s" in line
    # stable slow gains, default settle: it names the sampling and the gains
    refused(["calibrate", "s10.csv", "--k1", "0.01", "--k2", "1e-4", "--k3", "0.01"],
            capsys, logs, "sampled every 10 s", "--control-s")  # fmt: skip


def test_json_lines_passport_names_the_line_of_the_log(logs, capsys, tmp_path):
    rows = [dict(gyro_bias_deg_h=[0, 0, 0], gyro_bias_std_deg_h=[0, 0, 0], body_frame="RFU",
                 method="control", gains=None, window_s=[0, 1], log=str(logs / g))
            for g in ("bench.csv", "nav.csv")]  # fmt: skip
    (tmp_path / "pp.json").write_text("\n".join(json.dumps(r) for r in rows) + "\n")
    refused(["navigate", str(logs / "nav.csv"), "--passport", "pp.json", "--out", "n.csv"],
            capsys, tmp_path, "2 passports", "line 2", "nav.csv")  # fmt: skip


# --------------------------------------------------------------------------------------------
# 5. Lossy or wrong outputs


def test_dotted_log_names_get_distinct_figures_in_the_suffix_format(logs, capsys, tmp_path):
    for day in ("day1", "day2"):
        shutil.copy(logs / "bench.csv", tmp_path / f"bench.{day}.csv")
        shutil.copy(logs / "bench.json", tmp_path / f"bench.{day}.json")
    rc, _, err = run(["calibrate", "bench.day1.csv", "bench.day2.csv", "--plot", "f.pdf",
                      "--out", "pp.json"], capsys, tmp_path)  # fmt: skip
    assert rc == 0, err
    for day in ("day1", "day2"):
        assert (tmp_path / f"f_bench.{day}.pdf").read_bytes()[:5] == b"%PDF-"
    lines = (tmp_path / "pp.json").read_text().splitlines()
    assert len(lines) == 2
    for ln in lines:  # strict JSON, estimates near the truth (noise-free logs)
        est = json.loads(ln, parse_constant=lambda c: pytest.fail(f"non-JSON {c}"))
        np.testing.assert_allclose(est["gyro_bias_deg_h"], BIAS_DEG_H, atol=0.02)
    refused(["calibrate", "bench.day1.csv", "--plot", "f.xyz"], capsys, tmp_path, "format")


def test_gzip_truth_and_log_from_simulate_read_back(tmp_path, capsys):
    from binscal_jax.nav import earth

    # the same noisy bench written twice, compressed and plain (the seed fixes the noise)
    sim = ["simulate", "--duration", "2", "--seed", "3", "--gyro-bias-deg-h", "1", "-2", "3",
           "--arw-deg-sqrt-h", "0.001"]  # fmt: skip
    for out in ("g.csv.gz", "p.csv"):
        rc, _, err = run([*sim, "--out", out], capsys, tmp_path)
        assert rc == 0, err
    # compressed, log and truth are byte for byte the plain files' text
    for gz, plain in (("g.csv.gz", "p.csv"), ("g_truth.csv.gz", "p_truth.csv")):
        assert gzip.decompress((tmp_path / gz).read_bytes()) == (tmp_path / plain).read_bytes()
    # read back, they give the plain files' values to the bit
    g, p = io.read_imu_log(tmp_path / "g.csv.gz"), io.read_imu_log(tmp_path / "p.csv")
    assert g.n == p.n == 200 and g.dt == p.dt
    for a, b in ((g.time, p.time), (g.dtheta, p.dtheta), (g.dv, p.dv)):
        np.testing.assert_array_equal(a, b)
    truth = io.read_navigation(tmp_path / "g_truth.csv.gz")
    np.testing.assert_array_equal(truth, io.read_navigation(tmp_path / "p_truth.csv"))
    # and they agree with the truth: the bench rests where the sidecar puts it, and the
    # log's mean rate minus the Earth rate (level, facing north, RFU axes) is the true bias
    # of g_truth.json to the noise of a 2 s mean, ARW / sqrt(2 s) = 0.042 deg/h (4 sigma:
    # 0.17 deg/h; a row lost or a digit changed in either file fails above)
    np.testing.assert_allclose(truth[:, 1:7], [[55.75, 37.62, 150.0, 0.0, 0.0, 0.0]] * len(truth),
                               rtol=0, atol=1e-9)  # fmt: skip
    assert truth[0, 0] == 0.0 and truth[-1, 0] == pytest.approx(g.time[-1], abs=1e-9)
    true = json.loads((tmp_path / "g_truth.json").read_text())
    lat = np.radians(55.75)
    w_ie = earth.RATE * np.array([0.0, np.cos(lat), np.sin(lat)])
    est = (g.dtheta.mean(axis=0) / g.dt - w_ie) / units.DEG_PER_H
    np.testing.assert_allclose(est, true["gyro_bias_deg_h"], rtol=0, atol=0.17)


def test_navigation_into_the_pole_region_is_refused(logs, capsys):
    # 300 m/s north for 30 s from 89.45 deg: 9 km = 0.081 deg, past the 89.5 deg limit
    refused(["navigate", "nav.csv", "--lat", "89.45", "--velocity", "0", "300", "0", "--out",
             "n.csv"], capsys, logs, "latitude", "89.5", "--velocity")  # fmt: skip


def test_negative_numbers_in_exponent_notation_are_values(logs, capsys):
    # argparse alone takes "-1e6" for a flag ("expected one argument": the wrong cause)
    refused(["calibrate", "bench.csv", "--k1", "-1e6"], capsys, logs, "--k1 must be a positive")
    refused(["calibrate", "bench.csv", "--k2", "-inf"], capsys, logs, "--k2 must be a positive")

"""`binscal calibrate` on logs in the contract format: passports, JSON Lines, frames, errors."""

import json
from pathlib import Path

import jax
import numpy as np
import pytest

from binscal_jax import io, units
from binscal_jax.calib import calibrate
from binscal_jax.cli import main as cli
from binscal_jax.model.statespace import gm_mean_variance as statespace_gm
from binscal_jax.nav import earth, imu, rotations
from binscal_jax.nav.rotations import body_to_rfu
from binscal_jax.sim import simulate

D = units.DEG_PER_H
SHARED = Path(__file__).resolve().parents[2] / "shared"
RLG_LOG = SHARED / "data" / "real" / "psins_lasergyro_static_1847s.csv.gz"


def _write_bench_log(path, seed, *, frame="RFU", heading_deg=0.0, tilt=(0.0, 0.0), t0=1000.0):
    b = simulate.bench(
        55.75, 37.62, 150.0, roll_deg=tilt[0], pitch_deg=tilt[1], heading_deg=heading_deg
    )
    errs = simulate.bins_tek_errors(jax.random.key(seed))
    t, th, dv = simulate.bench_record(b, 360.0, 100.0, errs, jax.random.key(100 + seed))
    meta = dict(
        latitude_deg=55.75,
        longitude_deg=37.62,
        altitude_m=150.0,
        roll_deg=tilt[0],
        pitch_deg=tilt[1],
        heading_deg=heading_deg,
        sample_rate_hz=100.0,
        true_gyro_bias_deg_h=[0.0, 0.0, 0.0],
    )  # an extra key the tools must ignore
    io.write_imu_log(
        path, np.asarray(t) + t0, np.asarray(th), np.asarray(dv), meta, body_frame=frame
    )
    b_eff_rfu = np.asarray(calibrate.effective_bias(errs, b.c_nb, b.lat)) / D
    return b_eff_rfu @ body_to_rfu(frame)  # in the log's axes


def test_several_logs_print_one_passport_per_line_in_input_order(tmp_path, capsys):
    truths = []
    paths = []
    for i, (frame, heading) in enumerate([("RFU", 0.0), ("FRD", 37.0), ("FLU", 200.0)]):
        p = tmp_path / f"bench{i}.csv.gz"
        truths.append(_write_bench_log(p, i + 1, frame=frame, heading_deg=heading))
        paths.append(str(p))
    assert cli.main(["calibrate", *paths]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 3
    for line, truth, frame, path in zip(lines, truths, ["RFU", "FRD", "FLU"], paths):
        p = json.loads(line)
        for key in (
            "gyro_bias_deg_h",
            "gyro_bias_std_deg_h",
            "body_frame",
            "method",
            "gains",
            "window_s",
        ):
            assert key in p
        assert p["body_frame"] == frame and p["log"] == path
        # 0.35 deg/h: the single-log bar (3.7 sigma of the 0.095 deg/h limit)
        np.testing.assert_allclose(p["gyro_bias_deg_h"], truth, atol=0.35)
        # the averaging window in the log's own clock (which starts at 1000 s)
        assert p["window_s"] == pytest.approx([1000.0 + 300.0 + 20.0, 1000.0 + 360.0])


def test_out_writes_the_passport_and_plot_draws_the_control_window(tmp_path, capsys, monkeypatch):
    from matplotlib.collections import LineCollection
    from matplotlib.figure import Figure

    drawn = []  # the figures the command saves, to read their axes' data
    save = Figure.savefig
    monkeypatch.setattr(Figure, "savefig", lambda f, *a, **k: (drawn.append(f), save(f, *a, **k)))
    log = tmp_path / "b.csv"
    truth = _write_bench_log(log, 4, tilt=(1.0, -0.7), heading_deg=37.0)
    out, fig = tmp_path / "p.json", tmp_path / "f.png"
    assert cli.main(["calibrate", str(log), "--out", str(out), "--plot", str(fig)]) == 0
    assert capsys.readouterr().out == ""
    p = json.loads(out.read_text())
    np.testing.assert_allclose(p["gyro_bias_deg_h"], truth, atol=0.35)
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # The figure draws the control window: 60 s of read-out from the control start (the
    # log's 1300 s), the averaging window (the passport's window_s, shaded) and on it each
    # axis's estimate; the right column zooms on that window.
    (f,) = drawn
    t_ctrl = 1000.0 + 300.0
    a, b = (w - t_ctrl for w in p["window_s"])  # 20, 60 s since the control start
    rows = np.array(f.axes[:6]).reshape(3, 2)
    for i, (whole, zoom) in enumerate(rows):
        for ax in (whole, zoom):
            t = ax.lines[0].get_xdata()
            assert t[0] == pytest.approx(0.0, abs=0.011)  # to a 100 Hz sample
            assert t[-1] == pytest.approx(60.0, abs=0.011)
            (span,) = ax.patches
            assert (span.get_x(), span.get_x() + span.get_width()) == pytest.approx((a, b))
            (est,) = [c for c in ax.collections if isinstance(c, LineCollection)]
            (x0, y0), (x1, y1) = est.get_segments()[0]
            assert (x0, x1) == pytest.approx((a, b))
            # the passport rounds to 1e-6 deg/h
            assert y0 == y1 == pytest.approx(p["gyro_bias_deg_h"][i], abs=2e-6)
        assert zoom.get_xlim() == pytest.approx((a, b))


def test_flags_override_the_sidecar(tmp_path, capsys):
    log = tmp_path / "b.csv"
    _write_bench_log(log, 5, heading_deg=0.0)
    assert cli.main(["calibrate", str(log)]) == 0
    good = json.loads(capsys.readouterr().out)
    # A wrong reference heading of psi = 5 deg (the bench faces north, level, RFU axes)
    # moves the Earth rate the method subtracts: it expects Omega_h = Omega cos(lat) along
    # (x, y) = (-sin psi, cos psi), the gyros sense it along (0, 1), so the estimate
    # shifts by Omega_h (sin psi, 1 - cos psi, 0) = (+0.738, +0.032, 0) deg/h.
    assert cli.main(["calibrate", str(log), "--heading", "5"]) == 0
    bad = json.loads(capsys.readouterr().out)
    psi, omega_h = np.radians(5.0), earth.RATE * np.cos(np.radians(55.75)) / D
    expected = omega_h * np.array([np.sin(psi), 1.0 - np.cos(psi), 0.0])
    shift = np.array(bad["gyro_bias_deg_h"]) - np.array(good["gyro_bias_deg_h"])
    # Both runs read the same samples, so the noise (0.1 deg/h) cancels in the shift; what
    # is left is the loops' response to the azimuth error beyond this projection, second
    # order in the 0.087 rad error: sin^2(5 deg) x 0.74 deg/h = 0.006 deg/h at most.
    # 0.01 deg/h tells 5 deg from 5 rad (-8 deg/h in x), from the flag ignored (0) and
    # from a sign error (-0.74).
    np.testing.assert_allclose(shift, expected, atol=0.01)


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--control-s", "4000"], "shorter than --start-s 0 + --align-s 300 + --control-s 4000"),
        (["--settle-s", "70"], "--settle-s 70 must lie in"),
        (["--k2", "-1"], "--k2 must be a positive number"),
        (["--body-frame", "NED"], "NED"),
        (["--bias-instability-deg-h", "0.1", "0.2", "--corr-time-s", "100"], "or three (E, N"),
        (["--bias-instability-deg-h", "0", "0", "-1", "--corr-time-s", "100"], "finite and >= 0"),
    ],
)
def test_bad_requests_are_one_clear_line_and_nothing_is_written(tmp_path, capsys, extra, message):
    log = tmp_path / "b.csv"
    _write_bench_log(log, 6)
    out = tmp_path / "p.json"
    assert cli.main(["calibrate", str(log), "--out", str(out), *extra]) != 0
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not out.exists()


def test_a_yaw_creep_prior_on_u_alone_widens_only_the_z_sigma(tmp_path, capsys):
    # `--bias-instability-deg-h 0 0 X`: a wander of the navigation frame's U axis alone (a
    # slow yaw creep of the base). On a level bench the body z axis is U, so the window
    # read-out's z 1-sigma gains the creep's mean over the averaging window against the
    # constant bias (0.05 deg/h, tau 600 s over 40 s: sqrt(gm_mean_variance) = 0.048 deg/h)
    # while x and y keep the bare 1-sigma: what reaches them is the levelled attitude's
    # tilt (~1e-5 rad) times the creep, and the transient correction's coupling of z into
    # x, y, both below 1e-3 of the x, y 1-sigma here.
    log = tmp_path / "b.csv"
    _write_bench_log(log, 8)
    assert cli.main(["calibrate", str(log)]) == 0
    bare = json.loads(capsys.readouterr().out)
    flags = ["--bias-instability-deg-h", "0", "0", "0.05", "--corr-time-s", "600"]
    assert cli.main(["calibrate", str(log), *flags]) == 0
    p = json.loads(capsys.readouterr().out)
    assert p["gyro_bias_deg_h"] == bare["gyro_bias_deg_h"]
    np.testing.assert_allclose(
        p["gyro_bias_std_deg_h"][:2], bare["gyro_bias_std_deg_h"][:2], rtol=1e-3
    )
    creep = np.sqrt(statespace_gm(0.05, 600.0, 40.0))
    z, z0 = p["gyro_bias_std_deg_h"][2], bare["gyro_bias_std_deg_h"][2]
    assert np.sqrt(z**2 - z0**2) == pytest.approx(creep, rel=0.05)
    assert p["noise_model"]["bias_instability_deg_h"] == pytest.approx([0.0, 0.0, 0.05])


def test_traditional_method_on_a_short_log_says_why_and_names_the_file(tmp_path, capsys):
    log = tmp_path / "short.csv"
    _write_bench_log(log, 8)  # 360 s: far below half a Schuler period of free run
    assert cli.main(["calibrate", str(log), "--method", "traditional"]) != 0
    err = capsys.readouterr().err.strip()
    assert err.startswith("binscal calibrate: error: short.csv: record too short")
    assert "Schuler" in err and len(err.splitlines()) == 1


def test_one_bad_log_among_several_writes_nothing(tmp_path, capsys):
    good = tmp_path / "good.csv"
    _write_bench_log(good, 7)
    bad = tmp_path / "bad.csv"
    bad.write_text("time,theta_x\n0.01,0.0\n")
    out = tmp_path / "p.jsonl"
    assert cli.main(["calibrate", str(good), str(bad), "--out", str(out)]) != 0
    assert "bad.csv" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.skipif(not RLG_LOG.exists(), reason="../shared/data/real is not present")
def test_recorded_ring_laser_gyro_log_gives_consistent_estimates_in_quiet_windows(capsys):
    # The parked-vehicle RLG record (see shared/data/real/README.md): quiet windows
    # 630-960 s and 1050-1500 s. Estimates from different windows must agree within 3x
    # their reported 1-sigma (combined: 0.3 % per pair and axis for an honest sigma), and
    # that 1-sigma must stay useful (< 1 deg/h). The chi2 bar of the sigma is in
    # tests/test_calibrate.py.
    est, std = [], []
    for start in (630, 800, 1050, 1300):
        args = [
            "calibrate",
            str(RLG_LOG),
            "--heading",
            "90.6",
            "--start-s",
            str(start),
            "--align-s",
            "60",
            "--control-s",
            "60",
        ]
        assert cli.main(args) == 0
        p = json.loads(capsys.readouterr().out)
        est.append(p["gyro_bias_deg_h"])
        std.append(p["gyro_bias_std_deg_h"])
    est, std = np.array(est), np.array(std)
    assert np.all(std < 1.0)
    for i in range(len(est)):
        for j in range(i + 1, len(est)):
            assert np.all(np.abs(est[i] - est[j]) < 3.0 * np.hypot(std[i], std[j]))
    # An independent estimate: the plain mean body rate over each whole quiet window minus
    # the Earth rate in the levelled frame (heading 90.6 deg), no loop, no mechanization.
    # On this rocking base it keeps the base rotation the gyros sense over its window (the
    # control loops cancel it against the accelerometers): it differs from the control
    # estimates by ~0.1 deg/h in x here. Its own 1-sigma is that of the static average over
    # the same stretch (`average.calibrate_average`, whose 1-sigma the chi^2 test of
    # test_calibrate.py checks on this log, as it does the control read-out's).
    from binscal_jax.calib import average

    log = io.read_imu_log(RLG_LOG)
    lat = np.radians(log.lat_deg)
    llh = np.array([lat, np.radians(log.lon_deg), log.alt_m])
    indep, indep_std = [], []
    for a, b in ((630.0, 960.0), (1050.0, 1500.0)):
        i0, i1 = (int(round((x - (log.time[0] - log.dt)) / log.dt)) for x in (a, b))
        f = log.dv[i0:i1].mean(axis=0)
        pitch, roll = np.arctan2(f[1], np.hypot(f[0], f[2])), np.arctan2(-f[0], f[2])
        c_nb = np.asarray(rotations.dcm_from_euler(roll, pitch, np.radians(90.6)))
        w_ie_n = earth.RATE * np.array([0.0, np.cos(lat), np.sin(lat)])
        indep.append((log.dtheta[i0:i1].mean(axis=0) / log.dt - c_nb.T @ w_ie_n) / D)
        half = 0.5 * (b - a)
        r = average.calibrate_average(
            log.dtheta[i0:i1], log.dv[i0:i1], log.dt, llh=llh,
            heading_ref_rad=np.radians(90.6), align_s=half, control_s=half,
        )  # fmt: skip
        indep_std.append(np.asarray(r.std_rad_s) / D)
    ref = np.array([indep[0], indep[0], indep[1], indep[1]])  # each window's quiet stretch
    ref_std = np.array([indep_std[0], indep_std[0], indep_std[1], indep_std[1]])
    diff = est - ref
    print("control estimates - independent mean-rate estimates [deg/h]:", diff, "1-sigma", std)
    # the two agree within 3 combined sigma (a sign or frame error would put them degrees
    # per hour apart: the Earth rate is 12 deg/h horizontal here)
    assert np.all(np.abs(diff) < 3.0 * np.hypot(std, ref_std)), (diff, std, ref_std)


def test_a_log_without_a_heading_is_calibrated_and_one_without_a_latitude_is_refused(
    tmp_path, capsys
):
    # no heading: accepted, the horizontal 1-sigma carries the Earth rate's unknown
    # projection (test_an_unknown_or_rough_heading_widens_only_the_horizontal_sigma); no
    # latitude: the Earth rate itself is unknown, refused with the flag that gives it
    log = tmp_path / "b.csv"
    _write_bench_log(log, 9)
    side = json.loads(log.with_suffix(".json").read_text())
    del side["heading_deg"]
    log.with_suffix(".json").write_text(json.dumps(side))
    assert cli.main(["calibrate", str(log)]) == 0
    assert json.loads(capsys.readouterr().out)["heading_known"] is False
    del side["latitude_deg"]
    log.with_suffix(".json").write_text(json.dumps(side))
    assert cli.main(["calibrate", str(log)]) != 0
    err = capsys.readouterr().err.strip()
    assert "latitude_deg unknown" in err and "--lat" in err and len(err.splitlines()) == 1


def test_method_average_writes_an_average_passport(tmp_path, capsys):
    log = tmp_path / "b.csv"
    truth = _write_bench_log(log, 4, heading_deg=37.0, tilt=(0.5, -0.3))
    assert cli.main(["calibrate", str(log), "--method", "average"]) == 0
    p = json.loads(capsys.readouterr().out)
    assert p["method"] == "average" and p["gains"] is None
    assert p["window_s"] == pytest.approx([1300.0, 1360.0])  # t0 = 1000 s, after 300 s
    err = np.array(p["gyro_bias_deg_h"]) - truth
    assert np.all(np.abs(err) < 4 * np.array(p["gyro_bias_std_deg_h"])), err
    # The 1-sigma from both sides: a T = 60 s mean of white gyro noise errs by ARW / sqrt(T)
    # (0.078 deg/h for the simulated 0.01 deg/sqrt(h)). The passport fits it from the
    # log's own 360 s Allan variance (8-90 s, ~45 clusters of 8 s), so it errs by ~15 %
    # per axis, and it reads ~12 % low on average (the relative misfit divides by the
    # noisy AVAR points). Pooled over the three independent axes the mean ratio errs by
    # ~8.5 %: [0.58, 1.18] is > 3.5 sigma of that either side of the fit's mean (0.88),
    # and fails a 1-sigma inflated by 1.35x or more, or one taken over the 360 s (0.41x).
    arw = float(simulate.bins_tek_errors(jax.random.key(4)).arw)  # the log's sensor
    limit = arw / np.sqrt(p["window_s"][1] - p["window_s"][0]) / D
    ratio = np.mean(np.array(p["gyro_bias_std_deg_h"]) / limit)
    assert 0.58 < ratio < 1.18, (ratio, p["gyro_bias_std_deg_h"], limit)


def test_passport_reports_the_accelerometer_tilt_floor_when_it_matters(tmp_path, capsys):
    # A MEMS-grade accelerometer: 8 mg vertical error shows as |f| - g at rest; with a
    # quiet gyro (ARW 0.001 deg/sqrt(h): sigma ~0.01 deg/h over 40 s) the floor of
    # ~0.01 deg/h per mg (0.08 deg/h) matters and is reported; BINS-TEK's 0.1 mg against
    # its ARW 0.01 deg/sqrt(h) (sigma ~0.1 deg/h, floor 0.001 deg/h) does not.
    b = simulate.bench(55.75, 37.62, 150.0)
    meta = dict(latitude_deg=55.75, longitude_deg=37.62, altitude_m=150.0, heading_deg=0.0)
    for name, mg, arw in (("mems", 8.0, 0.001), ("nav", 0.1, 0.01)):
        errs = imu.errors(gyro_bias_deg_h=3.0, accel_bias_mg=[0.0, 0.0, mg], arw_deg_sqrt_h=arw)
        t, th, dv = simulate.bench_record(b, 120.0, 100.0, errs, jax.random.key(1))
        io.write_imu_log(
            tmp_path / f"{name}.csv", np.asarray(t), np.asarray(th), np.asarray(dv), meta
        )
        assert cli.main(["calibrate", str(tmp_path / f"{name}.csv"), "--align-s", "60"]) == 0
        p = json.loads(capsys.readouterr().out)
        if name == "mems":
            floor = np.array(p["accel_tilt_floor_deg_h"])
            # x, y: Omega sinL x 8 mrad = 0.1 deg/h; z: Omega cosL x 8 mrad = 0.068 deg/h
            np.testing.assert_allclose(floor, [0.0995, 0.0995, 0.0677], rtol=0.05)
        else:
            assert "accel_tilt_floor_deg_h" not in p


def _write_mems_log(path, seed=5, seconds=420.0, rate=50.0):
    """An ADIS16405 / MTi-G-like static log, as such logs come: rates in rad/s and m/s^2,
    no heading (sidecar heading_deg null); biases 1100-3000 deg/h, ARW 2 deg/sqrt(h),
    accelerometer scale errors of 1.6 % and noise of 400 ug/sqrt(Hz), bias instability
    20 deg/h. Returns the true biases [deg/h] (RFU)."""
    b = simulate.bench(45.0, 10.0, 100.0, roll_deg=0.8, pitch_deg=-1.3, heading_deg=37.0)
    bias = np.array([2500.0, -1800.0, 1100.0])
    errs = imu.errors(gyro_bias_deg_h=bias, accel_bias_mg=[25.0, -40.0, 30.0],
                      accel_scale_ppm=16000.0, arw_deg_sqrt_h=2.0, vrw_m_s_sqrt_h=0.235,
                      gyro_bi_deg_h=20.0, gyro_bi_tau_s=300.0)  # fmt: skip
    t, th, dv = simulate.bench_record(b, seconds, rate, errs, jax.random.key(seed))
    meta = dict(latitude_deg=45.0, longitude_deg=10.0, altitude_m=100.0, heading_deg=None)
    io.write_imu_log(path, np.asarray(t), np.asarray(th), np.asarray(dv), meta, kind="rates")
    return bias


def test_a_mems_log_without_a_heading_is_calibrated_by_control_and_average(tmp_path, capsys):
    log = tmp_path / "adis.csv"
    bias = _write_mems_log(log)
    out = {}
    for method in ("control", "average"):
        assert cli.main(["calibrate", str(log), "--method", method]) == 0
        cap = capsys.readouterr()
        # one note: the bias of ~200x the Earth rate is taken as a MEMS gyro's, and the note
        # names the declaration that silences it
        assert len(cap.err.strip().splitlines()) == 1 and "--gyro-unit rad/s" in cap.err
        out[method] = p = json.loads(cap.out)
        assert p["heading_known"] is False and p["sensor_class"] == "MEMS"
        assert "the heading hardly matters" in p["heading_note"]
        est, std = np.array(p["gyro_bias_deg_h"]), np.array(p["gyro_bias_std_deg_h"])
        # the truth within 4 sigma (the bias instability of 20 deg/h is inside the sigma
        # as the ARW's 2 deg/sqrt(h) / sqrt(40-60 s) = 15-19 deg/h)
        assert np.all(np.abs(est - bias) < 4.0 * std), (method, est, std)
    # the control estimate within 3 of its 1-sigma of the static average (the bar)
    c, a = out["control"], out["average"]
    diff = np.abs(np.array(c["gyro_bias_deg_h"]) - np.array(a["gyro_bias_deg_h"]))
    assert np.all(diff < 3.0 * np.array(c["gyro_bias_std_deg_h"])), diff
    # the traditional fit needs a heading: refused with the flag that gives it
    assert cli.main(["calibrate", str(log), "--method", "traditional"]) == 2
    assert "--heading" in capsys.readouterr().err


def test_an_unknown_or_rough_heading_widens_only_the_horizontal_sigma(tmp_path, capsys):
    # A navigation-class bench (ARW 0.01 deg/sqrt(h): sigma ~0.08 deg/h over 60 s) at
    # 55.75 N: an unknown heading adds Omega cos(lat) / sqrt(2) = 6.0 deg/h to the level
    # bench's horizontal 1-sigma, a rough one of S = 2 deg adds Omega cos(lat) S = 0.29 deg/h
    # on one horizontal axis; z keeps its sigma.
    path = tmp_path / "b.csv"
    _write_bench_log(path, 1, heading_deg=0.0)
    std = {}
    for extra in ([], ["--heading-std-deg", "2"]):
        assert cli.main(["calibrate", str(path), "--method", "average", *extra]) == 0
        p = json.loads(capsys.readouterr().out)
        std[len(extra)] = np.array(p["gyro_bias_std_deg_h"])
        assert p["heading_known"] == (0.0 if not extra else 2.0)
    side = json.loads(io.sidecar_path(path).read_text())
    side["heading_deg"] = None
    io.sidecar_path(path).write_text(json.dumps(side))
    assert cli.main(["calibrate", str(path), "--method", "average"]) == 0
    p = json.loads(capsys.readouterr().out)
    assert p["heading_known"] is False and "heading_note" not in p
    h = 15.041067 * np.cos(np.radians(55.75))  # Omega cos(lat) [deg/h]
    s0 = std[0]
    np.testing.assert_allclose(p["gyro_bias_std_deg_h"][:2], np.hypot(s0[:2], h / np.sqrt(2)),
                               rtol=0.01)  # fmt: skip
    assert p["gyro_bias_std_deg_h"][2] == pytest.approx(s0[2], rel=0.01)
    rough = np.hypot(std[2], 0) ** 2 - s0**2  # the added variance of S = 2 deg
    assert np.sqrt(rough[0]) == pytest.approx(h * np.radians(2.0), rel=0.02)  # east: x
    assert rough[1] < 0.01 * rough[0] and abs(rough[2]) < 1e-9


def test_allan_and_tune_take_a_mems_log(tmp_path, capsys):
    # ARW within 20 % of a plain Allan deviation at 1 s (the bar): for white rate
    # noise sigma(1 s) [deg/s] x 60 is the ARW [deg/sqrt(h)]
    log = tmp_path / "mtig.csv"
    _write_mems_log(log, seed=9, seconds=600.0, rate=100.0)
    assert cli.main(["allan", str(log), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    r = io.read_imu_log(log, quiet=True)
    m = int(round(1.0 / r.dt))
    blocks = r.dtheta[: r.n // m * m].reshape(-1, m, 3).sum(axis=1)
    adev_1s = np.sqrt(0.5 * np.mean(np.diff(blocks, axis=0) ** 2, axis=0))  # [rad] per 1 s
    plain = np.degrees(adev_1s) * 60.0
    np.testing.assert_allclose(rep["gyro_arw_deg_sqrt_h"], plain, rtol=0.2)
    assert cli.main(["tune", "--from-log", str(log), "--control-s", "60", "--json"]) == 0
    t = json.loads(capsys.readouterr().out)
    assert all(np.isfinite(t[k]) for k in ("k1", "k2", "k3"))

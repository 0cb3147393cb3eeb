"""The one motion detector (`calib.stationarity`), the units judged by the log's own figures,
an unknown heading (`calib.heading`), and random valid logs of every class never refused."""

import json
from pathlib import Path

import jax
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from binscal_jax import io, units
from binscal_jax.calib import checks, heading, stationarity
from binscal_jax.cli import main as cli
from binscal_jax.errors import InputError
from binscal_jax.nav import align, imu
from binscal_jax.sim import simulate
from binscal_jax.sim import trajectory as tj

from .helpers import (
    RLG_ANGLE_COUNT,
    RLG_VELOCITY_COUNT,
    count_with_carry,
    random_bench,
    rlg_class_errors,
)

RLG_LOG = (
    Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "real"
    / "psins_lasergyro_static_1847s.csv.gz"
)  # fmt: skip
OMEGA = 7.292115e-5


def _mems(key, bias_dps=0.7):
    """An ADIS16405 / MTi-G-like MEMS IMU: biases ~0.7 deg/s, ARW 2 deg/sqrt(h), bias
    instability 20 deg/h, accelerometer biases of tens of mg and scale errors of 1.6 %,
    accelerometer noise 400 ug/sqrt(Hz) (4 mg a sample at 100 Hz)."""
    sign = np.where(np.asarray(jax.random.bernoulli(key, 0.5, (3,))), 1.0, -1.0)
    return imu.errors(
        gyro_bias_deg_h=bias_dps * 3600.0 * sign * np.array([1.0, 0.7, 0.4]),
        accel_bias_mg=[25.0, -40.0, 30.0], accel_scale_ppm=16000.0, arw_deg_sqrt_h=2.0,
        vrw_m_s_sqrt_h=0.235, gyro_bi_deg_h=20.0, gyro_bi_tau_s=300.0,
    )  # fmt: skip


CLASSES = {
    "navigation": lambda k: imu.errors(
        gyro_bias_deg_h=0.01, accel_bias_mg=0.05, arw_deg_sqrt_h=0.002, vrw_m_s_sqrt_h=0.002
    ),
    "tactical": lambda k: simulate.bins_tek_errors(k),
    "MEMS": _mems,
}


def _bench(errs, seconds, rate, seed, **site):
    b = simulate.bench(site.pop("lat_deg", 45.0), heading_deg=site.pop("heading_deg", 30.0),
                       roll_deg=1.0, pitch_deg=-2.0)  # fmt: skip
    _, th, dv = simulate.bench_record(b, seconds, float(rate), errs, jax.random.key(seed))
    return b, np.asarray(th), np.asarray(dv)


def test_quiet_logs_of_every_class_and_rate_are_called_moving_at_most_at_the_stated_rate():
    # 3 classes x 3 rates x 3 seeds = 27 quiet records (300 s at 50 Hz, 120 s at 200 Hz,
    # 60 s at 1000 Hz: long records have long windows, whose noise is fitted from few).
    # At the stated per-record false-alarm rate 1e-3 none may be called moving (P(any)
    # <= 2.7 % for an honest rate); at a nominal 0.2 (to make the rate measurable) the
    # count must stay below 27 x 0.2 + 3 sigma of its binomial spread (5.4 + 6.2):
    # Bonferroni makes the true rate lower, never higher.
    default, loose = 0, 0
    for cls, errs_of in CLASSES.items():
        for rate in (50, 200, 1000):
            for seed in range(3):
                key = jax.random.key(1000 * rate + seed)
                seconds = {50: 300.0, 200: 120.0, 1000: 60.0}[rate]
                _, th, dv = _bench(errs_of(key), seconds, rate, seed)
                default += not stationarity.detect_motion(th, dv, 1.0 / rate).stationary
                loose += not stationarity.detect_motion(
                    th, dv, 1.0 / rate, false_alarm=0.2
                ).stationary
    assert default == 0
    assert loose <= 11, loose


def test_the_detectors_quantiles_are_scipys():
    # the detector's t and Gaussian quantiles are computed without scipy (the log reader's
    # start-up): scipy.special's within 1e-13 relative, over more than the detector asks
    # for (fitted tails nu >= 3, nu_k up to a quarter of the windows, p from the 1e-3 false
    # alarm over tens of thousands of tests to the quartile); the table of q95 / q50 that
    # fits the tails is scipy's own
    from scipy import special

    worst = 0.0
    for nu in [*np.geomspace(1.0, 1e4, 41), 7.25, 18.521376150832072, np.inf]:
        for p in (0.25, 0.1, 0.025, 1e-3, 1e-5, 2.4154589371980677e-07, 1e-9, 1e-12):
            ref = -special.ndtri(p) if np.isinf(nu) else -special.stdtrit(nu, p)
            got = stationarity._t_quantile(p, nu)
            worst = max(worst, abs(got - ref) / ref)
    assert worst < 1e-13
    assert stationarity._t_quantile(0.75, 3.0) == -stationarity._t_quantile(0.25, 3.0)
    assert stationarity._t_quantile(0.5, 3.0) == 0.0
    nus, ratios = stationarity._ratio_table()
    ref = special.stdtrit(nus, 0.025) / special.stdtrit(nus, 0.25)
    np.testing.assert_allclose(ratios, ref, rtol=1e-14, atol=0)
    assert nus[0] == stationarity.NU_MIN and nus[-1] == 300.0


def test_a_gyro_bias_of_any_size_and_an_accelerometer_level_error_are_not_motion():
    # noise-free: any change at all would be found (the floors are float rounding), so
    # a bias read as motion, or |f| away from gravity read as motion, fails here
    for bias_dps in (0.0, 1.0, 30.0):
        errs = imu.errors(gyro_bias_deg_h=bias_dps * 3600.0, accel_bias_mg=[50.0, -80.0, 200.0],
                          accel_scale_ppm=[50000.0, -20000.0, 30000.0])  # fmt: skip
        _, th, dv = _bench(errs, 60.0, 100.0, 0)
        found = stationarity.detect_motion(th, dv, 0.01)
        assert found.stationary, (bias_dps, found.where())


def _tilt_step(th, dv, k, angle, dt):
    """The bench tilts by `angle` [rad] about x over one second from sample k: the gyros
    sense the rotation, the specific force turns with it."""
    th, dv = th.copy(), dv.copy()
    m = int(round(1.0 / dt))
    th[k : k + m, 0] += angle / m
    ramp = np.clip((np.arange(dv.shape[0]) - k) / m, 0.0, 1.0) * angle
    c, s = np.cos(ramp), np.sin(ramp)
    y, z = dv[:, 1].copy(), dv[:, 2].copy()
    dv[:, 1], dv[:, 2] = c * y + s * z, -s * y + c * z
    return th, dv


def test_a_tilt_step_and_a_short_turn_are_found_where_they_happen():
    # MEMS: a 0.5 deg tilt step at 60 s moves the specific force by 0.086 m/s^2, 200x the
    # 1 s window noise (400 ug/sqrt(Hz) / sqrt(1 s) = 4e-3 m/s^2)
    _, th, dv = _bench(_mems(jax.random.key(1)), 120.0, 100.0, 1)
    assert stationarity.detect_motion(th, dv, 0.01).stationary
    t2, d2 = _tilt_step(th, dv, 6000, np.radians(0.5), 0.01)
    found = stationarity.detect_motion(t2, d2, 0.01, t0=1000.0)
    assert not found.stationary
    assert any(a <= 1061.0 and b >= 1060.0 for a, b in found.moving_s), found.where()
    assert all(a >= 1040.0 and b <= 1080.0 for a, b in found.moving_s), found.where()
    # navigation grade: a turn of 1 deg/s for 1 s about z (the specific force does not
    # turn: only the body rate shows it), 1e-3 deg/s window noise
    _, th, dv = _bench(CLASSES["navigation"](None), 120.0, 100.0, 2)
    th = th.copy()
    th[8000:8100, 2] += np.radians(1.0) * 0.01
    found = stationarity.detect_motion(th, dv, 0.01)
    assert not found.stationary and found.moving_s[0][0] >= 70.0, found.where()
    assert any(a <= 80.5 and b >= 80.5 for a, b in found.moving_s), found.where()
    # the calibrations' check names the range in the log's clock and the flags
    with pytest.raises(InputError, match=r"bench\.csv: not a stationary bench: .* at 7\d"
                       r".*--start-s, --align-s and --control-s"):  # fmt: skip
        checks.check_stationary(th, dv, 0.01, what="bench.csv", t0=0.0)


def test_quiet_benches_counted_with_carry_are_at_rest_and_a_tilt_among_them_is_found():
    # RLG class (ARW 0.001 deg/sqrt(h)) counted with carry at 0.1 arcsec and 1.2225e-3 m/s,
    # like the recorded log, and written as differences of running totals: at 100 Hz a
    # gyro sees ~1.5 counts a sample and its own noise over a 1 s window is ~0.6 count, an
    # accelerometer's 0.03 count, so the counts' error (bounded by one count, a slow
    # sawtooth) is what the detector's windows see. It is the log's noise: 8 benches, any
    # heading, tilt and hemisphere, none called moving at the stated 1e-3 a record (P(any)
    # <= 0.8 % for an honest rate; 2 of the 8 were while the float rounding of the totals
    # hid the quantum from `detect_quantum`), nor the same counts compensated. A 1 arcmin
    # tilt step in one of them moves the specific force by 2.9e-3 m/s^2, 2.3 counts of a
    # 1 s window mean, and is found.
    rng = np.random.default_rng(3)
    for i in range(8):
        b, errs = random_bench(rng), rlg_class_errors(rng)
        _, th, dv = simulate.bench_record(b, 180.0, 100.0, errs, jax.random.key(2000 + i))
        th, dv = np.asarray(th), np.asarray(dv)
        counted = count_with_carry(th, RLG_ANGLE_COUNT), count_with_carry(dv, RLG_VELOCITY_COUNT)
        found = stationarity.detect_motion(*counted, 0.01)
        assert found.stationary, (i, found.where(), found.ratio)
        # the same counts through a compensation matrix (scale and alignment, 1e-4): no
        # multiples of one step, so no quantum to find; the samples' own differences give
        # the resolution (4 of the 8 were called moving without it, ratios 5-1450)
        m = np.eye(3) + rng.normal(0.0, 1e-4, (3, 3))
        found = stationarity.detect_motion(*(x @ m.T for x in counted), 0.01)
        assert found.stationary, (i, "compensated", found.where(), found.ratio)
        if i == 1:
            t2, d2 = _tilt_step(th, dv, 9000, np.radians(1.0 / 60.0), 0.01)
            t2, d2 = count_with_carry(t2, RLG_ANGLE_COUNT), count_with_carry(d2, RLG_VELOCITY_COUNT)
            moved = stationarity.detect_motion(t2, d2, 0.01)
            assert not moved.stationary
            assert any(a <= 91.0 and c >= 90.0 for a, c in moved.moving_s), moved.where()


def _sway(th, dv, b, dt, speed_m_s, freq_hz):
    """A base that translates back and forth: velocity speed sin(2 pi f t + phase) on each
    navigation axis (phases 0, 1, 2 rad), added to the velocity increments (body axes)."""
    t = np.arange(dv.shape[0] + 1) * dt
    v_n = speed_m_s * np.sin(2.0 * np.pi * freq_hz * t[:, None] + np.array([0.0, 1.0, 2.0]))
    return th, dv + np.diff(v_n, axis=0) @ np.asarray(b.c_nb)


def test_a_vibrating_base_is_at_rest_and_one_that_slides_is_not():
    # A tactical IMU (0.15 deg/sqrt(h), 0.05 m/s/sqrt(h)) on a base that sways 2 mm/s
    # (the vibrating benches: 1-2 mm/s) at 0.5 and 1.3 Hz, 100 and 200 Hz: the
    # window-mean force changes by up to 4 x 2 mm/s over a 1 s window, 8e-3 m/s^2, ~7x the
    # accelerometers' own 1.2e-3 there, and the gyros do not sense it (a translation). At
    # rest, at the stated 1e-3 a record (P(any of 4) <= 0.4 %); without the vibration term
    # the sensed-alike test called the 0.5 Hz sway moving (ratio 1.7-1.8; whole periods in
    # a window, 1, 2, 5 Hz, cancel). A sway of 5 cm/s at 0.37 Hz, 7x `REST_VELOCITY_M_S`
    # in std (residuals of ~0.1 m/s^2 against a vibration allowance of 0.012 at most), is
    # moving; with the allowance unbounded it passed (ratio 0.55).
    errs = imu.errors(
        gyro_bias_deg_h=[3.0, -2.0, 4.0], accel_bias_mg=[0.5, -0.3, 0.2],
        arw_deg_sqrt_h=0.15, vrw_m_s_sqrt_h=0.05,
    )  # fmt: skip
    for rate in (100, 200):
        b, th, dv = _bench(errs, 180.0, rate, 7)
        for f in (0.5, 1.3):
            found = stationarity.detect_motion(*_sway(th, dv, b, 1.0 / rate, 2e-3, f), 1.0 / rate)
            assert found.stationary, (rate, f, found.where(), found.ratio)
        slid = stationarity.detect_motion(*_sway(th, dv, b, 1.0 / rate, 5e-2, 0.37), 1.0 / rate)
        assert not slid.stationary, (rate, slid.ratio)


def test_leveling_rest_refuses_a_moving_window_and_one_whose_force_is_not_gravity():
    # a tactical bench at rest, in m/s^2: can be levelled
    b, th, dv = _bench(CLASSES["tactical"](jax.random.key(3)), 60.0, 100.0, 3)
    rest = stationarity.leveling_rest(th, dv, 0.01, float(b.lat), 0.0, t0=5.0)
    assert rest.at_rest and rest.motion.stationary and rest.force_is_gravity
    # the same bench read in g (dv / 9.8): at rest, but |f| is 1 where gravity is 9.8
    in_g = stationarity.leveling_rest(th, dv / units.G0, 0.01, float(b.lat), 0.0)
    assert in_g.motion.stationary and not in_g.force_is_gravity and not in_g.at_rest
    # 40 mg along the vertical is within the 0.5 m/s^2 (51 mg) of rest, 60 mg is not
    for mg, ok in ((40.0, True), (60.0, False)):
        up = dv + np.asarray(b.c_nb).T @ np.array([0.0, 0.0, mg * units.MG]) * 0.01
        assert stationarity.leveling_rest(th, up, 0.01, float(b.lat), 0.0).at_rest is ok, mg
    # a tilt step at 30 s: moving there, reported in the window's clock
    t2, d2 = _tilt_step(th, dv, 3000, np.radians(0.5), 0.01)
    moving = stationarity.leveling_rest(t2, d2, 0.01, float(b.lat), 0.0, t0=5.0)
    assert not moving.at_rest and moving.force_is_gravity
    assert any(a <= 35.5 and c >= 35.0 for a, c in moving.motion.moving_s), moving.motion.where()


@pytest.mark.skipif(not RLG_LOG.exists(), reason="shared/data/real is not available")
def test_the_ring_laser_gyro_logs_quiet_windows_are_at_rest_and_its_tilt_step_is_named():
    # The parked vehicle (shared/data/real/README.md): quiet 630-960 s and 1050-1500 s,
    # a tilt step of ~3 mrad at 990-1020 s. Rocking bursts of 1-2 counts in the quiet
    # windows are the base's noise; the step is not.
    log = io.read_imu_log(RLG_LOG, quiet=True)
    for w, t in ((630, 180), (780, 180), (800, 120), (1050, 180), (1200, 180), (1320, 180)):
        k0, n = int(round(w / log.dt)), int(round(t / log.dt))
        found = stationarity.detect_motion(log.dtheta[k0 : k0 + n], log.dv[k0 : k0 + n], log.dt)
        assert found.stationary, (w, found.where())
    k0, n = int(round(900 / log.dt)), int(round(180 / log.dt))
    with pytest.raises(
        InputError, match=r"rlg: not a stationary bench: .* at 9[89]\d-(\d+ s, \d+-)?10[0-2]\d s;"
    ):
        checks.check_stationary(log.dtheta[k0 : k0 + n], log.dv[k0 : k0 + n], log.dt,
                                what="rlg", t0=900.0)  # fmt: skip


# --------------------------------------------------------------------------------------------
# units by evidence


def _write_rates(path, th, dv, dt, factor_gyro=1.0, side=None):
    t = (np.arange(th.shape[0]) + 1) * dt
    table = np.column_stack([t, th / dt * factor_gyro, dv / dt])
    np.savetxt(path, table, delimiter=",", header=",".join(io.RATE_COLUMNS), comments="",
               fmt="%.12e")  # fmt: skip
    io.sidecar_path(path).write_text(json.dumps(side or {}))


def test_a_navigation_bench_in_deg_s_is_refused_and_a_mems_bias_is_accepted_with_a_note(
    tmp_path, capsys
):
    # the contract's bad log: a navigation-grade bench (accelerometer noise 8 ug/sqrt(Hz),
    # ~0.1 mg a sample at 100 Hz) written in deg/s, no unit declared: a mean 57x the Earth
    # rate, a bias of 850 deg/h no IMU of that class has, and read as deg/s the Earth rate
    site = {"latitude_deg": 45.0}
    _, th, dv = _bench(simulate.bins_tek_errors(jax.random.key(0)), 60.0, 100.0, 0)
    _write_rates(tmp_path / "nav.csv", th, dv, 0.01, 180.0 / np.pi, site)
    with pytest.raises(InputError, match=r"look like deg/s, not rad/s; declare --gyro-unit"):
        io.read_imu_log(tmp_path / "nav.csv", quiet=True)
    log = io.read_imu_log(tmp_path / "nav.csv", {"gyro_unit": "deg/s"}, quiet=True)
    np.testing.assert_allclose(log.dtheta, th, rtol=1e-10, atol=1e-16)
    # a MEMS log in rad/s with 0.7 deg/s biases: its class allows them: one note, naming
    # the declaration that silences it; declared, no note
    _, th, dv = _bench(_mems(jax.random.key(3)), 60.0, 100.0, 3)
    _write_rates(tmp_path / "mems.csv", th, dv, 0.01, 1.0, site)
    log = io.read_imu_log(tmp_path / "mems.csv")
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--gyro-unit rad/s" in err[0] and "MEMS" in err[0], err
    np.testing.assert_allclose(log.dtheta, th, rtol=1e-10, atol=1e-16)
    io.read_imu_log(tmp_path / "mems.csv", {"gyro_unit": "rad/s"})
    assert capsys.readouterr().err == ""


def test_the_deferred_unit_check_refuses_and_notes_as_the_reader_does(tmp_path, capsys):
    # `read_imu_log(evidence=False)` + `confirm_units` (what navigate runs while the
    # navigation computes) is the reader's own check, later: the same refusal of the
    # deg/s bench, the same note on the MEMS log, the same motion verdict; and navigate
    # writes nothing for the refused log
    site = {"latitude_deg": 45.0}
    _, th, dv = _bench(simulate.bins_tek_errors(jax.random.key(0)), 60.0, 100.0, 0)
    _write_rates(tmp_path / "nav.csv", th, dv, 0.01, 180.0 / np.pi, site)
    pending = io.read_imu_log(tmp_path / "nav.csv", quiet=True, evidence=False)
    assert pending.units_pending and pending.motion is None
    with pytest.raises(InputError, match=r"look like deg/s, not rad/s; declare --gyro-unit"):
        io.confirm_units(pending, quiet=True)
    out = tmp_path / "out.csv"
    args = ["navigate", str(tmp_path / "nav.csv"), "--heading", "0", "--roll", "0"]
    args += ["--pitch", "0", "--lon", "0", "--alt", "0", "--out", str(out)]
    assert cli.main(args) == 2 and not out.exists()
    assert "look like deg/s" in capsys.readouterr().err
    _, th, dv = _bench(_mems(jax.random.key(3)), 60.0, 100.0, 3)
    _write_rates(tmp_path / "mems.csv", th, dv, 0.01, 1.0, site)
    now = io.read_imu_log(tmp_path / "mems.csv", quiet=True)
    later = io.confirm_units(io.read_imu_log(tmp_path / "mems.csv", quiet=True, evidence=False))
    assert later.notes == now.notes and len(now.notes) == 1 and not later.units_pending
    assert later.motion.stationary == now.motion.stationary
    assert later.motion.ratio == now.motion.ratio
    capsys.readouterr()
    # a declared gyro unit leaves nothing pending (the reader takes it as it is)
    declared = io.read_imu_log(tmp_path / "mems.csv", {"gyro_unit": "rad/s"}, evidence=False)
    assert not declared.units_pending and io.confirm_units(declared) is declared


def test_a_moving_log_is_never_judged_by_a_static_unit_test():
    # The 600 s drive: its net turn makes a mean rate of 47x the Earth rate, which a
    # static test would read as deg (the old refusal); the detector calls it moving.
    tr = tj.trajectory(tj.ground_vehicle_600s(), lat_deg=55.0, rate_hz=50.0)
    th, dv = np.asarray(tr.dtheta), np.asarray(tr.dv)
    assert not stationarity.detect_motion(th, dv, tr.dt).stationary
    io.check_log_values("drive.csv", "increments", th, dv, tr.dt)


# --------------------------------------------------------------------------------------------
# unknown heading


def test_an_unknown_heading_widens_the_horizontal_sigma_by_the_earth_rates_projection():
    # Noise-free level benches at 64 uniform headings, calibrated (static average) at an
    # assumed heading 0 and corrected for a heading nobody knows: the error is the Earth
    # rate's unknown horizontal projection, Omega cos(lat) (sin psi, cos psi); its RMS per
    # axis must be Omega cos(lat) / sqrt(2) (64 headings: 1/sqrt(128) = 9 % sampling error
    # of an RMS, 3 sigma = 27 %) and the reported 1-sigma that value.
    from binscal_jax.calib import average

    lat = np.radians(50.0)
    bias = np.array([3.0, -5.0, 2.0]) * units.DEG_PER_H
    errs = imu.errors(gyro_bias_deg_h=bias / units.DEG_PER_H)
    rng = np.random.default_rng(0)
    e, s = [], []
    for psi in rng.uniform(0.0, 360.0, 64):
        b = simulate.bench(50.0, heading_deg=psi)
        _, th, dv = simulate.bench_record(b, 40.0, 10.0, errs)
        r = average.calibrate_average(th, dv, 0.1, llh=b.llh, heading_ref_rad=0.0,
                                      align_s=20.0, control_s=20.0)  # fmt: skip
        _, c_nb = align.align_reference(dv[:200], 0.0, b.llh)
        est, std = heading.apply_heading(r.bias_rad_s, r.std_rad_s, np.asarray(c_nb), lat)
        e.append(est - bias)
        s.append(std)
    e, s = np.array(e), np.array(s)
    want = OMEGA * np.cos(lat) / np.sqrt(2.0)
    rms = np.sqrt(np.mean(e[:, :2] ** 2, axis=0))
    np.testing.assert_allclose(rms, want, rtol=0.27)
    np.testing.assert_allclose(s[:, :2], want, rtol=1e-3)
    assert np.all(np.abs(e[:, 2]) < 1e-3 * units.DEG_PER_H)  # the vertical axis: untouched
    # a rough heading, S = 5 deg: Omega cos(lat) S on the axis that points east (sin e),
    # Omega cos(lat) sqrt(3)/2 S^2 on the north one (cos e - 1 ~ -e^2/2, E e^4 = 3 S^4),
    # each to O(S^2) relative (0.8 %)
    sig = np.radians(5.0)
    s5 = heading.heading_std_b(np.eye(3), lat, sig)
    assert s5[0] == pytest.approx(OMEGA * np.cos(lat) * sig, rel=0.01)
    assert s5[1] == pytest.approx(OMEGA * np.cos(lat) * np.sqrt(0.75) * sig**2, rel=0.02)
    assert s5[2] == 0.0


# --------------------------------------------------------------------------------------------
# random valid logs are never refused


@pytest.fixture(scope="module")
def drives():
    route = [tj.Segment(10.0), tj.Segment(15.0, speed_m_s=8.0, turn_deg=60.0),
             tj.Segment(15.0, slope_deg=3.0)]  # fmt: skip
    return {r: tj.trajectory(route, lat_deg=40.0, rate_hz=float(r)) for r in (50, 200)}


_GYRO = {"rad/s": 1.0, "deg/s": units.DEG, "deg/h": units.DEG_PER_H}
_ACCEL = {"m/s2": 1.0, "g": units.G0, "mg": units.MG}


_SLOW_OK = [HealthCheck.too_slow, HealthCheck.function_scoped_fixture]


@settings(max_examples=20, deadline=None, derandomize=True, suppress_health_check=_SLOW_OK)
@given(
    cls=st.sampled_from(sorted(CLASSES)),
    rate=st.sampled_from([50, 100, 400, 1000]),
    moving=st.booleans(),
    kind=st.sampled_from(["rates", "increments"]),
    gyro_unit=st.sampled_from([None, "rad/s", "deg/s", "deg/h"]),
    accel_unit=st.sampled_from([None, "m/s2", "g", "mg"]),
    lat=st.floats(-70.0, 70.0),
    psi=st.floats(0.0, 360.0),
    seed=st.integers(0, 1000),
)
def test_random_valid_logs_of_every_class_are_never_refused(
    tmp_path_factory, drives, cls, rate, moving, kind, gyro_unit, accel_unit, lat, psi, seed
):
    d = tmp_path_factory.mktemp("log")
    if moving:
        rate = min(drives, key=lambda r: abs(r - rate))
        tr = drives[rate]
        th, dv = np.asarray(tr.dtheta), np.asarray(tr.dv)
        lat = 40.0
    else:
        _, th, dv = _bench(CLASSES[cls](jax.random.key(seed)), 60.0, rate, seed,
                           lat_deg=lat, heading_deg=psi)  # fmt: skip
    dt = 1.0 / rate
    t = (np.arange(th.shape[0]) + 1) * dt
    side = {"latitude_deg": lat, "longitude_deg": 0.0, "altitude_m": 0.0}
    if kind == "rates":
        kg, ka = _GYRO[gyro_unit or "rad/s"], _ACCEL[accel_unit or "m/s2"]
        table = np.column_stack([t, th / dt / kg, dv / dt / ka])
        side.update({k: v for k, v in (("gyro_unit", gyro_unit), ("accel_unit", accel_unit)) if v})
        header = io.RATE_COLUMNS
    else:
        g_inc = {None: None, "rad/s": "rad", "deg/s": "deg", "deg/h": "arcsec"}[gyro_unit]
        kg = {None: 1.0, "rad": 1.0, "deg": units.DEG, "arcsec": units.ARCSEC}[g_inc]
        table = np.column_stack([t, th / kg, dv])
        if g_inc:
            side["gyro_unit"] = g_inc
        header = io.INCREMENT_COLUMNS
    path = d / "log.csv"
    np.savetxt(path, table, delimiter=",", header=",".join(header), comments="", fmt="%.15e")
    io.sidecar_path(path).write_text(json.dumps(side))
    log = io.read_imu_log(path, quiet=True)  # never an InputError
    np.testing.assert_allclose(log.dtheta, th, rtol=1e-9, atol=1e-15)
    if not moving:  # the calibrations' gate lets a quiet bench of any class through
        checks.check_stationary(log.dtheta, log.dv, log.dt, what="log.csv")


def test_the_arw_a_window_means_scatter_implies_is_the_noises_own():
    # white rate noise of 0.05 deg/sqrt(h) at 100 Hz, cut into 400 means of 30 s: their
    # scatter is N / sqrt(30 s) and gives N back (an RMS of 400: 3.5 % sampling error, 3
    # sigma 11 %); the smallest axis decides, a wider one (heading, tilt) does not
    n_arw = 0.05 * units.DEG_PER_SQRT_H
    rate = np.random.default_rng(2).normal(0.0, n_arw / np.sqrt(0.01), (400, 3000))
    scatter = rate.mean(axis=1).std()
    arw = stationarity.arw_from_mean_std_deg_sqrt_h([5.0 * scatter, scatter, 2.0 * scatter], 30.0)
    assert arw == pytest.approx(0.05, rel=0.11)
    # the class of an estimate: navigation (0.005 deg/sqrt(h), 0.05 deg/h), tactical by
    # either figure, MEMS by a bias of 200 deg/h
    sig = lambda arw_deg: np.full(3, arw_deg * units.DEG_PER_SQRT_H / np.sqrt(60.0))
    b = lambda deg_h: np.array([deg_h, 0.0, 0.0]) * units.DEG_PER_H
    assert stationarity.estimate_class(b(0.05), sig(0.005), 60.0) == "navigation"
    assert stationarity.estimate_class(b(0.05), sig(0.1), 60.0) == "tactical"
    assert stationarity.estimate_class(b(-5.0), sig(0.005), 60.0) == "tactical"
    assert stationarity.estimate_class(b(200.0), sig(0.005), 60.0) == "MEMS"


def test_account_heading_adds_back_the_earth_rate_an_unknown_heading_hides():
    # Noise-free level benches at three true headings, calibrated (static average) at the
    # assumed heading 0. With the heading unknown, account_heading adds back the horizontal
    # Earth rate the calibration subtracted at 0: what is left over the true bias is the
    # true horizontal Earth rate in body axes, of norm Omega cos(lat) whatever the heading,
    # inside a horizontal 1-sigma of Omega cos(lat) / sqrt(2); z is untouched.
    from binscal_jax.calib import average

    lat = np.radians(50.0)
    bias = np.array([3.0, -5.0, 2.0]) * units.DEG_PER_H
    errs = imu.errors(gyro_bias_deg_h=bias / units.DEG_PER_H)
    h = OMEGA * np.cos(lat)
    for psi in (0.0, 70.0, 200.0):
        b = simulate.bench(50.0, heading_deg=psi)
        _, th, dv = simulate.bench_record(b, 40.0, 10.0, errs)
        r = average.calibrate_average(th, dv, 0.1, llh=b.llh, heading_ref_rad=0.0,
                                      align_s=20.0, control_s=20.0)  # fmt: skip
        est, std = heading.account_heading(r.bias_rad_s, r.std_rad_s, dv[:200], lat)
        assert np.linalg.norm((est - bias)[:2]) == pytest.approx(h, rel=1e-6), psi
        assert abs(est[2] - bias[2]) < 1e-9 * units.DEG_PER_H
        np.testing.assert_allclose(std[:2], h / np.sqrt(2.0), rtol=1e-3)
        assert std[2] == pytest.approx(float(r.std_rad_s[2]), rel=1e-12)
    # known exactly: as it was; known to 5 deg on a bench facing North: the east axis (x)
    # gains Omega cos(lat) S, the bias stays
    same = heading.account_heading(bias, np.zeros(3), dv[:200], lat, heading_rad=0.0)
    np.testing.assert_array_equal(same[0], bias)
    b = simulate.bench(50.0)
    _, th, dv = simulate.bench_record(b, 20.0, 10.0, errs)
    est, std = heading.account_heading(bias, np.zeros(3), dv, lat, heading_rad=0.0,
                                       heading_std_rad=np.radians(5.0))  # fmt: skip
    np.testing.assert_array_equal(est, bias)
    assert std[0] == pytest.approx(h * np.radians(5.0), rel=0.01)


def test_the_heading_note_says_so_where_the_earth_rate_is_a_small_part_of_the_biases():
    # at 50 deg, Omega cos(lat) = 9.67 deg/h: 4.8 % of a 200 deg/h bias, 97 % of 10 deg/h
    lat = np.radians(50.0)
    note = heading.heading_note(np.array([10.0, -200.0, 0.0]) * units.DEG_PER_H, lat)
    assert note.startswith("biases up to 200 deg/h: ") and "= 9.67 deg/h" in note
    assert "(4.8 % of the largest bias)" in note
    assert heading.heading_note(np.array([10.0, 0.0, 0.0]) * units.DEG_PER_H, lat) is None

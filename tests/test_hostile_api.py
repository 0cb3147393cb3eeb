"""Hostile input to the Python functions a notebook calls: every public entry
point raises `InputError` or `ValueError` with one clear line, never NumPy's LinAlgError, a
ZeroDivisionError or a NaN result."""

import json
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from binscal_jax import io
from binscal_jax.calib import calibrate, checks, traditional
from binscal_jax.cli.common import check_outputs
from binscal_jax.errors import InputError
from binscal_jax.io import passport
from binscal_jax.nav import control, imu, sins
from binscal_jax.sim import simulate

DT = 0.01


@pytest.fixture(scope="module")
def record():
    b = simulate.bench(55.75, 37.6, 150.0)
    errs = imu.errors(gyro_bias_deg_h=[1.0, -2.0, 3.0])
    _, dth, dv = simulate.bench_record(b, 400.0, 1 / DT, errs, jax.random.key(0))
    return b, dth, dv


def _cal(record, **kw):
    b, dth, dv = record
    args = dict(llh=b.llh, heading_ref_rad=0.0, what="rec")
    args.update(kw)
    dth = args.pop("dtheta", dth)
    dv = args.pop("dv", dv)
    dt = args.pop("dt", DT)
    return calibrate.calibrate_control(dth, dv, dt, **args)


def _one_line(e) -> str:
    msg = str(e.value)
    assert "\n" not in msg and msg
    return msg


# --------------------------------------------------------------------------------------------
# 6. calibrate_control and friends


def test_nan_sample_names_the_sample(record):
    _, dth, _ = record
    bad = np.asarray(dth).copy()
    bad[1234, 1] = np.nan
    with pytest.raises(InputError) as e:
        _cal(record, dtheta=bad)
    assert "dtheta[1234, 1]" in _one_line(e)


@pytest.mark.parametrize(
    "gains, needle",
    [
        (control.gains(-0.5, 0.0127, 1.0), "K1 must be a positive"),
        (control.gains(0.5, 0.0127, np.nan), "K3 must be a positive"),
        (control.gains(0.5, 0.0127, 1000.0), "K3 < 200"),  # 1 - K3 dt: K3 < 2 / dt
        (control.gains(0.5, 0.0127, 1e-6), "settle"),  # 5 / K3 = 5e6 s > 60 s window
    ],
)
def test_bad_gains_are_refused(record, gains, needle):
    with pytest.raises(InputError) as e:
        _cal(record, gains=gains)
    assert needle in _one_line(e)


@pytest.mark.parametrize("name", ["dtheta", "dv"])
def test_float32_is_refused(record, name):
    _, dth, dv = record
    arr = {"dtheta": dth, "dv": dv}[name].astype(jnp.float32)
    with pytest.raises(InputError) as e:
        _cal(record, **{name: arr})
    assert "float32" in _one_line(e) and name in str(e.value)


@pytest.mark.parametrize(
    "kw, needle",
    [
        (dict(dt=0.0), "dt"),
        (dict(dt=np.nan), "dt"),
        (dict(align_s=np.nan), "align_s"),
        (dict(align_s=0.001), "holds 0 sample"),
        (dict(control_s=-1.0), "control_s"),
        (dict(settle_s=np.nan), "settle_s"),
        (dict(settle_s=59.99), "fewer than 10"),
        (dict(llh=jnp.array([np.pi / 2, 0.0, 0.0])), "pole"),
        (dict(llh=jnp.array([np.nan, 0.0, 0.0])), "llh"),
        (dict(llh=[0.9, 0.0]), "llh"),
        (dict(heading_ref_rad=np.inf), "heading"),
        (dict(heading_ref_rad="north"), "heading"),
        (dict(dv=np.zeros((10, 3))), "same shape"),
        (dict(dtheta=np.zeros((10,))), "shape"),
        (dict(dtheta="abc"), "dtheta"),
    ],
)
def test_bad_arguments_are_one_line_errors(record, kw, needle):
    with pytest.raises(InputError) as e:
        _cal(record, **kw)
    assert needle in _one_line(e)


def test_sampled_stability_matches_the_azimuth_step():
    # Phi_U(k+1) = (1 - K3 dt) Phi_U(k) (zero-order hold of -K3 Phi_U; its couplings to the
    # other states are Earth-rate small): the sampled loop is stable for K3 dt < 2 and, past
    # it, its radius is |1 - K3 dt|. Below, the slowest mode is the horizontal loop's
    # (continuous decay K1/2 = 0.25 1/s: radius ~ e^(-0.25 dt) = 0.9975).
    lat = np.radians(55.75)
    g = lambda k3: control.gains(0.5, 0.0127, k3)
    rho = lambda k3: checks.sampled_loop_radius(g(k3), lat, 0.0, DT)
    assert rho(1.98 / DT) == pytest.approx(np.exp(-0.25 * DT), abs=2e-4)
    assert rho(2.02 / DT) == pytest.approx(1.02, abs=1e-3)
    assert rho(3.0 / DT) == pytest.approx(2.0, abs=1e-3)
    with pytest.raises(InputError, match="K3 < 200"):
        checks.check_sampled_stability(g(2.02 / DT), lat, 0.0, DT)
    # a gain so large that the sampled loop's transition nearly overflows float64 (K1 dt ~
    # 5e306 at 20 Hz; the case hypothesis found in `binscal calibrate --k1 1e308`): an
    # unstable loop refused with the one-line error, not a LinAlgError from an overflowed
    # matrix. Its radius is |1 - K1 dt| ~ 5e306, or inf where the exponential overflows
    # (scipy's expm does or does not, by version): either way far above 1.
    huge = control.gains(1e308, 0.0127, 1.0)
    assert checks.sampled_loop_radius(huge, lat, 0.0, 0.05) > 1e306
    batch = control.gains(np.array([0.5, 1e308]), np.full(2, 0.0127), np.ones(2))
    radii = checks.sampled_loop_radius(batch, lat, 0.0, 0.05)
    assert radii[0] < 1.0 and radii[1] > 1e306
    with pytest.raises(InputError, match="unstable"):
        checks.check_sampled_stability(huge, lat, 0.0, 0.05)


def test_zero_noise_axis_fits_zero_and_noisy_axes_are_kept():
    rng = np.random.default_rng(0)
    rate = np.zeros((4000, 3))
    # axis 0 exactly 0 (the x gyro of a level bench facing North sees no Earth rate): AVAR
    # exactly 0, which made the relative-weight least squares fail (SVD of inf)
    rate[:, 1] = 1e-4 * rng.standard_normal(4000)  # white: N = 1e-4 * sqrt(dt)
    rate[::2, 2] = 1e-6  # a deterministic square wave: AVAR(dt) > 0, 0 at even m
    n, q = calibrate.fit_noise(rate, DT, 10.0)
    assert np.all(np.isfinite(n)) and np.all(np.isfinite(q))
    assert n[0] == 0.0 and q[0] == 0.0
    rate[:, 0] = 7e-5  # constant: AVAR is float64 rounding only (~1e-40)
    n, q = calibrate.fit_noise(rate, DT, 10.0)
    assert n[0] < 1e-15 and q[0] < 1e-15
    # white noise of std s at dt: N = s sqrt(dt). The fit over ~10 octaves of a 40 s record
    # leans on its shortest taus, whose Allan points have the most degrees of freedom (EDF
    # ~ 2700 at tau = dt from 4000 samples): N errs by ~1/sqrt(2 EDF) ~ 1.5 % and reads ~1 %
    # low (the relative misfit divides by the noisy points), so 8 % is > 4 sigma of it
    # for any seed
    assert n[1] == pytest.approx(1e-4 * np.sqrt(DT), rel=0.08)


def test_perfect_imu_calibrates_to_zero():
    b = simulate.bench(55.75, 37.6, 150.0)
    _, dth, dv = simulate.bench_record(b, 370.0, 1 / DT, imu.no_errors(), jax.random.key(0))
    res = calibrate.calibrate_control(dth, dv, DT, llh=b.llh, heading_ref_rad=0.0)
    # no sensor error: the estimate is the float64 rounding of the simulation, < 1e-6 deg/h
    assert np.all(np.abs(np.asarray(res.bias_rad_s)) < 1e-6 * np.pi / 180 / 3600)
    assert np.all(np.asarray(res.std_rad_s) < 1e-15)  # rounding only (2e-10 deg/h)


def test_traditional_and_sins_refuse_bad_input(record):
    b, dth, dv = record
    with pytest.raises(InputError, match="align_s"):
        traditional.calibrate_traditional(dth, dv, DT, llh=b.llh, heading_ref_rad=0.0,
                                          align_s=np.nan)  # fmt: skip
    with pytest.raises(InputError, match="pole"):
        traditional.calibrate_traditional(dth, dv, DT, llh=jnp.array([np.pi / 2, 0, 0]),
                                          heading_ref_rad=0.0, align_s=100.0)  # fmt: skip
    s0 = b.true_state()
    s32 = sins.NavState(q_nb=s0.q_nb.astype(jnp.float32), v_n=s0.v_n, llh=s0.llh)
    with pytest.raises(ValueError, match="state0.q_nb"):
        calibrate.bench_navigation(s32, dth[:10], dv[:10], DT, 0.0)
    with pytest.raises(ValueError, match="no samples"):
        from binscal_jax.nav import align

        align.align(dv[:0], 0.0, b.llh)


# --------------------------------------------------------------------------------------------
# io, passport, output paths


def test_writers_never_write_nan(tmp_path):
    t = np.arange(1, 4) * DT
    bad = np.zeros((3, 3))
    bad[1, 2] = np.nan
    with pytest.raises(ValueError, match="not written"):
        io.write_imu_log(tmp_path / "x.csv", t, bad, np.ones((3, 3)), {})
    assert not (tmp_path / "x.csv").exists()
    with pytest.raises(ValueError, match="finite"):
        passport.make_passport(np.array([np.nan, 0, 0]), np.zeros(3), body_frame="RFU",
                               method="control", gains=None, window_s=[0, 1])  # fmt: skip


def test_read_passport_json_lines_and_frames(tmp_path):
    rows = [dict(gyro_bias_deg_h=[1, 2, 3], body_frame="FRD", log=f"/x/{n}") for n in "ab"]
    p = tmp_path / "pp.json"
    p.write_text("\n".join(json.dumps(r) for r in rows))
    with pytest.raises(InputError, match="line 2 is the one of b"):
        passport.read_passport(p, log="b")
    p.write_text(json.dumps(rows[0]))
    got = passport.read_passport(p, "RFU")["gyro_bias_rfu_rad_s"]
    # FRD (x fwd, y right, z down) -> RFU (x right = FRD y, y fwd = FRD x, z up = -FRD z)
    np.testing.assert_allclose(got / (np.pi / 180 / 3600), [2, 1, -3])
    p.write_text(json.dumps(dict(rows[0], gyro_bias_deg_h=[1e300, 0, 0])))
    with pytest.raises(InputError, match="beyond any gyro"):
        passport.read_passport(p, "RFU")


def test_check_outputs(tmp_path):
    a = tmp_path / "a.csv"
    a.write_text("x")
    (tmp_path / "l.csv").symlink_to(a)
    os.link(a, tmp_path / "h.csv")
    ins = [("LOG", a)]
    for out in ("a.csv", "l.csv", "h.csv", "sub/../a.csv", "A.CSV"):
        (tmp_path / "sub").mkdir(exist_ok=True)
        with pytest.raises(InputError, match="input LOG"):
            check_outputs(inputs=ins, outputs=[("--out", tmp_path / out)])
    with pytest.raises(InputError, match="same file"):
        check_outputs(outputs=[("--a", tmp_path / "n.json"), ("--b", tmp_path / "./n.json")])
    with pytest.raises(InputError, match="folder"):
        check_outputs(outputs=[("--out", tmp_path / "sub")])
    with pytest.raises(InputError, match="does not exist"):
        check_outputs(outputs=[("--out", tmp_path / "no" / "x.json")])
    with pytest.raises(InputError, match="not a folder"):
        check_outputs(outputs=[("--out", a / "x.json")])
    check_outputs(inputs=ins, outputs=[("--out", tmp_path / "new.json"), ("--plot", None)])


@pytest.mark.parametrize(
    "side, needle",
    [
        ({"latitude_deg": 90.0}, "pole"),
        ({"latitude_deg": 89.9}, "89.5"),
        ({"sample_rate_hz": 0}, "sample_rate_hz"),
    ],
)
def test_sidecar_values(tmp_path, side, needle):
    t = np.arange(1, 11) * DT
    io.write_imu_log(tmp_path / "a.csv", t, np.zeros((10, 3)), np.tile([0, 0, 0.098], (10, 1)),
                     {})  # fmt: skip
    (tmp_path / "a.json").write_text(json.dumps(side))
    with pytest.raises(InputError, match=needle):
        io.read_imu_log(tmp_path / "a.csv")
    with pytest.raises(InputError, match="--rate 0"):
        io.read_imu_log(tmp_path / "a.csv", {"sample_rate_hz": 0.0, "latitude_deg": 1.0})


def test_several_files_are_written_all_or_none(tmp_path):
    (tmp_path / "a.csv").write_text("old")
    with pytest.raises(OSError):
        io.write_files_atomic([(tmp_path / "a.csv", b"new"), (tmp_path / "gone" / "b", b"x")])
    assert (tmp_path / "a.csv").read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.csv"]  # no temporary left


@pytest.mark.parametrize("duration, rate", [(np.nan, 100.0), (10.0, 0.0), (-1.0, 100.0),
                                            (1e-9, 100.0), (10.0, np.inf)])  # fmt: skip
def test_bench_record_refuses_what_holds_no_samples(duration, rate):
    b = simulate.bench(55.0)
    with pytest.raises(ValueError, match="bench_record"):
        simulate.bench_record(b, duration, rate, imu.no_errors(), jax.random.key(0))


def test_sins_run_refuses_bad_shapes():
    s0 = simulate.bench(55.0).true_state()
    for shape in ((10, 2), (0, 3), (3,)):
        with pytest.raises(ValueError, match="shape"):
            sins.run(s0, jnp.zeros(shape), jnp.zeros(shape), DT)
    with pytest.raises(ValueError, match="differ"):
        sins.run(s0, jnp.zeros((4, 3)), jnp.zeros((5, 3)), DT)


def test_static_average_refuses_what_the_control_method_refuses():
    # calibrate_average is called by notebooks as calibrate_control is: the same one-line
    # refusals for a NaN sample, the pole (ENU singular) and windows of too few samples.
    from binscal_jax.calib import average
    from binscal_jax.nav import imu
    from binscal_jax.sim import simulate

    b = simulate.bench(55.0, 37.0, 100.0)
    _, th, dv = simulate.bench_record(b, 120.0, 100.0, imu.no_errors())
    bad = np.array(th)
    bad[100, 1] = np.nan
    kw = dict(heading_ref_rad=0.0, align_s=60.0, control_s=60.0, what="r.csv")
    with pytest.raises(InputError, match=r"r\.csv: dtheta\[100, 1\] is nan"):
        average.calibrate_average(bad, dv, 0.01, llh=b.llh, **kw)
    with pytest.raises(InputError, match="r.csv: .*latitude"):
        average.calibrate_average(th, dv, 0.01, llh=jnp.array([np.pi / 2, 0.0, 0.0]), **kw)
    with pytest.raises(InputError, match="r.csv: .*samples"):
        average.calibrate_average(th, dv, 0.01, llh=b.llh, heading_ref_rad=0.0, align_s=60.0,
                                  control_s=0.05, what="r.csv")  # fmt: skip
    # a perfect IMU averages to zero bias (no noise: no Allan-fit failure)
    r = average.calibrate_average(th, dv, 0.01, llh=b.llh, **kw)
    assert np.all(np.abs(np.asarray(r.bias_rad_s)) < 1e-12)

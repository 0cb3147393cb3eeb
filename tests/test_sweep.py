"""Gain sweeps of one log: equal to one calibration per gain set, sharded or not."""

import os
import subprocess
import sys
from pathlib import Path

import jax
import numpy as np
import pytest

from binscal_jax import units
from binscal_jax.calib import calibrate
from binscal_jax.cli import main as cli
from binscal_jax.nav import control
from binscal_jax.sim import simulate
from binscal_jax.tuning import sweep, tune

D = units.DEG_PER_H
ROOT = Path(__file__).resolve().parents[1]


def _record(seconds=90.0, seed=1):
    b = simulate.bench(55.75, 37.62, 150.0, heading_deg=30.0)
    errs = simulate.bins_tek_errors(jax.random.key(seed))
    _, th, dv = simulate.bench_record(b, seconds, 100.0, errs, jax.random.key(10 + seed))
    return b, th, dv


GAINS = sweep.grid([0.3, 0.5], [0.0127, 0.03], [1.0, 2.0])


def test_sweep_equals_one_calibration_per_gain_set():
    # Same record, same leveling, same arithmetic (a scan that carries the window sum
    # instead of writing every state): equal to rounding. A chunk of 3 with 8 gain sets
    # also exercises the padded last chunk.
    b, th, dv = _record()
    kw = dict(llh=b.llh, heading_ref_rad=b.heading, align_s=30.0, control_s=60.0)
    bias, std = sweep.sweep_log(th, dv, 0.01, gains=GAINS, settle_s=15.0, chunk=3, **kw)
    for g, bi, si in zip(GAINS, bias, std):
        r = calibrate.calibrate_control(th, dv, 0.01, gains=control.gains(*g), settle_s=15.0, **kw)
        np.testing.assert_allclose(bi / D, np.asarray(r.bias_rad_s) / D, rtol=0, atol=1e-9)
        # The sweep's 1-sigma on this quiet bench is ARW / sqrt(T) with the simulated ARW
        # 0.01 deg/sqrt(h): the white gyro noise of the record over the averaging window
        # T = 60 s - settle (the gyro's Allan fit). The fit leans on its shortest taus,
        # whose Allan points have thousands of degrees of freedom (EDF ~ 6000 at tau = dt
        # over 90 s at 100 Hz): the fitted density errs by ~1/sqrt(2 EDF) ~ 1 % per axis,
        # so 5 % is > 4 sigma of it (and fails a window T taken without the settle,
        # sqrt(45/60) = 0.87x).
        limit = 0.01 * units.DEG_PER_SQRT_H / np.sqrt(60.0 - 15.0)
        np.testing.assert_allclose(si, limit, rtol=0.05)


def test_optimal_sweep_is_one_posterior_for_every_gain_set():
    # The optimal read-out's posterior does not depend on the gains (the feedback is a known
    # input of the model): the sweep fits the record's model once and gives every gain set
    # the same row, calibrate's optimal read-out. calibrate run with each set's own gains
    # agrees to a fraction of the 1-sigma (20 %: the nonlinear SINS's computed states differ
    # between gain sets at second order, the likelihood fit stops at a 0.1 % change of its
    # parameters, and along the flat white-noise / tilt split below the posterior mean moves
    # with them: 7 % seen; a read-out that depended on the gains would differ by its whole
    # transient, ~10 deg/h drifts times the loops' e^-t: many 1-sigmas). The 1-sigma is
    # the posterior over every second of the record, leveling included: below the control
    # window's own limit ARW / sqrt(60 s) (the record's, ARW / sqrt(90 s), is 0.82 of it).
    # How close to the record's limit one bench comes is the likelihood fit's: on this
    # bench's noise the fit splits part of the x, y gyros' white noise into a fast base
    # tilt (2.3 log-likelihood units for two more parameters; 1 of 9 seeds,
    # benchmarks/RESULTS.md, 2026-12-24 second), 0.8x the record's limit there; the Monte
    # Carlos of tests/test_calibrate.py pin the 1-sigma in the mean.
    b, th, dv = _record()
    kw = dict(llh=b.llh, heading_ref_rad=b.heading, align_s=30.0, control_s=60.0)
    bias, std = sweep.sweep_log(th, dv, 0.01, gains=GAINS, readout="optimal", **kw)
    assert np.all(bias == bias[0]) and np.all(std == std[0])
    arw = 0.01 * units.DEG_PER_SQRT_H
    assert np.all(std[0] < 0.95 * arw / np.sqrt(60.0)), std[0] * np.sqrt(90.0) / arw
    assert np.all(std[0] > 0.5 * arw / np.sqrt(90.0)), std[0] * np.sqrt(90.0) / arw
    for g in GAINS[[-1]]:  # the sweep fits at the paper gains; this set is another
        r = calibrate.calibrate_control(
            th, dv, 0.01, gains=control.gains(*g), readout="optimal", **kw
        )
        assert np.all(np.abs(bias[0] - np.asarray(r.bias_rad_s)) < 0.2 * std[0])
        # its 1-sigma in the same band as the sweep's, not equal to it: the maxima of the
        # split lie within 0.3-2 log-likelihood units and their x, y 1-sigmas span 2.3-2.95e-7
        # rad/s (0.76-0.96 of the record's limit: three starts at two gain sets,
        # benchmarks/RESULTS.md 2026-12-24 fourth), and which one a fit keeps moves with
        # the process's float rounding (a fresh clone's suite: 2.94 against the sweep's 2.46)
        s = np.asarray(r.std_rad_s)
        assert np.all((s > 0.5 * arw / np.sqrt(90.0)) & (s < 0.95 * arw / np.sqrt(60.0))), s


def test_batches_run_side_by_side_in_threads_fill_the_same_rows():
    # Three threads run the batches of 3 (the last one padded) of one compiled program at
    # once: every gain set's row must be the one a single thread computes, to the bit (the
    # same program on the same inputs), 1-sigma included. (The optimal read-out runs no
    # batches: one fit a log, whatever `workers` says.)
    b, th, dv = _record(seconds=50.0)
    kw = dict(llh=b.llh, heading_ref_rad=b.heading, align_s=20.0, control_s=30.0)
    kw |= dict(chunk=3, progress=False)
    one = sweep.sweep_log(th, dv, 0.01, gains=GAINS, workers=1, **kw)
    three = sweep.sweep_log(th, dv, 0.01, gains=GAINS, workers=3, **kw)
    np.testing.assert_array_equal(three[0], one[0])
    np.testing.assert_array_equal(three[1], one[1])
    assert len(np.unique(one[0][:, 0])) == len(GAINS)  # rows that a mix-up would show


def test_programs_compiled_early_are_the_ones_the_sweep_runs():
    # `compile_early` from shapes alone (what `binscal sweep` does before it reads the log):
    # the sweep takes both programs (leveling, chunk) instead of compiling its own and
    # gives the same rows to the bit; one of another shape is left alone.
    b, th, dv = _record(seconds=50.0)
    kw = dict(llh=b.llh, heading_ref_rad=b.heading, align_s=20.0, control_s=30.0)
    kw |= dict(chunk=3, workers=2, progress=False)
    programs = (sweep._level, sweep._chunk_window)
    try:
        ref = sweep.sweep_log(th, dv, 0.01, gains=GAINS, **kw)
        early = dict(n_sets=len(GAINS), align_s=20.0, control_s=30.0, chunk=3, workers=2)
        assert sweep.compile_early(0.01, **early)
        assert all(len(p._early) == 1 for p in programs)
        out = sweep.sweep_log(th, dv, 0.01, gains=GAINS, **kw)
        assert not any(p._early for p in programs)  # both taken
        np.testing.assert_array_equal(out[0], ref[0])
        np.testing.assert_array_equal(out[1], ref[1])
        assert sweep.compile_early(0.01, **(early | {"control_s": 25.0}))
        out = sweep.sweep_log(th, dv, 0.01, gains=GAINS, **kw)
        assert len(sweep._chunk_window._early) == 1  # not this sweep's shape
        np.testing.assert_array_equal(out[0], ref[0])
        assert not sweep.compile_early(0.01, **(early | {"control_s": 0.001}))  # no window
    finally:  # no compile left running past the test
        for p in programs:
            for done in p._early.values():
                done.exception()
            p._early.clear()


def test_default_settle_is_five_time_constants_capped_at_half_the_window():
    lat = np.radians(55.75)
    s = sweep.default_settle(
        np.array([[0.5, 0.0127, 1.0], [0.1, 0.0127, 1.0]]), lat, 0.0, 60.0, 0.01
    )
    assert s[0] == pytest.approx(calibrate.default_settle_s(control.paper_gains(), lat))
    assert s[1] == 30.0  # 5 / 0.05 = 100 s, capped


def test_sharded_sweep_on_two_cpu_devices_equals_the_unsharded_one(tmp_path):
    # The sharded path in its own process (the device count is fixed at JAX start-up).
    b, th, dv = _record(seconds=45.0)
    np.savez(tmp_path / "rec.npz", th=np.asarray(th), dv=np.asarray(dv))
    kw = dict(llh=b.llh, heading_ref_rad=b.heading, align_s=15.0, control_s=30.0, settle_s=10.0)
    ref, _ = sweep.sweep_log(th, dv, 0.01, gains=GAINS, **kw)
    code = f"""
import numpy as np, jax
from binscal_jax.sim import simulate
from binscal_jax.tuning import sweep
r = np.load({str(tmp_path / "rec.npz")!r})
b = simulate.bench(55.75, 37.62, 150.0, heading_deg=30.0)
g = sweep.grid([0.3, 0.5], [0.0127, 0.03], [1.0, 2.0])
bias, _ = sweep.sweep_log(r["th"], r["dv"], 0.01, gains=g, chunk=5, llh=b.llh,
    heading_ref_rad=b.heading, align_s=15.0, control_s=30.0, settle_s=10.0)
assert jax.device_count() == 2
np.save({str(tmp_path / "out.npy")!r}, bias)
"""
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2")
    env["PYTHONPATH"] = str(ROOT)
    subprocess.run([sys.executable, "-c", code], check=True, env=env, timeout=300)
    np.testing.assert_allclose(np.load(tmp_path / "out.npy"), ref, rtol=0, atol=1e-9 * D)


def test_compiler_options_an_xla_does_not_know_fall_back_to_a_plain_jit(monkeypatch):
    # A later jaxlib may drop the emitter option of `sweep._Program`: an unknown option is
    # refused when the program compiles, and the sweep must then compile without it.
    monkeypatch.setattr(sweep, "_COMPILER_OPTIONS", {"xla_binscal_no_such_option": True})
    f = sweep._Program(lambda x: 2.0 * x)
    assert float(f.compile(np.float64(1.0))(np.float64(1.5))) == 3.0
    assert f.use is f.plain  # and stays on the plain jit
    assert float(f.compile(np.float64(1.0))(np.float64(2.0))) == 4.0


def test_sweep_over_seeds_is_the_monte_carlo_per_gain_set():
    setup = tune.Setup(control_s=10.0, align_s=10.0)
    g = np.array([[0.5, 0.0127, 1.0], [0.4, 0.02, 2.0]])
    e = sweep.sweep_seeds(g, 4.0, setup, 3, jax.random.key(0), chunk=1)
    assert e.shape == (2, 3, 3)
    one = tune.monte_carlo(control.gains(*g[1]), 4.0, setup, 3, jax.random.key(0))
    np.testing.assert_allclose(e[1], np.asarray(one), rtol=1e-10, atol=1e-18)


def test_sweep_over_seeds_pads_its_last_batch_and_compiles_no_second_program():
    # 3 gain sets in batches of 2: the last batch padded to 2, so a sweep after one of the
    # same width compiles nothing (a batch of 1 would compile the whole Monte Carlo again);
    # and its rows are the Monte Carlo of their gain sets.
    setup = tune.Setup(control_s=10.0, align_s=10.0)
    g = np.array([[0.5, 0.0127, 1.0], [0.4, 0.02, 2.0], [0.6, 0.03, 1.5]])
    sweep.sweep_seeds(g[:2], 4.0, setup, 3, jax.random.key(0), chunk=2)
    compiles = []
    listener = lambda event, duration, **kw: compiles.append(event)
    jax.monitoring.register_event_duration_secs_listener(listener)
    try:
        e = sweep.sweep_seeds(g, 4.0, setup, 3, jax.random.key(0), chunk=2)
    finally:
        jax.monitoring.unregister_event_duration_listener(listener)
    assert "/jax/core/compile/backend_compile_duration" not in compiles
    one = tune.monte_carlo(control.gains(*g[2]), 4.0, setup, 3, jax.random.key(0))
    # the same arithmetic vmapped 2 wide instead of 1 (a padded row beside it): equal to
    # rounding (1e-10 relative); the errors are 5e-7-7e-6 rad/s, so 1e-18 absolute is < 1e-11
    np.testing.assert_allclose(e[2], np.asarray(one), rtol=1e-10, atol=1e-18)


def test_parse_range():
    np.testing.assert_allclose(sweep.parse_range("0.1:0.5:5", "--k1"), [0.1, 0.2, 0.3, 0.4, 0.5])
    np.testing.assert_allclose(sweep.parse_range("0.001:0.1:3", "--k2"), [0.001, 0.01, 0.1])
    np.testing.assert_allclose(sweep.parse_range("1,2.5", "--k3"), [1.0, 2.5])
    for bad in ("1:2", "a,b", "0:1:3", "1:2:0", ""):
        with pytest.raises(calibrate.InputError, match="--k1"):
            sweep.parse_range(bad, "--k1")


def test_cli_sweep_writes_one_row_per_gain_set(tmp_path, capsys):
    import json

    from binscal_jax import io

    from .test_cli_calibrate import _write_bench_log

    log = tmp_path / "b.csv"
    truth = _write_bench_log(log, 4)
    # a different gyro noise on each axis (1, 2, 4 x the sensor's ARW, white noise added
    # to the increments), so that an axis read against another's 1-sigma shows
    arw = float(simulate.bins_tek_errors(jax.random.key(4)).arw)  # the log's sensor
    scale = np.array([1.0, 2.0, 4.0])
    g = io.read_imu_log(log)
    extra = np.random.default_rng(0).standard_normal(g.dtheta.shape) * np.sqrt(scale**2 - 1.0)
    side = json.loads(io.sidecar_path(log).read_text())
    io.write_imu_log(log, g.time, g.dtheta + arw * np.sqrt(g.dt) * extra, g.dv, side)
    out = tmp_path / "s.csv"
    args = ["sweep", str(log), "--align-s", "60", "--control-s", "40", "--k1", "0.4,0.6"]
    args += ["--k2", "0.01:0.02:3", "--k3", "1", "--out", str(out)]
    assert cli.main(args) == 0
    rows = np.genfromtxt(out, delimiter=",", names=True)
    assert rows.shape == (6,)
    # the settle column is the settle the sweep averaged from: the default rule per set
    grid = sweep.grid([0.4, 0.6], np.linspace(0.01, 0.02, 3), [1.0])
    expect = sweep.default_settle(grid, np.radians(g.lat_deg), g.alt_m, 40.0, g.dt)
    np.testing.assert_allclose(rows["settle_s"], expect, rtol=1e-9)
    assert "bias_x_deg_h" in rows.dtype.names and "std_z_deg_h" in rows.dtype.names
    est = np.stack([rows[f"bias_{a}_deg_h"] for a in "xyz"], axis=1)
    std = np.stack([rows[f"std_{a}_deg_h"] for a in "xyz"], axis=1)
    # each axis's 1-sigma is its own: its ARW / sqrt(T) over the 40 s window less the
    # settle, to the ~1 % of the gyro's Allan fit on 100 s at 100 Hz (5 % > 4 sigma of it,
    # test_sweep_equals_one_calibration_per_gain_set)
    limit = arw * scale[None, :] / np.sqrt(40.0 - rows["settle_s"])[:, None] / D
    np.testing.assert_allclose(std, limit, rtol=0.05)
    # every gain set calibrates the same bench: each axis within 5 of its own sigma
    # (0.13, 0.27, 0.54 deg/h) of the truth
    assert np.all(np.abs(est - truth) < 5 * std), (est, truth, std)


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--k1", "0.1:x:3"], "--k1"),
        (["--k2", "-1"], "gains must be positive"),
        (["--control-s", "1000"], "shorter than"),
        (["--settle-s", "50"], "--settle-s"),
    ],
)
def test_bad_sweep_requests_are_one_clear_line_and_write_nothing(tmp_path, capsys, extra, message):
    from .test_cli_calibrate import _write_bench_log

    log = tmp_path / "b.csv"
    _write_bench_log(log, 5)
    out = tmp_path / "s.csv"
    assert (
        cli.main(
            ["sweep", str(log), "--align-s", "60", "--control-s", "40", *extra, "--out", str(out)]
        )
        == 2
    )
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1, err
    assert not out.exists()

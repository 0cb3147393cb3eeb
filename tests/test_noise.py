"""`binscal allan`: Allan deviation (allantools) and our fit of the noise figures."""

import json
from pathlib import Path

import jax
import numpy as np
import pytest

from binscal_jax import io, noise, units
from binscal_jax.cli import main as cli
from binscal_jax.nav import imu
from binscal_jax.sim import simulate

from .helpers import count_with_carry

DT = 0.01
RLG_LOG = (
    Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "real"
    / "psins_lasergyro_static_1847s.csv.gz"
)  # fmt: skip
# Peak of the Allan deviation of a first-order Gauss-Markov process of std sigma:
# 0.618 sigma (near tau = 1.89 T; IEEE Std 952 Annex C, El-Sheimy et al. 2008), read as a
# bias instability by the 0.664 flicker-floor convention.
GM_PEAK = 0.618


def _static_log(seconds=4250.0, seed=0, **extra):
    b = simulate.bench(55.75, 37.62, 150.0)
    errs = imu.errors(arw_deg_sqrt_h=0.01, vrw_m_s_sqrt_h=0.005, **extra)
    _, th, dv = simulate.bench_record(b, seconds, 100.0, errs, jax.random.key(seed))
    return np.asarray(th), np.asarray(dv)


def test_allantools_curve_agrees_with_the_package_allan_variance():
    # one truth: the overlapping AVAR of imu.allan_variance (the calibration's) and
    # allantools' oadev are the same estimator
    x = np.random.default_rng(1).standard_normal((20000, 2))
    curve = noise.allan_curve(x, DT, taus=[0.01, 0.1, 1.0, 10.0])
    for i, m in enumerate([1, 10, 100, 1000]):
        np.testing.assert_allclose(curve.adev[i] ** 2, imu.allan_variance(x, DT, m), rtol=1e-9)
    assert np.all(curve.lo < curve.adev) and np.all(curve.adev < curve.hi)


def test_white_noise_figures_of_a_4250_s_static_log_within_5_percent():
    # ARW 0.01 deg/sqrt(h), VRW 0.005 m/s/sqrt(h) (the BINS-TEK bench): the fit reads the
    # white term from ~60 Allan points; from 4250 s of data its statistical error is < 1 %,
    # so 5 % (the aim; its bar is 10 %) fails only for a wrong fit or unit.
    th, dv = _static_log()
    rep = noise.noise_report(th, dv, DT)
    np.testing.assert_allclose(rep["gyro_arw_deg_sqrt_h"], 0.01, rtol=0.05)
    np.testing.assert_allclose(rep["accel_vrw_m_s_sqrt_h"], 0.005, rtol=0.05)
    # the conventions: deg/s/sqrt(Hz) = deg/sqrt(s) = deg/sqrt(h) / 60; ug/sqrt(Hz)
    np.testing.assert_allclose(rep["gyro_arw_deg_s_sqrt_hz"], 0.01 / 60, rtol=0.05)
    np.testing.assert_allclose(rep["accel_vrw_ug_sqrt_hz"], 0.005 / 60 / 9.80665e-6, rtol=0.05)
    np.testing.assert_allclose(rep["gyro_sample_sigma_deg_s"], 0.01 / 60 / np.sqrt(DT), rtol=0.05)
    # no bias in the data: the bias instability is only a bound, and a small one
    assert not any(rep["gyro_bias_instability_resolved"])
    assert max(rep["gyro_bias_instability_deg_h"]) < 0.05
    assert all(x is None for x in rep["gyro_quantum_arcsec"])  # white noise: not quantized


def test_gauss_markov_bias_instability_within_25_percent():
    # sigma 0.3 deg/h, T = 30 s: the deviation peaks at 0.62 sigma = 0.19 deg/h near 57 s,
    # above the white 0.08 deg/h there. 4250 s hold ~140 correlation times: the realised
    # variance scatters by ~12 %; 24 seeded axes tried in development were all within 16 %.
    th, dv = _static_log(seed=3, gyro_bi_deg_h=0.3, gyro_bi_tau_s=30.0)
    rep = noise.noise_report(th, dv, DT)
    assert all(rep["gyro_bias_instability_resolved"])
    np.testing.assert_allclose(rep["gyro_bias_instability_deg_h"], GM_PEAK / 0.664 * 0.3, rtol=0.25)
    np.testing.assert_allclose(rep["gyro_arw_deg_sqrt_h"], 0.01, rtol=0.1)
    # read back as the prior `binscal calibrate` takes: the process's own std (the figure's
    # 25 %) and correlation time. T is read from where the deviation peaks, and the peak is
    # flat: the Gauss-Markov AVAR stays within 10 % of its maximum from tau = 1.06 T to
    # 3.3 T (the peak 1.89 T), about what the ~12 % errors of the AVAR points there blur,
    # so T is known only to within 0.56-1.76x of its value
    sigma, t_c = noise.gauss_markov_prior(
        np.array(rep["gyro_bias_instability_deg_h"]), np.array(rep["gyro_bias_instability_tau_s"])
    )
    np.testing.assert_allclose(sigma, 0.3, rtol=0.25)
    assert np.all((0.55 * 30.0 <= t_c) & (t_c <= 1.8 * 30.0)), t_c


def test_gauss_markov_allan_variance_matches_a_long_simulated_process():
    x = np.asarray(imu.gauss_markov(jax.random.key(4), 400000, 0.1, 1.0, 5.0))  # 4e4 s, T 5 s
    for tau in (1.0, 10.0, 50.0):
        m = int(round(tau / 0.1))
        got = imu.allan_variance(x, 0.1, m)
        # 8000 correlation times: each AVAR point to a few %
        np.testing.assert_allclose(got, noise.gauss_markov_avar(tau, 1.0, 5.0), rtol=0.1)


def test_quantized_increments_are_identified():
    rng = np.random.default_rng(2)
    step = 0.1 * units.ARCSEC
    counts = np.round(rng.normal(3.0, 2.0, (5000, 3)))
    assert noise.detect_quantum(counts * step) == pytest.approx([step] * 3, rel=1e-9)
    assert noise.detect_quantum(rng.normal(0, 1, (5000, 1)) * step) == [None]


def test_counts_differenced_from_a_running_sum_in_float_keep_their_quantum():
    # A logger that counts with carry and writes each increment as the difference of two
    # running totals (step x round(integral / step)) leaves float rounding of the totals'
    # size in every increment: 3 q and 3 q + 1e-22 are then distinct values, and the
    # smallest step between distinct values is rounding, not the quantum. The integral
    # here runs to ~5e3 counts over 5000 samples; its rounding is ~1e-12 of a count,
    # far inside the 1e-3 of a count the detector accepts.
    rng = np.random.default_rng(5)
    step = 0.1 * units.ARCSEC
    inc = count_with_carry(rng.normal(1.5, 0.3, (5000, 3)) * step, step)
    assert len(np.unique(inc[:, 0])) > len(np.unique(np.round(inc[:, 0] / step)))  # rounding
    assert noise.detect_quantum(inc) == pytest.approx([step] * 3, rel=1e-9)


@pytest.mark.skipif(not RLG_LOG.exists(), reason="shared/data/real is not available")
def test_ring_laser_gyro_log_gives_finite_figures_and_its_0_1_arcsec_quantum(capsys):
    assert cli.main(["allan", str(RLG_LOG), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    for key in ("gyro_arw_deg_sqrt_h", "accel_vrw_m_s_sqrt_h", "gyro_bias_instability_deg_h"):
        assert len(rep[key]) == 3 and np.all(np.isfinite(rep[key])), key
    # PSINS format: 0.1 arcsec per gyro count (shared/data/real/README.md)
    assert rep["gyro_quantum_arcsec"] == pytest.approx([0.1, 0.1, 0.1], rel=1e-6)


def test_allan_command_prints_the_conventions_and_writes_plot_and_kalibr(tmp_path, capsys):
    th, dv = _static_log(600.0, seed=5)
    log = tmp_path / "s.csv"
    io.write_imu_log(log, DT * np.arange(1, th.shape[0] + 1), th, dv, {"latitude_deg": 55.75})
    png, yaml = tmp_path / "a.png", tmp_path / "imu.yaml"
    assert cli.main(["allan", str(log), "--plot", str(png), "--kalibr", str(yaml)]) == 0
    out = capsys.readouterr().out
    for unit in ("deg/sqrt(h)", "deg/s/sqrt(Hz)", "m/s/sqrt(h)", "ug/sqrt(Hz)", "per-sample"):
        assert unit in out
    # the bias instability as the prior `binscal calibrate` takes (`noise.gauss_markov_prior`)
    assert "as a wander prior" in out and "--corr-time-s" in out
    assert png.read_bytes()[:4] == b"\x89PNG"
    text = yaml.read_text()
    dens = float(text.split("gyroscope_noise_density:")[1].split()[0])
    assert dens == pytest.approx(0.01 * units.DEG_PER_SQRT_H, rel=0.1)  # rad/s/sqrt(Hz)
    # too short a log: one line, nothing written
    io.write_imu_log(tmp_path / "t.csv", DT * np.arange(1, 101), th[:100], dv[:100], {})
    assert cli.main(["allan", str(tmp_path / "t.csv"), "--plot", str(tmp_path / "b.png")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "too few" in err
    assert not (tmp_path / "b.png").exists()

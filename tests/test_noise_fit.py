"""The Allan fit on records with a noise-free axis: a perfect simulated IMU, or one noisy axis
beside two quiet ones, gives figures (zero where there is no noise), never an error."""

import numpy as np

from binscal_jax import noise, units

DT = 0.01


def test_a_noise_free_record_has_zero_figures_and_no_error():
    # A perfect IMU on a bench: constant increments. Every AVAR point is zero, which the
    # relative misfit once weighed infinitely (SVD did not converge in `binscal allan`).
    n = 60_000
    dtheta = np.tile([1e-7, 5e-7, 6e-7], (n, 1)) * DT
    dv = np.tile([0.0, 0.0, 9.81], (n, 1)) * DT
    rep = noise.noise_report(dtheta, dv, DT)
    for key in ("gyro_arw_deg_sqrt_h", "gyro_bias_instability_deg_h", "accel_vrw_m_s_sqrt_h"):
        # constants written in float64: AVAR at the rounding level (1e-16 relative) at most
        assert np.all(np.isfinite(rep[key])) and np.max(rep[key]) < 1e-12, (key, rep[key])


def test_one_noisy_axis_keeps_its_arw_beside_two_noise_free_ones():
    # White rate noise of density N on x only: the fit of x must not depend on y, z being
    # exactly quiet. At 600 s and 100 Hz the ARW estimate from the 1 s point has an error of
    # ~1 / sqrt(2 * 600) ~ 3 % (1-sigma of the AVAR at tau = 1 s, edf ~ T / tau); 12 % is
    # four of those, and the per-axis fit takes N from all the short-tau points, better.
    rng = np.random.default_rng(0)
    n, arw = 60_000, 0.05 * units.DEG_PER_SQRT_H  # [rad/sqrt(s)]
    dtheta = np.zeros((n, 3))
    dtheta[:, 0] = arw * np.sqrt(DT) * rng.standard_normal(n)
    dv = np.tile([0.0, 0.0, 9.81 * DT], (n, 1))
    rep = noise.noise_report(dtheta, dv, DT)
    got = rep["gyro_arw_deg_sqrt_h"]
    assert abs(got[0] / 0.05 - 1.0) < 0.12, got
    assert got[1] == 0.0 and got[2] == 0.0, got

"""The read-out window's rules, stated once: the default settle time (where the window
average starts) and what every read-out averages."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from binscal_jax.calib import calibrate
from binscal_jax.model import analytic
from binscal_jax.nav import control
from binscal_jax.tuning import sweep

LAT = float(np.radians(55.75))


def _transient_left(gains, dt, settle_s):
    """max over axes of |omega_c(t) - omega_c(inf)| / |omega_c(inf)| at the first sample of
    the window, for constant drifts from rest, as `sins.run` samples the loop."""
    u = jnp.zeros(6).at[:3].set(1e-5)
    x0 = jnp.zeros(5)
    xs = analytic.discrete_response(LAT, 0.0, gains, dt, x0, u, n_steps=800, position=False)
    wc = np.asarray(xs) @ np.asarray(analytic.control_matrix(gains, position=False)).T
    left = np.max(np.abs(wc - wc[-1]), axis=1) / np.max(np.abs(wc[-1]))
    return left[int(np.ceil(settle_s / dt - 1e-9))]


def test_default_settle_leaves_e_minus_5_of_the_transient_of_the_loop_as_it_is_sampled():
    # The rule: five time constants of the slowest loop, e^-5 of the transient left when the
    # window opens. Sampled at dt = 0.1 s, gains K = (5, 5, 5) decay slower than the
    # continuous loop: the continuous rule (2 s) leaves 0.039 of the transient (6x e^-5),
    # the sampled rule (3.4 s, dt / -ln rho per time constant) 0.0023 (a 3x margin under
    # e^-5: the envelope's mode-shape prefactor is of order 1). A deterministic check.
    g, dt = control.gains(5.0, 5.0, 5.0), 0.1
    settle = calibrate.default_settle_s(g, LAT, dt=dt)
    assert _transient_left(g, dt, settle) < np.exp(-5.0)
    assert _transient_left(g, dt, calibrate.default_settle_s(g, LAT)) > 3 * np.exp(-5.0)
    # at 100 Hz the paper's gains settle as the continuous loop does: 5 / (K1 / 2) = 20 s
    assert calibrate.default_settle_s(control.paper_gains(), LAT, dt=0.01) == pytest.approx(20.0)


def test_a_batch_of_gain_sets_gets_each_set_s_settle_time_and_the_cap():
    # one rule for calibrate (one gain set) and the sweep (a batch): the same numbers to
    # the bit, and the sweep's cap at half the control window
    k = np.array([[0.5, 0.0127, 1.0], [5.0, 5.0, 5.0], [0.1, 0.0127, 1.0]])
    batch = calibrate.default_settle_s(control.gains(*k.T), LAT, dt=0.1)
    one = [calibrate.default_settle_s(control.gains(*row), LAT, dt=0.1) for row in k]
    np.testing.assert_array_equal(batch, one)
    capped = sweep.default_settle(k, LAT, 0.0, 60.0, 0.1)
    np.testing.assert_array_equal(capped, np.minimum(one, 30.0))
    assert one[2] == pytest.approx(100.0)  # 5 / 0.05: capped to 30 s in the sweep


def test_the_window_starts_on_the_sample_grid_whatever_the_rounding_of_the_division():
    # 16.1 s at 1 ms: 16.1 / 0.001 rounds to 16100.000000000002, and a plain ceil would
    # start the average one sample late (16101) where the model starts it on time
    assert 16.1 / 0.001 > 16100.0
    assert control.window_start(16.1, 0.001) == 16100.0
    assert control.window_start(15.0, 0.01) == 1500.0
    assert control.window_start(15.004, 0.01) == 1501.0  # off the grid: the next sample
    # NumPy in, NumPy out (the sweep's host code runs no JAX kernel); JAX in, JAX out
    assert isinstance(control.window_start(np.array([15.0, 20.0]), 0.01), np.ndarray)
    assert isinstance(control.window_start(jnp.asarray(15.0), 0.01), jax.Array)


def test_the_window_mean_is_the_mean_of_the_samples_from_k0_with_k0_traced_or_not():
    # the masked sum over all samples / the count equals the slice mean up to the rounding
    # of a different summation order (a few ulp of the mean: 1e-15 relative), and a traced
    # k0 (one compilation for every settle time) gives the same bits as a concrete one
    x = jax.random.normal(jax.random.key(0), (500, 3), dtype=jnp.float64) + 3.0
    for k0 in (0, 1, 137, 499):
        got = control.window_mean(x, k0)
        np.testing.assert_allclose(got, np.mean(np.asarray(x)[k0:], axis=0), rtol=1e-14)
        traced = jax.jit(control.window_mean)(x, jnp.int32(k0))
        np.testing.assert_array_equal(np.asarray(traced), np.asarray(got))

"""The static average: the simplest gyro-bias estimate a user would try on a bench.

Level over the first `align_s` seconds (`align.align`, heading from the bench reference),
then over the next `control_s` seconds (the same window the control method uses, here all
of it: there is no loop to settle)

    b = mean(omega~_b) - C_bn omega_ie^n,

the mean gyro rate minus the Earth rate projected with the levelled attitude. On a quiet
bench it reaches the averaging limit ARW / sqrt(T) over the whole window; on a real base it
keeps every rotation of the base the gyros sense (a tilt change delta over the window adds
delta / T), which the control method's horizontal loops cancel against the accelerometers.

Uncertainty (1-sigma per axis): the estimate errs by the window mean of what the gyros sense
besides the bias, so its 1-sigma is the long-run variance of the gyro-rate series itself
(`calibrate.readout_std`, the same estimator as the control read-out's: AVAR(tau) = N^2/tau
+ 3 Q^2/tau^2 fitted over the leveling + control segment, var = N^2/T + 2 Q^2/T^2), from
the tau the control read-out starts at with the paper's gains (`calibrate.correlation_time_s`,
two time constants of its slowest loop: 8 s), so that both methods are read at the same
frequencies (white noise is white at any tau, and a real base's rocking and vibration,
faster than that, read as bounded), to a quarter of the segment. The Earth-rate
mis-projection by the levelling error is the same accelerometer-bias floor as for every
static method (`calibrate.effective_bias`).
What a static bench can see and the uncertainty model: docs/method.md.
"""

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ..errors import InputError
from ..nav import align, control, earth, rotations
from .calibrate import correlation_time_s, readout_std
from .checks import MIN_AVERAGING_SAMPLES, check_bench, check_stationary


class AverageResult(eqx.Module):
    """Result of `calibrate_average` (SI, RFU body axes): bias_rad_s, std_rad_s (and its
    white and bounded parts noise_std_rad_s, boundary_std_rad_s) [rad/s]; the windows
    align_s, control_s [s]."""

    bias_rad_s: Float[Array, "3"]
    std_rad_s: Float[Array, "3"]
    noise_std_rad_s: Float[Array, "3"]
    boundary_std_rad_s: Float[Array, "3"]
    align_s: float = eqx.field(static=True)
    control_s: float = eqx.field(static=True)


def calibrate_average(
    dtheta,
    dv,
    dt: float,
    *,
    llh,
    heading_ref_rad: float,
    align_s: float = 300.0,
    control_s: float = 60.0,
    what: str = "record",
) -> AverageResult:
    """Static-average gyro biases of a bench record (module docstring).

    **Arguments:** as `calibrate.calibrate_control`: (n, 3) RFU increments [rad], [m/s],
    dt [s], llh (lat, lon [rad], h [m]), the bench heading [rad], the leveling and
    averaging windows [s] (consecutive from the start) and the record's name for messages.

    **Returns:** `AverageResult`; raises `io.InputError` for windows that do not fit or a
    record that is not a stationary bench.
    """
    rec = check_bench(dtheta, dv, dt, llh=llh, heading_rad=heading_ref_rad, align_s=align_s,
                      control_s=control_s, what=what, window="average")  # fmt: skip
    dtheta, dv, dt, llh, (lat, alt), n_align, n_ctrl = rec  # the checks of calibrate_control
    if n_ctrl < MIN_AVERAGING_SAMPLES:
        raise InputError(
            f"{what}: --control-s {control_s:g} gives {n_ctrl} samples to average at the "
            f"{dt:g} s sample interval; need at least {MIN_AVERAGING_SAMPLES}"
        )
    seg = slice(0, n_align + n_ctrl)
    check_stationary(dtheta[seg], dv[seg], dt, lat, alt, what)
    state0 = align.align(dv[:n_align], heading_ref_rad, llh)
    c_nb = rotations.dcm_from_quat(state0.q_nb)
    w_ie_b = c_nb.T @ earth.omega_ie_n(llh[0])
    rate = np.asarray(dtheta[seg]) / dt
    bias = control.window_mean(jnp.asarray(rate[n_align:]), 0) - w_ie_b  # the whole window
    tau_min = correlation_time_s(control.paper_gains(), lat, alt)  # the control read-out's
    noise, bound = readout_std(rate, dt, n_ctrl * dt, tau_min, what)
    return AverageResult(
        bias_rad_s=bias,
        std_rad_s=jnp.asarray(np.sqrt(noise**2 + bound**2)),
        noise_std_rad_s=jnp.asarray(noise),
        boundary_std_rad_s=jnp.asarray(bound),
        align_s=float(align_s),
        control_s=float(control_s),
    )

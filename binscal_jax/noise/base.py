"""What the control loops see of a base: the part of the gyro signal that the accelerometers
do not explain, its noise terms in the band the loops respond in, and how far the base turns
between leveling and control. Used by the tuner (`tune.noise_from_log`) and by the window
read-out's 1-sigma (`calibrate.calibrate_control`: the start of the control run).
"""

import numpy as np

from .allan import band_psd, nonneg_lstsq

# The band of the residual's spectrum that the horizontal figures are fitted to [Hz]: the
# loops respond up to their natural frequency, ~0.06 Hz for the paper's gains and < 0.3 Hz
# for any set the tuner takes (K_max), and pass (omega_n / omega)^2 of the power above it
# (< 1 % from 1 Hz on). A parked vehicle's residual rises ~f^2.2 from 0.1 to 5 Hz (RLG log:
# vibration), so the white terms are read where the loops see them, not where the
# vibration's shape decides them (Allan blocks of 0.05-10 s gave the RLG log a VRW of
# 0.020 m/s/sqrt(h) that its own spectrum at 0.005-0.05 Hz puts at ~0.004).
PSD_BAND_HZ = 1.0


def sensed_alike_angle(dtheta, dv, dt: float, g: float):
    """The horizontal gyro angle that the accelerometers do not explain, per sample (n, 2)
    [rad].

    A level base that tilts turns the measured gravity: for small angles
    d f_x / dt = -g omega_y, d f_y / dt = g omega_x, so the tilt the accelerometers imply is
    alpha = (f_y / g, -f_x / g). The horizontal loops compare exactly these two (the
    computed attitude rotates with the gyros; the velocity error grows with the specific
    force it then mis-projects), so motion sensed alike cancels there (on the RLG log:
    0.005 deg/h scatter against 0.15 deg/h of rocking in the static average). The residual
    r = theta_gyro - alpha (the integrated gyro angle at the interval midpoints less the
    sample's accelerometer tilt) keeps what does not cancel: gyro noise (a random walk),
    accelerometer noise and vibration (in alpha), and a ramp (Earth rate, biases).
    """
    th, f = np.asarray(dtheta), np.asarray(dv) / dt
    angle = np.cumsum(th[:, :2], axis=0) - 0.5 * th[:, :2]  # at the interval midpoints
    return angle - np.stack([f[:, 1], -f[:, 0]], axis=1) / g


def residual_noise(dtheta, dv, dt: float, g: float, axis: int | None = None):
    """The three white terms of the model fitted to the spectrum of `sensed_alike_angle` (x
    and y pooled, or column `axis` alone) up to `PSD_BAND_HZ` (`noise.band_psd`, bands of a
    tenth of a decade, each weighed alike on its relative misfit, `noise.nonneg_lstsq`).
    Column 0 holds gyro x and accelerometer y (f_y / g), column 1 gyro y and accelerometer
    x: a parked vehicle sways sideways more than fore and aft (RLG log, 1050-1500 s: VRW
    0.0026 m/s/sqrt(h) in column 1, none in column 0). One-sided, with
    D(f) = 2 (1 - cos(2 pi f dt)) / dt^2 the spectrum of a per-sample difference:

        S(f) = 2 N^2 / D(f)          gyro white rate: a random walk of the angle
             + 2 VRW^2 / g^2         accelerometer white noise: white tilt
             + 2 w^2 dt D(f) / g^2   vibration: a base velocity w white per sample (the
                                     `tune.Setup.vel_jitter` model), whose specific force
                                     is its difference

    **Returns:** (N^2 [rad^2/s], VRW^2 [m^2/s^3], w^2 [m^2/s^2]).
    """
    r = sensed_alike_angle(dtheta, dv, dt, g)
    f, p, _, _ = band_psd(r if axis is None else r[:, axis : axis + 1], dt, PSD_BAND_HZ)
    d = 2.0 * (1.0 - np.cos(2.0 * np.pi * f * dt)) / dt**2
    basis = np.stack([2.0 / d, np.full_like(f, 2.0 / g**2), 2.0 * dt * d / g**2], axis=1)
    w = 1.0 / np.where(p > 0, p, np.inf)  # relative misfit
    arw2, vrw2, jit2 = nonneg_lstsq(basis * w[:, None], w * p)
    return float(arw2), float(vrw2), float(jit2)


def start_velocity(dtheta, dv, dt: float, g: float, f_lo: float = 0.05) -> float:
    """RMS per horizontal axis of the base's vibration velocity at one instant [m/s], as the
    start of a control run sees it: the computed velocity starts at zero while the base
    moves at w(t0), so the loop takes -w(t0) for a velocity error, whatever the frequency of
    w (a step), as long as w changes within the window (above `f_lo`, Hz; slower motion is
    common to the whole window). From the spectrum of `sensed_alike_angle` up to the
    Nyquist frequency less the gyro and accelerometer white terms of `residual_noise`, as a
    velocity (g^2 S / D(f)), integrated over f > f_lo. On a white-per-sample vibration this
    is the `residual_noise` w; on the RLG log 1.25 mm/s against a fitted w of 0.7 mm/s: a
    parked vehicle's sway has most of its velocity above 2 Hz, beyond the fit's band."""
    arw2, vrw2, _ = residual_noise(dtheta, dv, dt, g)
    f, p, _, width = band_psd(sensed_alike_angle(dtheta, dv, dt, g), dt, 0.5 / dt, 20)
    d = 2.0 * (1.0 - np.cos(2.0 * np.pi * f * dt)) / dt**2
    vib = np.clip(p - 2.0 * arw2 / d - 2.0 * vrw2 / g**2, 0.0, None) * g**2 / d
    return float(np.sqrt(np.sum((vib * width)[f >= f_lo])))


def base_tilt(dtheta, dv, dt: float, g: float, align_s: float) -> float:
    """How far the base turns between a leveling window and each second after it, as both
    sensors see it [rad] (RMS per horizontal axis): with d_gyro(t) the change of the 1 s mean
    gyro angle (a line through the record taken out: Earth rate and biases) against its mean
    over the `align_s` before it, and d_acc(t) the same of the accelerometer tilt alpha
    (`sensed_alike_angle`), tilt^2 = mean(d_gyro d_acc) over x, y (clipped at zero). A turn
    of the base is in both; the gyro's random walk and the accelerometer's noise and
    vibration (a parked vehicle's sway: 200 urad of 1 s "tilt" on the RLG log that its RLGs
    do not see) are in one each and average out of the product. 0 when the record holds no
    second after the first leveling window."""
    dth, dv = np.asarray(dtheta), np.asarray(dv)
    m = max(int(round(1.0 / dt)), 1)
    nb = dv.shape[0] // m
    na = max(int(round(align_s / (m * dt))), 1)
    if nb <= na:
        return 0.0
    angle = np.cumsum(dth[:, :2], axis=0) - 0.5 * dth[:, :2]  # at the interval midpoints
    ang = angle[: nb * m].reshape(nb, m, 2).mean(axis=1)
    t = np.arange(nb, dtype=float)
    poly = np.polynomial.polynomial
    ang = ang - poly.polyval(t, poly.polyfit(t, ang, 1)).T  # Earth rate and gyro biases
    f = dv[: nb * m].reshape(nb, m, 3).sum(axis=1) / (m * dt)
    alpha = np.stack([f[:, 1], -f[:, 0]], axis=1) / g

    def change(x):  # against the mean of the na blocks before
        c = np.cumsum(np.concatenate([np.zeros((1, 2)), x]), axis=0)
        return x[na:] - (c[na:nb] - c[: nb - na]) / na

    return float(np.sqrt(max(np.mean(change(ang) * change(alpha)), 0.0)))


__all__ = ["PSD_BAND_HZ", "sensed_alike_angle", "residual_noise", "start_velocity", "base_tilt"]

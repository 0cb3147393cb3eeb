"""The experiment a tuning is for (`tune.Setup`) from what is known of it: figures in
display units, each one left out taken from a log's own noise where a log is given
(`tune.noise_from_log`), else a default. What `binscal tune` builds from its flags.
"""

import numpy as np

from .. import units
from . import tune

# Where neither a figure nor a log gives one: the sensor, the rate and the bias of
# `tune.Setup`'s own defaults (ARW 0.01 deg/sqrt(h), VRW 0.005 m/s/sqrt(h), 100 Hz,
# 10 deg/h), at a mid latitude at sea level (`tune.Setup` itself defaults to the paper's
# 55.75 deg, 150 m).
DEFAULT_LAT_DEG = 45.0
DEFAULT_ALT_M = 0.0


def _figure(x):
    """A `tune.Setup` noise figure: one number, or one per axis (as a log gives them)."""
    return tuple(float(a) for a in x) if np.ndim(x) else float(x)


def setup_for(
    control_s: float,
    *,
    arw_deg_sqrt_h=None,
    vrw_m_s_sqrt_h=None,
    bias_deg_h=None,
    bias_instability_deg_h: float | tuple[float, float, float] = 0.0,
    corr_time_s: float = 0.0,
    base_tilt_urad=None,
    align_s: float = 60.0,
    lat_deg=None,
    alt_m=None,
    dt_s=None,
    dtheta=None,
    dv=None,
) -> tune.Setup:
    """`tune.Setup` for a control window of `control_s` [s] from figures in display units.

    With a log's increments (`dtheta`, `dv`, at `dt_s`, its site `lat_deg`, `alt_m`), the
    ARW, VRW, base tilt and vibration left out are the log's (`tune.noise_from_log`, per
    axis); a figure given overrides the log's. Without a log, the figures left out are the
    defaults of `tune.Setup` (ARW 0.01 deg/sqrt(h), VRW 0.005 m/s/sqrt(h), a 100 Hz rate,
    bias 10 deg/h), no base tilt or vibration, at `DEFAULT_LAT_DEG`, `DEFAULT_ALT_M`.

    **Arguments:**
    - control_s: the control window T [s]
    - arw_deg_sqrt_h [deg/sqrt(h)], vrw_m_s_sqrt_h [m/s/sqrt(h)]: white noise figures
    - bias_deg_h: expected gyro bias, RMS per axis [deg/h]
    - bias_instability_deg_h [deg/h], corr_time_s [s]: Gauss-Markov bias wander (0: none),
      one figure for every axis or three (E, N, U)
    - base_tilt_urad: RMS tilt of the base between leveling and control [urad]
    - align_s: the leveling window [s]
    - lat_deg [deg], alt_m [m]: the site; dt_s: the sampling interval [s]
    - dtheta, dv: (n, 3) increments of a stationary log [rad], [m/s], or None

    **Returns:** `tune.Setup` (SI).
    """
    defaults = tune.Setup._field_defaults
    lat_deg = DEFAULT_LAT_DEG if lat_deg is None else lat_deg
    alt = alt_m or DEFAULT_ALT_M  # None (or 0): the default
    dt = defaults["dt"] if dt_s is None else dt_s
    arw = defaults["arw"] if arw_deg_sqrt_h is None else arw_deg_sqrt_h * units.DEG_PER_SQRT_H
    vrw = defaults["vrw"] if vrw_m_s_sqrt_h is None else vrw_m_s_sqrt_h * units.M_S_PER_SQRT_H
    tilt = (base_tilt_urad or 0.0) * 1e-6
    jitter = 0.0
    if dtheta is not None:
        nz = tune.noise_from_log(dtheta, dv, dt, np.radians(lat_deg), alt, align_s)
        arw = nz.arw if arw_deg_sqrt_h is None else arw
        vrw = nz.vrw if vrw_m_s_sqrt_h is None else vrw
        tilt = nz.base_tilt if base_tilt_urad is None else tilt
        jitter = nz.vel_jitter
    bias = defaults["bias"] if bias_deg_h is None else float(bias_deg_h) * units.DEG_PER_H
    return tune.Setup(
        control_s=float(control_s),
        dt=float(dt),
        lat=float(np.radians(lat_deg)),
        alt=float(alt),
        arw=_figure(arw),
        vrw=_figure(vrw),
        bias=bias,
        bias_instability=_figure(np.asarray(bias_instability_deg_h, float) * units.DEG_PER_H),
        corr_time_s=float(corr_time_s),
        base_tilt=float(tilt),
        vel_jitter=_figure(jitter),
        align_s=float(align_s),
    )

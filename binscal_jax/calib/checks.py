"""Checks of what the calibrations are given: a record of increments (shape, dtype, finite
values), the bench site, the windows, a stationary bench, and the sampled loop's stability
for a gain set. Each raises `InputError` with one line naming the cause and the fix."""

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..errors import InputError
from ..model import analytic
from ..nav.control import Gains
from ..nav.earth import Site
from ..nav.frames import MAX_LATITUDE_DEG


def check_stationary(dtheta, dv, dt, lat=None, alt=None, what="record", *, t0=None):
    """Reject a record that is not at rest, by `stationarity.detect_motion`: a change of
    the specific force's direction or of the body rate beyond the record's own noise (a
    record at rest is refused with probability 1e-3). A constant accelerometer level error
    and a gyro bias of any size pass. The message names the moving time ranges.

    **Arguments:**
    - dtheta, dv: (n, 3) increments [rad], [m/s]
    - dt: sample interval [s]
    - lat, alt: the site (unused: the test needs no gravity model; kept for the callers)
    - what: the record's name for the message
    - t0: the clock at the record's start [s], or None to give times from its start
    """
    from .stationarity import detect_motion

    found = detect_motion(dtheta, dv, dt, t0=0.0 if t0 is None else t0)
    if found.stationary:
        return found
    clock = "s" if t0 is not None else "s from the start of the window"
    raise InputError(
        f"{what}: not a stationary bench: the specific force's direction or the body rate "
        f"changes beyond the record's own noise at {found.where()}"
        + ("" if t0 is not None else f" ({clock})")
        + "; choose a quiet stretch with --start-s, --align-s and --control-s, or record at "
        "rest"
    )


# The averaging window must hold at least this many samples (below it the mean and the Allan
# fit of its noise say nothing).
MIN_AVERAGING_SAMPLES = 10


def is_real(x) -> bool:
    """A real scalar (Python, NumPy or a 0-d JAX array), not a bool."""
    if isinstance(x, bool | np.bool_):
        return False
    try:
        a = np.asarray(x)
    except Exception:  # noqa: BLE001
        return False
    return a.ndim == 0 and (
        np.issubdtype(a.dtype, np.integer) or np.issubdtype(a.dtype, np.floating)
    )


def check_record(dtheta, dv, dt, what: str = "record"):
    """Check a record of increments for the calibrations: float64 arrays of shape (n, 3),
    the same n, finite values, a positive finite dt. Returns them as JAX arrays; raises
    `InputError` (one line naming the first bad sample) otherwise."""
    if not is_real(dt) or not np.isfinite(dt) or dt <= 0:
        raise InputError(f"{what}: dt must be a positive number of seconds, got {dt!r}")
    out = []
    for name, x in (("dtheta", dtheta), ("dv", dv)):
        try:
            a = np.asarray(x)
        except Exception:  # noqa: BLE001  (anything that is not an array)
            raise InputError(f"{what}: {name} must be an (n, 3) float64 array") from None
        if a.dtype != np.float64:
            raise InputError(
                f"{what}: {name} has dtype {a.dtype}; calibration needs float64 (biases of "
                "1e-7 rad/s next to the Earth rate: single precision loses them)"
            )
        if a.ndim != 2 or a.shape[1] != 3 or a.shape[0] < 1:
            raise InputError(f"{what}: {name} must have shape (n, 3), got {a.shape}")
        bad = ~np.isfinite(a)
        if bad.any():
            k, j = np.argwhere(bad)[0]
            raise InputError(
                f"{what}: {name}[{k}, {j}] is {a[k, j]}, not a finite number; repair the "
                "record or cut it before that sample"
            )
        out.append(jnp.asarray(a))
    if out[0].shape != out[1].shape:
        raise InputError(
            f"{what}: dtheta {out[0].shape} and dv {out[1].shape} must have the same shape"
        )
    return out[0], out[1]


def check_site(llh, heading_rad, what: str = "record"):
    """Check the bench site (lat, lon [rad], h [m]) and heading [rad]: finite, latitude
    within +-MAX_LATITUDE_DEG (the ENU frame is singular at the poles: there the heading
    and the transport rate tan(L) are undefined; at 89.9 deg the z estimate is already off
    by 0.014 deg/h). Returns llh as a float64 JAX array."""
    a = np.asarray(llh)
    if a.shape != (3,) or not np.issubdtype(a.dtype, np.number) or not np.all(np.isfinite(a)):
        raise InputError(f"{what}: llh must be 3 finite numbers (lat, lon [rad], h [m])")
    if abs(np.degrees(a[0])) > MAX_LATITUDE_DEG:
        raise InputError(
            f"{what}: latitude {np.degrees(a[0]):g} deg: the ENU navigation frame is singular "
            f"at the poles; binscal works within +-{MAX_LATITUDE_DEG:g} deg"
        )
    try:
        h = float(heading_rad)
    except (TypeError, ValueError):
        raise InputError(f"{what}: heading_ref_rad must be a number [rad]") from None
    if not np.isfinite(h):
        raise InputError(f"{what}: heading_ref_rad must be finite, got {heading_rad!r}")
    return jnp.asarray(a, dtype=jnp.float64)


def _gain_parts(lat, alt):
    """F0 of the free loop and dF/dK1, dF/dK2, dF/dK3 (F(K) is linear in the gains), as
    NumPy arrays of the 5-state model without position (all its modes are controlled)."""
    f0 = np.asarray(analytic.error_model(lat, alt, None, position=False)[0])
    parts = []
    for k in np.eye(3):
        fk = analytic.error_model(lat, alt, Gains(*map(jnp.asarray, k)), position=False)[0]
        parts.append(np.asarray(fk) - f0)
    return f0, parts


def _radius(f0, parts, k, dt):
    """Spectral radius of the sampled loop (`analytic.discrete_model`, computed the same way
    in NumPy: A = e^{F0 dt} + int_0^dt e^{F0 s} ds (F(K) - F0)); k (3,) gives a float,
    k (m, 3) one radius per gain set (m,) (scipy's expm takes the stack). A transition that
    overflows float64 (gains of ~1e300 / dt) has an infinite radius: unstable."""
    from scipy.linalg import expm

    n = f0.shape[0]
    batch = np.ndim(k) == 2
    kk = np.asarray(k, dtype=float).reshape(-1, 3)
    m = np.zeros((kk.shape[0], 2 * n, 2 * n))
    m[:, :n, :n] = f0
    m[:, :n, n:] = np.einsum("bi,ijk->bjk", kk, np.stack(parts))
    with np.errstate(over="ignore", invalid="ignore"):
        e = expm(m * dt)
        a = e[:, :n, :n] + e[:, :n, n:]
    finite = np.all(np.isfinite(a), axis=(1, 2))
    rho = np.full(kk.shape[0], np.inf)
    if finite.any():
        rho[finite] = np.max(np.abs(np.linalg.eigvals(a[finite])), axis=-1)
    return rho if batch else float(rho[0])


def sampled_loop_radius(gains: Gains, lat, alt, dt: float):
    """Spectral radius of the control loops as `sins.run` samples them at dt (the transition
    matrix of `analytic.discrete_model`, 5 states: velocity and attitude errors). Below 1
    the sampled loop is stable; a continuous-time stable gain set is not at every rate
    (the azimuth loop alone steps Phi_U by (1 - K3 dt), unstable for K3 dt > 2).

    **Returns:** a float for scalar gains; for a batch (leaves of shape (m,)) one radius
    per gain set, (m,)."""
    f0, parts = _gain_parts(lat, alt)
    k = np.stack([np.asarray(gains.k1), np.asarray(gains.k2), np.asarray(gains.k3)], axis=-1)
    return _radius(f0, parts, k.astype(float).tolist() if k.ndim == 1 else k, dt)


def check_sampled_stability(gains: Gains, lat, alt, dt: float, what: str = "record") -> float:
    """Refuse gains that are not positive finite numbers, or whose sampled loop is unstable
    at dt (spectral radius >= 1), naming the largest stable value of each offending gain
    (the others held). Returns the spectral radius."""
    k = []
    for name in ("k1", "k2", "k3"):
        v = np.asarray(getattr(gains, name))
        if v.shape != () or not np.isfinite(v) or v <= 0:
            raise InputError(f"{what}: gain {name.upper()} must be a positive number, got {v}")
        k.append(float(v))
    f0, parts = _gain_parts(lat, alt)
    rho = _radius(f0, parts, k, dt)
    if rho < 1.0:
        return rho

    def largest_stable(trial_of):  # the largest t in (0, 1] with a stable trial_of(t)
        lo, hi = 0.0, 1.0
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if _radius(f0, parts, trial_of(mid), dt) < 1.0 else (lo, mid)
        return lo

    names = ("K1", "K2", "K3")
    singles = []  # a gain whose lowering alone (the others held) makes the loop stable
    for i, name in enumerate(names):
        t = largest_stable(lambda x, i=i: [x * v if j == i else v for j, v in enumerate(k)])
        if t > 0.0:
            singles.append(f"{name} < {t * k[i]:.3g} (given {k[i]:g})")
    lo, hi = 0.0, dt  # the longest sample interval at which these gains are stable
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _radius(f0, parts, k, mid) < 1.0 else (lo, mid)
    rate = f"a log sampled faster than {1 / lo:.3g} Hz" if lo > 0 else "a log sampled faster"
    if singles:
        fix = "lower " + " or ".join(singles) + " (--k1 --k2 --k3), or use " + rate
    else:
        fix = f"lowering one gain alone does not stabilise it; use {rate} (or lower the gains)"
    raise InputError(
        f"{what}: the control loop is unstable at the log's sampling interval of {dt:g} s "
        f"({1 / dt:.3g} Hz): spectral radius {rho:.3g} of the sampled loop; {fix}"
    )


def check_windows(align_s, control_s, dt: float, n: int, what: str, window: str = "control"):
    """The leveling and `window` (control, average) windows of an n-sample record at dt:
    positive seconds, at least 2 samples each, and inside the record; returns their sample
    counts (n_align, n_window). One-line `InputError` otherwise."""
    for name, v in (("align_s", align_s), ("control_s", control_s)):
        if not is_real(v) or not np.isfinite(v) or v <= 0:
            raise InputError(f"{what}: {name} must be a positive number of seconds, got {v!r}")
    n_align, n_ctrl = int(round(align_s / dt)), int(round(control_s / dt))
    for flag, v, k in (("--align-s", align_s, n_align), ("--control-s", control_s, n_ctrl)):
        if k < 2:
            raise InputError(
                f"{what}: {flag} {v:g} s holds {k} sample(s) of the log's {dt:g} s interval; "
                f"give at least {2 * dt:g} s"
            )
    if n_align + n_ctrl > n:
        raise InputError(
            f"{what}: record of {n * dt:.1f} s is shorter than align {align_s:g} s + {window} "
            f"{control_s:g} s; give a longer log or shorter windows (--align-s, --control-s)"
        )
    return n_align, n_ctrl


class CheckedRecord(NamedTuple):
    """A bench record and its windows as the calibrations take them (`check_bench`): the
    increments (n, 3) [rad, m/s], dt [s] as a float, llh (3,) [rad, rad, m], the site, and
    the sample counts of the leveling and the second window."""

    dtheta: jax.Array
    dv: jax.Array
    dt: float
    llh: jax.Array
    site: Site
    n_align: int
    n_ctrl: int


def check_bench(
    dtheta, dv, dt, *, llh, heading_rad, align_s, control_s, what="record", window="control"
) -> CheckedRecord:
    """What every static calibration checks first, before its own settings and the costlier
    `check_stationary`: the record (`check_record`), the site and heading (`check_site`) and
    the windows (`check_windows`; `window` names the second one in its messages)."""
    dtheta, dv = check_record(dtheta, dv, dt, what)
    dt = float(dt)
    llh = check_site(llh, heading_rad, what)
    n_align, n_ctrl = check_windows(align_s, control_s, dt, dtheta.shape[0], what, window)
    return CheckedRecord(dtheta, dv, dt, llh, Site(float(llh[0]), float(llh[2])), n_align, n_ctrl)

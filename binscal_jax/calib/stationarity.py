"""Is the IMU at rest? One detector, against the log's own noise; and what the noise says
of the sensor's class and of the gyro unit.

**The detector** (`detect_motion`) is a windowed generalised likelihood-ratio test in the
manner of the zero-velocity detectors of foot-mounted INS [1], [2], made blind to what a
static record may legitimately hold: a constant accelerometer level error (bias, scale
factor: |f| need not be gravity) and a gyro bias of any size (a constant rate is not
motion). What it tests is the *change* of the specific force's direction and of the body
rate between neighbouring windows, each normalised by the noise of its scale fitted to the
same log, with a false-alarm rate of at most `FALSE_ALARM` (1e-3) per record at rest.

[1] I. Skog, P. Handel, J.-O. Nilsson, J. Rantakokko, "Zero-velocity detection - an
    algorithm evaluation", IEEE Trans. Biomed. Eng. 57(11), 2010 (the SHOE GLRT).
[2] E. Foxlin, "Pedestrian tracking with shoe-mounted inertial sensors", IEEE CG&A 2005.
[3] P. D. Groves, "Principles of GNSS, Inertial, and Multisensor Integrated Navigation
    Systems", 2nd ed., Artech House 2013, sec. 4.4 (grades of IMU and their errors).

The rest of this module's notes (derivation, choices): docs/modules.md, section
`binscal_jax.calib.stationarity`.
"""

import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from .. import units
from ..nav.wgs84 import RATE as EARTH_RATE  # rad/s
from ..noise.allan import detect_quantum

if TYPE_CHECKING:
    from ..nav.align import ForceLevel

MIN_BLOCKS = 16  # windows a scale needs for its noise (and tails) to be fitted
FALSE_ALARM = 1e-3  # per record
NU_MIN = 3.0  # the heaviest tails fitted: Student t with 3 degrees of freedom (finite variance)
_MAD = 1.4826  # MAD -> sigma of a Gaussian
_REL_FLOOR = 1e-9  # float rounding of window means, relative to the level

# Sensor classes (module docstring, [3]): accelerometer white noise density [m/s^2/sqrt(Hz)]
# below which the IMU is navigation or tactical grade, and the gyro biases of each [rad/s].
NAV_ACCEL_DENSITY = 50.0 * units.UG  # 50 ug/sqrt(Hz)
NAV_GYRO_BIAS = 100.0 * units.DEG_PER_H  # 100 deg/h
MEMS_GYRO_BIAS = 5.0 * units.DEG  # 5 deg/s


@dataclass(frozen=True)
class Motion:
    """What `detect_motion` found.

    **Fields:**
    - stationary: no motion found
    - moving_s: (start, end) time ranges [s] where the specific force or the body rate
      changed beyond the noise (merged, in the clock of `t0`)
    - worst_s: the time [s] of the largest statistic, None when stationary
    - ratio: largest T / threshold (above 1 is motion)
    - force_noise: fitted 1-sigma of a window-mean difference of the specific force at the
      first scale [m/s^2], per axis
    - rate_noise: the same for the body rate [rad/s]
    - block_s: the first window length [s]
    - false_alarm: the probability that a record at rest is called moving
    - sample_noise: `sample_noise` of the record (gyro, accelerometer densities), None for a
      record too short to test
    """

    stationary: bool
    moving_s: tuple
    worst_s: float | None
    ratio: float
    force_noise: np.ndarray
    rate_noise: np.ndarray
    block_s: float
    false_alarm: float
    sample_noise: tuple | None = None

    def where(self, limit: int = 3) -> str:
        """The moving ranges as text, e.g. "990-1003 s, 1531-1533 s"."""
        parts = [f"{a:.6g}-{b:.6g} s" for a, b in self.moving_s[:limit]]
        more = len(self.moving_s) - limit
        return ", ".join(parts) + (f" and {more} more" if more > 0 else "")


def _sigma(d):
    """Robust 1-sigma of the columns of d about their medians (1.4826 MAD)."""
    med = np.median(d, axis=0)
    return _MAD * np.median(np.abs(d - med), axis=0), med


# The quantiles of Student's t and of the Gaussian that the detector's thresholds need, in
# the standard library's floats: the log reader runs the detector on every log, and importing
# scipy.special for them (~0.15 s) was most of its time. Against scipy.special's stdtrit and
# ndtri within 1e-13 relative for nu from 1 to 1e4 and p from 1e-12 to 0.25
# (tests/test_stationarity.py).


def _lgamma_half_ratio(a: float) -> float:
    """ln Gamma(a + 1/2) - ln Gamma(a) for a > 0, to a few ulps."""
    if a < 150.0:  # math.gamma overflows past 171
        return math.log(math.gamma(a + 0.5) / math.gamma(a))
    # Stirling's series of both, written so that nothing cancels: (a) ln(a + 1/2) - (a - 1/2)
    # ln a - 1/2 = a log1p(1 / (2a)) - 1/2 + ln(a) / 2, plus the difference of the tails
    tail = lambda z: 1 / (12 * z) - 1 / (360 * z**3) + 1 / (1260 * z**5) - 1 / (1680 * z**7)
    return (a * math.log1p(0.5 / a) - 0.5) + 0.5 * math.log(a) + (tail(a + 0.5) - tail(a))


def _betainc_cf(a: float, b: float, x: float) -> float:
    """The continued fraction of the regularized incomplete beta function, I_x(a, b) =
    x^a (1 - x)^b / (a B(a, b)) cf, by the modified Lentz method; it converges fast for
    x < (a + 1) / (a + b + 2)."""
    tiny = 1e-300
    c, d = 1.0, 1.0 - (a + b) * x / (a + 1.0)
    d = 1.0 / (d if abs(d) > tiny else tiny)
    h = d
    for m in range(1, 10000):
        for num in (
            m * (b - m) * x / ((a + 2 * m - 1.0) * (a + 2 * m)),
            -(a + m) * (a + b + m) * x / ((a + 2 * m) * (a + 2 * m + 1.0)),
        ):
            d = 1.0 + num * d
            d = 1.0 / (d if abs(d) > tiny else tiny)
            c = 1.0 + num / c
            c = c if abs(c) > tiny else tiny
            h *= d * c
        if abs(d * c - 1.0) < 1e-17:
            break
    return h


def _t_sf(t: float, nu: float) -> float:
    """P(T > t) for Student's t with nu degrees of freedom, t > 0: I_x(nu/2, 1/2) / 2 at
    x = nu / (nu + t^2), its logarithms taken so that a large nu (x near 1) loses nothing."""
    a, b = 0.5 * nu, 0.5
    r = nu + t * t
    x, y = nu / r, t * t / r  # y = 1 - x without the cancellation
    l1p = math.log1p(t * t / nu)  # -ln x
    # ln(x^a y^b / B(a, 1/2)), B(a, 1/2) = Gamma(a) Gamma(1/2) / Gamma(a + 1/2)
    front = -a * l1p + b * (2.0 * math.log(t) - math.log(nu) - l1p)
    front = math.exp(front + _lgamma_half_ratio(a) - 0.5 * math.log(math.pi))
    if x < (a + 1.0) / (a + b + 2.0):
        return 0.5 * front * _betainc_cf(a, b, x) / a
    return 0.5 * (1.0 - front * _betainc_cf(b, a, y) / b)


def _upper_root(p: float, sf, pdf, t0: float) -> float:
    """t > 0 with sf(t) = p < 1/2, by Newton's method on ln sf against ln t from t0 (the
    tail's ln sf is near linear in ln t for Student's t, near quadratic for the Gaussian),
    until the step stops shrinking (the rounding of sf) or is below 1e-16."""
    lp, u, last = math.log(p), math.log(t0), math.inf
    for i in range(100):
        t = math.exp(u)
        s = sf(t)
        step = (math.log(s) - lp) * s / (t * pdf(t))
        if i > 2 and abs(step) >= last:
            break
        u, last = u + max(min(step, 5.0), -1.0), abs(step)
        if abs(step) <= 1e-16:
            break
    return math.exp(u)


def _gauss_pdf(t: float) -> float:
    return math.exp(-0.5 * t * t) / math.sqrt(2.0 * math.pi)


def _gauss_sf(t: float) -> float:
    return 0.5 * math.erfc(t / math.sqrt(2.0))


@functools.lru_cache(maxsize=1024)
def _t_quantile(p: float, nu: float) -> float:
    """Upper p quantile of Student's t with nu degrees of freedom (nu = inf: Gaussian), for
    0 < p < 1 (the lower one is minus it, which keeps a tiny p exact)."""
    p, nu = float(p), float(nu)
    if p >= 0.5:
        return 0.0 if p == 0.5 else -_t_quantile(1.0 - p, nu)
    z = _upper_root(p, _gauss_sf, _gauss_pdf, math.sqrt(-2.0 * math.log(p)))
    if not math.isfinite(nu):
        return z
    # the density Gamma((nu+1)/2) / (sqrt(nu pi) Gamma(nu/2)) (1 + t^2/nu)^(-(nu+1)/2)
    k = math.exp(_lgamma_half_ratio(0.5 * nu)) / math.sqrt(nu * math.pi)
    pdf = lambda t: k * math.exp(-0.5 * (nu + 1.0) * math.log1p(t * t / nu))
    # from the Gaussian's quantile: the t's lies beyond it, in its heavier tail
    return _upper_root(p, lambda t: _t_sf(t, nu), pdf, z)


# q95 / q50 of |t_nu| (`_ratio_table`), scipy.special's stdtrit(nus, 0.025) / stdtrit(nus,
# 0.25) as scipy 1.17 computes them, kept here so that the table costs nothing and the
# fitted tails stay those of scipy's quantiles to the bit (tests/test_stationarity.py).
# fmt: off
_RATIOS = (
    4.160646129008336, 4.092731457127274, 4.029271656517867, 3.9699116160151324,
    3.9143296149036733, 3.8622337429533147, 3.8133587479940103, 3.767463254938405,
    3.724327308172254, 3.6837501960079715, 3.6455485216399692, 3.609554489920443,
    3.57561438343037, 3.5435872048679657, 3.5133434658114906, 3.4847641045148374,
    3.457739517629008, 3.4321686926662758, 3.407958429682718, 3.3850226420884755,
    3.3632817277359024, 3.342662002512064, 3.3230951895969283, 3.304517958362185,
    3.286871507594678, 3.2701011883476303, 3.2541561622640165, 3.2389890916905113,
    3.22455585831607, 3.210815307434331, 3.197729015249982, 3.185261076932051,
    3.1733779133663065, 3.1620480947791676, 3.1512421796000396, 3.1409325671013173,
    3.131093362507922, 3.121700253403651, 3.1127303963820583, 3.1041623129964035,
    3.0959757941585955, 3.088151812221998, 3.0806724400584384, 3.0735207765078436,
    3.0666808776390195, 3.060137693314404, 3.0538770086001463, 3.047885389606214,
    3.0421501333803933, 3.0366592215149857, 3.0314012771566725, 3.0263655251382318,
    3.021541754976488, 3.0169202865038574, 3.0124919379216433, 3.008247996082078,
    3.0041801888230095, 3.000280659194507, 2.9965419414306402, 2.9929569385321875,
    2.9895189013374974, 2.9862214089691097, 2.983058350553131, 2.980023908116969,
    2.9771125405787195, 2.9743189687487184, 2.9716381612700777, 2.969065321431095,
    2.966595874787552, 2.96422545753808, 2.961949905600045, 2.9597652443375773,
    2.9576676788971374, 2.955653585109388, 2.953719500919303, 2.951862118309273,
    2.9500782756827575, 2.9483649506781995, 2.946719253385398, 2.9451384199384334,
    2.94361980646111, 2.942160883342697, 2.9407592298232963, 2.9394125288695525,
    2.9381185623229547, 2.936875206304006, 2.935680426856871, 2.934532275820069,
    2.9334288869097715, 2.932368472003228, 2.931349317610587, 2.930369781524272,
    2.9294282896356667, 2.9285233329096187, 2.9276534645078733, 2.9268172970530726,
    2.9260135000255545, 2.9252407972856176, 2.9244979647144107, 2.923783827967071,
    2.923097260332013, 2.922437180690751, 2.921802551572948, 2.9211923773016966,
    2.920605702224303, 2.9200416090242283, 2.9194992171099385, 2.9189776810768286,
    2.918476189238497, 2.9179939622239, 2.9175302516370785, 2.9170843387764367,
    2.916655533410566, 2.9162431726079165, 2.9158466196176773, 2.9154652627994406,
    2.9150985145992427, 2.9147458105698716, 2.914406608433302, 2.914080387183268
)
# fmt: on


def _ratio_table():
    """q95 / q50 of |t_nu| on a grid of nu, from NU_MIN to 300 (2.91 for a Gaussian)."""
    return np.geomspace(NU_MIN, 300.0, len(_RATIOS)), np.array(_RATIOS)


def _tail_dof(z) -> float:
    """Degrees of freedom of a Student t fitted to |z| (z standardised by its median) by
    the ratio of its 95 % and 50 % quantiles: the heavy tails of a base that rocks in
    bursts, read off the central 95 % (a minority of moving windows does not move them);
    inf (Gaussian) when the tails are no heavier than a Gaussian's."""
    nus, ratios = _ratio_table()
    r = float(np.quantile(z, 0.95) / max(np.quantile(z, 0.5), 1e-300))
    return float(np.inf if r <= ratios[-1] else np.interp(-r, -ratios, nus))


def _window_quanta(dv, dtheta, m: int) -> list:
    """The resolution of the window sums of m samples per column (accelerometers, gyros):
    the quantum `detect_quantum` finds in the window sums (a log re-quantized from a coarser
    count shows its true resolution there), else the increments' own, else None."""
    x = np.concatenate([dv, dtheta], axis=1)
    nb = x.shape[0] // m
    if nb < 10:
        return [None] * 6
    sums = x[: nb * m].reshape(nb, m, 6).sum(axis=1)
    out = []
    for j, qr in enumerate(detect_quantum(x)):
        if qr is None:
            out.append(None)
            continue
        counts = np.round(sums[:, j] / qr)  # whole counts (the float sums' rounding off)
        qs = detect_quantum(counts[:, None])[0]
        out.append(qr * max(1.0, round(qs)) if qs is not None else qr)
    return out


def detect_motion(
    dtheta, dv, dt: float, *, t0: float = 0.0, false_alarm: float = FALSE_ALARM,
    block_s: float = 1.0,
) -> Motion:  # fmt: skip
    """Find where an IMU record is not at rest, against its own noise (module docstring).

    A constant accelerometer level error and a gyro bias of any size are not motion; a
    change of the specific force's direction (tilt, acceleration) or of the body rate (a
    turn starting or stopping) beyond what the record's own noise makes is. A record at
    rest is called moving with probability at most `false_alarm`.

    **Arguments:**
    - dtheta: (n, 3) angle increments [rad]
    - dv: (n, 3) velocity increments [m/s]
    - dt: sample interval [s]
    - t0: time of the start of the first interval [s] (for the ranges reported)
    - false_alarm: probability per record of calling a record at rest moving
    - block_s: the shortest window [s] (rounded to whole samples, at least one)

    **Returns:** `Motion`. A record too short for `MIN_BLOCKS` windows is reported
    stationary (nothing can be told).
    """
    dtheta = np.asarray(dtheta, dtype=float)
    dv = np.asarray(dv, dtype=float)
    m0 = max(1, int(round(block_s / dt)))
    n = dtheta.shape[0]
    quanta = np.array([0.0 if v is None else v for v in _window_quanta(dv, dtheta, m0)])
    # the specific force across its mean direction (2 axes: its direction), then the rate
    f_mean = dv.sum(axis=0)
    g_level = max(float(np.linalg.norm(f_mean)) / max(n * dt, dt), 1e-300)
    across = np.linalg.svd(f_mean[None, :])[2][1:].T  # (3, 2) orthonormal, across f_mean
    x = np.concatenate([dv @ across, dtheta], axis=1)  # increments: f dt, w dt
    q = np.concatenate([np.full(2, quanta[:3].max()), quanta[3:]])
    level = np.concatenate([np.full(2, g_level), np.abs(dtheta.sum(axis=0)) / max(n * dt, dt)])
    level[2:] = np.maximum(level[2:], EARTH_RATE)
    # the data's resolution where no quantum is found (counts rotated by a compensation
    # matrix are no multiples of one step): a window sum errs by the count error at its two
    # ends, whose difference is what the samples' own second differences show, sd(x_k -
    # x_(k-1)) (= q / sqrt(2), the quantum's term below, for a white count error; a white
    # noise's is 1/sqrt(m) of its window term, so it never raises that)
    resolution = np.std(np.diff(x, axis=0), axis=0)
    scales = []
    m = m0
    while n // m >= MIN_BLOCKS:
        scales.append(m)
        m *= 2
    if not scales:
        return Motion(True, (), None, 0.0, np.zeros(2), np.zeros(3), m0 * dt, false_alarm)
    tests = 5 * sum(n // m - 1 for m in scales)
    cs = np.concatenate([np.zeros((1, 5)), np.cumsum(x, axis=0)])
    rng = np.random.default_rng(0)  # a fixed seed: the same log gets the same verdict
    levels = []  # per scale: |d - median| (k, 5), its dithered form, the floors
    for m in scales:
        nb = n // m
        means = (cs[m : nb * m + 1 : m] - cs[0 : (nb - 1) * m + 1 : m]) / (m * dt)
        d = np.diff(means, axis=0)
        a = np.abs(d - np.median(d, axis=0))
        # counts: d is a whole number of q / (m dt); the quantiles of a discrete variable
        # jump between counts, so they are read off d spread uniformly over its count
        u = rng.uniform(-0.5, 0.5, a.shape) * (q / (m * dt))
        floor = np.maximum(q / (np.sqrt(2.0) * m * dt), _REL_FLOOR * level)
        floor = np.maximum(floor, resolution / (m * dt))
        q50 = np.maximum(np.median(np.abs(a + u), axis=0), 0.6745 * floor)
        levels.append((m, a, np.abs(a + u) / q50, q50))
    # one tail per sensor (accelerometer direction, gyros), pooled over axes and scales
    nu = np.empty(5)
    for cols in (slice(0, 2), slice(2, 5)):
        z = np.concatenate([zz[:, cols].ravel() for _, _, zz, _ in levels])
        nu[cols] = _tail_dof(z)
    flagged = []  # (start, end) sample indices
    worst, worst_at, noise0 = 0.0, None, None
    for m, a, _, q50 in levels:
        # a scale read off k differences is itself uncertain: as a variance estimate the
        # median's has ~0.37 k degrees of freedom, fewer for correlated neighbours
        # (0.25 k); the t of the lesser of the two dofs carries both
        nu_k = np.minimum(nu, max(1.0, 0.25 * a.shape[0]))
        thr = np.array([_t_quantile(false_alarm / (4.0 * tests), v) for v in nu_k])
        scale = q50 / np.array([_t_quantile(0.25, v) for v in nu_k])
        if noise0 is None:
            noise0 = scale
        r = np.max(a / (scale * thr), axis=1)
        k = int(np.argmax(r))
        if r[k] > worst:
            worst, worst_at = float(r[k]), (k * m, (k + 2) * m)
        for j in np.nonzero(r > 1.0)[0]:
            flagged.append((int(j) * m, (int(j) + 2) * m))
    dens = sample_noise(dtheta, dv, dt)
    extra, r_sens = _sensed_alike(
        dtheta, dv, dt, m0, across, quanta=quanta, false_alarm=0.5 * false_alarm, densities=dens,
        resolution=resolution[:2],
    )  # fmt: skip
    flagged += extra
    if r_sens[0] > worst:
        worst, worst_at = r_sens
    ranges = []
    for a, b in sorted(flagged):
        if ranges and a <= ranges[-1][1]:
            ranges[-1][1] = max(ranges[-1][1], b)
        else:
            ranges.append([a, b])
    moving = tuple((t0 + a * dt, t0 + b * dt) for a, b in ranges)
    at = None if not moving else t0 + 0.5 * (worst_at[0] + worst_at[1]) * dt
    return Motion(
        stationary=not moving,
        moving_s=moving,
        worst_s=at,
        ratio=worst,
        force_noise=noise0[:2],
        rate_noise=noise0[2:],
        block_s=m0 * dt,
        false_alarm=false_alarm,
        sample_noise=dens,
    )


# Leveling needs the accelerometers in m/s^2: the mean specific force of the window must be
# gravity within 0.5 m/s^2 (50 mg: far above accelerometer level errors, far below a log in
# units of g). Rest itself is judged by `detect_motion`.
REST_FORCE_M_S2 = 0.5


class Rest(NamedTuple):
    """What `leveling_rest` found of a leveling window.

    **Fields:**
    - motion: `detect_motion` of the window (its `stationary`, and where it moves)
    - force: `nav.align.ForceLevel` of the window (|mean f| and normal gravity)
    """

    motion: Motion
    force: "ForceLevel"

    @property
    def force_is_gravity(self) -> bool:
        """|mean f| within `REST_FORCE_M_S2` of gravity: accelerometers in m/s^2, at rest."""
        return bool(self.force.error_m_s2 <= REST_FORCE_M_S2)

    @property
    def at_rest(self) -> bool:
        """No motion found and the mean specific force is gravity: the window can be levelled."""
        return self.motion.stationary and self.force_is_gravity


def leveling_rest(dtheta, dv, dt: float, lat_rad, alt_m, *, t0: float = 0.0) -> Rest:
    """Whether a window can be levelled: at rest by `detect_motion` (against the window's
    own noise), and its mean specific force gravity within `REST_FORCE_M_S2` (what a window
    in other units than m/s^2, or accelerating along the vertical, fails). A steady
    horizontal acceleration cannot be told from a tilt (it changes |f| only to second
    order), so it passes both.

    **Arguments:**
    - dtheta, dv: (n, 3) increments of the window [rad], [m/s]
    - dt: sample interval [s]
    - lat_rad: latitude [rad]; alt_m: height [m]
    - t0: the clock at the window's start [s] (for the moving ranges reported)

    **Returns:** `Rest`.
    """
    from ..nav.align import force_level  # JAX: the log reader imports this module without

    return Rest(detect_motion(dtheta, dv, dt, t0=t0), force_level(dv, dt, lat_rad, alt_m))


# A bench at rest may vibrate: a lab floor, a parked vehicle's sway (~1 mm/s on the recorded
# RLG log), a vibrating base of 1-2 mm/s. Up to a base velocity of this std [m/s] (2.5x the
# largest of those) the sensed-alike test takes the vibration for the log's noise; a base
# whose velocity changes more is moving (a vehicle under way changes its speed by tenths of
# a m/s in seconds).
REST_VELOCITY_M_S = 5e-3


def _vibration_variance(e, white, window_s: float):
    """Variance of the sensed-alike residuals e (k, 2) that a vibrating base adds beyond
    their white noise `white` (2,) [(m/s^2)^2]: the base's velocity v across the specific
    force, which the gyros do not sense, enters each residual as its second difference over
    the windows, (v_(j+2) - 2 v_(j+1) + v_j) / L (L = `window_s`). Read off the residuals'
    own robust scatter (a minority of moving windows does not move it), clipped at zero and
    at a velocity std of `REST_VELOCITY_M_S` with the three velocities independent:
    6 v^2 / L^2."""
    excess = np.maximum(_sigma(e)[0] ** 2 - white, 0.0)
    return np.minimum(excess, 6.0 * REST_VELOCITY_M_S**2 / window_s**2)


def _sensed_alike(dtheta, dv, dt, m, across, *, quanta, false_alarm, densities, resolution):
    """The test of a base that rocks but does not move: at rest the specific force turns
    only as the gyros sense the body turn (a tilt is sensed alike by both, a constant gyro
    bias adds a constant), whereas an acceleration turns it with no rotation. The
    residual e_j = (f_{j+1} - f_j) + (theta_j x f) across f, theta_j the gyro angle
    between the centres of windows j and j + 1 of m samples, has at rest the white noise
    of the samples alone (the accelerometers' window means, the gyros' angle), anchored
    to the sample-to-sample noise and so not to the windows: a record that moves most of
    the time cannot pass its motion off as noise; beyond it only a base's vibration, up to
    a velocity std of `REST_VELOCITY_M_S` (`_vibration_variance`). Gaussian, Bonferroni
    over its windows.
    `densities`: `sample_noise` of the record; `resolution`: `detect_motion`'s of the force
    across its mean direction (2,). Returns the flagged (start, end) sample ranges and
    (largest ratio, its range)."""
    n = dv.shape[0]
    nb = n // m
    if nb < MIN_BLOCKS:
        return [], (0.0, None)
    cf = np.concatenate([np.zeros((1, 3)), np.cumsum(dv, axis=0)])
    cw = np.concatenate([np.zeros((1, 3)), np.cumsum(dtheta, axis=0)])
    f = (cf[m : nb * m + 1 : m] - cf[0 : (nb - 1) * m + 1 : m]) / (m * dt)
    g = float(np.linalg.norm(f.mean(axis=0)))
    centres = np.arange(nb) * m + m // 2
    theta = cw[centres[1:]] - cw[centres[:-1]]
    theta = theta - np.median(theta, axis=0)  # a constant bias turns nothing
    e = (np.diff(f, axis=0) + np.cross(theta, f.mean(axis=0))) @ across
    e = e - np.median(e, axis=0)
    # white noise of the samples: accelerometers' window mean difference, gyros' angle
    g_dens, a_dens = densities
    sig_a = np.sqrt(2.0 / (m * dt)) * a_dens @ np.abs(across)
    sig_w = g * np.sqrt(m * dt) * g_dens @ np.abs(across[:, ::-1])  # theta x f: the other axis
    q = max(float(np.max(quanta[:3])), 0.0) / (np.sqrt(2.0) * m * dt)
    # the count error where no quantum is found (`detect_motion`'s resolution): the force's
    # window means err by it at their ends, the gyro angle between two centres at its two
    # ends (a white count error c: sd of the samples' differences sqrt(6) sd(c))
    q_a = resolution / (m * dt)
    q_w = g * np.std(np.diff(dtheta @ np.abs(across[:, ::-1]), axis=0), axis=0) / np.sqrt(3.0)
    white = sig_a**2 + sig_w**2 + np.maximum(q**2, q_a**2) + q_w**2
    # the base's vibration: what the residuals scatter beyond the white noise, up to that of
    # a base velocity of REST_VELOCITY_M_S (`_vibration_variance`)
    sig = np.sqrt(white + _vibration_variance(e, white, m * dt)) + _REL_FLOOR * g
    thr = _t_quantile(false_alarm / (2.0 * 2 * e.shape[0]), np.inf)
    r = np.max(np.abs(e) / (sig * thr), axis=1)
    k = int(np.argmax(r))
    flagged = [(int(j) * m, (int(j) + 2) * m) for j in np.nonzero(r > 1.0)[0]]
    return flagged, (float(r[k]), (k * m, (k + 2) * m))


def sample_noise(dtheta, dv, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """White-noise densities of the gyros [rad/sqrt(s)] and the accelerometers
    [m/s/sqrt(s)] per axis, from the sample-to-sample differences (1.4826 MAD / sqrt(2)
    times sqrt(dt)): robust to a minority of moving samples, blind to any slow signal
    (bias, tilt, its wander). Quantization and vibration count as noise here.

    **Arguments:** increments dtheta, dv (n, 3) [rad], [m/s]; dt [s].

    **Returns:** (gyro density (3,), accelerometer density (3,)).
    """
    dtheta, dv = np.asarray(dtheta, dtype=float), np.asarray(dv, dtype=float)
    g, _ = _sigma(np.diff(dtheta / dt, axis=0))
    a, _ = _sigma(np.diff(dv / dt, axis=0))
    return g * np.sqrt(dt / 2.0), a * np.sqrt(dt / 2.0)


@dataclass(frozen=True)
class UnitEvidence:
    """What a record at rest says of its gyro unit (`gyro_unit_evidence`).

    **Fields:**
    - verdict: "radians" (nothing against the contract's unit), "degrees" (the values read
      as radians need a bias beyond the sensor's class, read as degrees they are the Earth
      rate plus a bias within it) or "large bias" (read as radians the bias is far above
      the Earth rate but within the class: accepted, with a note)
    - ratio: |mean rate| / Earth rate, the values read as radians
    - accel_density: accelerometer white noise [m/s^2/sqrt(Hz)] (median of the axes)
    - grade: "navigation/tactical" or "MEMS" (from accel_density)
    - bias_bound: the class's largest gyro bias [rad/s]
    - bias_rad, bias_deg: the smallest bias [rad/s] each reading needs (over the unknown
      heading; over the latitude too when it is not given)
    """

    verdict: str
    ratio: float
    accel_density: float
    grade: str
    bias_bound: float
    bias_rad: float
    bias_deg: float


def _least_bias(w, up, lat):
    """Smallest |w - Omega^b| over the heading (and over the latitude when lat is None):
    the Earth rate has Omega sin(lat) along `up` and Omega cos(lat) across it."""
    if lat is None:
        return abs(float(np.linalg.norm(w)) - EARTH_RATE)
    wu = float(w @ up)
    wh = float(np.linalg.norm(w - wu * up))
    return float(np.hypot(wu - EARTH_RATE * np.sin(lat), wh - EARTH_RATE * np.cos(lat)))


def gyro_unit_evidence(
    dtheta, dv, dt: float, lat_rad=None, angle_factor=units.DEG, densities=None
) -> UnitEvidence:
    """Judge whether a record at rest read as radians is really in degrees (module
    docstring). Call it only on a record `detect_motion` calls stationary.

    **Arguments:**
    - dtheta, dv: (n, 3) increments as read, gyro values taken as [rad], [m/s]
    - dt: sample interval [s]
    - lat_rad: the site's latitude [rad], or None (then only the magnitude is used)
    - angle_factor: the unit suspected, in radians (pi/180: degrees)
    - densities: `sample_noise` of the record where it is known (`Motion.sample_noise`)

    **Returns:** `UnitEvidence`.
    """
    dtheta, dv = np.asarray(dtheta, dtype=float), np.asarray(dv, dtype=float)
    n = dtheta.shape[0]
    w = dtheta.sum(axis=0) / (n * dt)
    f = dv.sum(axis=0) / (n * dt)
    up = f / max(float(np.linalg.norm(f)), 1e-300)
    g_dens, a_dens = sample_noise(dtheta, dv, dt) if densities is None else densities
    a = float(np.median(a_dens))
    nav = a < NAV_ACCEL_DENSITY
    bound = NAV_GYRO_BIAS if nav else MEMS_GYRO_BIAS
    # the mean's own noise (white, per axis) as a margin
    tol = 5.0 * float(np.max(g_dens)) / np.sqrt(n * dt)
    b_rad = _least_bias(w, up, lat_rad)
    b_deg = _least_bias(w * angle_factor, up, lat_rad)
    ok_rad = b_rad <= bound + tol
    ok_deg = b_deg <= bound + tol * angle_factor
    ratio = float(np.linalg.norm(w)) / EARTH_RATE
    if not ok_rad and ok_deg:
        verdict = "degrees"
    elif ratio > 20.0:
        verdict = "large bias"
    else:
        verdict = "radians"
    return UnitEvidence(
        verdict, ratio, a, "navigation/tactical" if nav else "MEMS", bound, b_rad, b_deg
    )


# Gyro classes by angle random walk [deg/sqrt(h)] and by bias [deg/h] ([3], sec. 4.4).
_ARW_CLASSES = ((0.01, "navigation"), (0.5, "tactical"))
_BIAS_CLASSES = ((0.1, "navigation"), (100.0, "tactical"))
CLASSES = ("navigation", "tactical", "MEMS")


def sensor_class(arw_deg_sqrt_h: float, bias_deg_h: float) -> str:
    """The gyro class two figures imply, the lower of the two: "navigation" (ARW up to
    0.01 deg/sqrt(h), biases up to 0.1 deg/h), "tactical" (up to 0.5 deg/sqrt(h) and
    100 deg/h) or "MEMS" (above) ([3], sec. 4.4).

    **Arguments:** the angle random walk [deg/sqrt(h)] and the largest bias [deg/h].
    """

    def grade(x, table):
        for lim, name in table:
            if x <= lim:
                return CLASSES.index(name)
        return 2

    return CLASSES[
        max(grade(abs(arw_deg_sqrt_h), _ARW_CLASSES), grade(abs(bias_deg_h), _BIAS_CLASSES))
    ]


def arw_from_mean_std_deg_sqrt_h(std_rad_s, averaging_s: float) -> float:
    """The angle random walk [deg/sqrt(h)] that the 1-sigma of a bias estimate averaged
    over `averaging_s` implies: white rate noise of density N gives a T-mean of 1-sigma
    N / sqrt(T), so N = sigma sqrt(T). The smallest axis's, as the others may carry more
    than white noise (an unknown heading's projection, a base tilt): an upper estimate of
    the gyros' ARW, what `sensor_class` needs of it.

    **Arguments:** std_rad_s: (3,) 1-sigma per axis [rad/s]; averaging_s: the averaging
    time [s].
    """
    return float(np.min(std_rad_s)) * np.sqrt(averaging_s) / units.DEG_PER_SQRT_H


def estimate_class(bias_rad_s, std_rad_s, averaging_s: float) -> str:
    """The gyro class (`sensor_class`) a static bias estimate implies: the ARW its 1-sigma
    gives (`arw_from_mean_std_deg_sqrt_h`) and its largest bias.

    **Arguments:**
    - bias_rad_s: (3,) the estimated biases [rad/s]
    - std_rad_s: (3,) their 1-sigma from the noise [rad/s]: before a heading's term is
      added (`heading.account_heading` widens the horizontal axes by the Earth rate, not
      by noise)
    - averaging_s: the averaging time [s]
    """
    big = float(np.max(np.abs(bias_rad_s))) / units.DEG_PER_H
    return sensor_class(arw_from_mean_std_deg_sqrt_h(std_rad_s, averaging_s), big)

"""Moving trajectories from segments, with the true state and exact raw IMU increments.

A trajectory is a list of `Segment`s, each of which changes the speed, the heading and the
path slope smoothly over its duration (a stop is a segment to speed 0 followed by one that
keeps it). The vehicle moves along its forward axis (no side slip), pitched with the slope,
and rolls with the lateral acceleration (a car body rolls to the outside of a turn):

    v_n(t) = s(t) (sin psi cos theta, cos psi cos theta, sin theta),
    C_nb(t) = Rz(-psi) Rx(theta) Ry(phi),   phi = roll_per_g * s psi' / g,

with s the speed, psi the heading, theta the slope. Each profile is a sum of smooth steps
S(u) = u^4 (35 - 84 u + 70 u^2 - 20 u^3) (S' = 140 u^3 (1 - u)^3; S, S', S'', S''' are
continuous), one a segment, so speed, acceleration, heading, yaw rate and roll are
continuous and the body rate and specific force are continuously differentiable.

From these analytic functions (derivatives by forward-mode autodiff, exact to rounding):

- position: dllh/dt = llh_rate(llh, v_n(t)) on WGS84 by classical Runge-Kutta (4th order)
  at the sampling step; the local error dt^5 v''''/2880 is ~1e-13 m a step here;
- body rate: omega_ib^b = omega_nb^b + C_bn (omega_ie^n + omega_en^n), omega_nb^b from
  [omega_nb^b x] = C_nb^T dC_nb/dt;
- specific force: f^b = C_bn (dv_n/dt - g_n + (2 omega_ie^n + omega_en^n) x v_n);
- raw increments dtheta_k, dv_k: integrals of omega_ib^b and f^b over each interval by
  Gauss-Legendre quadrature (`nodes` points, exact for polynomials of degree 2 nodes - 1),
  with the position at the nodes by cubic Hermite interpolation between samples. Segment
  boundaries fall on sample times, so every interval is smooth and the quadrature converges.

No coning or sculling precompensation: these are what an ideal IMU would output, and the
mechanization (`sins.run`) must turn them back into the trajectory.

References: Savage, *Strapdown Analytics* (2000), ch. 7 (the inverse problem); Titterton &
Weston (2004), ch. 3 and 11.
"""

import functools
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._types import f64
from ..errors import InputError
from ..jsonfile import read_json
from ..nav import align, earth, sins
from ..nav.rotations import (
    cross,
    dcm_from_euler,
    dcm_from_quat,
    euler_from_quat,
    quat_from_dcm,
    quat_from_euler,
    small_angle_error,
)
from ..nav.sins import NavState


@dataclass(frozen=True)
class Segment:
    """One piece of a trajectory: smooth changes over `duration_s` [s].

    **Fields:**
    - duration_s: length [s]; a whole number of samples at the trajectory's rate
    - speed_m_s: speed at the end [m/s] (None: unchanged)
    - turn_deg: heading change [deg], positive to the right (clockwise seen from above)
    - slope_deg: path slope at the end [deg], positive uphill (None: unchanged)
    """

    duration_s: float
    speed_m_s: float | None = None
    turn_deg: float = 0.0
    slope_deg: float | None = None


@dataclass(frozen=True)
class Trajectory:
    """A simulated trajectory: the truth at every sample and the clean raw increments.

    **Fields:**
    - time: (n + 1,) sample times [s], time[0] = 0 the start of the first interval
    - states: `NavState` with leading axis n + 1: the true attitude, velocity, position
    - dtheta, dv: (n, 3) clean increments [rad], [m/s], RFU body axes, interval k ending at
      time[k + 1]
    - dt: sampling interval [s]
    - roll, pitch, heading: (n + 1,) true Euler angles [rad], heading in [0, 2 pi)
    - motion: the analytic `Motion` behind it (pose and sensor outputs at any time)
    """

    time: np.ndarray
    states: NavState
    dtheta: jax.Array
    dv: jax.Array
    dt: float
    roll: np.ndarray
    pitch: np.ndarray
    heading: np.ndarray
    motion: "Motion"

    @property
    def n(self) -> int:
        return int(self.dtheta.shape[0])

    @property
    def initial_state(self) -> NavState:
        return jax.tree.map(lambda a: a[0], self.states)


def _step(u):
    """Smooth step S(u) on [0, 1] (0 below, 1 above), C^3 at both ends."""
    u = jnp.clip(u, 0.0, 1.0)
    return u**4 * (35.0 + u * (-84.0 + u * (70.0 - 20.0 * u)))


class Motion(eqx.Module):
    """The analytic motion of a trajectory: pose and sensor outputs at any time.

    A pytree of the segment breakpoints and the profile values there (built by
    `motion`), so that jit-compiled code built on it is reused for any route with the same
    number of segments. `Motion.sensors` gives point samples of the same motion (e.g. for
    a rates log).

    **Fields:**
    - t0: (k + 1,) segment starts and the end [s]
    - speed, heading, slope: (k + 1,) profile values at those times [m/s, rad, rad]
    - roll_per_g: roll per g of lateral acceleration [rad]; g_ref: that g [m/s^2]
    """

    t0: jax.Array
    speed: jax.Array
    heading: jax.Array
    slope: jax.Array
    roll_per_g: jax.Array
    g_ref: jax.Array

    @property
    def duration(self) -> float:
        return float(self.t0[-1])

    def profiles(self, t):
        """(speed [m/s], heading [rad], slope [rad]) at time t (scalar) [s]."""
        i = jnp.clip(jnp.searchsorted(self.t0, t, side="right") - 1, 0, self.t0.shape[0] - 2)
        st = _step((t - self.t0[i]) / (self.t0[i + 1] - self.t0[i]))
        return tuple(v[i] + (v[i + 1] - v[i]) * st for v in (self.speed, self.heading, self.slope))

    def pose(self, t):
        """(C_nb, v_n [m/s], (roll, pitch, heading) [rad]) at time t [s] (scalar)."""
        s, psi, th = self.profiles(t)
        _, psi_dot, _ = jax.jvp(self.profiles, (t,), (jnp.ones_like(t),))[1]
        roll = self.roll_per_g * s * psi_dot / self.g_ref
        c_nb = dcm_from_euler(roll, th, psi)
        ct = jnp.cos(th)
        v_n = s * jnp.stack([jnp.sin(psi) * ct, jnp.cos(psi) * ct, jnp.sin(th)])
        return c_nb, v_n, jnp.stack([roll, th, psi])

    def sensors(self, t, llh):
        """(omega_ib_b [rad/s], f_b [m/s^2]) at time t [s] and position llh (lat, lon [rad],
        h [m]): what ideal gyros and accelerometers read at that instant."""
        (c_nb, v_n, _), (c_dot, a_n, _) = jax.jvp(self.pose, (t,), (jnp.ones_like(t),))
        w = c_nb.T @ c_dot  # [omega_nb^b x]
        omega_nb_b = 0.5 * jnp.stack([w[2, 1] - w[1, 2], w[0, 2] - w[2, 0], w[1, 0] - w[0, 1]])
        lat, alt = llh[0], llh[2]
        w_ie = earth.omega_ie_n(lat)
        w_en = earth.omega_en_n(lat, alt, v_n)
        omega_ib_b = omega_nb_b + c_nb.T @ (w_ie + w_en)
        f_b = c_nb.T @ (a_n - earth.gravity_n(lat, alt) + cross(2.0 * w_ie + w_en, v_n))
        return omega_ib_b, f_b


def motion(segments, *, speed0, heading0, slope0, roll_per_g, g_ref, dt) -> Motion:
    """A `Motion` from segments and the start values (SI: m/s, rad; dt [s] the sampling
    interval, on whose grid every segment must end)."""
    t0, s, psi, th = [], [float(speed0)], [float(heading0)], [float(slope0)]
    t = 0.0
    for seg in segments:
        k = seg.duration_s / dt
        if seg.duration_s <= 0 or abs(k - round(k)) > 1e-6:
            raise ValueError(
                f"segment duration {seg.duration_s} s is not a positive whole number of "
                f"samples of {dt} s"
            )
        t0.append(t)
        t += round(k) * dt
        s.append(s[-1] if seg.speed_m_s is None else float(seg.speed_m_s))
        psi.append(psi[-1] + np.radians(seg.turn_deg))
        th.append(th[-1] if seg.slope_deg is None else np.radians(seg.slope_deg))
        if s[-1] < 0:
            raise ValueError("speed must not be negative (drive forwards)")
    if not t0:
        raise ValueError("a trajectory needs at least one segment")
    return Motion(f64(t0 + [t]), f64(s), f64(psi), f64(th), f64(roll_per_g), f64(g_ref))


def _positions(llh0, v_start, v_half, v_end, dt):
    """Positions at the sample times by RK4 (velocities at start, middle, end of each step)."""

    def body(y, vs):
        v0, vh, v1 = vs
        k1 = earth.llh_rate(y, v0)
        k2 = earth.llh_rate(y + 0.5 * dt * k1, vh)
        k3 = earth.llh_rate(y + 0.5 * dt * k2, vh)
        k4 = earth.llh_rate(y + dt * k3, v1)
        y = y + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        return y, y

    _, ys = jax.lax.scan(body, llh0, (v_start, v_half, v_end))
    return jnp.concatenate([llh0[None, :], ys])


@eqx.filter_jit
def _build(motion: Motion, llh0, dt: float, n: int, nodes: int):
    """Truth and increments of `trajectory` (compiled once per shape, dt, n and nodes)."""
    x, w = np.polynomial.legendre.leggauss(nodes)
    c, w = jnp.asarray(0.5 * (x + 1.0)), jnp.asarray(0.5 * w)  # nodes in (0, 1), sum w = 1
    t = dt * jnp.arange(n + 1, dtype=jnp.float64)
    c_nb, v_n, eul = jax.vmap(motion.pose)(t)
    _, v_half, _ = jax.vmap(motion.pose)(t[:-1] + 0.5 * dt)
    llh = _positions(llh0, v_n[:-1], v_half, v_n[1:], dt)
    rate = jax.vmap(earth.llh_rate)(llh, v_n)
    # cubic Hermite position at the nodes from the samples and their llh rates (error
    # ~ dt^4 |v^(3)| / 384 ~ 1e-9 m, where the Earth terms need only metres)
    h00, h10 = 2 * c**3 - 3 * c**2 + 1, c**3 - 2 * c**2 + c
    h01, h11 = -2 * c**3 + 3 * c**2, c**3 - c**2
    llh_nodes = (
        h00[None, :, None] * llh[:-1, None, :]
        + h10[None, :, None] * dt * rate[:-1, None, :]
        + h01[None, :, None] * llh[1:, None, :]
        + h11[None, :, None] * dt * rate[1:, None, :]
    )  # (n, nodes, 3)
    t_nodes = t[:-1, None] + dt * c[None, :]
    om, f = jax.vmap(jax.vmap(motion.sensors))(t_nodes, llh_nodes)
    dtheta = dt * jnp.einsum("j,kjc->kc", w, om)
    dv = dt * jnp.einsum("j,kjc->kc", w, f)
    q = jax.vmap(quat_from_dcm)(c_nb)
    return t, NavState(q_nb=q, v_n=v_n, llh=llh), dtheta, dv, eul


def trajectory(
    segments,
    *,
    lat_deg: float,
    lon_deg: float = 0.0,
    alt_m: float = 0.0,
    heading_deg: float = 0.0,
    speed_m_s: float = 0.0,
    slope_deg: float = 0.0,
    rate_hz: float = 100.0,
    roll_per_g_deg: float = -20.0,
    nodes: int = 4,
) -> Trajectory:
    """Simulate a moving trajectory from segments: the truth and the clean raw increments.

    **Arguments:**
    - segments: a sequence of `Segment`
    - lat_deg, lon_deg [deg], alt_m [m]: start position (WGS84)
    - heading_deg [deg, clockwise from North], speed_m_s [m/s], slope_deg [deg]: start
    - rate_hz: sampling rate [Hz]; every segment must last a whole number of samples
    - roll_per_g_deg: body roll per g of lateral acceleration [deg/g]; negative rolls to
      the outside of a turn (a car, about -3 to -7 in reality; the default -20 is harsh, to
      exercise the roll channel), positive banks into it (a coordinated aircraft: about 57)
    - nodes: Gauss-Legendre points per interval for the increments (4: exact to degree 7)

    **Returns:** a `Trajectory` (truth at n + 1 sample times from 0, n intervals).
    """
    dt = 1.0 / float(rate_hz)
    d = np.pi / 180.0
    mo = motion(
        segments,
        speed0=speed_m_s,
        heading0=heading_deg * d,
        slope0=slope_deg * d,
        roll_per_g=roll_per_g_deg * d,
        g_ref=float(earth.gravity(lat_deg * d, alt_m)),
        dt=dt,
    )
    n = int(round(mo.duration / dt))
    llh0 = jnp.array([lat_deg * d, lon_deg * d, alt_m], dtype=jnp.float64)
    t, states, dtheta, dv, eul = _build(mo, llh0, dt, n, nodes)
    eul = np.asarray(eul)
    return Trajectory(
        time=np.asarray(t),
        states=states,
        dtheta=dtheta,
        dv=dv,
        dt=dt,
        roll=eul[:, 0],
        pitch=eul[:, 1],
        heading=np.mod(eul[:, 2], 2 * np.pi),
        motion=mo,
    )


def point_rates(traj: Trajectory, times) -> tuple[np.ndarray, np.ndarray]:
    """Point samples of the body rate [rad/s] and specific force [m/s^2] of a trajectory's
    motion at arbitrary `times` [s] (e.g. interval mid-points, to make a rates log of the
    same motion), RFU axes, shape (len(times), 3) each."""
    times = jnp.asarray(times, dtype=jnp.float64)
    # position at the requested times: linear between the truth samples is enough for the
    # Earth terms (0.1 m of position changes them by < 1e-12 relative)
    llh = np.asarray(traj.states.llh)
    llh_t = jnp.stack([jnp.interp(times, traj.time, llh[:, i]) for i in range(3)], axis=1)
    om, f = jax.jit(jax.vmap(traj.motion.sensors))(times, llh_t)
    return np.asarray(om), np.asarray(f)


def ground_vehicle_600s() -> list[Segment]:
    """The acceptance trajectory: 600 s of a ground vehicle with turns up to 180 deg, 3-4 deg
    slopes, stops, speeds up to 20 m/s (start at rest)."""
    S = Segment
    return [
        S(20.0),  # standing still
        S(20.0, speed_m_s=10.0),  # pull away
        S(15.0, turn_deg=90.0),  # right turn
        S(20.0, speed_m_s=20.0, slope_deg=3.0),  # accelerate up a 3 deg slope
        S(30.0),
        S(10.0, slope_deg=0.0),
        S(30.0, speed_m_s=12.0, turn_deg=-180.0),  # slow down into a U-turn to the left
        S(25.0, turn_deg=45.0, slope_deg=-4.0),  # down a 4 deg slope
        S(20.0, speed_m_s=18.0),
        S(15.0, slope_deg=0.0, turn_deg=-30.0),
        S(20.0, speed_m_s=0.0),  # stop
        S(15.0),  # standing
        S(20.0, speed_m_s=15.0, turn_deg=-90.0),  # pull away turning left
        S(30.0, turn_deg=180.0),  # a 180 deg right turn at speed
        S(25.0, speed_m_s=20.0, slope_deg=3.5),
        S(20.0, slope_deg=0.0),
        S(25.0, turn_deg=60.0),
        S(20.0, speed_m_s=8.0, turn_deg=-120.0),
        S(20.0, speed_m_s=16.0, slope_deg=-3.0),
        S(30.0, turn_deg=90.0, slope_deg=0.0),
        S(20.0, speed_m_s=0.0),  # stop
        S(10.0),
        S(25.0, speed_m_s=12.0, turn_deg=180.0),  # turn round
        S(25.0, slope_deg=4.0, turn_deg=-45.0),
        S(20.0, slope_deg=0.0, speed_m_s=20.0),
        S(20.0, turn_deg=-90.0),
        S(15.0, speed_m_s=0.0),  # final stop
        S(35.0),
    ]


def read_route(path) -> list[Segment]:
    """The segments of a route file (`binscal simulate --kind trajectory --route`): a JSON
    list of objects with `duration_s` (> 0) and optionally `speed_m_s` (0 to 1000; null
    keeps the speed), `turn_deg`, `slope_deg` (within +-60; null keeps the slope). Raises
    `InputError` with one line naming the file, the segment and the fix."""
    path = Path(path)
    items = read_json(path, "fix the route file", flag="--route")
    if not isinstance(items, list) or not items:
        raise InputError(f"{path.name}: a route is a non-empty JSON list of segments")
    segs = []
    keys = ("duration_s", "speed_m_s", "turn_deg", "slope_deg")
    for i, it in enumerate(items):
        where = f"{path.name}: segment {i + 1}"
        if not isinstance(it, dict) or set(it) - set(keys) or "duration_s" not in it:
            raise InputError(
                f"{where}: {it!r}; use the keys duration_s, speed_m_s, turn_deg, slope_deg"
            )
        for k, v in it.items():
            if v is None and k in ("speed_m_s", "slope_deg"):
                continue
            if isinstance(v, bool) or not isinstance(v, int | float) or not np.isfinite(v):
                raise InputError(f"{where}: {k} = {v!r}; give a finite number")
        if not it["duration_s"] > 0:
            raise InputError(f"{where}: duration_s = {it['duration_s']!r}; give a positive one")
        if it.get("speed_m_s") is not None and not 0 <= it["speed_m_s"] <= 1000:
            raise InputError(f"{where}: speed_m_s = {it['speed_m_s']!r}; give 0 to 1000 m/s")
        if it.get("slope_deg") is not None and not abs(it["slope_deg"]) < 60:
            raise InputError(f"{where}: slope_deg = {it['slope_deg']!r}; give less than 60 deg")
        segs.append(Segment(**it))
    return segs


@jax.jit
def _attitude_errors(q_est, q_true):
    return jax.vmap(lambda a, b: small_angle_error(dcm_from_quat(a), dcm_from_quat(b)))(
        q_est, q_true
    )


def state_errors(est: NavState, truth: NavState) -> dict[str, np.ndarray]:
    """Errors of navigated states against the truth, sample by sample.

    **Arguments:**
    - est, truth: `NavState`s with the same leading axis

    **Returns:** a dict of (n,) arrays: `horizontal` and `vertical` position errors [m]
    (north and east arcs on the WGS84 radii), `velocity` (norm) [m/s], `attitude` (norm of
    the small-angle error Phi) [rad]. JAX arrays: it traces, so a jitted run can summarise
    itself with the same formulas.
    """
    le, lt = jnp.asarray(est.llh), jnp.asarray(truth.llh)
    r_m, r_n = earth.radii(lt[:, 0])
    d_north = (le[:, 0] - lt[:, 0]) * (r_m + lt[:, 2])
    d_east = (le[:, 1] - lt[:, 1]) * (r_n + lt[:, 2]) * jnp.cos(lt[:, 0])
    phi = _attitude_errors(jnp.asarray(est.q_nb), jnp.asarray(truth.q_nb))
    return {
        "horizontal": jnp.hypot(d_north, d_east),
        "vertical": jnp.abs(le[:, 2] - lt[:, 2]),
        "velocity": jnp.linalg.norm(jnp.asarray(est.v_n) - jnp.asarray(truth.v_n), axis=1),
        "attitude": jnp.linalg.norm(phi, axis=1),
    }


def max_errors_against_table(truth, nav_time, states: NavState, name: str = "truth") -> dict:
    """Largest errors of navigated states against a truth in the navigation-output table
    format (`io.read_navigation`: time, lat, lon [deg], alt, v_E, v_N, v_U, roll, pitch,
    heading [deg]), over the times both cover; the truth is linearly interpolated to the
    navigation times (roll and heading unwrapped first).

    **Returns:** the maxima of `state_errors` (`horizontal`, `vertical` [m], `velocity`
    [m/s], `attitude` [rad]) and `span`, the compared time range [s]. `InputError` (naming
    `name`) when the two do not overlap.
    """
    tt = truth[:, 0]
    keep = (nav_time >= tt[0] - 1e-9) & (nav_time <= tt[-1] + 1e-9)
    if not keep.any():
        raise InputError(
            f"{name}: the truth covers {tt[0]:g}-{tt[-1]:g} s, the navigation "
            f"{nav_time[0]:g}-{nav_time[-1]:g} s: no overlap; give the truth of this log"
        )
    t = nav_time[keep]
    d = np.pi / 180.0
    cols = []
    for j in range(1, 10):
        y = truth[:, j]
        if j in (7, 9):  # roll and heading wrap
            y = np.unwrap(y * d) / d
        cols.append(np.interp(t, tt, y))
    c = np.column_stack(cols)
    e = jnp.asarray(c[:, 6:9] * d)
    q = jax.jit(jax.vmap(quat_from_euler))(e[:, 0], e[:, 1], e[:, 2])
    t_states = NavState(
        q_nb=q,
        v_n=jnp.asarray(c[:, 3:6]),
        llh=jnp.asarray(np.column_stack([c[:, 0] * d, c[:, 1] * d, c[:, 2]])),
    )
    est = jax.tree.map(lambda a: a[np.nonzero(keep)[0]], states)
    out = {k: float(v.max()) for k, v in state_errors(est, t_states).items()}
    out["span"] = (float(t[0]), float(t[-1]))
    return out


class Navigation(NamedTuple):
    """What `navigate` returns.

    **Fields:**
    - state0: the initial `NavState` (levelled, or from the Euler angles)
    - states: the states at `sins.output_indices`, state0 first (`sins.run`)
    - euler_rad: (m, 3) roll, pitch, heading of `states` [rad]
    - moved: (3,) how far the final state is from state0: horizontal and vertical distance
      [m] and velocity change [m/s] (`state_errors` of the one against the other): a
      bench's final errors, a vehicle's distance from its start
    """

    state0: NavState
    states: NavState
    euler_rad: jax.Array
    moved: jax.Array


@functools.partial(jax.jit, static_argnames=("n_level", "vertical", "output_every"))
def navigate(
    dtheta, dv, dt, llh0, euler0, v0, *, n_level: int = 0, vertical="free", output_every=1
) -> Navigation:
    """Free-inertial navigation of a record: the initial state, the run from it, the Euler
    angles of its output and how far it ended from its start, as one compiled program
    (each eager JAX call would compile on its own).

    **Arguments:**
    - dtheta, dv: (n, 3) raw increments [rad], [m/s], RFU body axes
    - dt: sample interval [s]
    - llh0: (3,) initial latitude, longitude [rad], height [m]
    - euler0: (3,) initial roll, pitch, heading [rad]; with `n_level` only the heading is
      used
    - v0: (3,) initial ENU velocity [m/s] (unused with `n_level`: leveling needs rest)
    - n_level: level over the first n_level samples (`align.align`: roll and pitch from the
      accelerometers, at rest) and navigate from the end of that window; 0: start from
      euler0 and v0 at the first sample
    - vertical, output_every: as for `sins.run`

    **Returns:** `Navigation`.
    """
    if n_level:
        s0 = align.align(dv[:n_level], euler0[2], llh0)
    else:
        q0 = quat_from_euler(euler0[0], euler0[1], euler0[2])
        s0 = NavState(q_nb=q0, v_n=v0, llh=llh0)
    res = sins.run(
        s0, dtheta[n_level:], dv[n_level:], dt, vertical=vertical, output_every=output_every
    )
    last, start = jax.tree.map(lambda a: a[-1:], res.states), jax.tree.map(lambda a: a[None], s0)
    e = state_errors(last, start)
    moved = jnp.stack([e["horizontal"][0], e["vertical"][0], e["velocity"][0]])
    return Navigation(s0, res.states, jax.vmap(euler_from_quat)(res.states.q_nb), moved)

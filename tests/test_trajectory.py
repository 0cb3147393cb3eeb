"""Moving trajectories: the simulator's physics, and the mechanization reproducing them."""

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from binscal_jax import io
from binscal_jax.nav import earth, rotations, sins
from binscal_jax.sim import simulate
from binscal_jax.sim import trajectory as tj

SITE = dict(lat_deg=55.75, lon_deg=37.62, alt_m=150.0)
REFERENCE = Path(__file__).resolve().parents[2] / "shared" / "data" / "reference"


@pytest.fixture(scope="module")
def ground_600s():
    return tj.trajectory(tj.ground_vehicle_600s(), heading_deg=30.0, **SITE)


@pytest.fixture(scope="module")
def ground_600s_navigated(ground_600s):
    tr = ground_600s
    return sins.run(tr.initial_state, tr.dtheta, tr.dv, tr.dt, vertical="free")


def test_the_acceptance_trajectory_has_the_required_motion(ground_600s):
    tr = ground_600s
    v = np.asarray(tr.states.v_n)
    speed = np.linalg.norm(v, axis=1)
    assert tr.time[-1] == pytest.approx(600.0)
    assert speed.max() == pytest.approx(20.0, abs=1e-9)  # up to 20 m/s
    # stops: several separate stretches at exactly zero speed after moving
    still = speed < 1e-12
    starts_of_stops = np.count_nonzero(still[1:] & ~still[:-1])
    assert starts_of_stops >= 3
    # slopes of 3-4 deg, both ways, and the height follows: h' = v sin(slope)
    assert np.degrees(tr.pitch.max()) == pytest.approx(4.0, abs=1e-9)
    assert np.degrees(tr.pitch.min()) == pytest.approx(-4.0, abs=1e-9)
    h = np.asarray(tr.states.llh[:, 2])
    # central differences are off by dt^2/6 h^(3), ~1e-6 m/s where the slope changes
    np.testing.assert_allclose(np.gradient(h, tr.dt)[1:-1], v[1:-1, 2], atol=1e-5)
    # turns up to 180 deg: the heading unwrapped over a turn segment changes by 180
    psi = np.unwrap(tr.heading)
    k = int(round(sum(s.duration_s for s in tj.ground_vehicle_600s()[:13]) / tr.dt))
    m = k + int(round(30.0 / tr.dt))
    assert np.degrees(psi[m] - psi[k]) == pytest.approx(180.0, abs=1e-9)
    # roll from lateral acceleration: -20 deg/g of s psi'; a right turn rolls the body left
    a_lat = speed * np.gradient(psi, tr.dt)
    g = float(earth.gravity(np.radians(55.75), 150.0))
    sel = slice(10, -10)
    np.testing.assert_allclose(tr.roll[sel], np.radians(-20.0) * a_lat[sel] / g, atol=1e-6)
    assert np.degrees(np.abs(tr.roll).max()) > 5.0


def test_standing_still_gives_exactly_the_bench_increments(ground_600s):
    # The first 20 s stand still: Earth rate and gravity only, which `simulate.bench`
    # computes independently (closed form). Agreement to float64 rounding of a sum of 4
    # quadrature terms (a few ulp of 0.098 m/s and 7e-7 rad).
    tr = ground_600s
    b = simulate.bench(heading_deg=30.0, **SITE)
    th, dv = simulate.bench_increments(b, 1900, tr.dt)
    np.testing.assert_allclose(tr.dtheta[:1900], th, rtol=0, atol=1e-20)
    np.testing.assert_allclose(tr.dv[:1900], dv, rtol=0, atol=1e-16)


def test_truth_position_integrates_the_truth_velocity(ground_600s):
    # Independent of earth.llh_rate (which the trajectory integrates with): the truth
    # positions mapped to ECEF with the WGS84 ellipsoid formula typed here, differentiated
    # centrally, against C_en v_n (ENU axes in ECEF). The difference quotient is off by
    # dt^2/6 x^(3) ~ 2e-5 m/s for the ~1 m/s^3 jerks here, rounding adds 6e6 m * 1e-16 / dt
    # ~ 1e-7 m/s, so 1e-4 m/s bounds it; a wrong radius (R_M for R_N) or a missing cos(lat)
    # would be off by ~1e-3 to 1 of 20 m/s.
    a, e2 = 6378137.0, 6.69437999014e-3
    tr = ground_600s
    llh = np.asarray(tr.states.llh)
    v = np.asarray(tr.states.v_n)
    lat, lon, h = llh[:, 0], llh[:, 1], llh[:, 2]
    n_prime = a / np.sqrt(1.0 - e2 * np.sin(lat) ** 2)
    r = np.stack([(n_prime + h) * np.cos(lat) * np.cos(lon),
                  (n_prime + h) * np.cos(lat) * np.sin(lon),
                  (n_prime * (1.0 - e2) + h) * np.sin(lat)], axis=1)  # fmt: skip
    i = np.arange(1, llh.shape[0] - 1, 250)
    fd = (r[i + 1] - r[i - 1]) / (2 * tr.dt)
    sl, cl, so, co = np.sin(lat[i]), np.cos(lat[i]), np.sin(lon[i]), np.cos(lon[i])
    east = np.stack([-so, co, 0.0 * so], axis=1)
    north = np.stack([-sl * co, -sl * so, cl], axis=1)
    up = np.stack([cl * co, cl * so, sl], axis=1)
    want = v[i, 0:1] * east + v[i, 1:2] * north + v[i, 2:3] * up
    assert np.abs(v[i]).max() > 10.0  # it moves: the check has something to see
    np.testing.assert_allclose(fd, want, rtol=0, atol=1e-4)


def test_increments_are_converged_in_the_quadrature():
    # 4 Gauss-Legendre nodes (exact to degree 7) against 8 (degree 15): the integrands are
    # smooth inside each interval (segment ends on samples), so the two agree to rounding.
    segs = [tj.Segment(5.0, speed_m_s=10.0), tj.Segment(10.0, turn_deg=90.0, slope_deg=4.0)]
    a = tj.trajectory(segs, nodes=4, **SITE)
    b = tj.trajectory(segs, nodes=8, **SITE)
    # Rounding: the rates come from C^T dC/dt with entries ~1, i.e. ~1e-15 rad/s, times
    # dt; 1e-16 rad and 1e-15 m/s per increment are ~1e-14 relative.
    np.testing.assert_allclose(a.dtheta, b.dtheta, rtol=0, atol=1e-16)  # rad; |dtheta| ~ 2e-3
    np.testing.assert_allclose(a.dv, b.dv, rtol=0, atol=1e-15)  # m/s; |dv| ~ 0.1


# A 45 s drive used by several tests (one compilation of the trajectory builder serves all).
ROUTE_45S = [
    tj.Segment(5.0),
    tj.Segment(10.0, speed_m_s=15.0, turn_deg=45.0),
    tj.Segment(20.0, turn_deg=-180.0, slope_deg=4.0),
    tj.Segment(10.0, speed_m_s=0.0),
]


def _inertial_kinematics(tr):
    """C_ib, inertial velocity d(r_i)/dt and gravitation G_i at the samples, from the truth by
    plain ECEF geometry (no mechanization, no llh_rate): i = ECEF at t = 0, rotating at
    Omega; ENU axes in ECEF from (lat, lon); r_e from the WGS84 ellipsoid formula;
    gravitation G = g_normal - Omega x (Omega x r)."""
    llh = np.asarray(tr.states.llh)
    lat, lon, h = llh[:, 0], llh[:, 1], llh[:, 2]
    sl, cl, so, co = np.sin(lat), np.cos(lat), np.sin(lon), np.cos(lon)
    z = np.zeros_like(lat)
    c_en = np.stack(
        [np.stack([-so, co, z], 1), np.stack([-sl * co, -sl * so, cl], 1),
         np.stack([cl * co, cl * so, sl], 1)], axis=2
    )  # fmt: skip
    a = earth.RATE * tr.time
    c_ie = np.stack(
        [np.stack([np.cos(a), np.sin(a), z], 1), np.stack([-np.sin(a), np.cos(a), z], 1),
         np.stack([z, z, z + 1.0], 1)], axis=2
    )  # fmt: skip
    c_nb = np.asarray(jax.vmap(rotations.dcm_from_quat)(tr.states.q_nb))
    c_ib = c_ie @ c_en @ c_nb
    n_e = earth.A / np.sqrt(1.0 - earth.E2 * sl**2)
    r_e = np.stack([(n_e + h) * cl * co, (n_e + h) * cl * so, (n_e * (1 - earth.E2) + h) * sl], 1)
    w = np.array([0.0, 0.0, earth.RATE])
    v_e = np.einsum("kij,kj->ki", c_en, np.asarray(tr.states.v_n))
    rdot_i = np.einsum("kij,kj->ki", c_ie, v_e + np.cross(w[None, :], r_e))
    g = np.asarray(earth.gravity(lat, h))
    g_e = np.einsum("kij,kj->ki", c_en, np.stack([z, z, -g], 1))
    centripetal = earth.RATE**2 * np.stack([r_e[:, 0], r_e[:, 1], z], 1)
    g_i = np.einsum("kij,kj->ki", c_ie, g_e - centripetal)
    return c_ib, rdot_i, g_i


def test_increments_match_the_inertial_motion_of_the_truth():
    # An independent check of the simulator's inverse physics: in the inertial frame the
    # attitude change over an interval is the rotation vector of C_ib(k-1)^T C_ib(k), and
    # the velocity change is C_ib(k-1) dv_b + integral of gravitation; no nav-frame terms.
    tr = tj.trajectory(ROUTE_45S, **SITE)
    c_ib, rdot_i, g_i = _inertial_kinematics(tr)
    th, dv = np.asarray(tr.dtheta), np.asarray(tr.dv)
    rel = np.einsum("kji,kjl->kil", c_ib[:-1], c_ib[1:])
    rv = np.asarray(jax.vmap(lambda m: rotations.rotvec_from_quat(rotations.quat_from_dcm(m)))(rel))
    coning = np.cross(th[:-1], th[1:]) / 12.0  # two-sample rotation-vector correction
    # Measured 2.8e-12 rad (the O(h^4) rest of the rotation-vector series); the coning term
    # itself is 1.1e-9, the Earth rate 7e-7 a sample: 3e-11 separates them all.
    assert np.abs(coning).max() > 1e-10
    np.testing.assert_allclose(rv[1:], th[1:] + coning, rtol=0, atol=3e-11)
    thp, dvp = np.vstack([th[:1], th[:-1]]), np.vstack([dv[:1], dv[:-1]])
    dv_b = (
        dv + 0.5 * np.cross(th, dv) + np.cross(th, np.cross(th, dv)) / 6.0
        + (np.cross(thp, dv) + np.cross(dvp, th)) / 12.0
    )  # fmt: skip
    pred = np.einsum("kij,kj->ki", c_ib[:-1], dv_b) + 0.5 * (g_i[:-1] + g_i[1:]) * tr.dt
    # Measured 2.7e-10 m/s per interval; 3e-9 is 10x that, while a missing Coriolis term
    # would be off by 2 Omega v dt ~ 2e-5 and a missing transport term by v^2/R dt ~ 4e-7.
    np.testing.assert_allclose(np.diff(rdot_i, axis=0), pred, rtol=0, atol=3e-9)


def _max_errors(out, truth):
    e = tj.state_errors(out.states, truth)
    return {k: float(v.max()) for k, v in e.items()}


def test_navigating_the_600s_ground_vehicle_reproduces_the_truth(
    ground_600s, ground_600s_navigated
):
    e = _max_errors(ground_600s_navigated, ground_600s.states)
    # The acceptance bars:
    assert e["horizontal"] < 0.05  # m
    assert e["vertical"] < 0.1  # m
    assert e["velocity"] < 5e-4  # m/s
    assert np.degrees(e["attitude"]) < 1e-4  # deg
    # ... and much tighter, because both the increments and the mechanization are good to
    # third order: measured 0.09 mm, 0.02 mm, 2.5e-7 m/s, 5e-9 deg. Without the second-order
    # rotation compensation 1/6 dtheta x (dtheta x dv) in `sins.step` it is 9.4 mm and
    # 3.3e-5 m/s, so these bars (10x the measurement) pin that term down.
    assert e["horizontal"] < 1e-3
    assert e["velocity"] < 3e-6
    assert np.degrees(e["attitude"]) < 1e-7


def test_mechanization_error_is_the_trapezoid_transient_plus_a_third_order_rest():
    # One turn at speed. The largest position error is not a drift: the trapezoidal position
    # update overshoots by (dt^2/12) (a(t) - a(0)) (the composite trapezoid's error term),
    # which comes and goes with the acceleration. What remains after removing it is the
    # algorithm's true error, O(dt^3) (two-sample coning/sculling and the second-order
    # rotation compensation are exact to that order): halving dt divides it by ~8.
    segs = [tj.Segment(10.0, speed_m_s=15.0), tj.Segment(20.0, turn_deg=180.0)]
    rest = []
    for rate in (25.0, 50.0):
        tr = tj.trajectory(segs, rate_hz=rate, **SITE)
        out = sins.run(tr.initial_state, tr.dtheta, tr.dv, tr.dt, vertical="free")
        le, lt = np.asarray(out.states.llh), np.asarray(tr.states.llh)
        r_m, r_n = (np.asarray(r) for r in earth.radii(lt[:, 0]))
        d_east = (le[:, 1] - lt[:, 1]) * (r_n + lt[:, 2]) * np.cos(lt[:, 0])
        d_north = (le[:, 0] - lt[:, 0]) * (r_m + lt[:, 2])
        a = np.gradient(np.asarray(tr.states.v_n)[:, :2], tr.dt, axis=0)  # a(0) = 0 here
        trapezoid = tr.dt**2 / 12.0 * a
        err = np.column_stack([d_east, d_north])
        # the transient explains the error to within 5 % at its peak (measured 0.3 %)
        peak = int(np.argmax(np.hypot(*err.T)))
        assert np.hypot(*(err[peak] - trapezoid[peak])) < 0.05 * np.hypot(*trapezoid[peak])
        rest.append(np.hypot(*(err - trapezoid).T).max())
    order = np.log2(rest[0] / rest[1])
    # measured 2.96; 2.5-3.5 separates it from a second-order (4x) or fourth-order (16x) law
    assert 2.5 < order < 3.5, rest


@pytest.mark.skipif(not REFERENCE.is_dir(), reason="../shared/data/reference is not here")
def test_pyins_reference_trajectory_navigates_within_pyins_own_accuracy():
    log = io.read_imu_log(REFERENCE / "pyins_trajectory_300s_clean.csv.gz")
    truth = io.read_navigation(REFERENCE / "pyins_trajectory_300s_clean_truth.csv.gz")
    d = np.pi / 180.0
    s0 = sins.NavState(
        q_nb=rotations.quat_from_euler(log.roll_deg * d, log.pitch_deg * d, log.heading_deg * d),
        v_n=jnp.zeros(3),
        llh=jnp.array([log.lat_deg * d, log.lon_deg * d, log.alt_m]),
    )
    out = sins.run(s0, jnp.asarray(log.dtheta), jnp.asarray(log.dv), log.dt, vertical="free")
    eul = jnp.asarray(truth[::100, 7:10] * d)
    q_true = jax.vmap(rotations.quat_from_euler)(eul[:, 0], eul[:, 1], eul[:, 2])
    t_states = sins.NavState(
        q_nb=q_true,
        v_n=jnp.asarray(truth[::100, 4:7]),
        llh=jnp.asarray(
            np.column_stack([truth[::100, 1] * d, truth[::100, 2] * d, truth[::100, 3]])
        ),
    )
    est = sins.NavState(
        q_nb=out.states.q_nb[::100], v_n=out.states.v_n[::100], llh=out.states.llh[::100]
    )
    e = {k: float(v.max()) for k, v in tj.state_errors(est, t_states).items()}
    # pyins's own integrator on this file (README of the reference): 0.053 m, 0.003 m,
    # 3.7e-4 m/s, 3.9e-7 deg. Match or beat it:
    assert e["horizontal"] < 0.053
    assert e["vertical"] < 0.003
    assert e["velocity"] < 3.7e-4
    assert np.degrees(e["attitude"]) < 3.9e-7
    # Measured 0.17 mm, 9.5e-6 m, 1.8e-6 m/s, 6e-8 deg (the truth file's 10 significant
    # digits in degrees are 1e-10 deg, ~1e-5 m); without the 2nd-order rotation
    # compensation it is 53.6 mm like pyins's own. 10x margins:
    assert e["horizontal"] < 2e-3
    assert e["velocity"] < 2e-5


def test_rates_and_increments_of_the_same_motion_navigate_alike():
    # A rates log sampled at the middle of each interval, turned into increments as
    # rate * dt (io's rule), differs from the exact integrals by dt^3 x''/24 per interval
    # (io module docstring). Its navigation must differ from the increments' by no more than
    # that error can explain: velocity by sum |delta dv| + g sum |delta dtheta| (remaining
    # time), position by the time integral of that.
    tr = tj.trajectory(ROUTE_45S, **SITE)
    mid = tr.time[:-1] + 0.5 * tr.dt
    om, f = tj.point_rates(tr, mid)
    th_r, dv_r = jnp.asarray(om * tr.dt), jnp.asarray(f * tr.dt)
    d_th = np.linalg.norm(np.asarray(tr.dtheta) - om * tr.dt, axis=1)
    d_dv = np.linalg.norm(np.asarray(tr.dv) - f * tr.dt, axis=1)
    assert d_th.max() > 1e-10 and d_dv.max() > 1e-9  # small, but not zero: a real test
    out_i = sins.run(tr.initial_state, tr.dtheta, tr.dv, tr.dt, vertical="free")
    out_r = sins.run(tr.initial_state, th_r, dv_r, tr.dt, vertical="free")
    e = tj.state_errors(out_r.states, out_i.states)
    g = 9.82
    remaining = tr.time[-1] - tr.time[1:]
    v_bound = np.sum(d_dv) + g * np.sum(d_th * remaining)
    assert e["velocity"].max() < v_bound
    assert e["horizontal"].max() < v_bound * tr.time[-1]
    assert e["horizontal"].max() < 1e-3  # m: the bound is itself small at 100 Hz
    # Sampled at the END of each interval instead, the rates are late by half a sample:
    # the navigated vehicle lags the truth by dt/2, i.e. by speed * dt / 2 = 7.5 cm at
    # 15 m/s (within 10 %: the lag is exact for the kinematics, the Earth terms are not
    # delayed).
    om_e, f_e = tj.point_rates(tr, tr.time[1:])
    out_e = sins.run(tr.initial_state, jnp.asarray(om_e * tr.dt), jnp.asarray(f_e * tr.dt), tr.dt)
    lag = tj.state_errors(out_e.states, out_i.states)["horizontal"]
    assert lag.max() == pytest.approx(15.0 * tr.dt / 2, rel=0.1)


def test_navigate_levels_a_bench_and_reports_how_far_a_drive_ended_from_its_start():
    # a clean tilted bench, levelled over its first 10 s: the roll and pitch given are
    # ignored (leveling finds the true 2 and -3 deg), the heading is taken, and a clean
    # bench moves by rounding only
    b = simulate.bench(40.0, roll_deg=2.0, pitch_deg=-3.0, heading_deg=80.0)
    th, dv = simulate.bench_increments(b, 3000, 0.01)
    euler0 = jnp.array([0.5, 0.5, float(b.heading)])
    nav = tj.navigate(th, dv, 0.01, b.llh, euler0, jnp.zeros(3), n_level=1000, output_every=7)
    np.testing.assert_allclose(np.degrees(nav.euler_rad[0]), [2.0, -3.0, 80.0], atol=1e-9)
    assert nav.states.llh.shape == (len(sins.output_indices(2000, 7)), 3)
    assert float(nav.moved.max()) < 1e-6
    # a drive from its true start: `moved` is the final state's distance from the start,
    # as the truth has it (the mechanization follows the truth to millimetres)
    tr = tj.trajectory(ROUTE_45S, **SITE)
    s = tr.initial_state
    e0 = rotations.euler_from_quat(s.q_nb)
    nav = tj.navigate(tr.dtheta, tr.dv, tr.dt, s.llh, e0, s.v_n, vertical="free")
    first, last = (
        jax.tree.map(lambda a: a[:1], tr.states),
        jax.tree.map(lambda a: a[-1:], tr.states),
    )
    truth = tj.state_errors(last, first)
    want = [float(truth[k][0]) for k in ("horizontal", "vertical", "velocity")]
    assert want[0] > 100.0  # it went somewhere
    np.testing.assert_allclose(np.asarray(nav.moved), want, atol=1e-2)

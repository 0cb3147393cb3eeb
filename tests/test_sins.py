"""The mechanization against physics: rest, Schuler, coning, frames, batching, gradients."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import binscal_jax as bj
from binscal_jax.nav import earth, rotations, sins
from binscal_jax.nav.imu import apply_errors, errors
from binscal_jax.sim import simulate

from .helpers import central_difference

DT = 0.01


def _run_bench(b, duration_s, vertical="hold", dtheta=None, dv=None, state0=None):
    n = int(duration_s / DT)
    th, v = simulate.bench_increments(b, n, DT)
    th = th if dtheta is None else dtheta
    v = v if dv is None else dv
    return sins.run(b.true_state() if state0 is None else state0, th, v, DT, vertical=vertical)


def test_clean_stationary_imu_stays_put_for_an_hour():
    # Exact increments of a bench: the only error source is float64 rounding (1e-16 per
    # operation, 360 000 steps -> random walk ~1e-13), far below the 1e-6 m/s, 1e-9 rad bar.
    b = simulate.bench(55.75, 37.6, 150.0, roll_deg=0.7, pitch_deg=-1.2, heading_deg=37.0)
    out = _run_bench(b, 3600.0)
    assert float(jnp.max(jnp.abs(out.states.v_n))) < 1e-6
    c_true = b.c_nb
    err = jax.vmap(lambda q: rotations.small_angle_error(rotations.dcm_from_quat(q), c_true))(
        out.states.q_nb[::1000]
    )
    assert float(jnp.max(jnp.abs(err))) < 1e-9
    q_norm = jnp.linalg.norm(out.states.q_nb, axis=1)
    assert float(jnp.max(jnp.abs(q_norm - 1.0))) < 1e-14


def _tilted_start(b, tilt_n_rad=0.0, tilt_e_rad=0.0):
    phi = jnp.array([tilt_e_rad, tilt_n_rad, 0.0])
    c0 = (jnp.eye(3) - rotations.skew(phi)) @ b.c_nb
    return sins.NavState(q_nb=rotations.quat_from_dcm(c0), v_n=jnp.zeros(3), llh=b.llh)


def test_tilt_at_equator_oscillates_with_the_schuler_period_of_the_east_channel():
    # At the equator the Foucault coupling Omega sin(lat) vanishes and a tilt about North
    # drives only dV_E = -g Phi_N: a pure oscillation at sqrt(g / (R_N + h)).
    b = simulate.bench(0.0, 0.0, 0.0)
    out = _run_bench(b, 16000.0, state0=_tilted_start(b, tilt_n_rad=1e-4))
    ve = np.asarray(out.states.v_n[:, 0])
    t = DT * np.arange(ve.size)
    up = np.where((ve[:-1] < 0) & (ve[1:] >= 0))[0]  # upward zero crossings, one a period
    t_up = t[up] - ve[up] / (ve[up + 1] - ve[up]) * DT
    assert len(t_up) >= 3
    period = np.mean(np.diff(t_up))
    _, r_n = earth.radii(0.0)
    expected = 2 * np.pi * np.sqrt(float(r_n) / float(earth.gravity(0.0, 0.0)))
    # Tolerance 0.5 % (the issue's). The residual physics is second order: tilt 1e-4 rad
    # changes g by 1e-8 relative; the Earth-rate coupling through Phi_U is ~Omega^2/nu^2.
    assert period == pytest.approx(expected, rel=5e-3)
    # and it is much closer than that: the mechanization has no first-order error here
    assert period == pytest.approx(expected, rel=2e-4)


def test_tilt_at_site_latitude_shows_the_schuler_period_in_the_speed_error():
    # At 55.75 N the Foucault rate Omega sin(lat) turns the oscillation plane, but the
    # horizontal speed error still returns to ~zero once every Schuler period. (Half-way it
    # does not: the latitude error couples back through the Earth rate, Omega * dLat.)
    lat = np.radians(55.75)
    b = simulate.bench(55.75, 37.6, 150.0)
    out = _run_bench(b, 3 * 5100.0, state0=_tilted_start(b, tilt_n_rad=1e-4, tilt_e_rad=5e-5))
    speed = np.asarray(jnp.linalg.norm(out.states.v_n[:, :2], axis=1))
    t = DT * np.arange(speed.size)
    # local minima of the speed (decimate to 1 s for a clean search)
    s1, t1 = speed[::100], t[::100]
    mins = [i for i in range(1, len(s1) - 1) if s1[i] < s1[i - 1] and s1[i] <= s1[i + 1]]
    mins = [i for i in mins if s1[i] < 0.05 * s1.max()]
    periods = np.diff(t1[mins])
    r_m, r_n = earth.radii(lat)
    r = np.sqrt(float(r_m * r_n)) + 150.0
    expected = 2 * np.pi * np.sqrt(r / float(earth.gravity(lat, 150.0)))
    # 0.5 %: R_M and R_N differ by 0.5 % at this latitude, so the two channels' periods
    # differ by 0.25 %; minima are located to the 1 s grid (0.02 % of 5060 s).
    assert len(periods) >= 2
    np.testing.assert_allclose(periods, expected, rtol=5e-3)


def _coning_increments(alpha, omega, h, n):
    """Exact increments of classical coning: C_ib(t) = Rz(Wt) Rx(a) Rz(-Wt), whose body rate
    is W (-sin a sin Wt, sin a cos Wt, cos a - 1) (see the test below)."""
    t = h * np.arange(n + 1)
    sa = np.sin(alpha)
    dth = np.stack(
        [
            sa * np.diff(np.cos(omega * t)),
            sa * np.diff(np.sin(omega * t)),
            np.full(n, omega * (np.cos(alpha) - 1.0) * h),
        ],
        axis=1,
    )
    return dth


def _coning_true(alpha, omega, t):
    return rotations.rot_z(omega * t) @ rotations.rot_x(alpha) @ rotations.rot_z(-omega * t)


def _integrate(dth, coning):
    def body(carry, x):
        q, prev = carry
        q = rotations.quat_multiply(
            q, rotations.quat_from_step_rotvec(sins.body_rotation(prev, x, coning))
        )
        return (q, x), None

    q0 = rotations.quat_from_dcm(_coning_true(0.05, 0.0, 0.0))
    (q, _), _ = jax.lax.scan(body, (q0, dth[0]), jnp.asarray(dth))
    return q


@pytest.mark.parametrize("coning", [True, False])
def test_coning_drift_matches_the_analytic_algorithm_error(coning):
    alpha, omega, h = np.radians(1.0), 2 * np.pi * 5.0, 0.01
    n_periods = 100
    n = int(round(n_periods * 2 * np.pi / omega / h))
    dth = _coning_increments(alpha, omega, h, n)
    q0_true = _coning_true(alpha, omega, 0.0)

    def body(carry, x):
        q, prev = carry
        dq = rotations.quat_from_step_rotvec(sins.body_rotation(prev, x, coning))
        return (rotations.quat_multiply(q, dq), x), None

    (q, _), _ = jax.lax.scan(body, (rotations.quat_from_dcm(q0_true), jnp.asarray(dth[0])), dth)
    c_est = rotations.dcm_from_quat(q)
    c_true = _coning_true(alpha, omega, n * h)  # = q0_true after whole periods
    err = rotations.rotvec_from_quat(rotations.quat_from_dcm(c_true.T @ c_est))
    rate = -float(err[2]) / (n * h)  # drift about the cone axis [rad/s]
    # The algorithm error per step: the rotation-vector equation's 1/2 alpha x omega term
    # integrates to 1/2 sin^2 a (x - sin x) about the cone axis (x = W h); the correction
    # dtheta_{k-1} x dtheta_k / 12 supplies 1/3 sin^2 a sin^2(x/2) sin x of it.
    x = omega * h
    missing = 0.5 * np.sin(alpha) ** 2 * (x - np.sin(x))
    if coning:
        missing -= np.sin(alpha) ** 2 * np.sin(x / 2) ** 2 * np.sin(x) / 3
    expected = missing / h
    # 5 %: the neglected higher-order terms of the rotation-vector equation are of relative
    # size |dtheta|^2 ~ (x sin a)^2 ~ 3e-5 and alpha^2 ~ 3e-4.
    assert rate == pytest.approx(expected, rel=0.05)
    if coning:  # the correction removes >98 % of the uncorrected drift (x^4-order residual)
        uncorrected = 0.5 * np.sin(alpha) ** 2 * (x - np.sin(x)) / h
        assert abs(rate) < 0.03 * uncorrected


def test_coning_test_motion_has_the_body_rate_it_claims():
    # d/dt C = C [omega x]: check the stated body rate by a central difference of C(t).
    alpha, omega, t, e = 0.3, 2.0, 0.7, 1e-6
    c = _coning_true(alpha, omega, t)
    dc = (_coning_true(alpha, omega, t + e) - _coning_true(alpha, omega, t - e)) / (2 * e)
    w = c.T @ dc
    sa, ca = np.sin(alpha), np.cos(alpha)
    expected = omega * np.array([-sa * np.sin(omega * t), sa * np.cos(omega * t), ca - 1])
    np.testing.assert_allclose([w[2, 1], w[0, 2], w[1, 0]], expected, atol=1e-8)


# A frame's axes in RFU components, written out by hand (independent of rotations.py):
# FRD = (forward, right, down) = (y, x, -z) of RFU; FLU = (forward, left, up) = (y, -x, z).
_IN_FRAME = {
    "FRD": lambda a: np.stack([a[:, 1], a[:, 0], -a[:, 2]], axis=1),
    "FLU": lambda a: np.stack([a[:, 1], -a[:, 0], a[:, 2]], axis=1),
}


@pytest.mark.parametrize("frame", ["FRD", "FLU"])
def test_the_same_bench_in_frd_and_flu_axes_navigates_identically(frame, tmp_path):
    # A tilted, biased bench whose sensors are mounted in another frame: the file holds the
    # RFU data seen through that frame's axes (by hand, above), read back through io as a
    # user's log would be. It must navigate exactly as the RFU data: any wrong sign or a
    # transposed conversion turns the 1 deg roll / -0.5 deg pitch into another tilt and the
    # bench drifts at g * (tilt change) ~ 0.1 m/s^2, far above the 1e-12 bar.
    import json

    from binscal_jax import io

    b = simulate.bench(45.0, 10.0, 100.0, roll_deg=1.0, pitch_deg=-0.5, heading_deg=37.0)
    n = 6000
    th, dv = simulate.bench_increments(b, n, DT)
    th, dv = apply_errors(errors(gyro_bias_deg_h=[3.0, -5.0, 7.0], accel_bias_mg=0.1), th, dv, DT)
    th_f, dv_f = _IN_FRAME[frame](np.asarray(th)), _IN_FRAME[frame](np.asarray(dv))
    if frame == "FRD":  # physics check of the frame: a level FRD accelerometer reads -g on z
        assert float(np.mean(dv_f[:, 2])) < -9.7 * DT
    rows = [
        f"{DT * (k + 1):.9f}," + ",".join(f"{x:.17e}" for x in (*th_f[k], *dv_f[k]))
        for k in range(n)
    ]
    log = tmp_path / "log.csv"
    log.write_text("time,theta_x,theta_y,theta_z,dv_x,dv_y,dv_z\n" + "\n".join(rows) + "\n")
    (tmp_path / "log.json").write_text(json.dumps({"body_frame": frame}))
    read = io.read_imu_log(log)
    out_rfu = sins.run(b.true_state(), th, dv, DT, vertical="hold")
    out_f = sins.run(
        b.true_state(), jnp.asarray(read.dtheta), jnp.asarray(read.dv), DT, vertical="hold"
    )
    np.testing.assert_allclose(out_f.states.v_n, out_rfu.states.v_n, atol=1e-12)
    np.testing.assert_allclose(out_f.states.q_nb, out_rfu.states.q_nb, atol=1e-14)


def test_vmap_over_records_equals_a_python_loop():
    b = simulate.bench(55.75, 37.6, 150.0)
    th, dv = simulate.bench_increments(b, 3000, DT)
    errs = errors(arw_deg_sqrt_h=0.01, vrw_m_s_sqrt_h=0.01, gyro_bias_deg_h=10.0)
    keys = jax.random.split(jax.random.key(0), 4)
    recs = [apply_errors(errs, th, dv, DT, k) for k in keys]
    ths = jnp.stack([r[0] for r in recs])
    dvs = jnp.stack([r[1] for r in recs])
    batched = jax.vmap(lambda a, c: sins.run(b.true_state(), a, c, DT).states.v_n)(ths, dvs)
    for i in range(4):
        single = sins.run(b.true_state(), ths[i], dvs[i], DT).states.v_n
        np.testing.assert_allclose(batched[i], single, rtol=1e-12, atol=1e-15)


def test_the_unjitted_run_is_the_jitted_run_without_its_jit():
    # `run_unjitted` is what a caller traces into its own program (the sweep's chunks): the
    # same computation, so the same values to the last bit, and no jit wrapper of its own
    # (a jitted function has `lower`; tracing it inside vmap would batch its jaxpr again).
    b = simulate.bench(55.75, 37.6, 150.0)
    th, dv = simulate.bench_increments(b, 500, DT)
    th, dv = apply_errors(errors(arw_deg_sqrt_h=0.01, gyro_bias_deg_h=10.0), th, dv, DT,
                          jax.random.key(1))  # fmt: skip
    a = sins.run(b.true_state(), th, dv, DT, vertical="hold")
    u = jax.jit(lambda x, y: sins.run_unjitted(b.true_state(), x, y, DT, vertical="hold"))(th, dv)
    np.testing.assert_array_equal(np.asarray(u.states.q_nb), np.asarray(a.states.q_nb))
    np.testing.assert_array_equal(np.asarray(u.states.v_n), np.asarray(a.states.v_n))
    assert hasattr(sins.run, "lower") and not hasattr(sins.run_unjitted, "lower")


def test_gradient_through_the_scan_matches_central_differences():
    # d(final east velocity)/d(gyro bias): 10 deg/h over 200 s, free vertical channel.
    b = simulate.bench(55.75, 37.6, 150.0)
    th, dv = simulate.bench_increments(b, 20_000, DT)

    def final_v(bias_dph):
        errs = errors(gyro_bias_deg_h=bias_dph)
        a, c = apply_errors(errs, th, dv, DT)
        return sins.run(b.true_state(), a, c, DT).states.v_n[-1, 0]

    x0 = jnp.array([10.0, -10.0, 5.0])
    g_rev = jax.grad(final_v)(x0)
    g_fwd = jax.jacfwd(final_v)(x0)
    # eps: the function is nearly linear in the bias, so truncation is tiny; 1e-3 deg/h
    # keeps the rounding error (1e-16 * |v| / eps) below 1e-10 relative.
    g_fd = central_difference(final_v, np.asarray(x0), 1e-3)
    np.testing.assert_allclose(g_rev, g_fwd, rtol=1e-10)
    np.testing.assert_allclose(g_rev, g_fd, rtol=1e-5)
    # and at exactly zero error (catches NaNs of zero-angle branches)
    g0 = jax.grad(final_v)(jnp.zeros(3))
    assert np.all(np.isfinite(g0)) and float(jnp.abs(g0[1])) > 0


def test_float32_input_is_refused_with_a_fix():
    b = simulate.bench(55.75)
    th, dv = simulate.bench_increments(b, 10, DT)
    with pytest.raises(TypeError, match="float64"):
        sins.run(b.true_state(), th.astype(jnp.float32), dv, DT)


def test_unknown_vertical_mode_is_refused():
    b = simulate.bench(55.75)
    th, dv = simulate.bench_increments(b, 10, DT)
    with pytest.raises(ValueError, match="vertical"):
        sins.run(b.true_state(), th, dv, DT, vertical="damped")


def test_package_runs_in_float64():
    # In a fresh interpreter: this test process has x64 on from conftest.py whatever the
    # package does, so only a clean import shows that importing binscal_jax enables it.
    import subprocess
    import sys

    code = (
        "import jax.numpy as jnp, binscal_jax as bj\n"
        "print(jnp.zeros(1).dtype, bj.sim.simulate.bench(10.0).lat.dtype, jnp.asarray(0.1).dtype)\n"
    )
    env = {k: v for k, v in __import__("os").environ.items() if k != "JAX_ENABLE_X64"}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                       timeout=120)  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["float64", "float64", "float64"]


# --- decimated output and accumulated sums ------------------------------------------------


class _WindowSum(sins.Accumulate):
    """Sum of (omega_c_n, v_n) over the intervals k >= k0: a window read-out in the carry."""

    k0: int

    def __call__(self, k, state, omega_c_n):
        return jnp.where(k >= self.k0, jnp.concatenate([omega_c_n, state.v_n]), 0.0)


def _controlled_record(n, seed=0):
    b = simulate.bench(55.75, 37.6, 150.0, roll_deg=0.4, heading_deg=30.0)
    th, dv = simulate.bench_increments(b, n, DT)
    errs = errors(arw_deg_sqrt_h=0.01, vrw_m_s_sqrt_h=0.01, gyro_bias_deg_h=[10.0, -7.0, 4.0])
    th, dv = apply_errors(errs, th, dv, DT, jax.random.key(seed))
    return b, th, dv


@pytest.mark.parametrize("k", [2, 8, 10, 100, 333])
def test_decimated_states_are_the_full_rate_states_at_the_output_samples(k):
    # The same steps in the same order: any slip of the chunking (a step skipped, run twice,
    # or fed the wrong increment) moves the state by at least one step's rotation, ~1e-9.
    # The remainder (1234 = 3 * 333 + 235, = 12 * 100 + 34, ...) ends with sample n.
    n = 1234
    b, th, dv = _controlled_record(n)
    fb = bj.nav.control.ControlRates(bj.nav.control.paper_gains(), b.c_nb)
    full = sins.run(b.true_state(), th, dv, DT, vertical="hold", feedback=fb)
    dec = sins.run(b.true_state(), th, dv, DT, vertical="hold", feedback=fb, output_every=k)
    idx = sins.output_indices(n, k)
    assert idx[0] == 0 and idx[-1] == n and np.all(np.diff(idx)[:-1] == k)
    for name in ("q_nb", "v_n", "llh"):
        # The two are compiled as two programs, whose arithmetic XLA may fuse and contract
        # differently: equal to a few ulps of the O(1) quaternion (6.7e-16 measured with
        # XLA:CPU's elemental emitter, 0 with its fusion emitters). 1e-13 absolute sits 1e4
        # below the smallest slip and ~1e2 above that rounding.
        np.testing.assert_allclose(
            getattr(dec.states, name), getattr(full.states, name)[idx], rtol=0, atol=1e-13
        )
    # the decimated feedback row is the mean of the full-rate rows it covers: to the
    # rounding of the attitude above through the gains (K x 1e-15 rad ~ 1e-15 rad/s, 4e-16
    # measured), while a row counted in the wrong chunk moves a mean by the rate's change
    # over one sample / k, >= 3e-11 rad/s here (the loops settle over seconds)
    mean = np.stack([np.mean(full.omega_c_n[i:j], axis=0) for i, j in zip(idx[:-1], idx[1:])])
    np.testing.assert_allclose(dec.omega_c_n, mean, rtol=0, atol=1e-13)
    assert dec.omega_c_n.shape == (len(idx) - 1, 3)


@pytest.mark.parametrize("k", [1, 7, 100])
def test_accumulated_window_sums_equal_the_sums_of_the_full_rate_series(k):
    n, k0 = 3000, 1100
    b, th, dv = _controlled_record(n)
    fb = bj.nav.control.ControlRates(bj.nav.control.paper_gains(), b.c_nb)
    full = sins.run(b.true_state(), th, dv, DT, vertical="hold", feedback=fb)
    out = sins.run(
        b.true_state(), th, dv, DT, vertical="hold", feedback=fb, output_every=k,
        accumulate=_WindowSum(k0),
    )  # fmt: skip
    # interval k is computed from states[k]: the sums pair omega_c_n[k] with v_n[k]
    want = np.concatenate([full.omega_c_n[k0:].sum(0), full.states.v_n[k0:-1].sum(0)])
    # summation order differs (running sum vs numpy's pairwise): ~n eps relative
    np.testing.assert_allclose(out.sums, want, rtol=1e-11, atol=1e-15)
    # and the window edge is where it is asked for: one interval more changes the sums
    shifted = sins.run(
        b.true_state(), th, dv, DT, vertical="hold", feedback=fb, output_every=k,
        accumulate=_WindowSum(k0 - 1),
    )  # fmt: skip
    assert float(jnp.max(jnp.abs(shifted.sums[:3] - out.sums[:3]))) > 1e-8


def test_decimated_run_vmaps_over_gains_and_its_gradient_matches_central_differences():
    n, k0 = 2000, 1000
    b, th, dv = _controlled_record(n, seed=1)

    def readout(k2, every):
        fb = bj.nav.control.ControlRates(bj.nav.control.gains(0.5, k2, 1.0), b.c_nb)
        out = sins.run(
            b.true_state(), th, dv, DT, vertical="hold", feedback=fb, output_every=every,
            accumulate=_WindowSum(k0),
        )  # fmt: skip
        return out.sums[0] / (n - k0) + out.states.v_n[-1, 1]

    k2s = jnp.array([0.005, 0.0127, 0.03])
    batched = jax.vmap(lambda k2: readout(k2, 8))(k2s)
    for i in range(3):
        assert float(batched[i]) == pytest.approx(float(readout(k2s[i], 8)), rel=1e-12)
        assert float(batched[i]) == pytest.approx(float(readout(k2s[i], 1)), rel=1e-12)
    f = lambda k2: readout(k2, 10)
    g_rev = jax.grad(f)(0.0127)
    g_fwd = jax.jacfwd(f)(0.0127)
    # smooth in K2 over 1e-6: truncation ~f''' eps^2 is far below the 1e-6 bar
    g_fd = central_difference(lambda x: f(float(x)), np.asarray(0.0127), 1e-6)
    np.testing.assert_allclose(g_rev, g_fwd, rtol=1e-10)
    np.testing.assert_allclose(g_rev, g_fd, rtol=1e-6)
    assert abs(float(g_rev)) > 0


@pytest.mark.parametrize("k, vertical", [(1, "free"), (8, "hold")])
def test_the_batched_form_of_the_step_computes_the_same_run(k, vertical):
    # `batched=True` writes the same formulas on components instead of stacked vectors
    # (a layout for XLA, not other arithmetic): a changed formula in either form moves the
    # states by at least one step's rotation or velocity increment, ~1e-9. The bar, 1e-12
    # relative, leaves room for XLA contracting a multiply-add differently in the two forms
    # (one rounding, 1e-16, per step over 1500 steps). Full rate with the free vertical
    # channel, decimated with it held: both loops of `run` and both vertical branches.
    n, k0 = 1500, 700
    b, th, dv = _controlled_record(n, seed=2)
    k2s = jnp.array([0.005, 0.0127, 0.03])

    def run(k2, batched):
        fb = bj.nav.control.ControlRates(bj.nav.control.gains(0.5, k2, 1.0), b.c_nb)
        return sins.run(
            b.true_state(), th, dv, DT, vertical=vertical, feedback=fb, output_every=k,
            accumulate=_WindowSum(k0), batched=batched,
        )  # fmt: skip

    one = jax.vmap(lambda k2: run(k2, False))(k2s)
    wide = jax.vmap(lambda k2: run(k2, True))(k2s)
    for name in ("q_nb", "v_n", "llh"):
        a, w = getattr(one.states, name), getattr(wide.states, name)
        np.testing.assert_allclose(w, a, rtol=1e-12, atol=1e-15)
    # omega_c = K2 v: the velocity's rounding (< 1e-15 m/s) times K2 <= 0.03 stays below
    # 1e-16 rad/s; a formula error of 1e-9 m/s would show as 1e-11
    np.testing.assert_allclose(wide.omega_c_n, one.omega_c_n, rtol=1e-12, atol=1e-16)
    np.testing.assert_allclose(wide.sums, one.sums, rtol=1e-12, atol=1e-15)
    if k == 1:  # and its gradient in the gains is the single form's
        f = lambda k2, batched: run(k2, batched).sums[0]
        np.testing.assert_allclose(
            jax.grad(f)(0.0127, True), jax.grad(f)(0.0127, False), rtol=1e-10
        )


def test_output_every_must_be_a_positive_int():
    b = simulate.bench(55.75)
    th, dv = simulate.bench_increments(b, 10, DT)
    for bad in (0, -3, 2.5):
        with pytest.raises(ValueError, match="output_every"):
            sins.run(b.true_state(), th, dv, DT, output_every=bad)


def test_the_carry_packs_a_state_and_steps_as_run_does():
    # pack_carry then unpack_carry gives the state back; the carry has the state's 10
    # numbers, the feedback rate's 3 and the sums; one `step` from it is run's first step
    b = simulate.bench(30.0, 10.0, 20.0, roll_deg=1.0, heading_deg=45.0)
    s0 = b.true_state()
    c = sins.pack_carry(s0, n_sums=2)
    assert c.shape == (15,) and np.all(np.asarray(c[10:]) == 0.0)
    back = sins.unpack_carry(c)
    for a, e in zip((back.q_nb, back.v_n, back.llh), (s0.q_nb, s0.v_n, s0.llh)):
        np.testing.assert_array_equal(a, e)
    th, dv = simulate.bench_increments(b, 5, 0.01)
    th = th + 1e-6  # a turning body: coning and sculling are not zero
    x = sins.body_increments(th, dv)[0]
    c1, _ = sins.step(sins.pack_carry(s0), x, 0.01, vertical="free", alt_ref=s0.llh[2],
                      feedback=sins.NoFeedback())  # fmt: skip
    first = jax.tree.map(lambda a: a[1], sins.run(s0, th, dv, 0.01).states)
    for a, e in zip(jax.tree.leaves(sins.unpack_carry(c1)), jax.tree.leaves(first)):
        np.testing.assert_allclose(a, e, rtol=1e-15, atol=1e-15)

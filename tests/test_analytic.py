"""Linear error model and the paper's closed forms (eqs. (2)-(14)) against the nonlinear SINS.

Each comparison is normalised by the peak of the nonlinear (or full linear) signal, as the
issue asks: error = max_t |linear - nonlinear| / max_t |nonlinear|. Expected values come from
physics (radii, gravity, the Earth rate, the loop algebra), never from the code's own output.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from binscal_jax import units
from binscal_jax.model import analytic, statespace
from binscal_jax.nav import control, earth, imu, rotations, sins
from binscal_jax.sim import simulate

from .helpers import central_difference

DT = 0.01
W = earth.RATE


def _bench():
    # tilted and turned, so the body -> navigation projection (eq. (5)) is exercised
    return simulate.bench(55.75, 37.6, 150.0, roll_deg=1.0, pitch_deg=-0.5, heading_deg=30.0)


def _nonlinear(b, duration_s, errs, *, feedback=None, vertical="hold"):
    _, th, dv = simulate.bench_record(b, duration_s, 1.0 / DT, errs)
    out = sins.run(b.true_state(), th, dv, DT, vertical=vertical, feedback=feedback)
    c = jax.vmap(rotations.dcm_from_quat)(out.states.q_nb)
    phi = jax.vmap(rotations.small_angle_error, in_axes=(0, None))(c, b.c_nb)
    return out, np.asarray(phi)


def _rel(model, truth):
    """max |model - truth| / max |truth| over time."""
    return float(np.max(np.abs(np.asarray(model) - np.asarray(truth))) / np.max(np.abs(truth)))


def _free_run(bias_scale):
    """Free INS, 4250 s (the paper's record), biases (1, -0.7, 0.5) * bias_scale deg/h and
    (0.05, -0.05, 0.03) mg, vertical held; sampled every 10 s. Returns t, nonlinear
    (dv_e, dv_n, phi_e, phi_n, phi_u) and the model inputs u."""
    b = _bench()
    errs = imu.errors(
        gyro_bias_deg_h=np.array([1.0, -0.7, 0.5]) * bias_scale,
        accel_bias_mg=[0.05, -0.05, 0.03],
    )
    out, phi = _nonlinear(b, 4250.0, errs)
    k = slice(None, None, 1000)
    v = np.asarray(out.states.v_n)[k]
    t = DT * np.arange(out.states.v_n.shape[0])[k]
    nl = np.concatenate([v[:, :2], phi[k]], axis=1)
    return b, t, nl, analytic.nav_inputs(b.c_nb, errs.gyro_bias, errs.accel_bias)


@pytest.fixture(scope="module")
def free_small():
    return _free_run(0.1)


def test_free_run_with_small_biases_matches_the_nonlinear_sins_within_2_percent(free_small):
    b, t, nl, u = free_small
    F, G = analytic.error_model(b.lat, b.alt)
    x = analytic.response(F, G, jnp.zeros(F.shape[0]), u, t)
    errs = [_rel(x[:, i], nl[:, i]) for i in range(5)]
    print("free run, 0.1 deg/h, 4250 s: dv_e, dv_n, phi_e, phi_n, phi_u rel. errors", errs)
    # 2 % (the issue's). What remains is second order in the errors: with |dV| ~ 7 m/s the
    # transport-rate products dV_E^2 tanL / R ~ 1e-5 m/s^2 act for an hour (~1 % of the
    # 2.4 m/s peak of dV_N); tilts and heading error are < 5e-3 rad.
    assert errs[0] < 0.02 and errs[1] < 0.02  # velocity errors
    assert errs[4] < 0.02  # heading error
    assert max(errs[2], errs[3]) < 0.02  # tilts, not asked for, hold too


def test_without_the_latitude_error_the_free_model_drifts_off(free_small):
    # The Earth rate seen at the computed latitude, W (0, -sinL, cosL) dL, is a drift of
    # ~W dV_N t / R: by the end of the record it is comparable to the bias itself. Dropping
    # dL (the paper's 5-state eq. (2)) costs several % over 4250 s; keeping it gains >= 5x.
    b, t, nl, u = free_small
    full = analytic.response(*analytic.error_model(b.lat, b.alt), jnp.zeros(7), u, t)
    five = analytic.response(
        *analytic.error_model(b.lat, b.alt, position=False), jnp.zeros(5), u, t
    )
    e_full = max(_rel(full[:, i], nl[:, i]) for i in range(5))
    e_five = max(_rel(five[:, i], nl[:, i]) for i in range(5))
    print("max rel. error with dL", e_full, "without", e_five)
    assert e_five > 0.03
    assert e_five > 5 * e_full


def test_linear_model_breaks_down_with_10_deg_h_biases_over_the_paper_record(free_small):
    # SUMMARY.md: with ~10 deg/h the heading drifts ~12 deg and the speed error reaches
    # hundreds of m/s within the record; the small-angle, zero-velocity linearisation then
    # fails (transport rate dV/R ~ 1e-4 1/s exceeds the Earth rate). Show that it does, and
    # that the misfit is what a linearisation predicts: its neglected terms are second order
    # in the errors, so the *relative* misfit grows in proportion to the bias, 10x from 0.1
    # to 1 deg/h (+-25 %: higher orders and the tilt floor), and at 10 deg/h it is at least
    # half of that law's 100x extrapolation (beyond it the products saturate or compound).
    def rel_errors(run):
        b, t, nl, u = run
        x = analytic.response(*analytic.error_model(b.lat, b.alt), jnp.zeros(7), u, t)
        return np.array([_rel(x[:, i], nl[:, i]) for i in range(5)]), nl

    e01, _ = rel_errors(free_small)
    e1, _ = rel_errors(_free_run(1.0))
    e10, nl = rel_errors(_free_run(10.0))
    print("free run, 4250 s: rel. errors at 0.1 / 1 / 10 deg/h", e01, e1, e10,
          "peak |heading| [deg]", np.degrees(np.abs(nl[:, 4]).max()))  # fmt: skip
    assert np.degrees(np.max(np.abs(nl[:, 4]))) > 10.0  # the regime SUMMARY.md describes
    assert e10[1] > 0.1 and e10[4] > 0.1  # off by > 10 % in dV_N and heading
    for i in (0, 1, 4):  # dV_E, dV_N, heading: the channels with a clean signal
        assert 7.5 < e1[i] / e01[i] < 12.5
    for i in (0, 4):
        assert 0.5 * 100 * e01[i] < e10[i] < 3 * 100 * e01[i]


# --- control rates, eq. (9) -----------------------------------------------------------------


@pytest.fixture(scope="module")
def control_run():
    b = _bench()
    gains = control.paper_gains()
    errs = imu.errors(gyro_bias_deg_h=[10.0, -8.0, 6.0], accel_bias_mg=[0.1, -0.1, 0.05])
    out, phi = _nonlinear(b, 60.0, errs, feedback=control.ControlRates(gains, b.c_nb))
    u = analytic.nav_inputs(b.c_nb, errs.gyro_bias, errs.accel_bias)
    return b, gains, out, phi, u


def test_control_run_rates_and_attitude_match_the_linear_model_within_1_percent(control_run):
    b, gains, out, phi, u = control_run
    n = out.omega_c_n.shape[0]
    t = DT * np.arange(n)  # omega_c_n[k] is computed from the state at t_k
    F, G = analytic.error_model(b.lat, b.alt, gains)
    x = analytic.response(F, G, jnp.zeros(7), u, t)
    wc_lin = x @ analytic.control_matrix(gains).T
    wc = np.asarray(out.omega_c_n)
    m = t >= 1.0
    e_wc = [_rel(wc_lin[m, i], wc[m, i]) * np.max(np.abs(wc[m, i])) / np.max(np.abs(wc[:, i]))
            for i in range(3)]  # fmt: skip
    e_phi = [
        float(np.max(np.abs(x[m, 2 + i] - phi[:n][m, i])) / np.max(np.abs(phi[:, i])))
        for i in range(3)
    ]
    print("control run: omega_c rel. errors", e_wc, "Phi rel. errors", e_phi)
    # 1 % (the issue's). Angles stay < 1e-3 rad and speeds < 5 mm/s, so nonlinearity is
    # ~1e-4; the mechanization applies the feedback from the state at the start of each
    # 10 ms step (explicit Euler), which changes the K3 = 1 decay rate by K3 dt / 2 = 0.5 %
    # and the transient by at most 0.5 % / e of its peak.
    assert max(e_wc) < 0.01
    assert max(e_phi) < 0.01


def test_sampled_model_reproduces_the_mechanizations_feedback_timing(control_run):
    # The continuous F(K) misses the explicit (held over 10 ms) feedback of sins.run by up to
    # K dt / 2 of the transient; the zero-order-hold model used for the noise read-out must
    # remove that: its residual is the nonlinearity (~1e-4, angles < 1e-3 rad) only.
    b, gains, out, phi, u = control_run
    n = out.omega_c_n.shape[0]
    xs = analytic.discrete_response(b.lat, b.alt, gains, DT, jnp.zeros(7), u, n_steps=n - 1)
    wc_d = xs @ analytic.control_matrix(gains).T
    wc = np.asarray(out.omega_c_n)
    F, G = analytic.error_model(b.lat, b.alt, gains)
    wc_c = (
        analytic.response(F, G, jnp.zeros(7), u, DT * np.arange(n))
        @ analytic.control_matrix(gains).T
    )
    e_d = max(_rel(wc_d[:, i], wc[:, i]) for i in range(3))
    e_c = max(_rel(wc_c[:, i], wc[:, i]) for i in range(3))
    print("omega_c rel. error: sampled model", e_d, "continuous model", e_c)
    assert e_d < 5e-4
    assert e_d < e_c / 3


def test_control_steady_states_11_and_13_hold_within_1_percent(control_run):
    b, gains, out, phi, u = control_run
    eps = np.asarray(u[:3])
    wc_end = np.asarray(out.omega_c_n[-1])  # 60 s = 15 time constants 2/K1 after start
    ss = analytic.steady_state(gains, b.lat, b.alt, u)
    print("omega_c(60 s) / eps - 1:", wc_end / eps - 1.0)
    # eq. (11) in the paper's form omega_c = eps (nu^2/(K2 g) = 1.2e-5 and the Earth-rate
    # terms W Phi / eps ~ 1e-3 are the neglected parts), and our steady_state, within 1 %:
    np.testing.assert_allclose(wc_end, eps, rtol=0.01)
    np.testing.assert_allclose(wc_end, ss.omega_c, rtol=0.01)
    # eq. (13): Phi_U -> -eps_U / K3; eq. (12): the tilts carry the accelerometer errors
    np.testing.assert_allclose(phi[-1, 2], -eps[2] / gains.k3, rtol=0.01)
    np.testing.assert_allclose(phi[-1, :2], [ss.phi_e, ss.phi_n], rtol=0.01)
    v_end = np.asarray(out.states.v_n[-1, :2])  # dV_E -> eps_N / K2, dV_N -> -eps_E / K2
    np.testing.assert_allclose(v_end, [eps[1] / gains.k2, -eps[0] / gains.k2], rtol=0.01)


def test_vertical_channel_diverges_at_sqrt_2g_over_a_as_the_nonlinear_sins_does():
    b = simulate.bench(55.75, 37.6, 150.0)
    errs = imu.errors(gyro_bias_deg_h=[0.1, -0.1, 0.05], accel_bias_mg=[0.05, -0.05, 0.05])
    out, phi = _nonlinear(b, 1500.0, errs, vertical="free")
    k = slice(None, None, 100)
    t = DT * np.arange(out.states.v_n.shape[0])[k]
    F, G = analytic.error_model(b.lat, b.alt, vertical=True)
    u = analytic.nav_inputs(b.c_nb, errs.gyro_bias, errs.accel_bias)
    x = analytic.response(F, G, jnp.zeros(9), u, t)
    names = analytic.state_names(vertical=True)
    dh = np.asarray(out.states.llh[k, 2]) - 150.0
    e_h = _rel(x[:, names.index("dh")], dh)
    e_vu = _rel(x[:, names.index("dv_u")], out.states.v_n[k, 2])
    print("vertical: dh rel. error", e_h, "peak dh [m]", dh.max())
    # 1 %: at 880 m the gravity gradient is still linear to h/a ~ 1e-4
    assert e_h < 0.01 and e_vu < 0.01
    lam = np.linalg.eigvals(np.asarray(F))
    g = float(earth.gravity(b.lat, b.alt)) / (1 - 2 * 150.0 / earth.A)  # Somigliana g0
    # 2e-3: the Coriolis coupling 2 W cosL with the East channel (whose Schuler rate is
    # comparable) shifts lambda^2 by ~(2 W cosL)^2 / (2 g/a) ~ 2e-3, lambda by ~1e-3.
    assert np.max(lam.real) == pytest.approx(np.sqrt(2 * g / earth.A), rel=2e-3)


def test_eigen_periods_at_55_75_north_are_schuler_split_by_foucault_and_the_earth_day():
    lat = np.radians(55.75)
    modes = analytic.mode_periods(lat, 0.0)
    r_m, r_n = (float(r) for r in earth.radii(lat))
    g = float(earth.gravity(lat, 0.0))
    nu2 = g * (1 / r_m + 1 / r_n) / 2  # mean Schuler frequency^2 of the two channels
    s = W * np.sin(lat)
    print("Schuler", modes.schuler_s / 60, "min; +-Foucault", modes.schuler_fast_s / 60,
          modes.schuler_slow_s / 60, "min; Earth", modes.earth_s / 3600, "h")  # fmt: skip
    # Schuler about 84.4 min (SUMMARY.md)
    assert modes.schuler_s / 60 == pytest.approx(84.4, abs=0.1)
    # A Foucault pendulum: (s^2 + nu^2)^2 + 4 s^2 W^2 sin^2 L = 0 gives the two frequencies
    # sqrt(nu^2 + (W sinL)^2) +- W sinL (Britting 1971, ch. 10). The channels' nu^2 differ by
    # 0.5 % (R_M vs R_N); that anisotropy d = 4e-9 1/s^2 adds to the split in quadrature,
    # (d / (2 nu W sinL))^2 / 2 ~ 3e-4 of W sinL, i.e. < 2e-5 of each frequency: rel 1e-4.
    w0 = np.sqrt(nu2 + s**2)
    assert modes.schuler_s == pytest.approx(2 * np.pi / w0, rel=1e-4)
    assert 2 * np.pi / modes.schuler_fast_s == pytest.approx(w0 + s, rel=1e-4)
    assert 2 * np.pi / modes.schuler_slow_s == pytest.approx(w0 - s, rel=1e-4)
    # so the split is the Foucault rate, to the 3e-4 of the anisotropy: 1e-3
    assert modes.foucault_s == pytest.approx(2 * np.pi / s, rel=1e-3)
    # The Earth-rate mode: exactly W in this model (sidereal day, 23.93 h); eig is exact to
    # ~1e-16 of |F| ~ 10 (g), i.e. ~1e-15 rad/s absolute against 7e-5.
    assert modes.earth_s == pytest.approx(2 * np.pi / W, rel=1e-6)
    assert modes.earth_s / 3600 == pytest.approx(23.93, abs=0.01)


def test_loop_parameters_are_the_poles_of_the_controlled_model():
    lat = np.radians(55.75)
    gains = control.paper_gains()
    lp = analytic.loop_parameters(gains, lat, 150.0)
    # the paper's quoted values (SUMMARY.md)
    assert float(lp.omega_n) == pytest.approx(0.353, abs=5e-4)
    assert float(lp.zeta) == pytest.approx(0.71, abs=5e-3)
    F, _ = analytic.error_model(lat, 150.0, gains, position=False)
    lam = np.linalg.eigvals(np.asarray(F))
    cplx = lam[lam.imag > 1e-3]
    real = lam[np.abs(lam.imag) <= 1e-3]
    # 1e-3: the Earth-rate couplings (2 W sinL between the channels, W between tilt and
    # azimuth) move the poles by ~W/omega_n ~ 2e-4 relative; R_M vs R_N by nu^2/(K2 g) 1e-5.
    np.testing.assert_allclose(np.abs(cplx), lp.omega_n, rtol=1e-3)
    np.testing.assert_allclose(-cplx.real, lp.decay_rate, rtol=1e-3)
    np.testing.assert_allclose(cplx.imag, lp.omega_d, rtol=1e-3)
    np.testing.assert_allclose(-real, gains.k3, rtol=1e-3)
    # settling time: for t >= t_s the full model's omega_c is within tol of its final value,
    # up to the underdamped amplitude factor 1/sqrt(1 - zeta^2) that the envelope omits
    tol = 0.02
    ts = float(analytic.loop_parameters(gains, lat, 150.0, tol=tol).settling_s)
    u = jnp.array([1.0, -1.0, 1.0, 0.0, 0.0, 0.0]) * 10.0 * units.DEG_PER_H
    t = np.linspace(ts, 3 * ts, 200)
    x = analytic.response(F, analytic.error_model(lat, 150.0, gains, position=False)[1],
                          jnp.zeros(5), u, t)  # fmt: skip
    wc = x @ analytic.control_matrix(gains, position=False).T
    bound = tol / np.sqrt(1 - float(lp.zeta) ** 2) * np.abs(np.asarray(u[:3]))
    assert np.all(np.abs(np.asarray(wc) - np.asarray(u[:3])) <= 1.01 * bound)


# --- the paper's simplified closed forms ----------------------------------------------------


def _balanced_inputs(gyro_deg_h=0.1):
    """Gyro drifts and accelerometer errors of comparable effect in every channel, with
    signs such that they add (R eps_N and da_E / nu both positive in dV_E, both negative in
    dV_N), so that no channel's peak is a small difference."""
    eps = np.array([1.0, 0.7, 0.5]) * gyro_deg_h * units.DEG_PER_H
    da = np.array([0.05, -0.05, 0.0]) * units.MG
    return jnp.asarray(np.concatenate([eps, da]))


def test_schuler_form_4_holds_while_earth_rate_times_t_is_small_and_fails_over_the_record():
    lat = np.radians(55.75)
    u = _balanced_inputs()
    x0 = jnp.array([0.01, -0.01, 2e-5, -1e-5, 1e-4])  # initial velocity, tilt, heading errors
    t = np.linspace(0.0, 4250.0, 851)
    F, G = analytic.error_model(lat, 150.0)
    full = np.asarray(analytic.response(F, G, jnp.concatenate([x0, jnp.zeros(2)]), u, t))
    sch = np.asarray(analytic.schuler_response(lat, 150.0, t, u, x0).stack())

    def worst(t_max):
        m = t <= t_max
        return max(_rel(sch[m, i], full[m, i]) for i in range(5))

    print("eq. (4) vs full model, worst rel. error up to 300/1000/4250 s:",
          worst(300.0), worst(1000.0), worst(4250.0))  # fmt: skip
    # Eq. (4) drops the Earth-rate couplings (Coriolis 2 W sinL, Foucault W sinL, azimuth
    # W cosL), each of which transfers ~(coefficient x t) of one channel into another. With
    # inputs of comparable effect per channel that is a relative error of a few W t:
    # bound 4 W t (0.09 at 300 s).
    assert worst(300.0) < 4 * W * 300.0
    # ... and over the paper's 4250 s (W t = 0.31) it fails badly: the Foucault rotation of
    # the oscillation plane and the azimuth coupling are no longer small.
    assert worst(4250.0) > 0.3
    # The growth law of the misfit: once it is above the ~0.02 floor of the initial
    # conditions, it is one to four times W t (first order in W t, plus its square).
    for t_max in (1000.0, 2000.0, 4250.0):
        assert W * t_max < worst(t_max) < 4 * W * t_max


def test_damped_form_10_matches_the_full_model_for_the_paper_gains():
    lat = np.radians(55.75)
    gains = control.paper_gains()
    u = _balanced_inputs(10.0)
    x0 = jnp.array([0.01, -0.02, 1e-3, -2e-3, 5e-3])
    t = np.linspace(0.0, 60.0, 601)
    F, G = analytic.error_model(lat, 150.0, gains)
    full = np.asarray(analytic.response(F, G, jnp.concatenate([x0, jnp.zeros(2)]), u, t))
    cf = analytic.damped_response(gains, lat, 150.0, t, u, x0)
    wc_full = full @ np.asarray(analytic.control_matrix(gains)).T
    e = [_rel(cf.stack()[:, i], full[:, i]) for i in range(5)]
    e_wc = [_rel(cf.omega_c[:, i], wc_full[:, i]) for i in range(3)]
    print("eq. (10) vs full F(K), paper gains: states", e, "omega_c", e_wc)
    # 5e-3: the dropped couplings W / (loop rate ~0.25 1/s) ~ 3e-4 relative, times the
    # ratio of cross-channel amplitudes (the 5 mrad heading start leaks into Phi_E).
    assert max(e) < 5e-3 and max(e_wc) < 5e-3


def test_damped_form_10_handles_overdamped_loops():
    lat = np.radians(30.0)
    gains = control.gains(1.0, 0.0127, 1.0)  # zeta = 1.42
    u = _balanced_inputs(10.0)
    t = np.linspace(0.0, 200.0, 401)
    F, G = analytic.error_model(lat, 0.0, gains, position=False)
    full = np.asarray(analytic.response(F, G, jnp.zeros(5), u, t))
    cf = np.asarray(analytic.damped_response(gains, lat, 0.0, t, u).stack())
    assert float(analytic.loop_parameters(gains, lat).zeta) > 1.0
    err = max(_rel(cf[:, i], full[:, i]) for i in range(5))
    print("eq. (10), overdamped: worst rel. error", err)
    # 5e-3 as above (slowest loop rate here 0.07 1/s: W / 0.07 ~ 1e-3)
    assert err < 5e-3


def test_damped_form_10_fails_when_the_loops_are_as_slow_as_the_earth_rate():
    # K1 = 2e-4, K3 = 1e-4 1/s and omega_n ~ nu: the loop rates are ~W, so the couplings
    # (10) drops are as large as the terms it keeps.
    lat = np.radians(55.75)
    gains = control.gains(2e-4, 1e-8, 1e-4)
    u = _balanced_inputs()
    t = np.linspace(0.0, 20000.0, 401)
    F, G = analytic.error_model(lat, 0.0, gains)
    wc_full = np.asarray(analytic.response(F, G, jnp.zeros(7), u, t)) @ np.asarray(
        analytic.control_matrix(gains).T
    )
    cf = analytic.damped_response(gains, lat, 0.0, t, u)
    worst = max(_rel(cf.omega_c[:, i], wc_full[:, i]) for i in range(3))
    print("eq. (10) with loops at the Earth rate: worst omega_c rel. error", worst)
    assert worst > 0.3
    # The size law: the dropped couplings are W against the loops' decay rate
    # sigma = zeta omega_n, so the misfit is ~W / sigma. Ten times faster loops (K1, K3 x 10,
    # K2 x 100: the same zeta-like shape) must bring it to within a factor 2 of W / sigma.
    fast = control.gains(2e-3, 1e-6, 1e-3)
    t = np.linspace(0.0, 2000.0, 401)
    F, G = analytic.error_model(lat, 0.0, fast)
    wc_full = np.asarray(analytic.response(F, G, jnp.zeros(7), u, t)) @ np.asarray(
        analytic.control_matrix(fast).T
    )
    cf = analytic.damped_response(fast, lat, 0.0, t, u)
    worst_fast = max(_rel(cf.omega_c[:, i], wc_full[:, i]) for i in range(3))
    lp = analytic.loop_parameters(fast, lat)
    w_over_sigma = W / float(lp.zeta * lp.omega_n)
    print("x10 faster loops: worst", worst_fast, "W / sigma", w_over_sigma)
    assert 0.5 * w_over_sigma < worst_fast < 2 * w_over_sigma


def test_azimuth_readout_picks_up_the_earth_rate_through_a_large_tilt():
    # Eq. (13) drops W cosL Phi_E from the azimuth loop: a tilt about East turns part of the
    # North Earth rate into the computed Up axis, so omega_c_U -> eps_U - W cosL Phi_E, and
    # the tilt is set by the accelerometer error, Phi_E ~ -da_N / g (eq. (12)). With 0.1 mg
    # (1e-4 rad) the term is 8e-4 deg/h, negligible; with 5 mg it is 0.04 deg/h, and the
    # paper's form misses 8 % of a 0.5 deg/h eps_U.
    lat = np.radians(55.75)
    gains = control.paper_gains()
    eps = np.array([1.0, 0.7, 0.5]) * units.DEG_PER_H
    da = np.array([0.0, -5.0, 0.0]) * units.MG
    u = jnp.asarray(np.concatenate([eps, da]))
    F, G = analytic.error_model(lat, 0.0, gains, position=False)
    x_ss = np.linalg.solve(np.asarray(F), -np.asarray(G @ u))
    wc_u = (np.asarray(analytic.control_matrix(gains, position=False)) @ x_ss)[2]
    phi_e = x_ss[2]
    print("azimuth read-out error / eps_U:", wc_u / eps[2] - 1, "tilt Phi_E", phi_e)
    assert abs(wc_u / eps[2] - 1) > 0.05  # eq. (13)'s omega_c_U = eps_U is off by > 5 %
    # ... by the Earth-rate term; 1 % covers dV_E tanL / R (1e-5) and W sinL Phi_N
    np.testing.assert_allclose(wc_u - eps[2], -W * np.cos(lat) * phi_e, rtol=0.01)


def test_readout_equals_the_drift_only_when_k2_g_dominates_nu_squared():
    # Eq. (11) in the paper's form (dV_E -> eps_N / K2, so omega_c_N -> eps_N) needs
    # K2 g >> nu^2. With K2 = 1e-6, K2 g ~ 6 nu^2 and the horizontal read-out is biased low by
    # the factor K2 g / (nu^2 + K2 g) (solve (10) for its steady state).
    lat = np.radians(55.75)
    gains = control.gains(0.005, 1e-6, 1.0)
    u = _balanced_inputs()
    F, G = analytic.error_model(lat, 0.0, gains, position=False)
    x_ss = np.linalg.solve(np.asarray(F), -np.asarray(G @ u))
    wc = np.asarray(analytic.control_matrix(gains, position=False)) @ x_ss
    r_m, r_n = (float(r) for r in earth.radii(lat))
    g = float(earth.gravity(lat, 0.0))
    k2g = 1e-6 * g
    expected = np.array([k2g / (g / r_m + k2g), k2g / (g / r_n + k2g)])
    ratio = wc[:2] / np.asarray(u[:2])
    print("omega_c / eps (E, N) with K2 = 1e-6:", ratio, "expected", expected)
    assert np.all(ratio < 0.9)  # the paper's omega_c = eps is off by > 10 %
    # 5 %: eq. (10) itself now drops Earth-rate couplings against loop rates of only
    # zeta omega_n = 2.5e-3 1/s (W / 2.5e-3 = 3 %, with opposite signs in E and N: the
    # Coriolis/Foucault rotation between the channels)
    np.testing.assert_allclose(ratio, expected, rtol=0.05)
    np.testing.assert_allclose(
        analytic.steady_state(gains, lat, 0.0, u).omega_c[:2] / u[:2], expected, rtol=1e-9
    )


def test_projection_to_body_axes_small_angle_form_8_is_first_order():
    eps = np.array([3.0, -2.0, 1.5]) * units.DEG_PER_H
    for ang_deg, expect_ok in ((1.0, True), (10.0, False)):
        a = np.radians(ang_deg) * np.array([0.8, -0.6, 1.0])  # roll, pitch, heading
        full = analytic.nav_to_body(eps, *a)
        small = analytic.nav_to_body(eps, *a, small_angle=True)
        # eq. (6) is the exact inverse of eq. (5): C_nb b = eps
        c_nb = rotations.dcm_from_euler(*a)
        np.testing.assert_allclose(c_nb @ full, eps, rtol=0, atol=1e-15 * np.abs(eps).max())
        err = np.max(np.abs(small - full)) / np.max(np.abs(eps))
        # the neglected terms are second order: |err| <= |angles|^2 (|a| = 1.6 * angle)
        amax = np.linalg.norm(a)
        print(f"{ang_deg} deg: small-angle projection error {err:.2e}, angle^2 {amax**2:.2e}")
        assert err <= amax**2
        assert (err < 1e-3) == expect_ok  # 1 deg: 0.1 %-level; 10 deg: several %


# --- noise: the read-out of eq. (14) -----------------------------------------------------------


ARW = 0.01 * units.DEG_PER_SQRT_H  # the paper's sensor (SUMMARY.md)
VRW = 0.005 * units.M_S_PER_SQRT_H


def test_readout_variance_matches_a_monte_carlo_of_the_nonlinear_sins():
    b = simulate.bench(55.75, 37.6, 150.0)
    gains = control.paper_gains()
    settle_s, control_s = 20.0, 60.0
    errs = imu.errors(arw_deg_sqrt_h=0.01, vrw_m_s_sqrt_h=0.005)
    fb = control.ControlRates(gains, b.c_nb)
    k0, k1 = int(np.ceil(settle_s / DT)), int(round(control_s / DT))

    @jax.jit
    @jax.vmap
    def one(key):
        _, th, dv = simulate.bench_record(b, control_s, 1.0 / DT, errs, key)
        out = sins.run(b.true_state(), th, dv, DT, vertical="hold", feedback=fb)
        return jnp.mean(out.omega_c_n[k0:k1], axis=0), out.omega_c_n[-1]

    n_seeds, chunk = 1500, 250
    keys = jax.random.split(jax.random.key(20261212), n_seeds)
    res = [one(keys[i : i + chunk]) for i in range(0, n_seeds, chunk)]
    mean_wc = np.concatenate([np.asarray(r[0]) for r in res])
    last_wc = np.concatenate([np.asarray(r[1]) for r in res])
    P = np.asarray(
        analytic.readout_covariance(
            gains, b.lat, ARW, VRW, settle_s=settle_s, control_s=control_s, dt=DT, alt=b.alt
        )
    )
    # no biases and a start from the true state: the mean is zero, so the second moment is
    # the variance (n_seeds degrees of freedom)
    ratio = np.mean(mean_wc**2, axis=0) / np.diag(P)
    print("read-out sigma [deg/h]:", np.sqrt(np.diag(P)) / units.DEG_PER_H, "MC/analytic", ratio)
    # 10 % (the issue's); the Monte Carlo variance itself scatters by sqrt(2/1500) = 3.7 %, so
    # this is a 2.7-sigma band per axis.
    np.testing.assert_allclose(ratio, 1.0, rtol=0.10)
    # The instantaneous rate at 60 s is stationary (15 time constants): its variance is
    # H P H^T of the continuous Lyapunov solution (dt -> 0 of the same noise).
    P_ss = analytic.stationary_covariance(gains, b.lat, ARW, VRW, alt=b.alt)
    H = analytic.control_matrix(gains, position=False)
    ratio_inst = np.mean(last_wc**2, axis=0) / np.diag(np.asarray(H @ P_ss @ H.T))
    print("instantaneous omega_c variance, MC / Lyapunov:", ratio_inst)
    np.testing.assert_allclose(ratio_inst, 1.0, rtol=0.10)


def test_long_window_readout_tends_to_the_averaging_limit_arw_over_sqrt_t():
    # SUMMARY.md: averaging white gyro noise N over T gives sigma = N / sqrt(T). The loop
    # passes gyro noise at zero frequency with gain K2 g / omega_n^2 = 1 - 1.2e-5 and blocks
    # accelerometer noise (a constant da only tilts the platform), so the long-window limit
    # is N^2 / T per axis. 1e-3 covers the DC gain and the Earth-rate couplings (~1e-4).
    lat = np.radians(55.75)
    gains = control.paper_gains()
    T = 40.0
    Pa = np.asarray(analytic.readout_covariance_asymptotic(gains, lat, ARW, VRW, T))
    np.testing.assert_allclose(np.diag(Pa), ARW**2 / T, rtol=1e-3)
    # Finite windows add attitude boundary terms (Phi(t2) - Phi(t1)) / T to the read-out
    # (integrate Phi_dot = ... - n + omega_c over the window). Gyro noise alone: a correction
    # of relative order 1 / (K T) in the variance, so it must shrink ~10x from T = 40 to 400 s;
    # accelerometer noise alone: only the boundary term, sigma ~ 1 / T (sigma * T constant).
    # dt = 0.05 s to keep the scan short: the sampled model is dt-independent (zero-order hold).
    d, s_vrw = [], []
    for T in (40.0, 400.0):
        cov = lambda a, v: np.diag(
            np.asarray(
                analytic.readout_covariance(
                    gains, lat, a, v, settle_s=20.0, control_s=20.0 + T, dt=0.05
                )
            )
        )
        d.append(np.max(np.abs(np.sqrt(cov(ARW, 0.0)) / (ARW / np.sqrt(T)) - 1.0)))
        s_vrw.append(np.sqrt(cov(0.0, VRW))[:2] * T)
    print("gyro-noise sigma vs N/sqrt(T) - 1 at T = 40, 400 s:", d, "VRW sigma*T:", s_vrw)
    assert d[0] < 0.05  # 2.5 % for the paper's gains
    assert d[1] < d[0] / 5  # ~1/T
    np.testing.assert_allclose(s_vrw[1], s_vrw[0], rtol=0.1)


def _drift_jacobian(g, lat, alt, dt, settle, t_ctrl):
    """The window mean's Jacobian in a drift sequence (3 out, n, 3 navigation axes): a
    step-by-step scan of the sampled loop with the drift held over each interval (another
    construction than `readout_covariance`'s doubling)."""
    A, B = analytic.discrete_input_model(lat, alt, g, dt, position=False)
    H = analytic.control_matrix(g, position=False)
    n, k0 = int(round(t_ctrl / dt)), int(control.window_start(settle, dt))

    def window_mean(drift):
        def step(x, d):
            return A @ x + B[:, :3] @ d, H @ x

        return jnp.mean(jax.lax.scan(step, jnp.zeros(A.shape[0]), drift)[1][k0:], axis=0)

    return np.asarray(jax.jacobian(window_mean)(jnp.zeros((n, 3))))


def test_readout_covariance_of_a_wander_is_the_sum_over_its_correlations():
    # A Gauss-Markov drift b_k per navigation axis (std sigma, a = e^{-dt/tau}) through the
    # sampled loop: the window mean is linear in the drift sequence, r = sum_k h_k b_k, so
    # its covariance is sum_jk h_j sigma^2 a^|j-k| h_k^T. h is built here another way than
    # the model's doubling: the Jacobian of a step-by-step scan of the same loop. Both are
    # exact; the tolerance is rounding (1e-10 relative over a 300 x 300 kernel).
    lat, alt, dt, settle, t_ctrl, tau = np.radians(55.75), 150.0, 0.1, 10.0, 40.0, 30.0
    g = control.paper_gains()
    sigma = np.array([0.1, 0.2, 0.3]) * units.DEG_PER_H  # E, N, U: a different figure each
    P = analytic.readout_covariance(
        g, lat, 0.0, 0.0, settle_s=settle, control_s=t_ctrl, dt=dt, alt=alt, position=False,
        wander_sigma=jnp.asarray(sigma), wander_tau_s=tau,
    )  # fmt: skip
    h = _drift_jacobian(g, lat, alt, dt, settle, t_ctrl)  # (3 out, n, 3 axes)
    k = np.arange(h.shape[1])
    kernel = np.exp(-dt / tau) ** np.abs(k[:, None] - k[None, :])
    ref = np.einsum("ijq,jk,lkq,q->il", h, kernel, h, sigma**2)
    np.testing.assert_allclose(np.asarray(P), ref, rtol=1e-10, atol=1e-10 * np.max(ref))
    # and the physics: the loops (time constants ~1-2 s) follow a 30 s wander, so the read-out
    # is nearly the 30 s window's mean of b itself, `statespace.gm_mean_variance` (the loops'
    # lag shortens the effective window by ~1 s of 30: a few per cent)
    mean_var = [statespace.gm_mean_variance(s, tau, t_ctrl - settle) for s in sigma]
    np.testing.assert_allclose(np.diag(np.asarray(P)), mean_var, rtol=0.05)


def test_readout_covariance_gradient_in_log_gains_matches_finite_differences():
    lat = np.radians(55.75)

    def sigma_sum(log_k):
        k = jnp.exp(log_k)
        g = control.Gains(k[0], k[1], k[2])
        P = analytic.readout_covariance(g, lat, ARW, VRW, settle_s=5.0, control_s=15.0, dt=0.05)
        return jnp.sum(jnp.sqrt(jnp.diag(P))) / units.DEG_PER_H

    x0 = jnp.log(jnp.array([0.5, 0.0127, 1.0]))
    g_rev = jax.grad(sigma_sum)(x0)
    g_fd = central_difference(sigma_sum, np.asarray(x0), 1e-5)
    # rtol 1e-5: the function is smooth; eps 1e-5 in log K gives truncation ~1e-10 and
    # rounding ~1e-16 / 1e-5 relative
    np.testing.assert_allclose(g_rev, g_fd, rtol=1e-5)
    # and the settling time too (tuning trades the two)
    ts = lambda lk: analytic.loop_parameters(
        control.Gains(*jnp.exp(lk)), lat, 0.0
    ).settling_s  # fmt: skip
    # (for the paper's gains the slowest loop is K1/2, so d t_s / d log K2,3 = 0; the finite
    # difference of a 15.6 s quantity has rounding ~1e-16 * 15.6 / 1e-5 ~ 2e-10: atol 1e-8)
    np.testing.assert_allclose(
        jax.grad(ts)(x0), central_difference(ts, np.asarray(x0), 1e-5), rtol=1e-5, atol=1e-8
    )


def test_response_vmaps_over_latitude_and_gains_like_a_loop():
    lats = jnp.radians(jnp.array([0.0, 30.0, 55.75, 70.0]))
    u = _balanced_inputs()
    t = jnp.linspace(0.0, 1000.0, 11)

    def f(lat, k2):
        F, G = analytic.error_model(lat, 0.0, control.gains(0.5, k2, 1.0))
        return analytic.response(F, G, jnp.zeros(7), u, t)

    k2s = jnp.array([0.01, 0.02, 0.03, 0.04])
    batched = jax.vmap(f)(lats, k2s)
    for i in range(4):
        np.testing.assert_allclose(batched[i], f(lats[i], k2s[i]), rtol=1e-12, atol=1e-20)
    assert batched.dtype == jnp.float64


# --- the read-out biases of eqs. (11) and (13), reproduced by the nonlinear SINS ------------


def _controlled_steady_readout(gains, errs, duration_s, window_s, lat_deg=55.75):
    """Nonlinear SINS with ControlRates on a level, North-pointing bench (body = ENU axes),
    clean except for `errs`: mean omega_c_n and mean tilt Phi over the last `window_s`,
    summed in the carry (sins.Accumulate), no per-step output kept."""
    b = simulate.bench(lat_deg, 37.6, 0.0)
    _, th, dv = simulate.bench_record(b, duration_s, 1.0 / DT, errs)
    n, k0 = th.shape[0], th.shape[0] - int(round(window_s / DT))

    class Window(sins.Accumulate):
        def __call__(self, k, state, omega_c_n):
            phi = rotations.small_angle_error(rotations.dcm_from_quat(state.q_nb), b.c_nb)
            return jnp.where(k >= k0, jnp.concatenate([omega_c_n, phi]), 0.0)

    fb = control.ControlRates(gains, b.c_nb)
    out = sins.run(b.true_state(), th, dv, DT, vertical="hold", feedback=fb,
                   output_every=1000, accumulate=Window())  # fmt: skip
    mean = np.asarray(out.sums) / (n - k0)
    return b, mean[:3], mean[3:]


def test_nonlinear_sins_reproduces_the_k2_g_over_nu2_plus_k2_g_readout_factor():
    # K2 = 1e-6: K2 g ~ 6 nu^2, so eq. (11)'s omega_c = eps is biased low by the factor
    # K2 g / (nu^2 + K2 g) ~ 0.86. Loop decay rate zeta omega_n = K1 / 2 = 2.5e-3 1/s: after
    # 3000 s the transient is e^-7.5 ~ 6e-4 of the bias; averaged over the last 1000 s.
    gains = control.gains(0.005, 1e-6, 1.0)
    eps = np.array([1.0, 0.7, 0.5]) * units.DEG_PER_H
    errs = imu.errors(gyro_bias_deg_h=np.array([1.0, 0.7, 0.5]))
    b, wc, _ = _controlled_steady_readout(gains, errs, 4000.0, 1000.0)
    lat = float(b.lat)
    r_m, r_n = (float(r) for r in earth.radii(lat))
    g = float(earth.gravity(lat, 0.0))
    k2g = 1e-6 * g
    # East read-out from the East drift: the North channel, R_M (and vice versa)
    expected = np.array([k2g / (g / r_m + k2g), k2g / (g / r_n + k2g)])
    ratio = wc[:2] / eps[:2]
    print("nonlinear SINS omega_c / eps (E, N), K2 = 1e-6:", ratio, "expected", expected)
    assert np.all(ratio < 0.9)  # eq. (11)'s omega_c = eps is off by > 10 %
    # The full linear model (with the latitude error: the steady dV ~ eps / K2 ~ 3 m/s
    # walks the position ~10 km in the record, and W sinL dLat drifts the read-out by ~4 %)
    # over the same window is what the nonlinear SINS does (1 %: second-order terms of
    # 1 deg/h errors) ...
    F, G = analytic.error_model(lat, 0.0, gains)
    u = jnp.asarray(np.concatenate([eps, np.zeros(3)]))
    t = np.linspace(3000.0, 4000.0, 201)
    x = np.asarray(analytic.response(F, G, jnp.zeros(7), u, t))
    wc_lin = (x @ np.asarray(analytic.control_matrix(gains)).T).mean(axis=0)
    print("linear model over the window / eps:", wc_lin[:2] / eps[:2])
    np.testing.assert_allclose(wc[:2], wc_lin[:2], rtol=0.01)
    # ... and the closed-form factor holds to what eq. (10) drops: Earth-rate couplings
    # against a loop decay rate of 2.5e-3 1/s (W / 2.5e-3 = 3 % each, times the ratio of
    # the other channel's drift, up to 1 / 0.7) and the latitude drift above (4 %): 10 %.
    np.testing.assert_allclose(ratio, expected, rtol=0.10)


def test_nonlinear_sins_reproduces_the_earth_rate_bias_of_the_azimuth_readout():
    # A 5 mg North accelerometer bias tilts the loop's steady state about East by
    # Phi_E ~ -da_N / g ~ 5e-3 rad; the computed Up axis then sees W cosL Phi_E of the North
    # Earth rate, so omega_c_U -> eps_U - W cosL Phi_E: 0.04 deg/h, 8 % of eps_U = 0.5 deg/h
    # (eq. (13) says omega_c_U = eps_U). Paper gains, 20 s settling; mean over 100-300 s.
    gains = control.paper_gains()
    errs = imu.errors(gyro_bias_deg_h=[1.0, 0.7, 0.5], accel_bias_mg=[0.0, -5.0, 0.0])
    b, wc, phi = _controlled_steady_readout(gains, errs, 300.0, 200.0)
    eps_u = 0.5 * units.DEG_PER_H
    lat = float(b.lat)
    print("nonlinear azimuth read-out error / eps_U:", wc[2] / eps_u - 1, "Phi_E", phi[0])
    g = float(earth.gravity(lat, 0.0))
    # the tilt eq. (12) sets: -da_N / g, plus K1 dV_N / g = -K1 eps_E / (K2 g) (0.4 %)
    assert phi[0] == pytest.approx(5.0 * units.MG / g, rel=0.02)
    assert abs(wc[2] / eps_u - 1) > 0.05  # eq. (13)'s omega_c_U = eps_U is off by > 5 %
    # by the Earth-rate term. What the linear model leaves out is second order: the 5 mrad
    # tilt also turns the North drift into the computed Up axis, Phi_E eps_N = 1.7e-8 rad/s
    # (0.7 % of eps_U, 9 % of the term); dV tanL / R and W sinL Phi_N are < 1e-9. Bound
    # the rest by 1.5 x that product.
    eps_n = 0.7 * units.DEG_PER_H
    np.testing.assert_allclose(
        wc[2] - eps_u, -W * np.cos(lat) * phi[0], rtol=0, atol=1.5 * abs(phi[0]) * eps_n
    )


def test_binary_powering_equals_step_by_step_propagation_for_every_settle_sample():
    # readout_covariance and window_mean_response jump over the two time-invariant
    # segments (k < k0, k0 <= k < k1) by binary powering. The reference here steps the
    # augmented state z = (x, sum of H x) sample by sample, as sins.run steps the SINS, and
    # averages discrete_response's rows. Exact algebra on both sides: they agree to float64
    # rounding (products of ~k1 well-conditioned 8x8 matrices: 1e-9 relative is loose by
    # 1e3). Settle samples 0, 1, odd and even k0, and the last one (k1 - 1) exercise every
    # bit of the powering; an off-by-one in the window or a swapped composition fails by
    # >1e-3 (one sample of 75 moves the mean by ~1 %).
    lat, alt, dt, k1 = np.radians(55.75), 150.0, 0.2, 75
    gains = control.gains(0.3, 0.01, 0.7)
    A, G = analytic.discrete_model(lat, alt, gains, dt, position=False)
    H = np.asarray(analytic.control_matrix(gains, position=False))
    A, G = np.asarray(A), np.asarray(G)
    q = np.concatenate([np.full(3, ARW**2), np.full(3, VRW**2)]) * dt
    for k0 in (0, 1, 6, 37, 74):
        P = np.zeros((8, 8))
        for k in range(k1):
            Ak = np.zeros((8, 8))
            Ak[:5, :5], Ak[5:, 5:] = A, np.eye(3)
            if k >= k0:
                Ak[5:, :5] = H
            P = Ak @ P @ Ak.T
            P[:5, :5] += G @ np.diag(q) @ G.T
        ref = P[5:, 5:] / (k1 - k0) ** 2
        got = analytic.readout_covariance(
            gains, lat, ARW, VRW, settle_s=k0 * dt, control_s=k1 * dt, dt=dt, alt=alt,
            position=False,
        )  # fmt: skip
        np.testing.assert_allclose(np.asarray(got), ref, rtol=1e-9, atol=1e-12 * np.max(ref))
        x0 = jnp.array([0.01, -0.02, 1e-4, -2e-4, 3e-4])
        u = jnp.array([1e-6, -2e-6, 3e-6, 1e-4, -1e-4, 0.0])
        xs = analytic.discrete_response(lat, alt, gains, dt, x0, u, n_steps=k1 - 1, position=False)
        ref_mean = np.mean(np.asarray(xs)[k0:k1] @ H.T, axis=0)
        got_mean = analytic.window_mean_response(
            lat, alt, gains, dt, x0[None], u[None], k0=k0, n_ctrl=k1
        )
        np.testing.assert_allclose(np.asarray(got_mean)[0], ref_mean, rtol=1e-9)


def test_expm_equals_the_library_exponential_and_its_gradient():
    # analytic.expm (scaled and squared Taylor, compiled small) against
    # jax.scipy.linalg.expm (Pade): the Van Loan matrix of the paper's loop at 1 ms to 1 s
    # steps, and random 16 x 16 matrices of 1-norm ~0.01-200. float64 rounding grows with
    # the squarings (~s ulps): 1e-12 relative covers s <= 10.
    import jax.scipy.linalg as jsl

    from binscal_jax.nav import control

    g = control.paper_gains()
    F0, G = analytic.error_model(0.97, 150.0, None, position=False)
    FK, _ = analytic.error_model(0.97, 150.0, g, position=False)
    n = F0.shape[0]
    M = jnp.zeros((2 * n + 6, 2 * n + 6))
    M = M.at[:n, :n].set(F0).at[:n, n : 2 * n].set(FK - F0).at[:n, 2 * n :].set(G)
    rng = np.random.default_rng(0)
    cases = [M * dt for dt in (1e-3, 1e-2, 0.1, 1.0)]
    cases += [rng.normal(size=(16, 16)) * sc for sc in (0.003, 0.1, 1.0, 10.0, 50.0)]
    for a in cases:
        ref = np.asarray(jsl.expm(a))
        np.testing.assert_allclose(
            np.asarray(analytic.expm(a)), ref, atol=1e-12 * np.abs(ref).max()
        )
    f = lambda fn: jax.grad(lambda x: jnp.sum(fn(x * M * 0.01) ** 2))(1.0)
    assert float(f(analytic.expm)) == pytest.approx(float(f(jsl.expm)), rel=1e-12)


def test_the_numpy_window_mean_of_a_batch_of_gain_sets_equals_the_compiled_one_per_set():
    # Host code (calibrate's transient correction, the sweep's one per gain set) computes
    # the window mean in NumPy, a batch of gain sets at once, with no compilation; the
    # tuner traces the same function in JAX. Both run the same algebra (Van Loan exponential,
    # binary powering) with other summation orders: rounding of ~60 products of
    # well-conditioned 14 x 14 matrices, ~1e-14 relative, so 1e-11 is loose by 1e3, while a
    # batch axis mixed up with a matrix axis, or a wrong bit of k0, is an O(1) error.
    rng = np.random.default_rng(5)
    m = 7
    k1, k2, k3 = rng.uniform(0.05, 2, m), rng.uniform(0.002, 0.1, m), rng.uniform(0.2, 3, m)
    k0 = np.array([0, 1, 2, 37, 1000, 4095, 5999])
    x0, u = rng.normal(size=(2, 5)) * 1e-3, rng.normal(size=(2, 6)) * 1e-5
    lat, alt, dt, n = np.radians(-33.9), 20.0, 0.005, 6000
    got = analytic.window_mean_response(
        lat, alt, control.Gains(k1, k2, k3), dt, x0, u, k0=k0, n_ctrl=n
    )
    assert isinstance(got, np.ndarray) and got.shape == (m, 2, 3)
    one = jax.jit(
        lambda g, k: analytic.window_mean_response(
            lat, alt, g, dt, jnp.asarray(x0), jnp.asarray(u), k0=k, n_ctrl=n
        )
    )
    for i in range(m):
        ref = np.asarray(one(control.gains(k1[i], k2[i], k3[i]), jnp.asarray(k0[i])))
        np.testing.assert_allclose(got[i], ref, rtol=0, atol=1e-11 * np.abs(ref).max())
    # and the covariance form of the powering (Q given), per matrix of a batch
    A = rng.normal(size=(3, 6, 6)) / 3
    Q = np.eye(6)
    F, S = analytic.binary_power(A, np.array([5, 64, 999]), 26, Q)
    for i, k in enumerate((5, 64, 999)):
        Fr, Sr = jax.jit(lambda a, kk: analytic.binary_power(a, kk, 26, jnp.asarray(Q)))(
            jnp.asarray(A[i]), jnp.asarray(k)
        )
        np.testing.assert_allclose(F[i], Fr, rtol=0, atol=1e-11 * np.abs(Fr).max())
        np.testing.assert_allclose(S[i], Sr, rtol=0, atol=1e-11 * np.abs(Sr).max())

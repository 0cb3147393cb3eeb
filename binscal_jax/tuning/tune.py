"""Auto-tuning of the control gains K1-K3 and the settle time for a time budget.

The objective is the expected squared read-out error per axis of `calibrate.calibrate_control`
for a control window of T seconds after leveling, split into three parts (`Split`):

- transient: the read-out of a loop that starts at rest and converges to omega_c = eps. It
  is linear in the drift, r = M eps, with M the window mean of (omega_c_k - eps) for unit
  drifts, stepped by `analytic.window_mean_response` exactly as `sins.run` steps the loop; for
  drifts of RMS B per axis its covariance is B^2 M M^T. (Leveling absorbs the
  accelerometer errors: the loop starts in their equilibrium, so they add nothing.) The
  shipped window read-out is corrected by (I + M)^-1 (`calibrate.corrected_window`): the
  transient is then gone, and the two parts below pass through the same matrix. The
  paper's plain average (`correct=False`) keeps B^2 M M^T: what `pareto_front` trades.
- noise: `analytic.readout_covariance` (white gyro and accelerometer noise through the
  sampled loop, exact), with an optional first-order Gauss-Markov bias instability (sigma
  per navigation axis, tau_c): its spread against the constant bias, the loop's filtering
  included (a state of the same sampled loop, exact), as `calibrate_control` states it.
- disturbance: a tilt of the base between the leveling and the control window of RMS A per
  horizontal axis (what drives the transient on the RLG log at 15 s): an
  initial attitude error Phi_E, Phi_N ~ A, through the same M-type response.

The rest of this module's notes (derivation, choices): docs/modules.md, section
`binscal_jax.tuning.tune`.
"""

from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .. import units
from .._types import f64
from ..calib import calibrate
from ..model import analytic, statespace
from ..nav import control, earth
from ..noise import base
from ..sim import simulate

D = units.DEG_PER_H
# K_max dt = 0.2: the sampled loop keeps >= 10 samples per time constant.
_KMAX_DT = 0.2


class Setup(NamedTuple):
    """The experiment to tune for (SI).

    control_s: control window T [s]; dt: sampling interval [s]; lat [rad]; alt [m];
    arw [rad/sqrt(s)]: one figure, or a tuple of three per axis (x, y: the horizontal loops
    of the level, North-facing bench; z: azimuth), as `noise_from_log` gives them;
    vrw [m/s/sqrt(s)]: one figure or three per accelerometer (x, y, z);
    bias [rad/s] (RMS per axis of the drift);
    bias_instability [rad/s] and corr_time_s [s]: Gauss-Markov wander (0 = none), one
    figure for every axis or three (E, N, U: the bench's x, y, z), as `calibrate_control`
    takes the prior;
    base_tilt [rad] (RMS per horizontal axis); vel_jitter [m/s]: the base's vibration
    velocity, white from sample to sample, one figure or two (along x, y)
    (`noise_from_log`);
    align_s: leveling before the window [s] (Monte Carlo only).
    """

    control_s: float
    dt: float = 0.01
    lat: float = float(np.radians(55.75))
    alt: float = 150.0
    arw: float | tuple[float, float, float] = 0.01 * units.DEG_PER_SQRT_H
    vrw: float | tuple[float, float, float] = 0.005 / 60.0
    bias: float = 10.0 * D
    bias_instability: float | tuple[float, float, float] = 0.0
    corr_time_s: float = 0.0
    base_tilt: float = 0.0
    vel_jitter: float | tuple[float, float] = 0.0
    align_s: float = 60.0


class Split(NamedTuple):
    """Expected squared read-out error per axis [(rad/s)^2], by cause."""

    transient: jax.Array
    noise: jax.Array
    disturbance: jax.Array

    @property
    def total(self):
        return self.transient + self.noise + self.disturbance


def k_max(setup: Setup, lat=None):
    """Upper bounds of (K1, K2, K3) that keep the sampled loop stable (see module)."""

    lat = setup.lat if lat is None else lat
    g = float(earth.gravity(lat, setup.alt))
    w = _KMAX_DT / setup.dt
    return np.array([w, w * w / g, w])


def gains_from_y(y, kmax):
    """K = K_max sigmoid(y): positive, bounded, ~ K_max e^y for small K (y (3,) or (3, n)
    with kmax (3, 1))."""
    k = jnp.asarray(kmax) * jax.nn.sigmoid(y)
    return control.Gains(k[0], k[1], k[2])


def y_from_gains(g: control.Gains, kmax):
    k = jnp.stack([g.k1, g.k2, g.k3])
    k = k / jnp.asarray(kmax).reshape((3,) + (1,) * (k.ndim - 1))
    return jnp.log(k) - jnp.log1p(-k)


class _Model(NamedTuple):
    """What the window objective needs of a `Setup`, as arrays: traced, so that one
    compilation of the tuner serves every budget, site and sensor (SI; n_ctrl = T/dt samples)."""

    lat: jax.Array
    alt: jax.Array
    arw2: jax.Array
    weights: jax.Array
    vrw: jax.Array
    bias: jax.Array
    tilt: jax.Array
    dt: jax.Array
    n_ctrl: jax.Array
    vel_jitter: jax.Array
    align_s: jax.Array
    wander_sigma: jax.Array
    wander_tau_s: jax.Array


def axis_weights(limit_var):
    """Weight of each axis in the tuner's cost: 1 / its averaging limit squared
    (`limit_var_axes`), normalised to mean 1 (all 1 for one ARW figure). Each axis then
    counts relative to what it could reach: the settle time is shared, and without this the
    yaw wander of a parked vehicle (z: 20-60x the horizontal ARW) would choose it for the
    horizontal loops too."""
    w = 1.0 / jnp.asarray(limit_var)
    return w / jnp.mean(w)


def weighted_total(split: Split, setup: Setup) -> float:
    """The tuner's cost of a `Split` (deg/h)^2: the axes weighted by `axis_weights`."""
    return float(jnp.sum(axis_weights(limit_var_axes(setup)) * split.total)) / D**2


def _per_axis(figure, n: int) -> np.ndarray:
    return np.broadcast_to(np.asarray(figure, dtype=float), (n,))


def arw_axes(setup: Setup) -> np.ndarray:
    """The ARW per axis [rad/sqrt(s)] (3,), from one figure or three."""
    return _per_axis(setup.arw, 3)


def vrw_axes(setup: Setup) -> np.ndarray:
    """The VRW per accelerometer [m/s/sqrt(s)] (3,), from one figure or three."""
    return _per_axis(setup.vrw, 3)


def jitter_axes(setup: Setup) -> np.ndarray:
    """The vibration velocity along x, y [m/s] (2,), from one figure or two."""
    return _per_axis(setup.vel_jitter, 2)


def wander_axes(setup: Setup) -> np.ndarray:
    """The bias instability's std per navigation axis E, N, U [rad/s] (3,), from one
    figure or three (zeros without a correlation time: no wander)."""
    if setup.corr_time_s <= 0.0:
        return np.zeros(3)
    return _per_axis(setup.bias_instability, 3)


def _wander_tau_s(setup: Setup) -> float:
    """The wander's correlation time [s]; 1 s stands in where none is stated (its sigma is
    then 0, `wander_axes`), so that the Gauss-Markov factor e^{-dt/tau} stays finite."""
    return setup.corr_time_s if setup.corr_time_s > 0.0 else 1.0


def limit_var_axes(setup: Setup) -> np.ndarray:
    """Per axis [(rad/s)^2] (3,): the averaging limit squared over the control window, the
    white ARW^2 / T and the wander's T-mean variance (`statespace.gm_mean_variance`)."""
    t = setup.control_s
    wander = [statespace.gm_mean_variance(s, setup.corr_time_s, t) for s in wander_axes(setup)]
    return arw_axes(setup) ** 2 / t + np.asarray(wander)


def _model(setup: Setup) -> _Model:
    return _Model(
        f64(setup.lat),
        f64(setup.alt),
        f64(arw_axes(setup) ** 2),
        f64(axis_weights(limit_var_axes(setup))),
        f64(vrw_axes(setup)),
        f64(setup.bias),
        f64(setup.base_tilt),
        f64(setup.dt),
        jnp.asarray(int(round(setup.control_s / setup.dt)), dtype=jnp.int32),
        f64(jitter_axes(setup)),
        f64(setup.align_s),
        f64(wander_axes(setup)),
        f64(_wander_tau_s(setup)),
    )


def _window_split(gains, settle_s, m: _Model, correct: bool = True) -> Split:
    """`Split` of the window read-out (navigation = body axes: a level bench facing North):
    corrected for the transient as `calibrate_control` ships it, or (correct False) the
    paper's plain average."""
    window = dict(settle_s=settle_s, dt=m.dt, c=jnp.eye(3), n_ctrl=m.n_ctrl)
    cov = analytic.readout_covariance_arrays(
        m.lat, m.alt, gains, jnp.sqrt(m.arw2), m.vrw, **window, vel_jitter=m.vel_jitter,
        position=False, wander_sigma=m.wander_sigma, wander_tau_s=m.wander_tau_s,
    )  # fmt: skip
    k0 = control.window_start(settle_s, m.dt)
    # cases: unit drifts from rest (3), then the starts a real base leaves (6: tilts E, N
    # and vibration velocities, `analytic.start_cases`)
    x0 = jnp.concatenate([jnp.zeros((3, 5)), analytic.start_cases(m.lat, m.alt, m.align_s)])
    u = jnp.zeros((9, 6)).at[:3, :3].set(jnp.eye(3))
    r = analytic.window_mean_response(m.lat, m.alt, gains, m.dt, x0, u, k0=k0, n_ctrl=m.n_ctrl)
    M = (r[:3] - jnp.eye(3)).T  # (3 out, 3 drifts)
    Mt = r[3:5].T  # (3 out, 2 tilts)
    Mv = r[5:].T  # (3 out, 4 vibration sources)
    transient = m.bias**2 * jnp.sum(M**2, axis=1)
    if correct:  # the read-out times (I + M)^-1: no transient, the rest through it
        t = jnp.linalg.inv(jnp.eye(3) + M)
        cov, Mt, Mv, transient = t @ cov @ t.T, t @ Mt, t @ Mv, jnp.zeros(3)
    # the vibration sources are w_c E, N and w_0 E, N (`analytic.start_cases`)
    jit2 = jnp.tile(m.vel_jitter**2, 2)[None, :]
    disturbance = m.tilt**2 * jnp.sum(Mt**2, axis=1) + jnp.sum(Mv**2 * jit2, axis=1)
    return Split(transient, jnp.diag(cov), disturbance)


_window_split_jit = eqx.filter_jit(_window_split)


def window_split(gains, settle_s, setup: Setup, correct: bool = True) -> Split:
    """Expected squared error of the window read-out per axis, by cause (module docstring):
    corrected for the transient as `calibrate_control` ships it, or (correct False) the
    paper's plain average. Differentiable in the gains (log K); the mean is over the
    samples k >= `control.window_start(settle_s, dt)`. One compilation for every setup
    (`_Model`)."""
    settle = jnp.asarray(settle_s, dtype=jnp.float64)
    return _window_split_jit(gains, settle, _model(setup), correct)


def optimal_split(setup: Setup, model: statespace.Params | None = None, c_nb=None) -> Split:
    """Expected squared error of the optimal read-out per axis: the posterior covariance of
    the drifts under the state-space model of the whole record, leveling + control
    (`statespace.run_filter`; it does not depend on the data, so it runs on zeros, nor on
    the gains), measured at every sample as the read-out measures it, with the setup's
    bias wander.

    model None: at the setup's white densities, the base's tilt, yaw and vibration and the
    measurement noise at the model's floors (a quiet, unquantized bench). model: a log's
    fitted parameters (`calibrate.record_model`, the fit `calibrate_control` makes for its
    optimal read-out) with c_nb its bench attitude (None: level, facing North): the same
    model's posterior for a record of the setup's length, the log's base motion and
    quantization included."""
    n = int(round((setup.align_s + setup.control_s) / setup.dt))
    if model is None:
        model = statespace.floors()._replace(
            n_g=jnp.asarray(arw_axes(setup)), n_a=f64(np.sqrt(np.mean(vrw_axes(setup) ** 2)))
        )
    c = np.eye(3) if c_nb is None else np.asarray(c_nb)
    sigma = tuple(float(x) for x in wander_axes(setup))
    wander = statespace.Wander(sigma, float(setup.corr_time_s))
    out = statespace.filter_at(
        jnp.zeros((n, 5)), model, setup.lat, setup.alt, control.paper_gains(), setup.dt,
        jnp.asarray(c), wander=wander,
    )  # fmt: skip
    z = jnp.zeros(3)
    return Split(z, jnp.asarray(np.diag(c.T @ np.asarray(out.cov_n) @ c)), z)


def split(gains, settle_s, setup: Setup, readout: str = "window", model=None, c_nb=None) -> Split:
    """`window_split` or `optimal_split`: the optimal read-out's on a quiet bench, or under
    a log's fitted model (`model`, `c_nb`: `calibrate.record_model`) on any base. Raises
    ValueError for the optimal read-out on a tilting base without a fitted model
    (`check_optimal_setup`)."""
    if readout == "optimal":
        check_optimal_setup(setup, model)
        return optimal_split(setup, model, c_nb)
    return window_split(gains, settle_s, setup)


def check_optimal_setup(setup: Setup, model=None) -> None:
    """The optimal read-out's prediction is the state-space model's posterior, in which a
    base tilt is a fitted process of the log (`calibrate.record_model`), not the window's
    start term `Setup.base_tilt`: without a model only a quiet bench is predicted (the
    window's figure in its place would be a prediction under the wrong read-out's name).
    Raises ValueError."""
    if model is None and setup.base_tilt != 0.0:
        raise ValueError(
            "the optimal read-out's prediction under a base tilt needs the log's fitted model "
            "(--from-log); without one it is predicted for a quiet bench (base tilt 0)"
        )


class Tuned(NamedTuple):
    """A gain set with its settle time, read-out and prediction."""

    name: str
    gains: control.Gains
    settle_s: float
    readout: str
    split: Split

    @property
    def rms_deg_h(self) -> np.ndarray:
        return np.sqrt(np.asarray(self.split.total)) / D

    def as_dict(self) -> dict:
        r = lambda x: [round(float(v), 6) for v in x]
        return {
            "name": self.name,
            "k1": float(self.gains.k1),
            "k2": float(self.gains.k2),
            "k3": float(self.gains.k3),
            "settle_s": round(float(self.settle_s), 4),
            "readout": self.readout,
            "predicted_rms_deg_h": r(self.rms_deg_h),
            "transient_rms_deg_h": r(np.sqrt(np.asarray(self.split.transient)) / D),
            "noise_rms_deg_h": r(np.sqrt(np.asarray(self.split.noise)) / D),
            "disturbance_rms_deg_h": r(np.sqrt(np.asarray(self.split.disturbance)) / D),
        }


def settle_grid(setup: Setup, n: int = 9) -> np.ndarray:
    """Settle times tried: 0 to 0.8 T."""
    return np.linspace(0.0, 0.8 * setup.control_s, n)


def _cost(y, args):
    settle, model, kmax, weight, correct = args
    s = _window_split(gains_from_y(y, kmax), settle, model, correct)
    # (deg/h)^2 keeps the cost O(1); weight trades the transient against the rest (fronts)
    return jnp.sum(model.weights * (weight * s.transient + s.noise + s.disturbance)) / D**2


def optimise_gains(setup: Setup, settle_s, start: control.Gains, weight=1.0, correct=True):
    """Gains minimising the window objective at a fixed settle time (optimistix BFGS over
    y, K = K_max sigmoid(y)) for the corrected read-out, or (correct False, as
    `pareto_front` trades it) the plain one. One compilation for every setup, settle time
    and weight: all are traced."""
    kmax = jnp.asarray(k_max(setup))
    y0 = y_from_gains(start, kmax)
    y = _solve(y0, f64(settle_s), _model(setup), kmax, f64(weight), bool(correct))
    return gains_from_y(y, kmax)


@eqx.filter_jit
def _solve(y0, settle, model, kmax, weight, correct):
    import optimistix as optx  # here, not at import: 0.3 s that only the tuner needs

    sol = optx.minimise(
        _cost,
        optx.BFGS(rtol=1e-8, atol=1e-10),
        y0,
        args=(settle, model, kmax, weight, correct),
        max_steps=400,
        throw=False,
    )
    return sol.value


def best_settle(gains, setup: Setup) -> Tuned:
    """The paper-style baseline: fixed gains, the settle time of the grid that is best."""
    splits = [window_split(gains, s, setup) for s in settle_grid(setup)]
    i = int(np.argmin([weighted_total(s, setup) for s in splits]))
    return Tuned("paper", gains, float(settle_grid(setup)[i]), "window", splits[i])


def classical_gains(setup: Setup, tau_s: float | None = None) -> control.Gains:
    """Second-order design with damping sqrt(2)/2 and decay time constant tau (default
    T/10): K1 = 2/tau, omega_n^2 = 2/tau^2 = nu^2 + K2 g, K3 = 1/tau."""

    tau = setup.control_s / 10.0 if tau_s is None else tau_s
    g = float(earth.gravity(setup.lat, setup.alt))
    nu2 = float(earth.schuler_frequency(setup.lat, setup.alt)) ** 2
    return control.gains(2.0 / tau, max(2.0 / tau**2 - nu2, 1e-12) / g, 1.0 / tau)


def classical(setup: Setup) -> Tuned:
    g = classical_gains(setup)
    settle = setup.control_s / 2.0
    return Tuned("classical", g, settle, "window", window_split(g, settle, setup))


def measurable(gains, settle_s: float, setup: Setup) -> bool:
    """Whether `calibrate_control` can put its 1-sigma on this read-out: its long-run
    variance fit needs the read-out series from the settle time to the end of the control
    run (leveling + control) to hold 4 x 2 time constants of the slowest loop
    (`calibrate._control_readout_std`); slower loops are refused, so the tuner does not
    pick them."""
    tau2 = calibrate.correlation_time_s(gains, setup.lat, setup.alt)
    return 4.0 * tau2 <= setup.align_s + setup.control_s - settle_s - setup.dt


def starts(setup: Setup) -> list[control.Gains]:
    """Starting gains of the tuner: the paper's and the classical design at tau = T/10 (the
    window mean is oscillatory in the gains of an underdamped loop, so the objective has
    local minima; measured at T = 15 s: from K1 = 0.1, K2 = 0.001 BFGS stops at 2x the
    cost of the minimum these starts find)."""
    return [control.paper_gains(), classical_gains(setup)]


def tune(
    setup: Setup,
    readout: str = "window",
    start: control.Gains | None = None,
    model: statespace.Params | None = None,
    c_nb=None,
) -> Tuned:
    """Tuned gains and settle time for `setup` (module docstring): BFGS over the gains from
    each start (`starts`, or only `start`) for each settle time of `settle_grid`, then once
    more at the two settle times half a grid step either side of the best; the best is
    kept. The optimal read-out's prediction (`optimal_split`) does not depend on the gains
    (they only keep the loops stable); with `model` and `c_nb` (`calibrate.record_model`)
    it is the log's fitted model's."""
    if readout not in calibrate.READOUTS:
        raise ValueError(f"readout must be one of {calibrate.READOUTS}, got {readout!r}")
    if readout == "optimal":
        check_optimal_setup(setup, model)
    st0 = starts(setup) if start is None else [start]
    grid = settle_grid(setup)
    best = None
    # the search runs on a model sampled at <= 1500 steps (dt m, K_max dt m = 0.2), the
    # polish and every reported number at the true dt
    m = max(int(np.ceil(setup.control_s / setup.dt / 1500.0)), 1)
    coarse = setup._replace(dt=setup.dt * m)

    def consider(g, s, su=setup):
        nonlocal best
        if not measurable(g, s, setup):
            return
        sp = window_split(g, s, su)
        if best is None or weighted_total(sp, setup) < weighted_total(best.split, setup):
            best = Tuned("tuned", g, float(s), "window", sp)

    kc = k_max(coarse)
    clip = lambda g: control.gains(*np.minimum([float(g.k1), float(g.k2), float(g.k3)], 0.9 * kc))
    for s in grid:
        for g0 in st0:
            consider(optimise_gains(coarse, s, clip(g0)), s, coarse)
    if best is None:  # no optimum the read-out can put a 1-sigma on: the starts
        for s in grid:
            for g0 in st0:
                consider(g0, s, coarse)
    if best is None:
        raise ValueError(
            f"no gain set settles within the {setup.align_s + setup.control_s:g} s of leveling "
            "and control that the read-out's 1-sigma needs (`measurable`)"
        )
    h = 0.5 * (grid[1] - grid[0])
    s_best, g_best = best.settle_s, best.gains
    best = None
    consider(g_best, s_best)  # the search's set at the true dt: a polish may leave `measurable`
    for s in (s_best - h, s_best, s_best + h):
        if 0.0 <= s <= grid[-1]:
            consider(optimise_gains(setup, s, g_best), s)
    if readout == "optimal":
        sp = split(best.gains, best.settle_s, setup, "optimal", model, c_nb)
        best = best._replace(readout="optimal", split=sp, settle_s=0.0)
    return best


def limit_deg_h(setup: Setup, record: bool = False) -> float:
    """The averaging limit ARW / sqrt(T) over the whole control window [deg/h] (RMS over the
    axes for per-axis figures); record True: over the whole stationary record, leveling
    included (the optimal read-out's limit, shared/ESTIMATION.md)."""
    t = setup.control_s + (setup.align_s if record else 0.0)
    return float(np.sqrt(np.mean(arw_axes(setup) ** 2) / t)) / D


def budget_front(setup: Setup, budgets_s=(5, 10, 15, 30, 60, 120, 300), readout="window"):
    """Error versus time budget: for each T, the RMS over axes [deg/h] of the tuned gains,
    the paper's gains (best settle), the classical design, and the limit ARW/sqrt(T)."""
    rows = []
    for t in budgets_s:
        s = setup._replace(control_s=float(t))
        rms = lambda tu: float(np.sqrt(np.mean(np.asarray(tu.split.total)))) / D
        rows.append(
            {
                "control_s": float(t),
                "tuned": rms(tune(s, readout)),
                "paper": rms(best_settle(control.paper_gains(), s)),
                "classical": rms(classical(s)),
                "limit": limit_deg_h(s),
            }
        )
    return rows


def pareto_front(setup: Setup, settle_s: float, weights=(0.01, 0.1, 1.0, 10.0, 100.0)):
    """Transient versus noise of the paper's plain average (the trade the correction by
    (I + M)^-1 removes) for a fixed budget and settle time: minimise w transient + noise +
    disturbance for each weight w; returns (transient RMS, noise RMS) over axes [deg/h] and
    the gains, one per weight."""
    out = []
    start = classical_gains(setup)
    for w in weights:
        g = optimise_gains(setup, settle_s, start, weight=w, correct=False)
        sp = window_split(g, settle_s, setup, correct=False)
        out.append(
            {
                "weight": float(w),
                "transient_rms_deg_h": float(np.sqrt(np.mean(np.asarray(sp.transient)))) / D,
                "noise_rms_deg_h": float(np.sqrt(np.mean(np.asarray(sp.noise)))) / D,
                "k1": float(g.k1),
                "k2": float(g.k2),
                "k3": float(g.k3),
            }
        )
    return out


# --- Monte Carlo through the nonlinear mechanization ------------------------------------


def monte_carlo(
    gains, settle_s, setup: Setup, n_seeds: int, key, readout: str = "window", correct=True
):
    """Read-out errors of `n_seeds` simulated benches (level, facing North) through the
    nonlinear SINS: leveling over align_s, the control run, the read-out; drifts N(0, B^2)
    per axis, white ARW/VRW noise, the setup's bias wander (Gauss-Markov, stationary from
    the first sample; the error is against the constant bias), an initial tilt N(0, A^2)
    per horizontal axis; the same keys for every gain set (common random numbers).

    The window read-out is `calibrate_control`'s estimate (its leveling, control run,
    window mean and correction by (I + M)^-1; correct False: the plain average), vmapped
    over the benches and differentiable in the gains; on a bench without tilt it equals
    `calibrate_control`'s to rounding (tests/test_tune.py). The optimal one is
    `calibrate.calibrate_control` itself (its likelihood fit of the model on each record),
    on a quiet bench (base_tilt 0).

    **Returns:** errors (n_seeds, 3) [rad/s] (estimate - effective bias).
    """
    keys = jax.random.split(key, n_seeds)
    if readout != "optimal":
        return _mc(gains, jnp.asarray(settle_s, dtype=jnp.float64), keys, setup, bool(correct))
    if setup.base_tilt != 0.0:
        raise ValueError("tune.monte_carlo: the optimal read-out's Monte Carlo is a quiet bench")
    th, dv, truth = _mc_records(keys, setup)
    b = simulate.bench(np.degrees(setup.lat), 0.0, setup.alt)
    err = []
    for i in range(n_seeds):
        r = calibrate.calibrate_control(
            th[i], dv[i], setup.dt, llh=b.llh, heading_ref_rad=float(b.heading),
            align_s=setup.align_s, control_s=setup.control_s, gains=gains, readout="optimal",
            bias_instability=tuple(wander_axes(setup)), corr_time_s=float(setup.corr_time_s),
        )  # fmt: skip
        err.append(np.asarray(r.bias_rad_s) - np.asarray(truth[i]))
    return np.array(err)


def _mc_one(k, setup: Setup):
    """One simulated bench of `monte_carlo`: (dtheta, dv, effective bias, the tilt key)."""
    from ..nav import imu

    b = simulate.bench(np.degrees(setup.lat), 0.0, setup.alt)
    n = int(round(setup.align_s / setup.dt)) + int(round(setup.control_s / setup.dt))
    kb, kn, kt = jax.random.split(k, 3)
    bias = setup.bias * jax.random.normal(kb, (3,))
    # the wander per navigation axis is per body axis here: the bench is level, facing North
    errs = imu.errors(
        gyro_bias_deg_h=bias / D,
        arw_deg_sqrt_h=np.asarray(setup.arw) / units.DEG_PER_SQRT_H,
        vrw_m_s_sqrt_h=vrw_axes(setup) * 60.0,
        gyro_bi_deg_h=wander_axes(setup) / D,
        gyro_bi_tau_s=_wander_tau_s(setup),
    )
    th, dv = simulate.bench_increments(b, n, setup.dt)
    if np.any(jitter_axes(setup) > 0.0):
        kn, kv = jax.random.split(kn)
        # vibration: a horizontal base velocity w_k, white per sample (the bench faces
        # North: body x, y = East, North); the accelerometers sense w_k - w_{k-1}
        w = jitter_axes(setup)[None, :] * jax.random.normal(kv, (n + 1, 2))
        dv = dv.at[:, :2].add(jnp.diff(w, axis=0))
    th, dv = imu.apply_errors(errs, th, dv, setup.dt, kn)
    return th, dv, calibrate.effective_bias(errs, b.c_nb, b.lat), kt


@eqx.filter_jit
def _mc_records(keys, setup: Setup):
    th, dv, truth, _ = jax.vmap(lambda k: _mc_one(k, setup))(keys)
    return th, dv, truth


@eqx.filter_jit
def _mc(gains, settle_s, keys, setup: Setup, correct: bool):
    from ..nav import align, rotations

    b = simulate.bench(np.degrees(setup.lat), 0.0, setup.alt)
    n_al, n_ctrl = int(round(setup.align_s / setup.dt)), int(round(setup.control_s / setup.dt))
    dt = setup.dt
    k0 = control.window_start(settle_s, dt)
    # (I + M)^-1 in navigation axes, as `calibrate.window_correction` (there in NumPy)
    t_n = jnp.linalg.inv(calibrate.drift_response(setup.lat, setup.alt, gains, dt, k0, n_ctrl).T)

    def one(k):
        th, dv, truth, kt = _mc_one(k, setup)
        s0, c_ref = align.align_reference(dv[:n_al], b.heading, b.llh)
        tilt = setup.base_tilt * jax.random.normal(kt, (2,))
        # the base tilted by `tilt` after leveling: the computed attitude is off by it
        c0 = (jnp.eye(3) - rotations.skew(jnp.stack([tilt[0], tilt[1], 0.0]))) @ c_ref
        s0 = eqx.tree_at(lambda s: s.q_nb, s0, rotations.quat_from_dcm(c0))
        r, _ = calibrate.control_run(s0, th[n_al:], dv[n_al:], dt, gains, c0)
        mean = control.window_mean(r, k0)
        return (c0.T @ t_n @ c0 @ mean if correct else mean) - truth

    return jax.vmap(one)(keys)


__all__ = [
    "Setup",
    "Split",
    "Tuned",
    "window_split",
    "optimal_split",
    "split",
    "optimise_gains",
    "best_settle",
    "classical_gains",
    "classical",
    "tune",
    "limit_deg_h",
    "budget_front",
    "pareto_front",
    "monte_carlo",
]


class LogNoise(NamedTuple):
    """Noise and base-motion figures of a log: the `Setup` fields of the same names (SI)."""

    arw: tuple[float, float, float]
    vrw: tuple[float, float, float]
    base_tilt: float
    vel_jitter: tuple[float, float]


def noise_from_log(
    dtheta, dv, dt: float, lat: float, alt: float, align_s: float = 60.0
) -> LogNoise:
    """Noise and base-motion figures of a stationary log for `Setup` (SI), with what the
    horizontal loops cancel (motion sensed alike by gyros and accelerometers) left out:

    - arw x, y [rad/sqrt(s)], vrw x, y [m/s/sqrt(s)] and vel_jitter x, y [m/s]: the gyro
      white rate, accelerometer white noise and per-sample vibration velocity fitted to the
      spectrum of `base.sensed_alike_angle` in the band the loops respond in
      (`base.residual_noise`), per axis: its x column holds gyro x and accelerometer y,
      its y column gyro y and accelerometer x, as the loop that reads each gyro's drift
      sees them (a vehicle sways more sideways than fore and aft). vrw z, which no
      horizontal loop sees, is the mean of x and y.
    - arw z: the z gyro's own white term (`calibrate.fit_noise`): yaw wander is sensed by it
      alone, and the azimuth loop follows it as it follows gyro noise.
    - base_tilt [rad]: how far the base turns between leveling and control as both sensors
      see it (`base.base_tilt`): a tilt between leveling and control does not cancel in the
      loops (they start off level by it); a vehicle's tilt steps count in full.

    Measured on simulated 1200 s benches (ARW 0.01 deg/sqrt(h), VRW 0.005 m/s/sqrt(h); tests
    in tests/test_tune.py): quiet, rocking (20 arcsec, sensed alike) and vibrating (2 mm/s)
    each give back the figures they were made with, and a lopsided one its per-axis VRW and
    vibration. On the RLG log (600-1500 s): ARW x, y 0.00084, 0.00068 deg/sqrt(h) (PSINS
    assumes 0.001 for this IMU), VRW x, y 0.0041, 0.0028 m/s/sqrt(h), vibration x, y 1.2,
    0.8 mm/s; pooled, the tuner predicted 0.022 deg/h on both horizontal axes for the
    paper's gains at 60 s where the log's 13 windows scatter 0.005 (x) and 0.020 (y);
    per axis from its step-free 1050-1500 s, 0.009 and 0.019.
    """
    dth, dvv = np.asarray(dtheta), np.asarray(dv)
    g = float(earth.gravity(lat, alt))
    fx, fy = (np.sqrt(base.residual_noise(dth, dvv, dt, g, axis=a)) for a in (0, 1))
    tau_max = min(100.0, dth.shape[0] * dt / 8.0)
    n_z, _ = calibrate.fit_noise(dth[:, 2:] / dt, dt, tau_max)
    f = lambda *v: tuple(float(x) for x in v)
    figures = dict(
        arw=f(fx[0], fy[0], n_z[0]),
        vrw=f(fy[1], fx[1], 0.5 * (fx[1] + fy[1])),  # column y: accelerometer x
        vel_jitter=f(fy[2], fx[2]),
    )
    return LogNoise(base_tilt=base.base_tilt(dth, dvv, dt, g, align_s), **figures)

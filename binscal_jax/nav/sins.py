"""Strapdown mechanization in the local-level ENU frame, scanned over a record of increments.

One step (time t_{k-1} -> t_k, interval dt) with raw increments dtheta_k [rad], dv_k [m/s]
(integrals of body rate and specific force over the interval, no precompensation):

1. Body rotation vector with the two-sample coning correction (previous interval):
   phi_b = dtheta_k + (1/12) dtheta_{k-1} x dtheta_k.
2. Specific-force increment with rotation compensation (to second order) and two-sample
   sculling:
   dv_b = dv_k + 1/2 dtheta_k x dv_k + 1/6 dtheta_k x (dtheta_k x dv_k)
          + (1/12)(dtheta_{k-1} x dv_k + dv_{k-1} x dtheta_k).
3. Mid-interval Earth terms: height predicted half a step ahead, velocity predicted from
   the specific force of this interval, then omega_ie, omega_en, g at the midpoint (the
   latitude of the start point: its half-step change is invisible, see the code).
   zeta = (omega_ie + omega_en + omega_c) dt, omega_c the optional control rate.
4. Velocity: v_k = v_{k-1} + (I - 1/2 [zeta x]) C_nb dv_b
                 + (g - (2 omega_ie + omega_en) x v_mid + a_c) dt.
5. Position: trapezoidal in velocity on the WGS84 radii at mid-interval height.
6. Attitude: q_nb,k = q(-zeta) * q_nb,{k-1} * q(phi_b), renormalised.

The vertical channel is free (pure inertial, unstable with the 2g/R gravity gradient) or held:
altitude clamped to the reference altitude and vertical speed to zero.

The control-rate feedback of eq. (9) of the paper enters as a `Feedback`: a module that maps
the computed state to an extra rotation rate omega_c of the computed navigation frame and an
extra acceleration a_c. Without one the step is the ordinary free-inertial SINS.

References: Savage, *Strapdown Analytics* (2000), ch. 7; Titterton & Weston (2004), ch. 11.
"""

from collections.abc import Callable
from typing import Literal, NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .._types import Quat, Vec3
from ..errors import InputError
from . import earth
from .rotations import (
    Parts,
    cross,
    cross_t,
    dcm_from_quat,
    dcm_from_quat_t,
    matvec,
    matvec_t,
    quat_from_step_rotvec,
    quat_from_step_rotvec_t,
    quat_multiply,
    quat_multiply_t,
    quat_normalize,
)

Vertical = Literal["free", "hold"]


class NavState(eqx.Module):
    """Navigation state: attitude, velocity and geodetic position.

    - q_nb: unit quaternion (wxyz) of C_nb, RFU body -> ENU
    - v_n: ENU velocity over the Earth [m/s]
    - llh: latitude [rad], longitude [rad], height above the ellipsoid [m]
    """

    q_nb: Quat
    v_n: Vec3
    llh: Vec3


class Feedback(eqx.Module):
    """An extra rate and acceleration injected into the mechanization (eq. (9) plugs in here).

    Subclasses implement `__call__(state) -> (omega_c_n [rad/s], a_c_n [m/s^2])`.
    """

    def __call__(self, state: NavState) -> tuple[Vec3, Vec3]:
        raise NotImplementedError


class NoFeedback(Feedback):
    """The ordinary free-inertial SINS."""

    def __call__(self, state: NavState) -> tuple[Vec3, Vec3]:
        z = jnp.zeros(3, dtype=state.v_n.dtype)
        return z, z


class NavOutput(eqx.Module):
    """What `run` returns.

    - states: the states at the output sample times, initial state first. With
      `output_every=k` these are samples 0, k, 2k, ..., m k (m = n // k) and, when k does not
      divide n, the last sample n as well: `output_indices(n, k)` lists them. Sample i is the
      end of interval i (the time column of an IMU log), sample 0 the start of the first one.
      With k = 1 that is every sample, n + 1 states.
    - omega_c_n: the feedback rate [rad/s] (zeros without feedback), one row per interval
      between consecutive output states: row j is the *mean* of the rates applied over the
      intervals from output sample j to output sample j + 1 (for k = 1 exactly the rate of
      interval j, computed from states[j]). A mean, not a sample, so that a decimated series
      still averages to the full-rate one.
    - sums: the whole-record sums of the `accumulate` function of `run` (shape (m,); empty
      without one).
    """

    states: NavState  # leaves with leading axis len(output_indices(n, k))
    omega_c_n: Float[Array, "r 3"]  # [rad/s], one row fewer than states
    sums: Float[Array, " m"]


class Accumulate(eqx.Module):
    """A quantity summed over every step of `run`, in its carry (no per-step output).

    Subclasses (or any callable with this signature) implement
    `__call__(k, state, omega_c_n) -> Float[Array, "m"]`: k the 0-based interval index (int32
    scalar; interval k goes from sample k to sample k + 1), state the state at sample k (the
    one the feedback of that interval is computed from), omega_c_n that interval's feedback
    rate [rad/s]. Mask with `jnp.where(k >= k0, value, 0.0)` to sum over a window.
    `run(...).sums` holds the totals. Array leaves of a Module are traced (vmap/grad go
    through them); a plain function is static.
    """

    def __call__(self, k, state: NavState, omega_c_n: Vec3) -> Float[Array, " m"]:
        raise NotImplementedError


# The scan carries one flat float64 vector and reads one (n, 7) array: on CPU every separate
# buffer in a while loop costs a copy or a slice per step, a large share of a step this small.
# Layout: q_nb, v_n, llh, omega_c of the last step (output only; with decimated output its sum
# over the steps since the last output row), then the running sums of an `Accumulate` (if
# any). The body-frame increments (coning, sculling) depend on the record only, not on the
# state, so `run` computes them for the whole record before the scan (`body_increments`):
# vectorised over the samples instead of in the sequential loop, and, when `run` is vmapped
# over feedback gains with one record, once for every gain set instead of once per set.
_Q, _V, _LLH, _WC = slice(0, 4), slice(4, 7), slice(7, 10), slice(10, 13)
_CARRY = 13


def pack_carry(state: NavState, n_sums: int = 0) -> Float[Array, " c"]:
    """The flat carry `step` advances, from a state: q_nb, v_n, llh, then zeros for the
    last step's feedback rate and `n_sums` running sums (the layout above)."""
    z = jnp.zeros(3 + n_sums, dtype=state.v_n.dtype)
    return jnp.concatenate([state.q_nb, state.v_n, state.llh, z])


def unpack_carry(c) -> NavState:
    """The `NavState` of a carry of `step` (or of rows of them, (..., c)): the inverse of
    `pack_carry` for the state's part."""
    return NavState(q_nb=c[..., _Q], v_n=c[..., _V], llh=c[..., _LLH])


def body_rotation(dtheta_prev: Vec3, dtheta: Vec3, coning: bool = True) -> Vec3:
    """Rotation vector of the body over one interval from raw angle increments, with the
    two-sample coning correction dtheta_{k-1} x dtheta_k / 12 (`coning=False` drops it;
    only for showing what it does)."""
    if not coning:
        return dtheta
    return dtheta + cross(dtheta_prev, dtheta) / 12.0


def body_increment(dtheta_prev: Vec3, dtheta: Vec3, dv_prev: Vec3, dv: Vec3) -> Float[Array, "7"]:
    """Steps 1-2 of the module docstring for one interval: the body rotation as a quaternion
    q_b = exp(phi_b) (two-sample coning) and the compensated velocity increment dv_b
    (rotation to second order, two-sample sculling), as one row (q_b, dv_b)."""
    phi_b = body_rotation(dtheta_prev, dtheta)
    dv_b = dv + 0.5 * cross(dtheta, dv) + (cross(dtheta_prev, dv) + cross(dv_prev, dtheta)) / 12.0
    # second-order rotation compensation: for constant rates the velocity increment in the
    # start axes is f h + (h^2/2) w x f + (h^3/6) w x (w x f) + O(h^4); without the last term
    # a turning vehicle drifts by O(dt^2) (9 mm in 600 s of the acceptance trajectory at
    # 100 Hz; with it 0.1 mm; see tests/test_trajectory.py)
    dv_b = dv_b + cross(dtheta, cross(dtheta, dv)) / 6.0
    return jnp.concatenate([quat_from_step_rotvec(phi_b), dv_b])


def body_increments(dtheta: Float[Array, "n 3"], dv: Float[Array, "n 3"]) -> Float[Array, "n 7"]:
    """`body_increment` of every interval of a record, (n, 7). The previous increments of the
    first interval are taken equal to its own (a constant-rate start: coning and sculling
    are zero there)."""
    dtheta_prev = jnp.concatenate([dtheta[:1], dtheta[:-1]])
    dv_prev = jnp.concatenate([dv[:1], dv[:-1]])
    return jax.vmap(body_increment)(dtheta_prev, dtheta, dv_prev, dv)


def step(
    carry: Float[Array, " c"],
    x: Float[Array, "7"],
    dt,
    *,
    vertical: Vertical,
    alt_ref,
    feedback: Feedback,
    k=None,
    accumulate=None,
    sum_omega_c: bool = False,
    batched: bool = False,
) -> tuple[Float[Array, " c"], Float[Array, " c"]]:
    """Steps 3-6 of the module docstring on the flat carry (the state) and one row of
    `body_increments` (q_b, dv_b). Pure.

    `k` (the interval index) and `accumulate` (see `Accumulate`) add the step's value to the
    running sums at the end of the carry; `sum_omega_c` adds the feedback rate to its slot
    instead of overwriting it (decimated output). `batched`: see `run`.

    **Returns:** the new carry, twice (it is also the output row; see `_CARRY`).
    """
    # One set of formulas in two representations of a 3-vector, chosen for how XLA fuses
    # the scan body. One trajectory: arrays (the vector operations of `rotations`), so
    # that XLA computes each vector once in a small kernel. Vmapped over many gain sets or
    # records (`batched`): `rotations.Parts`, tuples of (n,) components, so that XLA fuses
    # the step into a few wide kernels; a vector stacked there is a (3, n) buffer through
    # memory per vector. Which is faster where: `run`'s docstring. The values are the same
    # either way (tests/test_sins.py).
    f = _BATCHED if batched else _SINGLE
    # `keep`: values that many of the step's outputs share (`_keep_batched`): the Earth terms,
    # the specific-force increment and zeta. The traced one cannot be folded away by XLA.
    one = 1.0 + 0.0 * alt_ref
    keep = lambda v: f.keep(v, one)
    s = unpack_carry(carry)
    q_nb, v_n, llh = f.parts(s.q_nb), f.parts(s.v_n), f.parts(s.llh)
    q_b, dv_b = x[0:4], x[4:7]
    lat, alt = llh[0], llh[2]

    # 3a: every transcendental function and division of the step, evaluated once: the Earth
    # terms at the start latitude and the mid-interval height. Over half a step the latitude
    # moves < 1e-7 rad, which changes radii, gravity and the Earth rate by < 1e-11 relative.
    alt_mid = alt + 0.5 * dt * v_n[2]
    e = keep(earth.terms(*earth.sin_cos_lat(lat), alt_mid))

    # 3b: Earth rate, transport rate and gravity at mid-interval
    dv_sf = keep(f.matvec(f.dcm(q_nb), dv_b))
    w_ie = f.vec(earth.omega_ie_from(e))
    g_n = f.vec((0.0 * e.g, 0.0 * e.g, -e.g))
    # predictor of the mid-interval velocity; leaving out the transport rate here changes
    # v_mid by dt/2 |w_en x v| ~ 3e-7 m/s at 20 m/s, and the Coriolis term by ~1e-11 m/s^2
    v_mid = v_n + 0.5 * (dv_sf + (g_n - f.cross(2.0 * w_ie, v_n)) * dt)
    w_en = f.vec(earth.omega_en_from(e, v_mid))
    omega_c_n, a_c_n = feedback(s)
    omega_c, a_c = f.parts(omega_c_n), f.parts(a_c_n)
    zeta = keep((w_ie + w_en + omega_c) * dt)

    # 4: velocity
    dv_n = dv_sf - 0.5 * f.cross(zeta, dv_sf)
    v_new = v_n + dv_n + (g_n - f.cross(2.0 * w_ie + w_en, v_mid) + a_c) * dt
    if vertical == "hold":
        v_new = f.vec((v_new[0], v_new[1], 0.0 * v_new[2]))

    # 5: position (trapezoid in velocity, radii at mid-interval)
    llh_new = llh + dt * f.vec(earth.llh_rate_from(e, 0.5 * (v_n + v_new)))
    if vertical == "hold":
        # alt_ref + 0 * h, not alt_ref: in the batched form the held height stays a
        # per-gain-set component like the others; one shared by the whole batch among
        # per-gain-set components slows the batched step (benchmarks/RESULTS.md)
        llh_new = f.vec((llh_new[0], llh_new[1], alt_ref + 0.0 * llh_new[2]))

    # 6: attitude (both exponentials by their series: exact for these per-step angles)
    q_new = f.quat_multiply(f.quat_exp(-zeta), f.quat_multiply(q_nb, q_b))
    # One Newton step towards |q| = 1: the norm leaves 1 by ~1e-16 per step, so the first
    # order 1/|q| ~ (3 - |q|^2)/2 is exact to ~1e-32 and needs no square root.
    n2 = q_new[0] ** 2 + q_new[1] ** 2 + q_new[2] ** 2 + q_new[3] ** 2
    q_new = q_new * (1.5 - 0.5 * n2)

    # The output row is the carry itself: a separate output expression would make XLA
    # re-evaluate the whole step in a second fused kernel.
    parts = [q_new, v_new, llh_new, f.parts(carry[_WC]) + omega_c if sum_omega_c else omega_c]
    if accumulate is not None:
        parts.append(f.parts(carry[_CARRY:]) + f.parts(accumulate(k, s, omega_c_n)))
    new_carry = f.join(parts)
    return new_carry, new_carry


class _Form(NamedTuple):
    """The vector operations of `step` in one representation (see the comment there)."""

    parts: Callable  # an array -> this representation
    vec: Callable  # a tuple of components -> this representation
    join: Callable  # a list of vectors -> the flat carry
    dcm: Callable
    matvec: Callable
    cross: Callable
    quat_multiply: Callable
    quat_exp: Callable
    keep: Callable  # (a vector or `earth.EarthTerms`, a traced one) -> the same values


def _keep_batched(v, one):
    """v, computed once in the batched step. XLA fuses each carry component with all it
    depends on and copies cheap shared work into each such kernel (the step computed ~7 times
    over); an expensive operation it computes once and keeps. Dividing by a traced one (exact:
    the same values) marks v as expensive. Kept: the Earth terms, the specific-force
    increment and zeta, which shortens both compiling and running the wide sweep of
    benchmarks/bench_sweep.py; keeping v_mid, omega_c and v_new as well does not pay
    (benchmarks/RESULTS.md)."""
    kept = [c / one for c in v]
    return v._make(kept) if isinstance(v, earth.EarthTerms) else Parts(kept)


_SINGLE = _Form(
    parts=lambda a: a,
    vec=jnp.stack,
    join=jnp.concatenate,
    dcm=dcm_from_quat,
    matvec=matvec,
    cross=cross,
    quat_multiply=quat_multiply,
    quat_exp=quat_from_step_rotvec,
    keep=lambda v, one: v,
)
_BATCHED = _Form(
    parts=lambda a: Parts(a[i] for i in range(a.shape[-1])),
    vec=Parts,
    join=lambda vs: jnp.stack([c for v in vs for c in v]),
    dcm=dcm_from_quat_t,
    matvec=lambda m, v: Parts(matvec_t(m, v)),
    cross=lambda a, b: Parts(cross_t(a, b)),
    quat_multiply=lambda p, q: Parts(quat_multiply_t(p, q)),
    quat_exp=lambda phi: Parts(quat_from_step_rotvec_t(phi)),
    keep=_keep_batched,
)


class PrecisionError(InputError, TypeError):
    """An array in single precision where navigation needs float64: an `InputError` (a
    `ValueError`), as every bad input of the package, and a `TypeError`, as a wrong type is."""


def _check_float64(name, x):
    if jnp.asarray(x).dtype != jnp.float64:
        raise PrecisionError(
            f"{name} has dtype {jnp.asarray(x).dtype}; navigation needs float64 "
            "(import binscal_jax first, which enables jax_enable_x64, and pass float64 arrays)"
        )


# Decimated output: a scan that emits a row every step writes the whole carry out each step;
# a scan over rows whose body runs the steps in short inner `fori_loop`s avoids that, and is
# fastest for inner loops of 4-8 steps, not 10 or more, because XLA unrolls only short loops
# and the unrolled steps fuse (benchmarks/bench_sins.py; benchmarks/RESULTS.md). So a row of
# k steps runs as fori_loops of _INNER-sized chunks.
_INNER = (8, 7, 6, 5, 4)


def output_indices(n: int, output_every: int = 1):
    """The sample indices of `run(...).states` for a record of n intervals (NumPy ints):
    0, k, 2k, ..., (n // k) k, and n when k does not divide it."""
    idx = np.arange(0, n + 1, output_every)
    return idx if idx[-1] == n else np.append(idx, n)


def _inner_size(k: int) -> int:
    for c in _INNER:
        if k % c == 0:
            return c
    return _INNER[0]


def _advance(carry, xs, k0, st, batched=False):
    """Run the xs.shape[0] (static) steps of xs from carry; interval indices k0, k0 + 1, ...

    batched (`run`): one step a loop iteration. A step of hundreds of gain sets is long
    enough that the loop's own cost per iteration does not show, while every unrolled copy
    of the step is traced and compiled again, which lengthens tracing and compiling and
    does not shorten the run (the same values either way)."""
    k = xs.shape[0]
    if batched:
        ks = k0 + jnp.arange(k, dtype=jnp.int32)
        return jax.lax.scan(lambda c, xi: (st(c, xi[0], xi[1]), None), carry, (xs, ks))[0]
    if k <= _INNER[0]:
        return jax.lax.fori_loop(0, k, lambda i, c: st(c, xs[i], k0 + i), carry)
    size = _inner_size(k)
    a, r = divmod(k, size)
    chunks = xs[: a * size].reshape(a, size, xs.shape[1])

    def chunk(j, c):
        xc, base = chunks[j], k0 + j * size
        return jax.lax.fori_loop(0, size, lambda i, c: st(c, xc[i], base + i), c)

    carry = jax.lax.fori_loop(0, a, chunk, carry)
    if r == 0:
        return carry
    rest = xs[a * size :]
    base = k0 + a * size
    return jax.lax.fori_loop(0, r, lambda i, c: st(c, rest[i], base + i), carry)


@eqx.filter_jit
def run(
    state0: NavState,
    dtheta: Float[Array, "n 3"],
    dv: Float[Array, "n 3"],
    dt,
    *,
    vertical: Vertical = "free",
    feedback: Feedback | None = None,
    output_every: int = 1,
    accumulate=None,
    batched: bool = False,
) -> NavOutput:
    """Navigate a record of increments from `state0` with `jax.lax.scan`.

    **Arguments:**
    - state0: the state at the start of the first interval
    - dtheta, dv: raw increments, shape (n, 3) [rad], [m/s], RFU body axes
    - dt: sampling interval [s]
    - vertical: "free" or "hold" (altitude and vertical speed held at state0's)
    - feedback: optional control feedback (e.g. `binscal_jax.nav.control.ControlRates`)
    - output_every: k, keep the state every k-th sample only (`output_indices`); the states
      kept are those of the full-rate run (the same steps in the same order: equal to the
      last bit on CPU, see tests/test_sins.py), computed faster for k >= 4 (no output row
      a step; benchmarks/RESULTS.md)
    - accumulate: optional `Accumulate`: per-step values summed in the carry, returned in
      `sums` (e.g. a window mean of the read-out without storing every state)
    - batched: True where this run is vmapped over a wide batch (hundreds of gain sets or
      records): the step is then written on components for XLA (the comment in `step`),
      which pays off for wide batches only; narrow batches and single runs are faster
      without it (benchmarks/RESULTS.md). The same values either way.

    **Returns:** `NavOutput` (states at `output_indices(n, output_every)`, state0 first; the
    feedback rates; the sums). Pure and jit-compiled; vmap it over records or feedback gains,
    differentiate it in any array input. float32 inputs are refused (Earth rate 7e-5 rad/s,
    biases 1e-7 rad/s). The previous-interval increments of the first step are taken equal to
    the first ones (constant-rate start: the coning and sculling terms are then zero).
    """
    if vertical not in ("free", "hold"):
        raise ValueError(f"vertical must be 'free' or 'hold', got {vertical!r}")
    if not (isinstance(output_every, int) and output_every >= 1):
        raise ValueError(f"output_every must be a positive int, got {output_every!r}")
    state_leaves = (
        ("state0.q_nb", state0.q_nb),
        ("state0.v_n", state0.v_n),
        ("state0.llh", state0.llh),
    )
    for name, x in (("dtheta", dtheta), ("dv", dv), *state_leaves):
        _check_float64(name, x)
    for name, x in (("dtheta", dtheta), ("dv", dv)):  # shapes are static: jit-safe checks
        if jnp.ndim(x) != 2 or jnp.shape(x)[1] != 3 or jnp.shape(x)[0] < 1:
            raise InputError(f"{name} must have shape (n >= 1, 3), got {jnp.shape(x)}")
    if jnp.shape(dtheta) != jnp.shape(dv):
        raise InputError(f"dtheta {jnp.shape(dtheta)} and dv {jnp.shape(dv)} differ in shape")
    feedback = NoFeedback() if feedback is None else feedback
    dt = jnp.asarray(dt, dtype=jnp.float64)
    state0 = eqx.tree_at(lambda s: s.q_nb, state0, quat_normalize(state0.q_nb))
    n_sums = 0
    if accumulate is not None:
        z3 = jnp.zeros(3, dtype=jnp.float64)
        shape = jax.eval_shape(accumulate, jnp.int32(0), state0, z3).shape
        if len(shape) != 1:
            raise ValueError(f"accumulate must return a 1-d array, got shape {shape}")
        n_sums = shape[0]
    carry0 = pack_carry(state0, n_sums)
    alt_ref = state0.llh[2]
    xs = body_increments(dtheta, dv)
    n, k = xs.shape[0], output_every
    opts = dict(
        vertical=vertical,
        alt_ref=alt_ref,
        feedback=feedback,
        accumulate=accumulate,
        batched=batched,
    )

    if k == 1:
        if accumulate is None:
            body = lambda c, x: step(c, x, dt, **opts)
            _, rows = jax.lax.scan(body, carry0, xs)
        else:
            body = lambda c, xi: step(c, xi[0], dt, k=xi[1], **opts)
            _, rows = jax.lax.scan(body, carry0, (xs, jnp.arange(n, dtype=jnp.int32)))
        omega_c = rows[:, _WC]
    else:
        st = lambda c, x, i: step(c, x, dt, k=i, sum_omega_c=True, **opts)[0]
        m, r = divmod(n, k)

        def row(c, xr_j):
            xr, j = xr_j
            c = _advance(c.at[_WC].set(0.0), xr, j * k, st, batched)
            return c, c

        xr = xs[: m * k].reshape(m, k, xs.shape[1])
        c, rows = jax.lax.scan(row, carry0, (xr, jnp.arange(m, dtype=jnp.int32)))
        counts = jnp.full((m, 1), float(k))
        if r:
            last = _advance(c.at[_WC].set(0.0), xs[m * k :], m * k, st, batched)
            rows = jnp.concatenate([rows, last[None, :]])
            counts = jnp.concatenate([counts, jnp.full((1, 1), float(r))])
        omega_c = rows[:, _WC] / counts
    states = unpack_carry(jnp.concatenate([carry0[None, :], rows]))  # one copy, state0 first
    return NavOutput(states=states, omega_c_n=omega_c, sums=rows[-1, _CARRY:])


run_unjitted = run.__wrapped__
"""`run` without its `eqx.filter_jit`: the same arguments, checks and values, for tracing a
run straight into a caller's own jitted program (vmap of a jitted function would trace it,
then batch its jaxpr a second time: `tuning.sweep`'s chunk programs call this)."""

"""Batch sweeps of the control-rate calibration over gain grids, sharded over devices.

`sweep_log` calibrates one recorded log for every gain set of a grid: the leveling is done
once, then the control run is vmapped over the gain sets in chunks (a tqdm progress bar,
quiet when stderr is not a terminal), each chunk laid out over every visible device with
`jax.sharding` (a 1-D mesh over the gain axis: data-parallel, no communication; the same
code runs on one CPU, several GPUs, or a multi-host cluster after `jax.distributed`
initialisation). `sweep_seeds` does the same over gain grids x noise seeds of simulated
benches (`tune.monte_carlo`).

Why it is faster than vmapping `sins.run` at full rate: the window read-out needs only the
sum of b_k = C_bn(q_k) omega_c_k over the window, so `sins.run(output_every=n,
accumulate=WindowSum)` carries that sum and writes one output row (a full-rate vmapped
`sins.run` writes 10 floats of state and 3 of omega_c per step and gain set: 0.6 GB for
1024 gain sets x 6000 steps, all through memory), and it runs `sins.run(batched=True)`: the
step on components, fused by XLA into a few kernels as wide as the batch (2x faster per core
than the stacked-vector form, see `sins.step`), one step a loop iteration (`sins._advance`).

On one CPU device the batches run side by side, one host thread each (`host_workers`: one per
core): XLA:CPU runs each of the step's kernels on one core, and two executions of the same
compiled program from two threads run on two cores. On the 2-core machine of
benchmarks/bench_sweep.py 1024 gain sets x 6000 steps ran in 0.31-0.35 s as two batches of 512
against 0.53-0.66 s as one batch of 1024 (a program sharded over 2 CPU devices: 0.45 s, and a
slower compile). Devices beyond one share the work by sharding instead.

Why a fresh process starts fast: the chunk program is traced once (the leveling inside it)
and compiled with XLA:CPU's elemental emitter (`_COMPILER_OPTIONS`, 2.3 -> 1.5 s); the batched
step keeps its shared terms (`sins._keep_batched`, 1.3 -> 1.0 s, and a shorter run); and the
batches run in threads (above) on one CPU device, so that the compile is the unsharded one
(`binscal sweep --cpu-devices N` splits the CPU into N devices for the sharded path). The
persistent compilation cache of `binscal` (cli.py) skips the compile on a second run, and a
`binscal` process runs without the cyclic garbage collector and skips the interpreter's
teardown (cli.py: 0.3 s and 0.4 s of a cold sweep).

The 1-sigma of a gain set: for the window read-out the white and quantization noise of the
record's gyros over the window (`calibrate.fit_noise` + `window_mean_std`, the same for every
gain set): a quiet-bench figure, ARW/sqrt(T). `calibrate`'s own 1-sigma (the loop's noise model
on a quiet base, the long-run variance of the read-out series on a moving one, and the loops'
transient left in the window, `calibrate.transient_std`) would need every gain set's series
and model; calibrate the chosen gain set for that. For the optimal read-out the filter's posterior
(quiet base) or batch means (moving base), without its azimuth-wander term.
"""

import os
import sys

import jax
import jax.numpy as jnp
import numpy as np

from ..calib import calibrate, checks
from ..errors import InputError
from ..nav import align, control, rotations, sins


def parse_range(text: str, flag: str) -> np.ndarray:
    """`A:B:N` (N values from A to B, log-spaced when both are > 0 and B/A > 10, else
    linear) or a comma list `a,b,c` -> float array (one-line InputError otherwise)."""
    try:
        if ":" in text:
            a, b, n = text.split(":")
            a, b, n = float(a), float(b), int(n)
            if n < 1:
                raise ValueError
            if a > 0 and b > 0 and max(a, b) / min(a, b) > 10:
                v = np.geomspace(a, b, n)
            else:
                v = np.linspace(a, b, n)
        else:
            v = np.array([float(x) for x in text.split(",")])
    except ValueError:
        raise InputError(
            f"{flag} {text!r}: give A:B:N (N values from A to B) or a comma list a,b,c"
        ) from None
    if v.size == 0 or not np.all(np.isfinite(v)) or np.any(v <= 0):
        raise InputError(f"{flag} {text!r}: gains must be positive numbers")
    return v


def grid(k1, k2, k3) -> np.ndarray:
    """Every combination of the three gain lists, (n1 n2 n3, 3), k3 fastest."""
    a, b, c = np.meshgrid(np.asarray(k1), np.asarray(k2), np.asarray(k3), indexing="ij")
    return np.stack([a.ravel(), b.ravel(), c.ravel()], axis=1)


def default_settle(gains: np.ndarray, lat, alt, control_s: float) -> np.ndarray:
    """Per gain set: `calibrate.default_settle_s` (five time constants), at most half the
    control window [s]."""
    from ..model import analytic

    g = np.asarray(gains, dtype=float).reshape(-1, 3)
    lp = analytic.loop_parameters(control.gains(g[:, 0], g[:, 1], g[:, 2]), lat, alt, np.exp(-5.0))
    return np.minimum(np.asarray(lp.settling_s), 0.5 * control_s)


class WindowSum(sins.Accumulate):
    """Sum of the read-out b_k = C_bn(q_k) omega_c_k over the intervals k >= k0 (the window
    of the paper's average), carried through `sins.run` (no per-step output)."""

    k0: jax.Array

    def __call__(self, k, state, omega_c_n):
        # C_bn w = C_nb^T w, written out on components (no dot, no transpose: in the vmapped
        # scan body a dot is a library call per step; see `rotations` on components)
        c, w = rotations.dcm_from_quat_t(state.q_nb), omega_c_n
        b = [c[0][i] * w[0] + c[1][i] * w[1] + c[2][i] * w[2] for i in range(3)]
        return jnp.where(k >= self.k0, 1.0, 0.0) * jnp.stack(b)


def _window_sum(state0, dth, dv, dt, gains, c_ref, k0):
    """`WindowSum` of the control run of one gain set: one output row for the whole run."""
    # the function under `sins.run`'s jit: traced straight into the vmapped chunk program
    # (vmap of a jitted function traces it, then batches its jaxpr a second time: 0.2 s of
    # a fresh `binscal sweep`)
    out = sins.run.__wrapped__(
        state0,
        dth,
        dv,
        dt,
        vertical="hold",
        feedback=control.ControlRates(gains, c_ref),
        output_every=dth.shape[0],
        accumulate=WindowSum(k0),
        batched=True,
    )
    return out.sums


# XLA:CPU compiles the sweep's programs with its older elemental IR emitter: with the fusion
# emitters (XLA's default) the 1024-wide window program of benchmarks/bench_sweep.py took
# 2.3 s to compile against 1.5 s (medians of 5 alternating processes, 2 CPU devices), for
# the same run time and the same values to the last bit. A JAX or XLA that no longer knows
# the option compiles without it (`_Program`).
_COMPILER_OPTIONS = {"xla_cpu_use_fusion_emitters": False}


class _Program:
    """`jax.jit(fun)` with `_COMPILER_OPTIONS`, falling back to a plain `jax.jit` where the
    installed JAX or XLA does not take them (an unknown option is refused at compile time).
    `compile(*args)` returns the compiled program for arguments shaped like these (traced and
    compiled once, then callable from any thread)."""

    def __init__(self, fun):
        self.plain = jax.jit(fun)
        try:
            self.use = jax.jit(fun, compiler_options=_COMPILER_OPTIONS)
        except TypeError:  # a JAX without compiler_options
            self.use = self.plain

    def compile(self, *args):
        try:
            return self.use.lower(*args).compile()
        except jax.errors.JaxRuntimeError as e:
            if self.use is self.plain or "compile option" not in str(e):
                raise
            self.use = self.plain
            return self.plain.lower(*args).compile()


@_Program
def _chunk_window(dv_align, heading, llh, dth, dv, dt, k1, k2, k3, k0):
    state0, c_ref = align.align_reference(dv_align, heading, llh)  # traced into the chunk
    f = lambda a, b, c, k: _window_sum(state0, dth, dv, dt, control.Gains(a, b, c), c_ref, k)
    return jax.vmap(f)(k1, k2, k3, k0)


@_Program
def _chunk_optimal(dv_align, heading, llh, dth, dv, dt, k1, k2, k3, gvar, avar, k0):
    """gvar, avar: white-noise variances of the gyros, accelerometers per body axis."""
    state0, c_ref = align.align_reference(dv_align, heading, llh)  # traced into the chunk
    lat, alt = llh[0], llh[2]
    gcov, acov = c_ref @ jnp.diag(gvar) @ c_ref.T, c_ref @ jnp.diag(avar) @ c_ref.T

    def one(a, b, c, k0):
        g = control.Gains(a, b, c)
        readout, v_en, phi_n, _ = calibrate.control_run_states(state0, dth, dv, dt, g, c_ref)
        eps, cov, iq = calibrate.optimal_estimate(v_en, phi_n, g, lat, alt, dt, gcov, acov)
        w = jnp.where(jnp.arange(readout.shape[0]) >= k0, 1.0, 0.0)
        window = jnp.sum(w[:, None] * readout, axis=0) / jnp.sum(w)
        nb = 5  # batch means over [k0, n) as calibrate._batch_means_std
        k = jnp.arange(readout.shape[0])
        m = (readout.shape[0] - k0) // nb
        idx = jnp.where((k >= k0) & (k < k0 + nb * m), (k - k0) // jnp.maximum(m, 1), nb)
        blk = jax.ops.segment_sum(readout, idx, num_segments=nb + 1)[:nb] / m
        bm = jnp.std(blk, axis=0, ddof=1) / jnp.sqrt(nb)
        quiet = iq <= calibrate.QUIET_MAX
        bias = jnp.where(quiet, c_ref.T @ eps, window)
        var = jnp.diag(c_ref.T @ cov @ c_ref)
        return bias, jnp.where(quiet, var, bm**2)

    return jax.vmap(one)(k1, k2, k3, k0)


def _mesh_put(arrs, n_dev):
    """Lay the gain-axis arrays (NumPy) out over the devices (1-D mesh, axis 'g'), straight
    from host memory (an array already on one device would be resliced by small compiled
    programs, ~0.07 s in a fresh process)."""
    from jax.sharding import AxisType, NamedSharding, PartitionSpec

    if n_dev == 1:
        return arrs
    # Auto axes: XLA propagates the layout through the scan (data-parallel, no collectives)
    mesh = jax.make_mesh((n_dev,), ("g",), axis_types=(AxisType.Auto,))
    sh = NamedSharding(mesh, PartitionSpec("g"))
    return [jax.device_put(a, sh) for a in arrs]


def host_workers(n_sets: int, min_width: int = 256) -> int:
    """Batches of a sweep to run side by side (module docstring): on a single CPU device one
    per core, as many as leave each at least `min_width` gain sets (a narrower batch spends
    more of its step on per-kernel overhead); else 1 (several devices share the work by
    sharding, and a GPU runs one wide batch)."""
    if jax.device_count() > 1 or jax.default_backend() != "cpu":
        return 1
    # the cores this process may run on (a container's cpuset), not the host's count
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return max(1, min(cores or 1, n_sets // min_width))


def sweep_log(
    dtheta,
    dv,
    dt: float,
    *,
    llh,
    heading_ref_rad: float,
    gains: np.ndarray,
    align_s: float,
    control_s: float,
    settle_s: float | None = None,
    readout: str = "window",
    chunk: int | None = None,
    workers: int | None = None,
    what: str = "record",
    progress: bool | None = None,
):
    """Calibrate one stationary log for every gain set of `gains` (n, 3) [K1 1/s, K2 rad/s
    per m/s, K3 1/s] (module docstring).

    settle_s: start of the window average (default: five time constants of each gain set's
    slowest loop, `calibrate.default_settle_s`, capped at control_s / 2); readout "window" or
    "optimal"; chunk: gain sets per compiled batch (default: the gain sets split evenly over
    the workers, at most 1024; rounded up to a multiple of the device count); workers:
    batches run side by side in host threads (default `host_workers`); progress: tqdm bar
    (default: when stderr is a terminal).

    **Returns:** (bias (n, 3), std (n, 3)) [rad/s], RFU body axes (NumPy).
    """
    if readout not in calibrate.READOUTS:
        raise InputError(f"{what}: unknown read-out {readout!r}; use --readout window or optimal")
    gains = np.asarray(gains, dtype=float).reshape(-1, 3)
    llh = np.asarray(llh, dtype=np.float64)  # NumPy: no eager JAX kernels before the run
    lat, alt = float(llh[0]), float(llh[2])
    n_align, n_ctrl = int(round(align_s / dt)), int(round(control_s / dt))
    if align_s <= 0 or control_s <= 0:
        raise InputError(f"{what}: --align-s and --control-s must be positive")
    if n_align + n_ctrl > dtheta.shape[0]:
        raise InputError(
            f"{what}: record of {dtheta.shape[0] * dt:.1f} s is shorter than align {align_s:g} s"
            f" + control {control_s:g} s; give a longer log or shorter windows"
        )
    if settle_s is not None and not 0.0 <= settle_s < control_s - 10 * dt:
        raise InputError(
            f"{what}: --settle-s {settle_s:g} leaves no averaging window in --control-s "
            f"{control_s:g}"
        )
    seg = slice(0, n_align + n_ctrl)
    checks.check_stationary(dtheta[seg], dv[seg], dt, lat, alt, what)
    dv_align, heading = np.asarray(dv[:n_align]), np.float64(heading_ref_rad)
    # device_put, not jnp.asarray: that compiles a copy program (0.06 s of a fresh process)
    dth_c = jax.device_put(np.asarray(dtheta[n_align : n_align + n_ctrl]))
    dv_c = jax.device_put(np.asarray(dv[n_align : n_align + n_ctrl]))

    if settle_s is None:
        settle = default_settle(gains, lat, alt, control_s)
    else:
        settle = np.full(gains.shape[0], float(settle_s))
    k0 = np.ceil(settle / dt - 1e-9).astype(np.int64)

    n_white, q_quant = calibrate.fit_noise(
        np.asarray(dtheta[seg]) / dt, dt, max((n_ctrl * dt) / 4.0, dt)
    )
    if readout == "optimal":
        n_acc, _ = calibrate.fit_noise(np.asarray(dv[seg]) / dt, dt, max(n_ctrl * dt / 4.0, dt))

    n_dev = jax.device_count()
    n = gains.shape[0]
    workers = host_workers(n) if workers is None else int(workers)
    if workers < 1 or (chunk is not None and chunk < 1):
        raise InputError(f"{what}: chunk and workers must be >= 1, got {chunk}, {workers}")
    if chunk is None:
        chunk = min(1024, int(np.ceil(n / workers)))
    chunk = int(np.ceil(min(chunk, n) / n_dev) * n_dev)
    bias, std = np.zeros((n, 3)), np.zeros((n, 3))
    level = (dv_align, heading, llh)
    starts = range(0, n, chunk)

    def batch_args(i):
        j = min(i + chunk, n)
        pad = chunk - (j - i)
        gk = np.concatenate([gains[i:j], np.repeat(gains[j - 1 : j], pad, axis=0)])
        kk = np.concatenate([k0[i:j], np.repeat(k0[j - 1 : j], pad)])
        k1, k2, k3, kj = _mesh_put([gk[:, 0], gk[:, 1], gk[:, 2], kk], n_dev)
        if readout == "window":
            return (*level, dth_c, dv_c, dt, k1, k2, k3, kj)
        return (*level, dth_c, dv_c, dt, k1, k2, k3, n_white**2, n_acc**2, kj)

    # traced and compiled once, before the batches run (side by side in `workers` threads)
    program = (_chunk_window if readout == "window" else _chunk_optimal).compile(*batch_args(0))

    def run_batch(i):
        return i, jax.tree.map(np.asarray, program(*batch_args(i)))

    from concurrent.futures import ThreadPoolExecutor

    from tqdm.auto import tqdm

    show = sys.stderr.isatty() if progress is None else progress
    bar = tqdm(total=len(starts), disable=not show, desc="sweep", unit="batch")
    with ThreadPoolExecutor(max_workers=workers) as pool:
        for i, out in pool.map(run_batch, starts):
            j = min(i + chunk, n)
            kk = k0[i:j]
            if readout == "window":
                bias[i:j] = out[: j - i] / (n_ctrl - kk)[:, None]
                t_avg = (n_ctrl - kk) * dt
                std[i:j] = calibrate.window_mean_std(
                    n_white[None, :], q_quant[None, :], t_avg[:, None]
                )
            else:
                b, v = out
                bias[i:j] = b[: j - i]
                std[i:j] = np.sqrt(v[: j - i] + 2 * q_quant**2 / (n_ctrl * dt) ** 2)
            bar.update()
    bar.close()
    return bias, std


def sweep_seeds(gains: np.ndarray, settle_s: float, setup, n_seeds: int, key, chunk: int = 16):
    """Read-out errors over gain sets x noise seeds of simulated benches (`tune.monte_carlo`,
    common random numbers: the same seeds for every gain set), in batches of `chunk` gain
    sets, every batch as wide (the last one padded): the program compiles once (a 7 x 7 grid
    of 12 seeds, the quick notebook 04: 17.3 -> 10.8 s in a fresh process, the same values).
    (Host threads, as `sweep_log` runs its batches, gained 7 %: each batch re-traces the
    vmap in Python.)

    **Returns:** errors (n, n_seeds, 3) [rad/s]."""
    from . import tune

    gains = np.asarray(gains, dtype=float).reshape(-1, 3)
    n = gains.shape[0]
    chunk = max(1, min(int(chunk), n))
    f = lambda a, b, c: tune.monte_carlo(control.Gains(a, b, c), settle_s, setup, n_seeds, key)
    out = []
    for i in range(0, n, chunk):
        g = gains[i : i + chunk]
        g = np.concatenate([g, np.repeat(g[-1:], chunk - g.shape[0], axis=0)])
        e = jax.vmap(f)(*(jnp.asarray(g[:, m]) for m in range(3)))
        out.append(np.asarray(e)[: min(chunk, n - i)])
    return np.concatenate(out)


__all__ = ["parse_range", "grid", "sweep_log", "sweep_seeds"]

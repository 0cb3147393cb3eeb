"""Batch sweeps of the control-rate calibration over gain grids, on every device of one or
many processes.

`sweep_log` calibrates one recorded log for every gain set of a grid: the leveling is done
once, then the control run is vmapped over the gain sets in chunks (a tqdm progress bar,
quiet when stderr is not a terminal). `sweep_seeds` does the same over gain grids x noise
seeds of simulated benches (`tune.monte_carlo`).

Devices of one process. On several local devices (GPUs, or `binscal sweep --cpu-devices N`)
each chunk is laid out over them with `jax.sharding` (a 1-D mesh over the gain axis:
data-parallel, no communication). On one CPU device the batches run side by side instead,
one host thread each (`host_workers`: one per core): XLA:CPU runs each of the step's kernels
on one core, and two executions of one compiled program from two threads run on two cores,
while the program compiled for one device compiles faster than a sharded one.

The rest of this module's notes (derivation, choices): docs/modules.md, section
`binscal_jax.tuning.sweep`.
"""

import os
import sys
import threading
from concurrent.futures import Future, ThreadPoolExecutor

import jax
import jax.numpy as jnp
import numpy as np

from ..calib import calibrate, checks
from ..errors import InputError
from ..nav import align, control, earth, rotations, sins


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


def default_settle(gains: np.ndarray, lat, alt, control_s: float, dt: float) -> np.ndarray:
    """The sweep's settle time per gain set of `gains` (n, 3) [s]: `calibrate.default_settle_s`
    of the loop sampled at dt, capped at half the control window (each gain set keeps a
    window to average)."""
    g = np.asarray(gains, dtype=float).reshape(-1, 3)
    g = control.gains(g[:, 0], g[:, 1], g[:, 2])
    return calibrate.default_settle_s(g, lat, alt, dt=dt, cap_s=0.5 * control_s)


class WindowSum(sins.Accumulate):
    """Sum of the read-out b_k = C_bn(q_k) omega_c_k over the intervals k >= k0 (the window
    of the paper's average), carried through `sins.run` (no per-step output)."""

    k0: jax.Array

    def __call__(self, k, state, omega_c_n):
        # C_bn w = C_nb^T w, written out on components (no dot, no transpose: in the vmapped
        # scan body a dot is a library call per step; see `rotations` on components)
        c, w = rotations.dcm_from_quat_t(state.q_nb), omega_c_n
        b = [c[0][i] * w[0] + c[1][i] * w[1] + c[2][i] * w[2] for i in range(3)]
        return control.in_window(k, self.k0) * jnp.stack(b)


def _window_sum(state0, dth, dv, dt, gains, c_ref, k0):
    """`WindowSum` of the control run of one gain set: one output row for the whole run."""
    # traced straight into the vmapped chunk program (`sins.run_unjitted`)
    out = sins.run_unjitted(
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


# XLA:CPU compiles the sweep's programs with its older elemental IR emitter: the fusion
# emitters (XLA's default) compile this long scan body slower, for the same run time and
# the same values to the last bit (benchmarks/RESULTS.md). Its LLVM code in four parts
# generated side by side: since the log's read left the critical path (~0.05 s), a cold
# `binscal sweep` waits for the chunk program's compile, and the split shortens that wait
# on two cores against one part (the same values to the bit; benchmarks/RESULTS.md). A JAX
# or XLA that no longer knows an option compiles without them (`_Program`).
_COMPILER_OPTIONS = {
    "xla_cpu_use_fusion_emitters": False,
    "xla_cpu_parallel_codegen_split_count": 4,
}


class _Program:
    """`jax.jit(fun)` with `_COMPILER_OPTIONS`, falling back to a plain `jax.jit` where the
    installed JAX or XLA does not take them (an unknown option is refused at compile time).
    `compile(*args)` returns the compiled program for arguments shaped like these (traced and
    compiled once, then callable from any thread). `compile_early(*args)` starts that work
    before the arguments exist (shapes are enough): the trace and lowering in the caller's
    thread, the XLA compile in a thread of its own, which a later `compile` with arguments
    of the same signature (`_signature`) waits for instead of compiling again."""

    def __init__(self, fun):
        self.plain = jax.jit(fun)
        try:
            self.use = jax.jit(fun, compiler_options=_COMPILER_OPTIONS)
        except TypeError:  # a JAX without compiler_options
            self.use = self.plain
        self._early = {}  # _signature(args) -> Future of the compiled program

    def compile(self, *args):
        early = self._early.pop(_signature(args), None)
        if early is not None:
            return early.result()
        return self._compile(self.use.lower(*args), args)

    def _compile(self, lowered, args):
        try:
            return lowered.compile()
        except jax.errors.JaxRuntimeError as e:
            if self.use is self.plain or "compile option" not in str(e):
                raise
            self.use = self.plain
            return self.plain.lower(*args).compile()

    def compile_early(self, *args) -> bool:
        """Trace and lower here for arguments shaped like `args` (arrays or
        `jax.ShapeDtypeStruct`s; the part that holds the GIL), then compile in a new daemon
        thread (XLA releases the GIL, so the caller's thread goes on meanwhile). False, and
        nothing started, where tracing fails: the later `compile` then meets the error
        itself, at the point where it is reported today."""
        try:
            lowered = self.use.lower(*args)
        except Exception:
            return False
        done = Future()

        def work():
            try:
                done.set_result(self._compile(lowered, args))
            except BaseException as e:
                done.set_exception(e)

        self._early[_signature(args)] = done
        threading.Thread(target=work, name="compile-early", daemon=True).start()
        return True


def _signature(args) -> tuple:
    """What a compiled program depends on of its arguments: their tree structure and, per
    leaf, shape, dtype, weak type (a Python float is weak) and the number of devices it is
    laid out over (an array on one device and a shape alone give the same program)."""
    leaves, tree = jax.tree.flatten(args)

    def leaf(x):
        a = jax.typeof(x)
        sharding = getattr(x, "sharding", None)
        return a.shape, a.dtype, a.weak_type, 1 if sharding is None else sharding.num_devices

    return tree, tuple(leaf(x) for x in leaves)


# The chunk programs take the leveling's result (state0, c_ref) as inputs: the leveling is a
# program of its own, compiled and run in a second thread while this one compiles the chunk
# program (XLA compiles with the GIL released), and its result also serves the transient
# correction afterwards. It compiles with `_COMPILER_OPTIONS` as well (in half the time of
# XLA's default emitters, the same values to the last bit: benchmarks/RESULTS.md).
_level = _Program(align.align_reference)


def _per_set(state0, k1):
    """state0 repeated for each gain set of a chunk (k1's axis): vmapped over these, the
    scans' initial carries are batched from the start, so that JAX batches their bodies
    once instead of again after finding the carries batched (a shorter trace; the same
    program, since the batched scan would broadcast the carry itself)."""
    return jax.tree.map(lambda x: jnp.broadcast_to(x, k1.shape + x.shape), state0)


@_Program
def _chunk_window(state0, c_ref, dth, dv, dt, k1, k2, k3, k0):
    f = lambda s, a, b, c, k: _window_sum(s, dth, dv, dt, control.Gains(a, b, c), c_ref, k)
    return jax.vmap(f)(_per_set(state0, k1), k1, k2, k3, k0)


def _mesh_put(arrs, n_dev):
    """Lay the gain-axis arrays (NumPy) out over this process's devices (1-D mesh, axis
    'g'), straight from host memory (an array already on one device would be resliced by
    small compiled programs, each one more compile in a fresh process)."""
    from jax.sharding import AxisType, NamedSharding, PartitionSpec

    if n_dev == 1:
        return arrs
    # Auto axes: XLA propagates the layout through the scan (data-parallel, no collectives);
    # local devices only: across processes the grid is split by `process_rows`
    mesh = jax.make_mesh((n_dev,), ("g",), axis_types=(AxisType.Auto,), devices=jax.local_devices())
    sh = NamedSharding(mesh, PartitionSpec("g"))
    return [jax.device_put(a, sh) for a in arrs]


def host_workers(n_sets: int, min_width: int = 256) -> int:
    """Batches of a sweep to run side by side (module docstring): on a single CPU device one
    per core, as many as leave each at least `min_width` gain sets (a narrower batch spends
    more of its step on per-kernel overhead); else 1 (several devices share the work by
    sharding, and a GPU runs one wide batch)."""
    if jax.local_device_count() > 1 or jax.default_backend() != "cpu":
        return 1
    # the cores this process may run on (a container's cpuset), not the host's count
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return max(1, min(cores or 1, n_sets // min_width))


def join(
    coordinator: str | None = None,
    num_processes: int | None = None,
    process_id: int | None = None,
    *,
    timeout_s: float = 120.0,
) -> tuple[int, int]:
    """Join the processes of one sweep through JAX's own runtime (`jax.distributed`).

    `jax.distributed.initialize` with CPU collectives by gloo (the gather of `sweep_log`
    runs on the CPU as on accelerators), then the backend is started, so that its topology
    exchange (every process waits for all) is behind us before any process can fail on its
    input. Arguments left None are detected by JAX from the cluster's environment (SLURM,
    Open MPI, ...; there a process gets the GPU of its local rank); with all three given
    nothing is detected and the process keeps every device it sees.
    Every wait of the runtime is bounded by `timeout_s`: joining (the others must join
    within it), the heartbeats (a process silent for that long counts as dead, and the
    runtime ends the others) and the shutdown barrier of `leave`.

    **Arguments:**

    - coordinator: "HOST:PORT" of process 0, reachable by every process
    - num_processes: how many processes take part
    - process_id: this process's index, 0 to num_processes - 1
    - timeout_s: the bound on each wait above [s]

    **Returns:** (process_id, num_processes) as the runtime sees them.
    """
    t = max(1, int(np.ceil(timeout_s)))
    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    given = None not in (coordinator, num_processes, process_id)
    try:
        jax.distributed.initialize(
            coordinator,
            num_processes,
            process_id,
            # all three given: no detection, which would also hand a process under SLURM
            # only the GPU of its local rank (one process per node keeps all its GPUs)
            cluster_detection_method="deactivate" if given else None,
            initialization_timeout=t,
            heartbeat_timeout_seconds=t,
            shutdown_timeout_seconds=t,
        )
    except ValueError as e:  # no cluster detected, or inconsistent numbers
        raise InputError(
            f"no cluster to join ({str(e).rstrip('.')}): give --coordinator HOST:PORT "
            "--num-processes N --process-id I, or run --distributed under SLURM or Open MPI"
        ) from None
    jax.devices()
    return jax.process_index(), jax.process_count()


def leave() -> None:
    """End this process's part in a run of several processes (`jax.distributed.shutdown`:
    a barrier of every process, bounded by `join`'s timeout); nothing in one process."""
    if jax.process_count() > 1:
        jax.distributed.shutdown()


def process_rows(n: int) -> slice:
    """This process's share of n rows: contiguous slices of ceil(n / processes) rows in
    process order (the last ones shorter or empty), all of them in one process."""
    p, m = jax.process_index(), -(-n // jax.process_count())
    return slice(min(p * m, n), min((p + 1) * m, n))


def error_line(error: BaseException) -> str:
    """One line for an error: an `InputError`'s message, else the exception's type and the
    first line of its message."""
    if isinstance(error, InputError):
        return str(error).splitlines()[0] if str(error) else "error"
    return f"{type(error).__name__}: {error}".splitlines()[0]


_AGREE_BYTES = 256  # status byte + the message, UTF-8, cut to fit


def agree(error: BaseException | None = None, what: str = "") -> None:
    """Tell every process whether this one's part succeeded, and learn theirs.

    A collective (`multihost_utils.process_allgather` of a fixed-size status): every process
    of the run calls it at the same point of its work, with the error it met or None, so
    that a failure anywhere stops every process with one line instead of leaving them
    waiting in a later gather. Nothing in one process.

    **Arguments:**

    - error: what this process met, or None when its part succeeded
    - what: words after "process I of N failed" in the message (e.g. " in the sweep")

    **Returns:** None when every part succeeded, and on a process that failed (its caller
    raises its own error). **Raises:** `InputError` naming the first process that failed
    and its message, on every process that did not.
    """
    n_proc = jax.process_count()
    if n_proc == 1:
        return
    from jax.experimental import multihost_utils

    status = np.zeros(_AGREE_BYTES, np.uint8)
    if error is not None:
        text = error_line(error).encode()[: _AGREE_BYTES - 1]
        status[0] = 1
        status[1 : 1 + len(text)] = np.frombuffer(text, np.uint8)
    every = np.asarray(multihost_utils.process_allgather(status))
    failed = np.flatnonzero(every[:, 0])
    if error is None and failed.size:
        i = int(failed[0])
        text = bytes(every[i, 1:]).rstrip(b"\0").decode(errors="replace")
        raise InputError(f"process {i} of {n_proc} failed{what}: {text}")


def across_processes(fun, n: int, what: str = ""):
    """Run `fun` on this process's rows and gather every process's rows.

    `fun(rows)` (rows a slice of range(n), `process_rows`) returns a tuple of NumPy arrays
    with len(rows) rows each (shape (len(rows), ...), the same trailing shapes and dtypes on
    every process, also for an empty slice). Each process runs it on its own devices; then
    `agree`, and the rows are gathered with `multihost_utils.process_allgather` (each slice
    padded to the longest). In one process: `fun(slice(0, n))`.

    **Returns:** the tuple of arrays with all n rows, in order, on every process.
    """
    n_proc = jax.process_count()
    if n_proc == 1:
        return fun(slice(0, n))
    from jax.experimental import multihost_utils

    try:
        out = tuple(np.asarray(o) for o in fun(process_rows(n)))
    except BaseException as e:
        agree(e, what)
        raise
    agree(None, what)
    m = -(-n // n_proc)
    pad = [np.concatenate([o, np.zeros((m - o.shape[0], *o.shape[1:]), o.dtype)]) for o in out]
    every = multihost_utils.process_allgather(tuple(pad))
    return tuple(np.asarray(e).reshape(n_proc * m, *e.shape[2:])[:n] for e in every)


def _batching(n: int, chunk: int | None, workers: int | None, what: str) -> tuple[int, int]:
    """(workers, chunk) of a sweep of n >= 1 gain sets on this process's devices (the
    defaults of `sweep_log`)."""
    n_dev = jax.local_device_count()
    workers = host_workers(n) if workers is None else int(workers)
    if workers < 1 or (chunk is not None and chunk < 1):
        raise InputError(f"{what}: chunk and workers must be >= 1, got {chunk}, {workers}")
    if chunk is None:
        chunk = min(1024, int(np.ceil(n / workers)))
    return workers, int(np.ceil(min(chunk, n) / n_dev) * n_dev)


def _chunk_args(level, dth, dv, dt, gains, k0):
    """The arguments of the chunk program (`_chunk_window`): the leveling's result, the
    control window's increments, one chunk's gains (k1, k2, k3) and window starts."""
    return (*level, dth, dv, dt, *gains, k0)


def compile_early(
    dt: float,
    *,
    n_sets: int,
    align_s: float,
    control_s: float,
    readout: str = "window",
    chunk: int | None = None,
    workers: int | None = None,
) -> bool:
    """Start compiling the programs that `sweep_log` will run (the leveling and the chunk
    program), before the log is read.

    Their shapes follow from the sampling interval, the windows and the number of gain sets
    alone, so a caller that knows dt beforehand (a log's sidecar declares its rate) can have
    them traced and lowered now and compiled in threads of their own
    (`_Program.compile_early`) while it reads and checks the log; the `sweep_log` call with
    the same dt, windows, readout, chunk and workers and n_sets gain sets (this process's
    share) then takes these programs instead of compiling them. Any other call compiles its
    own, as without this: the values are the same either way. One CPU or accelerator device
    only (a sharded chunk program is compiled by `sweep_log` itself).

    **Returns:** whether a compile was started (False where the arguments do not make a
    sweep; `sweep_log` then reports what is wrong).
    """
    if readout != "window" or n_sets < 1 or jax.local_device_count() > 1:
        return False  # the optimal read-out compiles no chunk program (one fit a log)
    n_align, n_ctrl = int(round(align_s / dt)), int(round(control_s / dt))
    if n_align < 1 or n_ctrl < 1:
        return False
    try:
        _, chunk = _batching(n_sets, chunk, workers, "")
    except InputError:
        return False
    shape = lambda *s, dtype=np.float64: jax.ShapeDtypeStruct(s, dtype)
    llh = np.zeros(3)
    level_args = (shape(n_align, 3), np.float64(0.0), llh)
    if not _level.compile_early(*level_args):
        return False
    level = jax.eval_shape(align.align_reference, *level_args)
    g = (shape(chunk),) * 3
    args = _chunk_args(level, shape(n_ctrl, 3), shape(n_ctrl, 3), float(dt), g,
                       shape(chunk, dtype=np.int64))  # fmt: skip
    return _chunk_window.compile_early(*args)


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
    return_settle: bool = False,
):
    """Calibrate one stationary log for every gain set of `gains` (n, 3) [K1 1/s, K2 rad/s
    per m/s, K3 1/s] (module docstring).

    In a run of several processes (after `join`, or any `jax.distributed.initialize`) every
    process calls it with the same arguments: each sweeps its own slice of the grid
    (`process_rows`) and every one returns the whole result. A process whose slice fails
    raises its own error, and every other process an `InputError` naming it (`agree`).

    **Arguments:**

    - dtheta, dv: the log's increments (m, 3) [rad, m/s], RFU body axes
    - dt: sampling interval [s]
    - llh: latitude, longitude [rad], height [m]
    - heading_ref_rad: the bench's heading [rad]
    - gains: (n, 3) gain sets
    - align_s, control_s: leveling and control windows [s]
    - settle_s: start of the window average [s] (default: `default_settle`, five time
      constants of each gain set's slowest loop sampled at dt, capped at control_s / 2)
    - readout: "window" or "optimal" (the posterior of the record's fitted model, which does
      not depend on the gains: one `calibrate_control` fit a log, its row for every set)
    - chunk: gain sets per compiled batch (default: the process's gain sets split evenly
      over the workers, at most 1024; rounded up to a multiple of the local device count)
    - workers: batches run side by side in host threads (default `host_workers`)
    - what: the name of the record in error messages
    - progress: tqdm bar (default: when stderr is a terminal, on process 0)
    - return_settle: also return the settle time of each gain set [s] (settle_s, or the
      default the sweep computed), so that a caller need not compute it again

    **Returns:** (bias (n, 3), std (n, 3)) [rad/s], RFU body axes (NumPy); with
    `return_settle`, (bias, std, settle (n,)).
    """
    gains = np.asarray(gains, dtype=float).reshape(-1, 3)
    kw = dict(llh=llh, heading_ref_rad=heading_ref_rad, align_s=align_s, control_s=control_s)
    kw |= dict(settle_s=settle_s, readout=readout, chunk=chunk, workers=workers, what=what)
    kw |= dict(progress=progress)
    out = across_processes(
        lambda rows: _sweep_log(dtheta, dv, dt, gains=gains[rows], **kw), gains.shape[0]
    )
    return out if return_settle else out[:2]


def _sweep_log(
    dtheta,
    dv,
    dt,
    *,
    llh,
    heading_ref_rad,
    gains,
    align_s,
    control_s,
    settle_s,
    readout,
    chunk,
    workers,
    what,
    progress,
):
    """`sweep_log` on this process's devices for the gain sets `gains` (n, 3), n >= 0:
    (bias, std, settle)."""
    if readout not in calibrate.READOUTS:
        raise InputError(f"{what}: unknown read-out {readout!r}; use --readout window or optimal")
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
    if gains.shape[0] == 0:  # a process with no share of a grid smaller than the processes
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)
    if readout == "optimal":  # the posterior does not depend on the gains: one fit a log
        r = calibrate.calibrate_control(
            dtheta[seg], dv[seg], dt, llh=llh, heading_ref_rad=float(heading_ref_rad),
            align_s=align_s, control_s=control_s, readout="optimal", what=what,
        )  # fmt: skip
        n = gains.shape[0]
        rep = lambda x: np.repeat(np.asarray(x)[None, :], n, axis=0)  # noqa: E731
        return rep(r.bias_rad_s), rep(r.std_rad_s), np.zeros(n)
    dv_align, heading = np.asarray(dv[:n_align]), np.float64(heading_ref_rad)
    # device_put, not jnp.asarray: that compiles a copy program in a fresh process
    dth_c = jax.device_put(np.asarray(dtheta[n_align : n_align + n_ctrl]))
    dv_c = jax.device_put(np.asarray(dv[n_align : n_align + n_ctrl]))

    # The small jobs (the leveling, the default settle times, the window read-out's
    # transient correction in NumPy) run in a second thread, in this order, while this one
    # compiles the chunk program: XLA compiles with the GIL released, and only the shapes of
    # the leveling's result and of k0 enter the chunk program.
    def level_and_settle():
        level = _level.compile(dv_align, heading, llh)(dv_align, heading, llh)
        if settle_s is None:
            settle = default_settle(gains, lat, alt, control_s, dt)
        else:
            settle = np.full(n, float(settle_s))
        return level, settle, control.window_start(settle, dt).astype(np.int64)

    def transient_map():  # the window read-out's correction, C_bn (I + M)^-1 C_nb per set
        (_, c_ref), settle, _ = first.result()
        g = control.Gains(*(np.asarray(gains[:, i], dtype=np.float64) for i in range(3)))
        win = calibrate.Window(dt, align_s, control_s, settle)  # its k0: the k0 of the run
        return calibrate.window_correction(g, c_ref, earth.Site(lat, alt), win)

    n = gains.shape[0]
    aside = ThreadPoolExecutor(max_workers=1)  # runs its jobs in order, in one thread
    first = aside.submit(level_and_settle)
    transient = aside.submit(transient_map)
    aside.shutdown(wait=False)  # no more jobs; the thread ends when these are done
    level_shapes = jax.eval_shape(align.align_reference, dv_align, heading, llh)

    n_white, q_quant = calibrate.fit_noise(
        np.asarray(dtheta[seg]) / dt, dt, max((n_ctrl * dt) / 4.0, dt)
    )

    n_dev = jax.local_device_count()
    workers, chunk = _batching(n, chunk, workers, what)
    bias, std = np.zeros((n, 3)), np.zeros((n, 3))
    starts = range(0, n, chunk)

    def batch_args(level, i, k0):
        j = min(i + chunk, n)
        pad = chunk - (j - i)
        gk = np.concatenate([gains[i:j], np.repeat(gains[j - 1 : j], pad, axis=0)])
        kk = np.concatenate([k0[i:j], np.repeat(k0[j - 1 : j], pad)])
        k1, k2, k3, kj = _mesh_put([gk[:, 0], gk[:, 1], gk[:, 2], kk], n_dev)
        return _chunk_args(level, dth_c, dv_c, dt, (k1, k2, k3), kj)

    # traced and compiled once, before the batches run (side by side in `workers` threads);
    # by `compile_early` where the caller started it before the log was read
    program = _chunk_window.compile(*batch_args(level_shapes, 0, np.zeros(n, np.int64)))
    level, settle, k0 = first.result()

    def run_batch(i):
        return i, jax.tree.map(np.asarray, program(*batch_args(level, i, k0)))

    from tqdm.auto import tqdm

    show = sys.stderr.isatty() and jax.process_index() == 0 if progress is None else progress
    bar = tqdm(total=len(starts), disable=not show, desc="sweep", unit="batch")
    with ThreadPoolExecutor(max_workers=workers) as pool:
        for i, out in pool.map(run_batch, starts):
            j = min(i + chunk, n)
            kk = k0[i:j]
            bias[i:j] = out[: j - i] / (n_ctrl - kk)[:, None]
            t_avg = (n_ctrl - kk) * dt
            std[i:j] = calibrate.window_mean_std(n_white[None, :], q_quant[None, :], t_avg[:, None])
            bar.update()
    bar.close()
    # the read-out calibrate gives: corrected by (I + M)^-1
    t = transient.result()
    bias = np.einsum("nij,nj->ni", t, bias)
    std = np.sqrt(np.einsum("nij,nj->ni", t**2, std**2))  # independent axes' noise
    return bias, std, np.asarray(settle, dtype=float)


def sweep_seeds(gains: np.ndarray, settle_s: float, setup, n_seeds: int, key, chunk: int = 16):
    """Read-out errors over gain sets x noise seeds of simulated benches (`tune.monte_carlo`,
    common random numbers: the same seeds for every gain set).

    The gain sets run in batches of `chunk`, every batch as wide (the last one padded), so
    that the Monte Carlo program compiles once. Batches run one after the other: each batch
    traces the vmap in Python again, so host threads gain little here. In a run of several
    processes every process calls it with the same arguments, sweeps its own slice of the
    gain sets (`process_rows`) and returns the whole result (`sweep_log` says how a failure
    is shared).

    **Arguments:**

    - gains: (n, 3) gain sets [K1 1/s, K2 rad/s per m/s, K3 1/s]
    - settle_s: start of the window average [s]
    - setup: `tune.Setup` of the simulated benches
    - n_seeds: benches per gain set
    - key: JAX random key (the same benches for every gain set and every process)
    - chunk: gain sets per batch

    **Returns:** errors (n, n_seeds, 3) [rad/s] (estimate - effective bias).
    """
    gains = np.asarray(gains, dtype=float).reshape(-1, 3)
    f = lambda rows: (_sweep_seeds(gains[rows], settle_s, setup, n_seeds, key, chunk),)
    return across_processes(f, gains.shape[0])[0]


def _sweep_seeds(gains, settle_s, setup, n_seeds, key, chunk):
    from . import tune

    n = gains.shape[0]
    if n == 0:
        return np.zeros((0, n_seeds, 3))
    chunk = max(1, min(int(chunk), n))
    f = lambda a, b, c: tune.monte_carlo(control.Gains(a, b, c), settle_s, setup, n_seeds, key)
    out = []
    for i in range(0, n, chunk):
        g = gains[i : i + chunk]
        g = np.concatenate([g, np.repeat(g[-1:], chunk - g.shape[0], axis=0)])
        e = jax.vmap(f)(*(jnp.asarray(g[:, m]) for m in range(3)))
        out.append(np.asarray(e)[: min(chunk, n - i)])
    return np.concatenate(out)


__all__ = [
    "parse_range",
    "grid",
    "sweep_log",
    "compile_early",
    "sweep_seeds",
    "join",
    "leave",
    "process_rows",
    "agree",
    "across_processes",
    "error_line",
]

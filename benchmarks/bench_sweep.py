"""Benchmark of `binscal sweep`: a 32 x 32 gain sweep (1024 gain sets, 60 s control window at
100 Hz after 60 s leveling) of one simulated bench log.

1. Whole process (start-up, log reading, compile, run, CSV), five alternating runs of the
   plain vmapped script of the same computation (benchmarks/sweep_plain.py), `binscal
   sweep` with a warm compilation cache and `binscal sweep` with an empty one (cold, the
   first run in a fresh environment): medians, spread (min-max) and the ratio of each run to
   the plain run beside it. Every `binscal sweep` run is the real command (`cli.main` as a
   `binscal` process runs it) with JAX's compile-event listeners attached, so each run also
   says where its time went, as spans of its main thread that add up to its wall time:
   interpreter start (and teardown), imports, log reading, tracing, lowering to MLIR, the
   wait for the XLA compiles (which run beside the reading of the log), the run itself, the
   CSV, and the rest; and beside them the compiles' own durations (with the writing of their
   cache entries) or the reads of cached programs instead.
2. Config-steps per second after compile (gain sets x steps / median run time) on this
   machine's default backend (a GPU where one is at hand, else the CPU): on one device as
   one batch and as `binscal sweep` runs it (batches side by side in one thread per core on a
   CPU), and sharded over 2 CPU devices (each in its own process: the device count is fixed
   at start-up), against the plain script's computation after compile, in the same run.

    make bench      # or: .venv/bin/python benchmarks/bench_sweep.py [--runs N]
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable
GRID = ["--k1", "0.2:1.0:32", "--k2", "0.003:0.05:32", "--k3", "1"]

# A `binscal` process (cli.main with sys.argv, ending in os._exit) that records where its
# time goes, written as JSON to the file named by argv[1] from an atexit handler (cli.main
# runs those before it exits). The imports are timed by importing, before main, the modules
# that `binscal sweep` imports anyway, with the cyclic collector off as cli.main has it.
# The phases are spans of the main thread, which add up to the process's wall time: the
# XLA compiles run in threads of their own beside the main thread's reading of the log
# (`sweep.compile_early`), so what the main thread spends on them is the wait for their
# end ("compile wait"); the compiles' own durations, in whichever thread, are reported
# beside ("compile beside", "cache_read").
_PHASES = r"""
import gc, sys, threading, time
t0 = time.perf_counter()
gc.disable()
import atexit, json
import jax
import binscal_jax.cli.main as main
import binscal_jax.cli.sweep, binscal_jax.cli.calibrate, binscal_jax.tuning.sweep
import binscal_jax.io as bio, binscal_jax.tuning.sweep as sw
t_import = time.perf_counter()
ev, where, spans = {}, ["other"], {}
main_thread = lambda: threading.current_thread() is threading.main_thread()
def listen(event, duration, **kw):
    key = (where[0] if main_thread() else "beside", event.rsplit("/", 1)[-1])
    ev[key] = ev.get(key, 0.0) + duration
jax.monitoring.register_event_duration_secs_listener(listen)
def timed(owner, name, label):
    f = getattr(owner, name)
    def g(*a, **k):
        if not main_thread():
            return f(*a, **k)
        outer, t = where[0], time.perf_counter()
        where[0] = label
        try:
            return f(*a, **k)
        finally:
            spans[label] = spans.get(label, 0.0) + time.perf_counter() - t
            where[0] = outer
    setattr(owner, name, g)
timed(bio, "read_imu_log", "read")
timed(sw, "sweep_log", "sweep")
timed(sw._Program, "compile", "compile_wait")
timed(bio, "write_bytes_atomic", "write")
def report():
    total = time.perf_counter() - t0
    names = {"jaxpr_trace_duration": "trace", "jaxpr_to_mlir_module_duration": "lower",
             "backend_compile_duration": "compile", "cache_retrieval_time_sec": "cache_read"}
    on = lambda labels, e: sum(v for (w, k), v in ev.items() if k == e and w in labels)
    main_labels = ("other", "read", "sweep", "compile_wait", "write")
    out = dict(total_in_python=total, imports=t_import - t0, read=spans.get("read", 0.0),
               write=spans.get("write", 0.0))
    out["trace"] = on(main_labels, "jaxpr_trace_duration")
    out["lower"] = on(main_labels, "jaxpr_to_mlir_module_duration")
    # the main thread's own trace, lowering and compile inside the wait are counted there
    own = lambda labels: sum(on(labels, e) for e in names if e != "cache_retrieval_time_sec")
    out["compile_wait"] = spans.get("compile_wait", 0.0) - on(("compile_wait",),
        "jaxpr_trace_duration") - on(("compile_wait",), "jaxpr_to_mlir_module_duration")
    out["run"] = spans.get("sweep", 0.0) - spans.get("compile_wait", 0.0) - own(("sweep",))
    all_threads = tuple({w for w, _ in ev})
    out["cache_read"] = on(all_threads, "cache_retrieval_time_sec")
    # the compile event encloses a cache hit's read
    out["compile_beside"] = on(all_threads, "backend_compile_duration") - out["cache_read"]
    with open(path, "w") as f:
        json.dump(out, f)
atexit.register(report)
path, sys.argv = sys.argv[1], ["binscal", *sys.argv[2:]]
main.main()
"""
# main-thread spans (they add up to the wall time with "rest"), then the compiles beside
_ORDER = ("start", "imports", "read", "trace", "lower", "compile_wait", "run", "write")
_BESIDE = ("compile_beside", "cache_read")


def _run(cmd, env=None):
    t = time.perf_counter()
    subprocess.run(cmd, check=True, env=env, capture_output=True)
    return time.perf_counter() - t


def _sweep_phases(args, env, path):
    """One `binscal sweep` process with its phases: (wall [s], phases dict [s])."""
    t = _run([PY, "-c", _PHASES, str(path), *args], env)
    ph = json.loads(Path(path).read_text())
    ph["start"] = t - ph.pop("total_in_python")  # interpreter start-up and teardown
    ph["rest"] = t - sum(ph[k] for k in _ORDER)
    return t, ph


def _fmt(ts):
    return " ".join(f"{t:.2f}" for t in ts)


def _steps_per_s(log, n_dev, workers=None):
    code = f"""
import time, numpy as np
import binscal_jax as bj
log = bj.io.read_imu_log({str(log)!r})
g = bj.tuning.sweep.grid(np.linspace(0.2, 1, 32), np.geomspace(0.003, 0.05, 32), [1.0])
llh = np.array([np.radians(log.lat_deg), 0.0, log.alt_m])
f = lambda: bj.tuning.sweep.sweep_log(log.dtheta, log.dv, log.dt, llh=llh, heading_ref_rad=0.0,
    gains=g, align_s=60.0, control_s=60.0, settle_s=20.0, workers={workers})
f()
ts = []
for _ in range(3):
    t = time.perf_counter(); f(); ts.append(time.perf_counter() - t)
import jax
print(jax.device_count(), jax.default_backend(), sorted(ts)[1])
"""
    env = dict(os.environ, XLA_FLAGS=f"--xla_force_host_platform_device_count={n_dev}")
    env["PYTHONPATH"] = str(ROOT)
    out = subprocess.run([PY, "-c", code], check=True, env=env, capture_output=True, text=True)
    dev, backend, t = out.stdout.split()
    return int(dev), backend, 1024 * 6000 / float(t)


def _plain_steps_per_s(log):
    """The plain script's computation (benchmarks/sweep_plain.py), after compile, one device."""
    code = f"""
import sys, time, numpy as np
sys.path.insert(0, {str(ROOT / "benchmarks")!r})
import sweep_plain
run, _, _ = sweep_plain.build({str(log)!r}, 60.0, 60.0, 20.0)
np.asarray(run())
ts = []
for _ in range(3):
    t = time.perf_counter(); np.asarray(run()); ts.append(time.perf_counter() - t)
print(sorted(ts)[1])
"""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    out = subprocess.run([PY, "-c", code], check=True, env=env, capture_output=True, text=True)
    return 1024 * 6000 / float(out.stdout.split()[-1])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5, help="alternating runs (5)")
    ap.add_argument("--no-steps", action="store_true", help="skip the config-steps/s part")
    opts = ap.parse_args()
    sys.path.insert(0, str(ROOT))
    import jax

    import binscal_jax as bj

    tmp = Path(tempfile.mkdtemp(prefix="bench-sweep-"))
    log = tmp / "bench.csv.gz"
    b = bj.sim.simulate.bench(55.75, 37.62, 150.0)
    errs = bj.sim.simulate.bins_tek_errors(jax.random.key(0))
    t, th, dv = bj.sim.simulate.bench_record(b, 120.0, 100.0, errs, jax.random.key(1))
    meta = {"latitude_deg": 55.75, "longitude_deg": 37.62, "altitude_m": 150.0}
    bj.io.write_imu_log(log, t, th, dv, {**meta, "heading_deg": 0.0, "sample_rate_hz": 100.0})
    env = dict(os.environ, PYTHONPATH=str(ROOT), XDG_CACHE_HOME=str(tmp / "cache"))
    args = ["sweep", str(log), "--align-s", "60", "--control-s", "60", "--settle-s", "20"]
    args += [*GRID, "--out", str(tmp / "sweep.csv")]
    plain = [PY, str(ROOT / "benchmarks/sweep_plain.py"), str(log), "60", "60", "20"]
    plain += [str(tmp / "plain.csv")]
    _run([PY, "-m", "binscal_jax.cli", *args], env)  # fills the warm cache
    t_plain, warm, cold = [], [], []
    for i in range(opts.runs):  # alternating, so that a slow spell of the machine hits all three
        t_plain.append(_run(plain, env))
        warm.append(_sweep_phases(args, env, tmp / "warm.json"))
        cold_env = dict(env, XDG_CACHE_HOME=str(tmp / f"cold{i}"))
        cold.append(_sweep_phases(args, cold_env, tmp / "cold.json"))
    mp = statistics.median(t_plain)
    print(
        f"32 x 32 sweep, 60 s at 100 Hz, whole process ({opts.runs} alternating runs; "
        f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at the end):"
    )
    print(
        f"  plain vmapped script      median {mp:6.2f} s  spread {min(t_plain):.2f}-"
        f"{max(t_plain):.2f}  (runs {_fmt(t_plain)})"
    )
    for name, runs in (("warm cache", warm), ("cold cache", cold)):
        ts = [r[0] for r in runs]
        ratios = [p / s for p, s in zip(t_plain, ts)]
        print(
            f"  binscal sweep, {name} median {statistics.median(ts):6.2f} s  spread "
            f"{min(ts):.2f}-{max(ts):.2f}  (runs {_fmt(ts)})\n"
            f"      plain / sweep, run by run: {_fmt(ratios)}  (median "
            f"{statistics.median(ratios):.2f}x, worst {min(ratios):.2f}x)"
        )
        keys = [*_ORDER, "rest", *_BESIDE]
        med = {k: statistics.median(r[1][k] for r in runs) for k in keys}
        line = lambda ks: ", ".join(f"{k.replace('_', ' ')} {med[k]:.2f}" for k in ks)
        print(
            f"      where the time goes (medians [s], main thread): {line([*_ORDER, 'rest'])}"
            f"\n      beside it, in XLA's threads: {line(_BESIDE)}"
        )
    if opts.no_steps:
        return
    plain_rate = _plain_steps_per_s(log)
    print(f"  after compile, plain script:  {plain_rate / 1e6:6.2f} M config-steps/s")
    for n_dev, workers, how in (
        (1, 1, "one batch"),
        (1, None, "as binscal sweep"),
        (2, None, "sharded"),
    ):
        dev, backend, rate = _steps_per_s(log, n_dev, workers)
        if n_dev == 2 and backend != "cpu":
            continue  # XLA_FLAGS splits only the CPU
        print(
            f"  after compile, {dev} {backend} device(s), {how + ':':17s} {rate / 1e6:6.2f} M "
            f"config-steps/s   ({rate / plain_rate:.1f}x the plain script)"
        )


if __name__ == "__main__":
    main()

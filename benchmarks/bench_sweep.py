"""Benchmark of `binscal sweep`: a 32 x 32 gain sweep (1024 gain sets, 60 s control window at
100 Hz after 60 s leveling) of one simulated bench log.

1. Whole process (start-up, log reading, compile, run, CSV), median of 5, against the plain
   vmapped script of the same computation (benchmarks/sweep_plain.py), alternating in the
   same run; `binscal sweep` with a warm compilation cache and with an empty one (cold).
2. Config-steps per second after compile (gain sets x steps / median run time): on one CPU
   device as one batch and as `binscal sweep` runs it (batches side by side in one thread per
   core), and sharded over 2 CPU devices (each in its own process: the device count is fixed
   at start-up), against the plain script's computation after compile, in the same run.

    make bench      # or: .venv/bin/python benchmarks/bench_sweep.py
"""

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


def _run(cmd, env=None):
    t = time.perf_counter()
    subprocess.run(cmd, check=True, env=env, capture_output=True)
    return time.perf_counter() - t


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
print(jax.device_count(), sorted(ts)[1])
"""
    env = dict(os.environ, XLA_FLAGS=f"--xla_force_host_platform_device_count={n_dev}")
    env["PYTHONPATH"] = str(ROOT)
    out = subprocess.run([PY, "-c", code], check=True, env=env, capture_output=True, text=True)
    dev, t = out.stdout.split()
    return int(dev), 1024 * 6000 / float(t)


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
    sweep = [PY, "-m", "binscal_jax.cli", "sweep", str(log), "--align-s", "60", "--control-s"]
    sweep += ["60", "--settle-s", "20", *GRID, "--out", str(tmp / "sweep.csv")]
    plain = [PY, str(ROOT / "benchmarks/sweep_plain.py"), str(log), "60", "60", "20"]
    plain += [str(tmp / "plain.csv")]
    _run(sweep, env)  # fills the warm cache
    t_sweep, t_plain, t_cold = [], [], []
    for i in range(5):  # alternating, so that a slow spell of the machine hits all three
        t_plain.append(_run(plain, env))
        t_sweep.append(_run(sweep, env))
        t_cold.append(_run(sweep, dict(env, XDG_CACHE_HOME=str(tmp / f"cold{i}"))))
    ms, mp, mc = (statistics.median(t) for t in (t_sweep, t_plain, t_cold))
    print("32 x 32 sweep, 60 s at 100 Hz, whole process (median of 5; shared machine):")
    print(f"  plain vmapped script      {mp:6.2f} s   (runs {_fmt(t_plain)})")
    print(
        f"  binscal sweep, warm cache {ms:6.2f} s   ({mp / ms:.2f}x faster; runs {_fmt(t_sweep)})"
    )
    print(f"  binscal sweep, cold cache {mc:6.2f} s   ({mp / mc:.2f}x faster; runs {_fmt(t_cold)})")
    plain = _plain_steps_per_s(log)
    print(f"  after compile, plain script:  {plain / 1e6:6.2f} M config-steps/s")
    for n_dev, workers, how in (
        (1, 1, "one batch"),
        (1, None, "batches in threads"),
        (2, None, "sharded"),
    ):
        dev, rate = _steps_per_s(log, n_dev, workers)
        print(
            f"  after compile, {dev} device(s), {how + ':':19s} {rate / 1e6:6.2f} M config-steps/s"
            f"   ({rate / plain:.1f}x the plain script)"
        )


if __name__ == "__main__":
    main()

"""Whole-process benchmark: `binscal navigate` of a 4250 s, 100 Hz bench log (425 000 rows)
against a straightforward JAX script doing the same job (benchmarks/plain_navigate.py:
NumPy loadtxt, one lax.scan, np.savetxt), both as fresh processes, in the same run.

Runs, alternating, REPEATS times each: the script; `binscal navigate` with a warm persistent
compilation cache (the usual case from the second run on); and, once, with a cold cache and
with the cache off. Prints medians of the wall times and the ratio to the script. Also the
floor: `python -c "import jax"`. The log is simulated once into a temporary folder.

    make bench      # or: .venv/bin/python benchmarks/bench_navigate.py
"""

import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPEATS = 5
HERE = Path(__file__).resolve().parent
ROOT = HERE.parent


def _cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _wall(cmd, env, cpu=None) -> float:
    """Wall time of a fresh process; its user + system CPU time appended to `cpu`."""
    c, t = _cpu(), time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT)
    dt = time.perf_counter() - t
    if r.returncode != 0:
        sys.exit(f"bench_navigate: {' '.join(map(str, cmd))} failed:\n{r.stderr}")
    if cpu is not None:
        cpu.append(_cpu() - c)
    return dt


def main():
    py = sys.executable
    with tempfile.TemporaryDirectory(prefix="binscal-bench-") as tmp:
        tmp = Path(tmp)
        env = dict(os.environ, XDG_CACHE_HOME=str(tmp / "cache"), JAX_PLATFORMS="cpu")
        env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
        log = tmp / "bench.csv"
        sim = [py, "-m", "binscal_jax.cli", "simulate", "--out", log, "--duration", "4250",
               "--heading", "30", "--gyro-bias-deg-h", "10", "-5", "3",
               "--arw-deg-sqrt-h", "0.01", "--vrw-m-s-sqrt-h", "0.01"]  # fmt: skip
        print("bench_navigate: simulating the 425 000-row log ...", flush=True)
        _wall(sim, env)
        ours = [py, "-m", "binscal_jax.cli", "navigate", log, "--vertical", "hold",
                "--out", tmp / "nav.csv"]  # fmt: skip
        script = [py, HERE / "plain_navigate.py", log, tmp / "plain.csv"]
        t_import = _wall([py, "-c", "import jax"], env)
        t_cold = _wall(ours, env)  # fills the cache
        t_off = _wall(ours, dict(env, BINSCAL_NO_JIT_CACHE="1"))
        t_script, t_ours, t_dec = [], [], []
        c_script, c_ours, c_dec = [], [], []
        for _ in range(REPEATS):
            t_script.append(_wall(script, env, c_script))
            t_ours.append(_wall(ours, env, c_ours))
            t_dec.append(_wall([*ours, "--output-rate", "10"], env, c_dec))
        s, o, d = (statistics.median(x) for x in (t_script, t_ours, t_dec))
        cs, co, cd = (statistics.median(x) for x in (c_script, c_ours, c_dec))
        print(
            f"whole process, 425 000 rows in, navigation CSV out (median of {REPEATS}, "
            f"alternating; {os.cpu_count()} CPUs, possibly shared): wall [s], ratio to the "
            "script, CPU user+system [s]"
        )
        print(f"  python -c 'import jax' (floor)            {t_import:7.2f}")
        print(f"  plain JAX script (loadtxt, scan, savetxt)  {s:7.2f}  1.00x  cpu {cs:6.2f}")
        print(
            f"  binscal navigate, warm compile cache       {o:7.2f}  {o / s:4.2f}x  cpu {co:6.2f}"
        )
        print(
            f"  binscal navigate --output-rate 10, warm    {d:7.2f}  {d / s:4.2f}x  cpu {cd:6.2f}"
        )
        print(f"  binscal navigate, cold cache (once)        {t_cold:7.2f}  {t_cold / s:4.2f}x")
        print(f"  binscal navigate, cache off (once)         {t_off:7.2f}  {t_off / s:4.2f}x")


if __name__ == "__main__":
    main()

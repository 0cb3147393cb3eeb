"""Start-up of the `binscal` command: help without JAX, float64 whatever the import order."""

import os
import subprocess
import sys

import pytest

_PROBE = """
import runpy, sys
sys.argv = ["binscal", *{args!r}]
try:
    runpy.run_module("binscal_jax.cli", run_name="__main__")
except SystemExit as e:
    code = e.code
print("JAX" if "jax" in sys.modules else "NOJAX", code, file=sys.stderr)
"""


@pytest.mark.parametrize("args", [["--help"], ["sweep", "--help"], ["calibrate", "--help"]])
def test_help_imports_no_jax(args):
    # The issue: `binscal --help` took 1.96 s, all of it importing JAX for nothing.
    r = subprocess.run(
        [sys.executable, "-c", _PROBE.format(args=args)], capture_output=True, text=True
    )
    assert "usage: binscal" in r.stdout
    assert r.stderr.strip().splitlines()[-1] == "NOJAX 0", r.stderr


@pytest.mark.parametrize("jax_first", [False, True])
def test_the_package_gives_float64_whichever_is_imported_first(jax_first):
    # Earth rate 7e-5 rad/s against biases of 1e-7 rad/s: float32 is no navigation. The
    # package enables float64 before JAX's import or, after it, in JAX's configuration.
    order = "import jax; import binscal_jax" if jax_first else "import binscal_jax; import jax"
    code = f"{order}; import jax.numpy as jnp; print(jnp.zeros(1).dtype, jnp.asarray(1.0).dtype)"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert r.stdout.split() == ["float64", "float64"]


def test_a_binscal_process_flushes_its_output_and_keeps_its_compiled_programs(tmp_path):
    # A `binscal` process ends with os._exit (cli.py: the interpreter's teardown is 0.4 s of
    # a cold sweep). What must not be lost by it: stdout through a pipe (block-buffered),
    # the output file, and the compilation cache entries, readable by the next process.
    env = dict(os.environ, XDG_CACHE_HOME=str(tmp_path / "cache"), JAX_PLATFORMS="cpu")
    for name in ("BINSCAL_NO_JIT_CACHE", "PYTHONUNBUFFERED"):  # stdout block-buffered
        env.pop(name, None)
    exe = [sys.executable, "-m", "binscal_jax.cli"]
    log, nav = tmp_path / "bench.csv", tmp_path / "nav.csv"
    sim = [*exe, "simulate", "--duration", "5", "--out", str(log)]
    r = subprocess.run(sim, capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    # The second run is the same command with JAX's compilation-cache events written down
    # as they happen (one line each, appended and closed: the process ends with os._exit).
    events = tmp_path / "events.txt"
    probe = (
        "import runpy, sys, jax.monitoring\n"
        "def note(event, **kw):\n"
        "    if event.startswith('/jax/compilation_cache/'):\n"
        f"        with open({str(events)!r}, 'a') as f: f.write(event + '\\n')\n"
        "jax.monitoring.register_event_listener(note)\n"
        "sys.argv = ['binscal', *sys.argv[1:]]\n"
        "runpy.run_module('binscal_jax.cli', run_name='__main__')\n"
    )
    cache = tmp_path / "cache" / "binscal-jax" / "jax"
    outs, kept = [], []
    for first in (exe, [sys.executable, "-c", probe]):
        cmd = [*first, "navigate", str(log), "--out", str(nav)]
        r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
        assert r.returncode == 0 and r.stderr == "", r.stderr  # a bad cache entry warns
        outs.append((r.stdout.rsplit(" in ", 1)[0], nav.read_bytes()))  # less its timing
        assert r.stdout.endswith(" s\n") and len(r.stdout.splitlines()) == 1, r.stdout
        kept.append(sorted(e.name for e in cache.iterdir()))
    assert outs[0] == outs[1]
    assert kept[0] and all((cache / e).stat().st_size > 0 for e in kept[0])
    # reused: every program the second process asked the cache for was found there, and it
    # wrote no new entry
    seen = events.read_text().split()
    asked = seen.count("/jax/compilation_cache/compile_requests_use_cache")
    hits = seen.count("/jax/compilation_cache/cache_hits")
    assert asked > 0 and hits == asked and "/jax/compilation_cache/cache_misses" not in seen, seen
    assert kept[1] == kept[0]

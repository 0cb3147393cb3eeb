import os
import shutil
import subprocess
import sys
import tempfile

# One persistent compilation cache for the whole test run, set before JAX is imported: the
# pytest-xdist workers and the notebooks' Jupyter kernels inherit the environment of the
# process that started them, so a program compiled in one process (calibrate_control's
# read-outs on a given record length, the bench simulations, the detectors) is loaded, not
# compiled again, by the others; XLA compilation, not running the programs, is most of many
# tests' time. Every program is kept, the small ones too (each costs a compilation in every
# process). A fresh directory per run (a fresh clone tests the same); the process that made
# it removes it at the end. JAX keys each entry on the program, the jax/jaxlib version, the
# backend and its flags, so an entry never runs where it was not compiled for; an entry read
# while another process writes it is compiled again, with a warning (pyproject.toml ignores
# only that one). JAX_COMPILATION_CACHE_DIR given by the caller is used as it is (set empty,
# it turns the cache off).
_OWN_JIT_CACHE = None
if "JAX_COMPILATION_CACHE_DIR" not in os.environ:
    _OWN_JIT_CACHE = tempfile.mkdtemp(prefix="binscal-jit-")
    os.environ["JAX_COMPILATION_CACHE_DIR"] = _OWN_JIT_CACHE
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES", "0")

# XLA:CPU's elemental IR emitter instead of its fusion emitters, for every program of the run
# (the sweep's programs ask for it themselves, `tuning.sweep`): the long scan bodies of the
# mechanization compile faster (the compile-bound tests' times: benchmarks/RESULTS.md); the
# values agree to rounding (1e-13 relative over a 20 000-step run). XLA aborts a process on
# a flag it does not know, so a child process tries it first, once per run (the workers and
# the notebooks' kernels inherit the environment, with the outcome).
_FAST_COMPILE = "--xla_cpu_use_fusion_emitters=false"
if "BINSCAL_TEST_XLA_FLAGS_PROBED" not in os.environ:
    flags = (os.environ.get("XLA_FLAGS", "") + " " + _FAST_COMPILE).strip()
    probe = [sys.executable, "-c", "import jax; jax.numpy.zeros(1).block_until_ready()"]
    env = dict(os.environ, XLA_FLAGS=flags, JAX_PLATFORMS="cpu")
    try:
        ok = subprocess.run(probe, env=env, capture_output=True, timeout=300).returncode == 0
    except (OSError, subprocess.TimeoutExpired):
        ok = False
    if ok:
        os.environ["XLA_FLAGS"] = flags
    os.environ["BINSCAL_TEST_XLA_FLAGS_PROBED"] = "1"

import jax  # noqa: E402

import binscal_jax  # noqa: E402, F401  (enables x64)

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_rank_promotion", "raise")
# (again through the configuration, in case a plugin imported JAX before this file)
jax.config.update("jax_compilation_cache_dir", os.environ["JAX_COMPILATION_CACHE_DIR"])
jax.config.update(
    "jax_persistent_cache_min_compile_time_secs",
    float(os.environ["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"]),
)
jax.config.update(
    "jax_persistent_cache_min_entry_size_bytes",
    int(os.environ["JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES"]),
)

# Tests never write into the committed figures/ (io.figure_path honours this variable).
_OWN_FIGURES_DIR = None
if "BINSCAL_FIGURES_DIR" not in os.environ:
    _OWN_FIGURES_DIR = tempfile.mkdtemp(prefix="binscal-figures-")
    os.environ["BINSCAL_FIGURES_DIR"] = _OWN_FIGURES_DIR


def pytest_collection_modifyitems(config, items):
    """Run the notebooks (a minute or more each) first: pytest-xdist then fills the other
    core with the short unit tests instead of ending on one long notebook (the suite's wall
    time on 2 cores is set by its tail)."""
    items.sort(key=lambda item: item.get_closest_marker("notebook") is None)


def pytest_unconfigure(config):
    for own in (_OWN_JIT_CACHE, _OWN_FIGURES_DIR):  # made by this process (module top)
        if own is not None:
            shutil.rmtree(own, ignore_errors=True)

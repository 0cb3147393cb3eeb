"""Start-up of the `binscal` command: help without JAX, float64 whatever the import order."""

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

"""Execute the paired notebooks headless through a Jupyter kernel (nbclient).

    python notebooks/_execute.py [--quick] [--figures-dir DIR] [NN_topic.py ...]

For each `notebooks/NN_topic.py` (the jupytext twin that carries the diffs) the `.ipynb` is
first brought in line with it (`jupytext --update`, cell ids and metadata kept), then the
`.ipynb` is run cell by cell in a fresh `python3` kernel of this interpreter, with the
notebook folder as working directory. Outputs are not written back (the committed `.ipynb`
stay output-free, so their diffs stay readable); the figures are what the notebooks write
themselves, through `binscal_jax.io.figure_path`.

`--quick` sets BINSCAL_QUICK=1 (shorter records, fewer seeds: the `make test` mode) and
`--figures-dir` sets BINSCAL_FIGURES_DIR, which the kernel inherits. A failing cell stops
the run with the notebook's name and the cell's error, exit status 1; a notebook that raises
SystemExit (e.g. 06 when the recorded log of shared/ is absent) is reported as skipped.
"""

import argparse
import contextlib
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import jupytext
import nbclient
import nbformat
from nbclient.exceptions import CellExecutionError

HERE = Path(__file__).resolve().parent


def paired_notebooks(names=None) -> list[Path]:
    """The `NN_topic.py` scripts to run (all of them by default), in order."""
    if names:
        return [HERE / Path(n).with_suffix(".py").name for n in names]
    return sorted(p for p in HERE.glob("[0-9]*.py"))


def sync(script: Path) -> Path:
    """Write `script`'s `.ipynb` twin from the script, keeping the twin's cell ids."""
    twin = script.with_suffix(".ipynb")
    nb = jupytext.read(script)
    if twin.exists():
        old = nbformat.read(twin, as_version=4)
        nb = jupytext.combine.combine_inputs_with_outputs(nb, old, fmt="py:percent")
    jupytext.write(nb, twin)
    return twin


def execute(twin: Path, timeout_s: int = 1800) -> float:
    """Run `twin` in a fresh kernel; returns the wall time [s]."""
    return execute_notebook(nbformat.read(twin, as_version=4), twin.parent, timeout_s)


def execute_notebook(nb, folder: Path, timeout_s: int = 1800) -> float:
    """Run the notebook object `nb` cell by cell in a fresh `python3` kernel with `folder` as
    working directory (the kernel inherits this process's environment: BINSCAL_QUICK,
    BINSCAL_FIGURES_DIR); returns the wall time [s]. Raises CellExecutionError on the first
    failing cell; `timeout_s` per cell."""
    client = nbclient.NotebookClient(
        nb,
        timeout=timeout_s,
        kernel_name="python3",
        resources={"metadata": {"path": str(folder)}},
    )
    t = time.perf_counter()
    with _kernel_start_lock():
        # jupyter_client picks the kernel's ports by binding and releasing them, so two
        # processes starting kernels at once (pytest-xdist workers) can be handed the same
        # ports and one client then waits forever (jupyter_client issue 487; seen here: a
        # worker hung 10 min on a kernel that had gone idle). Start the kernel and its client
        # (which waits for the kernel's first reply, i.e. its ports bound) under a file lock;
        # `execute` reuses them and shuts the kernel down at the end. The kernel process's
        # own stderr carries only start-up chatter (a TCP transport notice); what cells
        # print, warnings and tracebacks included, comes back through the client.
        client.km = client.create_kernel_manager()
        client.start_new_kernel(stderr=subprocess.DEVNULL)
        client.start_new_kernel_client()
    client.execute()
    return time.perf_counter() - t


@contextlib.contextmanager
def _kernel_start_lock():
    """An exclusive lock across processes (POSIX fcntl; a no-op where that is missing)."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover (Windows)
        yield
        return
    path = Path(tempfile.gettempdir()) / "binscal-jax-kernel-start.lock"
    with open(path, "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


# What a notebook's SystemExit says when the recorded data it needs are absent (06): only
# that is a skip; any other SystemExit is a failure.
DATA_ABSENT = "the recorded log is not here"


def data_absent(error) -> bool:
    """Whether a `CellExecutionError` is a notebook's own stop for a missing recorded log."""
    return error.ename == "SystemExit" and DATA_ABSENT in str(error.evalue)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("notebooks", nargs="*", help="NN_topic.py (default: all)")
    p.add_argument("--quick", action="store_true", help="BINSCAL_QUICK=1 (short records)")
    p.add_argument("--figures-dir", help="write figures here (BINSCAL_FIGURES_DIR)")
    p.add_argument("--no-sync", action="store_true", help="run the .ipynb as they are")
    args = p.parse_args(argv)
    os.environ.setdefault("MPLBACKEND", "Agg")
    if args.quick:
        os.environ["BINSCAL_QUICK"] = "1"
    if args.figures_dir:
        os.environ["BINSCAL_FIGURES_DIR"] = str(Path(args.figures_dir).resolve())
    for script in paired_notebooks(args.notebooks):
        twin = script.with_suffix(".ipynb") if args.no_sync else sync(script)
        print(f"== {twin.name}{' (quick)' if args.quick else ''}", flush=True)
        try:
            wall = execute(twin)
        except CellExecutionError as e:
            if data_absent(e):
                print(f"   skipped: {e.evalue}", flush=True)
                continue
            print(f"{twin.name}: a cell failed:\n{e}", file=sys.stderr)
            return 1
        print(f"   ok in {wall:.1f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

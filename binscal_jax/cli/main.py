"""The `binscal` command: one subcommand a module in `binscal_jax.cli`.

Each command module has `add_parser(subparsers)` (which sets `func`) and returns an exit code
from `func(args)`. Bad input raises `InputError`: printed as one line on stderr, exit 2,
never a traceback.

Start-up: only the module of the command being run is imported (the others get an empty
placeholder subparser, enough for argparse to accept the name): `binscal navigate` does not
import matplotlib, which `demo` needs. `binscal`, `binscal --help` or an unknown command
import them all, for the full list; a command module imports JAX and the numerical modules
only inside the functions that run it, so that help imports no JAX
(tests/test_cli_startup.py). To add a command, add its module name to COMMANDS and keep its
top-level imports to the standard library, NumPy, `io` and `units`.

Compiled XLA programs are kept in a persistent cache under the user's cache directory
(`compilation_cache_dir`; BINSCAL_NO_JIT_CACHE=1 turns it off) when `binscal` runs as a
process, so a second run of the same command on a log of the same length skips compilation
(benchmarks/bench_navigate.py measures both). JAX keys each entry on the program, the
jax/jaxlib version, the backend and its flags, and XLA:CPU refuses to load an entry compiled
for other CPU features, so a stale or foreign entry is never run. Entries are written
without a lock (JAX locks only with a size limit, which needs the `filelock` package): a
process reading an entry while another writes it gets a warning and compiles, nothing worse.
`main(argv)` called from Python (tests, notebooks) leaves the caller's JAX configuration
alone.

Exit: a `binscal` process ends with `os._exit` once the command has returned and stdout and
stderr are flushed (`_exit_now`). Every output is written and closed (atomically) inside the
command, and JAX writes its cache entries when it compiles, so all the interpreter's
finalization would still do is tear down the XLA client, its thread pools and compiled
programs, a noticeable share of a short command's wall time (benchmarks/RESULTS.md).

Garbage collection: a `binscal` process runs with Python's cyclic collector off. Importing
JAX leaves of the order of a million long-lived objects that every full collection walks
again. Reference counting still frees everything that is not in a cycle, and what is left in
cycles is small (the peak memory of a command is the same either way; benchmarks/RESULTS.md).
"""

import argparse
import gc
import importlib
import os
import re
import sys
import warnings
from pathlib import Path

from .. import io
from ..errors import InputError

COMMANDS = ("demo", "calibrate", "simulate", "navigate", "allan", "tune", "sweep")


class _Parser(argparse.ArgumentParser):
    """argparse, with a usage error as one line (the cause and where to read the usage), and
    negative numbers in any float notation (-1e6, -inf) taken as values, not as flags."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(
            r"^-(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$|^-(inf|infinity|nan)$", re.IGNORECASE
        )

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message}; see {self.prog} --help\n")


def build_parser(argv=None) -> argparse.ArgumentParser:
    """The parser; with `argv` given, only the command it names is fully built (imported)."""
    p = _Parser(
        prog="binscal",
        description="Strapdown INS simulation and gyro-bias calibration by control angular "
        "rates (binscal-jax).",
    )
    sub = p.add_subparsers(dest="command", metavar="COMMAND", required=True)
    wanted = argv[0] if argv and argv[0] in COMMANDS else None
    for name in COMMANDS:
        if wanted is None or name == wanted:
            importlib.import_module(f"binscal_jax.cli.{name}").add_parser(sub)
        else:
            sub.add_parser(name)  # not run: its module (and what it imports) stays unloaded
    return p


def compilation_cache_dir() -> Path:
    """Where compiled programs are kept: $XDG_CACHE_HOME/binscal-jax/jax (default
    ~/.cache/binscal-jax/jax)."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "binscal-jax" / "jax"


def _enable_compilation_cache() -> None:
    if os.environ.get("BINSCAL_NO_JIT_CACHE"):
        return
    import jax

    path = compilation_cache_dir()
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:
        return  # read-only home: compile every time, as without a cache
    jax.config.update("jax_compilation_cache_dir", str(path))
    # every program of a command, the small ones too: each costs a compilation in a fresh process
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)


def _exit_now(rc: int) -> None:
    """End the process with `rc` after flushing stdout and stderr, without the interpreter's
    finalization (module docstring). atexit handlers run first: nothing registered is lost."""
    import atexit

    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe (`binscal ... | head`): nothing to add
            pass
    os._exit(rc)


def main(argv=None) -> int:
    process = argv is None  # a `binscal` process
    argv = [str(a) for a in (sys.argv[1:] if process else argv)]
    args = build_parser(argv).parse_args(argv)  # --help ends here, before any JAX
    if not process:
        return _run(args)
    gc.disable()  # before JAX is imported (module docstring)
    _enable_compilation_cache()
    _exit_now(_run(args))


def _run(args) -> int:
    try:
        with warnings.catch_warnings():
            if not os.environ.get("BINSCAL_DEBUG"):
                # stderr holds one line per problem; every result is checked finite instead
                warnings.simplefilter("ignore", RuntimeWarning)
            with io.deferred_notes() as notes:  # a refusal stays one line on stderr
                rc = int(args.func(args) or 0)
            for note in notes:
                print(note, file=sys.stderr)
            return rc
    except InputError as e:
        print(f"binscal {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"binscal {args.command}: interrupted", file=sys.stderr)
        return 130
    except OSError as e:  # the file system (disk full, permissions changed meanwhile)
        print(f"binscal {args.command}: error: {e.filename or ''}: {e.strerror}", file=sys.stderr)
        return 1
    except Exception as e:  # a bug: every bad input is meant to raise InputError above
        if os.environ.get("BINSCAL_DEBUG"):
            raise
        what = f"{type(e).__name__}: {e}".splitlines()[0][:200]
        print(
            f"binscal {args.command}: internal error ({what}); please report it as a bug "
            "with the command line (BINSCAL_DEBUG=1 shows the traceback)",
            file=sys.stderr,
        )
        return 70


if __name__ == "__main__":
    sys.exit(main())

"""The `binscal` command: one subcommand a module in `binscal_jax.commands`.

Each command module has `add_parser(subparsers)` (which sets `func`) and returns an exit code
from `func(args)`. Bad input raises `io.InputError`: printed as one line on stderr, exit 2,
never a traceback.
"""

import argparse
import importlib
import os
import re
import sys
import warnings

from .io import InputError

COMMANDS = ("demo", "calibrate", "simulate", "navigate", "allan")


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


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="binscal",
        description="Strapdown INS simulation and gyro-bias calibration by control angular "
        "rates (binscal-jax).",
    )
    sub = p.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMANDS:
        importlib.import_module(f"binscal_jax.commands.{name}").add_parser(sub)
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        with warnings.catch_warnings():
            if not os.environ.get("BINSCAL_DEBUG"):
                # stderr holds one line per problem; every result is checked finite instead
                warnings.simplefilter("ignore", RuntimeWarning)
            return int(args.func(args) or 0)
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

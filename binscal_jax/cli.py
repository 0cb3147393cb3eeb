"""The `binscal` command: one subcommand a module in `binscal_jax.commands`.

Each command module has `add_parser(subparsers)` (which sets `func`) and returns an exit code
from `func(args)`. Bad input raises `io.InputError`: printed as one line on stderr, exit 2,
never a traceback.
"""

import argparse
import importlib
import sys

from .io import InputError

COMMANDS = ("demo", "calibrate", "simulate", "navigate", "tune", "sweep", "allan")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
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
        return int(args.func(args) or 0)
    except InputError as e:
        print(f"binscal {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"binscal {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())

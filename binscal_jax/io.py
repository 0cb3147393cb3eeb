"""Files in and out: IMU logs, passports, navigation results, figure paths.

Every problem with a user's file raises `InputError` with one line that names the file, the
row or column, and the fix; the command line prints that line and exits non-zero.
"""

from pathlib import Path


class InputError(ValueError):
    """Bad user input: the message is one line, printed as is by the command line."""


def project_root(start: Path | None = None) -> Path | None:
    """The folder holding pyproject.toml above `start` (default: this file), or None."""
    p = (start or Path(__file__)).resolve()
    for d in [p, *p.parents]:
        if (d / "pyproject.toml").is_file():
            return d
    return None


def figure_path(name: str) -> Path:
    """`figures/<name>` of the project (found by walking up to pyproject.toml), so notebooks
    and the command line write to the same place whatever the working directory; falls back
    to ./figures outside a checkout."""
    root = project_root(Path.cwd()) or project_root() or Path.cwd()
    d = root / "figures"
    d.mkdir(parents=True, exist_ok=True)
    return d / name

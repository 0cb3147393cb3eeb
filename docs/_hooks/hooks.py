"""mkdocs hooks of the documentation site (mkdocs.yml `hooks:`).

- The committed pictures of `figures/` (written by the notebooks and `binscal demo`) are
  served under `figures/` of the site, so pages show the same files the README does, without
  a copy in `docs/`.
- `<!-- binscal-help COMMAND -->` in a page becomes the `binscal COMMAND --help` text of the
  installed parser, so the command-line page cannot drift from the flags.
"""

import contextlib
import os
import re
from pathlib import Path

from mkdocs.structure.files import File

ROOT = Path(__file__).resolve().parents[2]
HELP = re.compile(r"<!-- binscal-help (\w+) -->")


def on_files(files, config):
    for png in sorted((ROOT / "figures").glob("*.png")):
        files.append(File.generated(config, f"figures/{png.name}", abs_src_path=str(png)))
    return files


def _help(command: str) -> str:
    from binscal_jax.cli.main import build_parser

    parser = build_parser([command])
    sub = next(a for a in parser._actions if a.dest == "command").choices[command]
    old = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = "92"  # argparse wraps to the terminal: a fixed, readable width
    try:
        text = sub.format_help()
    finally:
        with contextlib.suppress(KeyError):
            del os.environ["COLUMNS"]
        if old is not None:
            os.environ["COLUMNS"] = old
    return f"```text\n{text.rstrip()}\n```"


def on_page_markdown(markdown, page, config, files):
    return HELP.sub(lambda m: _help(m.group(1)), markdown)

"""The documentation site builds strictly: no broken link, anchor or API reference, every
page in the nav present, every docstring of the API pages parsed without a warning."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_the_site_builds_strictly(tmp_path):
    pytest.importorskip("mkdocs", reason="mkdocs is not installed (pip install -e '.[docs]')")
    pytest.importorskip("mkdocstrings", reason="mkdocstrings is not installed")
    pytest.importorskip("material", reason="mkdocs-material is not installed")
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1", PYTHONPATH=str(ROOT))
    site = tmp_path / "site"
    # no -q: mkdocs counts the warnings that --strict turns into a failure only when it
    # logs them (with -q a broken link builds with exit status 0)
    cmd = [sys.executable, "-m", "mkdocs", "build", "--strict", "-f", "mkdocs.yml"]
    r = subprocess.run(
        [*cmd, "-d", str(site)], cwd=ROOT, env=env, capture_output=True, text=True, timeout=300
    )
    assert r.returncode == 0, r.stdout + r.stderr
    # the pages are there, the API reference has content, the figures and the generated
    # command-line help came along
    for page in (
        "index.html",
        "method/index.html",
        "formats/index.html",
        "cli/index.html",
        "notebooks/index.html",
        "sweeps/index.html",
        "benchmarks/index.html",
    ):
        assert (site / page).is_file(), page
    api = (site / "api" / "nav" / "index.html").read_text()
    assert "binscal_jax.nav.sins.run" in api and "<li>dtheta, dv:" in api
    assert "usage: binscal calibrate" in (site / "cli" / "index.html").read_text()
    assert "calibrate_control" in (site / "index.html").read_text()  # the README example
    assert "Measured results" in (site / "benchmarks" / "index.html").read_text()
    pngs = {p.name for p in (ROOT / "figures").glob("*.png")}
    assert pngs and pngs <= {p.name for p in (site / "figures").glob("*.png")}
    shutil.rmtree(site)


def _shell_lines(text: str):
    """The `binscal ...` command lines of the plain fenced blocks of a Markdown page, with
    backslash continuations joined and a shell redirection cut off."""
    lines, block, info = [], None, None
    for line in text.splitlines():
        if line.startswith("```"):
            block, info = ([], line[3:].strip()) if block is None else (None, None)
            continue
        if block is not None and info == "":
            block.append(line)
            joined = "\n".join(block).replace("\\\n", " ")
            if not line.endswith("\\"):
                last = joined.splitlines()[-1] if joined else ""
                if last.lstrip().startswith("binscal "):
                    lines.append(last.split(" > ")[0])
    return lines


def test_the_command_examples_of_the_docs_parse():
    """Every `binscal ...` example on the documentation pages names a command and flags the
    parser accepts (argparse exits on an unknown flag, a bad choice or a missing required
    argument), so the examples cannot drift from the command line."""
    import shlex

    from binscal_jax.cli.main import build_parser

    seen = 0
    for page in sorted((ROOT / "docs").glob("*.md")):
        for line in _shell_lines(page.read_text()):
            argv = shlex.split(line, comments=True)[1:]
            args = build_parser(argv).parse_args(argv)
            assert args.command == argv[0], (page.name, line)
            seen += 1
    assert seen >= 15  # the command-line page has examples for each of the seven commands

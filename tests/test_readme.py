"""The README's Python example, command lines and links, run as they are written: what a
newcomer copies must work."""

import contextlib
import io
import re
import shlex
from pathlib import Path

import jax
import numpy as np

from binscal_jax.cli.main import build_parser

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def _blocks(lang: str) -> list[str]:
    """The fenced blocks of the README whose info string is `lang` ("" for plain fences)."""
    blocks, current, info = [], None, None
    for line in README.splitlines():
        if line.startswith("```"):
            if current is None:
                current, info = [], line[3:].strip()
            else:
                if info == lang:
                    blocks.append("\n".join(current) + "\n")
                current = None
        elif current is not None:
            current.append(line)
    return blocks


def test_the_readme_has_one_python_example_and_the_two_make_commands():
    assert len(_blocks("python")) == 1
    # the quick start is exactly the two make commands
    assert ["make demo\nmake test\n"] == [b for b in _blocks("") if b.startswith("make")]


def test_the_python_example_runs_and_recovers_the_biases():
    """Exec the README's block as a user would paste it, then read its printed lines.

    The seed is fixed, so this is deterministic; the bars are those a correct implementation
    meets on any seed. Each axis: |estimate - effective bias| < 4 reported 1-sigma (a false
    alarm of 6e-5 per axis for a Gaussian error with an honest 1-sigma; the 1-sigma itself is
    checked against Monte Carlo in test_calibrate.py). Navigation: the paper's claim that the
    passport cuts the errors of the same record by more than 10x (here a 0.1 deg/h residual
    against ~10 deg/h biases: ~100x, so 10x leaves a wide margin)."""
    out = io.StringIO()
    # JAX's default rank promotion, as a user has it (conftest.py raises on it for the package)
    with contextlib.redirect_stdout(out), jax.numpy_rank_promotion("allow"):
        exec(compile(_blocks("python")[0], "README.md", "exec"), {"__name__": "readme"})
    text = out.getvalue()
    axes = re.findall(r"gyro ([xyz]): ([-+.\d]+) \+- ([.\d]+) deg/h \(truth ([-+.\d]+)\)", text)
    assert [a[0] for a in axes] == ["x", "y", "z"], text
    est, std, truth = (np.array([float(a[i]) for a in axes]) for i in (1, 2, 3))
    assert np.all(np.abs(truth) > 5.0), text  # ~10 deg/h biases, as the comment says
    assert np.all(np.abs(est - truth) < 4.0 * std), text
    speed = dict(re.findall(r"(raw|calibrated)\s+max \|v\| = ([.\d]+) m/s", text))
    assert float(speed["raw"]) > 10.0 * float(speed["calibrated"]), text


def test_the_command_lines_parse():
    """Each `binscal ...` line of the README's command-line block names a command and flags
    that exist (argparse exits on an unknown flag or a missing required one)."""
    block = next(b for b in _blocks("") if b.startswith("binscal "))
    lines = [ln for ln in block.splitlines() if ln.startswith("binscal ")]
    assert len(lines) == 3
    for line in lines:
        argv = shlex.split(line)[1:]
        args = build_parser(argv).parse_args(argv)
        assert args.command == argv[0]


def test_the_readme_links_and_figures_exist():
    """Every relative link and image of the README points at a file of the repository."""
    targets = re.findall(r"\]\(([^)#]+)\)", README) + re.findall(r'<img src="([^"]+)"', README)
    local = [t for t in targets if "://" not in t]
    assert len(local) >= 8
    missing = [t for t in local if not (ROOT / t).is_file()]
    assert not missing, missing
    assert "shared/" not in README  # nothing outside the repository

"""The notebooks: each `.ipynb` holds exactly the code of its jupytext `.py` twin."""

from pathlib import Path

import jupytext
import nbformat
import pytest

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"
SCRIPTS = sorted(NOTEBOOKS.glob("[0-9]*.py"))


def _cells(nb):
    return [(c.cell_type, c.source.strip()) for c in nb.cells if c.cell_type != "raw"]


def test_every_notebook_script_has_its_ipynb_twin():
    assert SCRIPTS, "no notebooks found"
    names = {p.stem for p in SCRIPTS}
    twins = {p.stem for p in NOTEBOOKS.glob("[0-9]*.ipynb")}
    assert names == twins


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.stem)
def test_ipynb_holds_the_same_cells_as_its_script(script):
    # What Jupyter runs (the .ipynb) must be what the diffs show (the .py): `make
    # sync-notebooks` (or notebooks/_execute.py) rewrites the twin from the script.
    from_script = jupytext.read(script)
    twin = nbformat.read(script.with_suffix(".ipynb"), as_version=4)
    assert _cells(twin) == _cells(from_script), (
        f"{script.name} and its .ipynb differ; run `make sync-notebooks`"
    )

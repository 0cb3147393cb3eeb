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


def _executor():
    import importlib.util

    spec = importlib.util.spec_from_file_location("_execute", NOTEBOOKS / "_execute.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.notebook
@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.stem)
def test_notebook_runs_through_a_jupyter_kernel_in_quick_mode(script, monkeypatch, tmp_path):
    # What `make notebooks-quick` does, as one test per notebook so that pytest-xdist spreads
    # them over the cores beside the unit tests. Each notebook asserts its own physics
    # (analytic vs simulated, 1-sigma both ways); a failing cell fails this test with that
    # cell's error. It runs the cells of the .py (the twin's are the same: test above), in
    # memory: nothing in notebooks/ is rewritten while other workers read it.
    from nbclient.exceptions import CellExecutionError

    monkeypatch.setenv("BINSCAL_QUICK", "1")
    monkeypatch.setenv("BINSCAL_FIGURES_DIR", str(tmp_path))  # never the committed figures/
    monkeypatch.setenv("MPLBACKEND", "Agg")
    executor = _executor()
    try:
        executor.execute_notebook(jupytext.read(script), NOTEBOOKS, timeout_s=600)
    except CellExecutionError as e:
        if executor.data_absent(e):  # 06 without the recorded log: nothing to run it on
            pytest.skip(f"{script.stem}: {e.evalue}")
        raise


def test_only_a_missing_log_skips_a_notebook(tmp_path):
    # Any other SystemExit in a notebook (a bad argument, a sys.exit(1) left in a cell) must
    # fail the notebook test, not hide as a skip.
    import nbformat.v4 as nbf
    from nbclient.exceptions import CellExecutionError

    executor = _executor()
    for code, absent in (
        ("raise SystemExit('the recorded log is not here: /x.csv')", True),
        ("raise SystemExit('cannot run: bad setting')", False),
    ):
        nb = nbf.new_notebook(cells=[nbf.new_code_cell(code)])
        with pytest.raises(CellExecutionError) as info:
            executor.execute_notebook(nb, tmp_path, timeout_s=60)
        assert executor.data_absent(info.value) is absent

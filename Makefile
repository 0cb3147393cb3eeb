# Every target bootstraps .venv by itself (fresh clone: only python3 and make needed).
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: bytecode demo test lint pytest docs docs-serve notebooks notebooks-quick sync-notebooks lab bench clean

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e ".[tests,notebooks,docs]"
	@touch $(STAMP)

# The package's bytecode, as pip compiles it for an installed wheel: an editable install
# leaves none, and with PYTHONDONTWRITEBYTECODE set every `binscal` process would compile its
# modules' source again. Only stale files are redone.
bytecode: $(STAMP)
	@$(BIN)/python -m compileall -q binscal_jax

demo: bytecode
	$(BIN)/binscal demo

lint: $(STAMP)
	$(BIN)/ruff format --check binscal_jax tests benchmarks notebooks
	$(BIN)/ruff check binscal_jax tests benchmarks notebooks

# The unit tests and every notebook in quick mode through a Jupyter kernel
# (tests/test_notebooks.py), spread over the cores by pytest-xdist (at most 4 workers:
# each holds its own JAX and compile caches; tests marked with one xdist_group share a
# worker, and so its cached records). WORKERS=0 runs them in this process.
WORKERS ?= auto
pytest: $(STAMP)
	$(BIN)/python -m pytest -q -m "not slow" -n $(WORKERS) --maxprocesses 4 --dist loadgroup

test: lint pytest

# The documentation site (mkdocs-material, API reference by mkdocstrings from the docstrings)
# into site/; --strict fails on a broken link, anchor or reference (tests/test_docs.py builds
# it the same way). docs-serve previews it at http://127.0.0.1:8000 while editing.
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict

docs-serve: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs serve

# Execute every notebook headless through a Jupyter kernel (nbclient), after bringing each
# .ipynb in line with its jupytext .py twin; the notebooks write their pictures to figures/.
notebooks: $(STAMP)
	$(BIN)/python notebooks/_execute.py

# The same in QUICK mode (shorter records), figures to a scratch folder so that a test run
# never overwrites the committed pictures.
notebooks-quick: $(STAMP)
	@d=$$(mktemp -d); $(BIN)/python notebooks/_execute.py --quick --figures-dir "$$d"; \
		rc=$$?; rm -rf "$$d"; exit $$rc

# Regenerate the .ipynb twins (no outputs) from the .py scripts that carry the diffs.
sync-notebooks: $(STAMP)
	$(BIN)/jupytext --update --to ipynb notebooks/[0-9]*.py

# JupyterLab from the project's own environment, opened on the notebooks.
lab: $(STAMP)
	$(BIN)/jupyter lab notebooks

bench: bytecode
	$(BIN)/python benchmarks/bench_sins.py
	$(BIN)/python benchmarks/bench_navigate.py
	$(BIN)/python benchmarks/bench_sweep.py

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache site

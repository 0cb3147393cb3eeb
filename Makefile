# Every target bootstraps .venv by itself (fresh clone: only python3 and make needed).
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test lint pytest notebooks notebooks-quick sync-notebooks bench clean

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e ".[tests,notebooks]"
	@touch $(STAMP)

demo: $(STAMP)
	$(BIN)/binscal demo

lint: $(STAMP)
	$(BIN)/ruff format --check binscal_jax tests benchmarks notebooks
	$(BIN)/ruff check binscal_jax tests benchmarks notebooks

pytest: $(STAMP)
	$(BIN)/python -m pytest -q -m "not slow"

test: lint pytest notebooks-quick

# Run every notebook script (plain Python, jupytext percent format) in full and write the
# pictures to figures/.
notebooks: $(STAMP)
	@for nb in notebooks/[0-9]*.py; do \
		echo "== $$nb"; MPLBACKEND=Agg $(BIN)/python "$$nb" || exit 1; \
	done

# The same in QUICK mode (shorter records), figures to a scratch folder so that a test run
# never overwrites the committed pictures.
notebooks-quick: $(STAMP)
	@d=$$(mktemp -d); for nb in notebooks/[0-9]*.py; do \
		echo "== $$nb (quick)"; \
		MPLBACKEND=Agg BINSCAL_QUICK=1 BINSCAL_FIGURES_DIR=$$d $(BIN)/python "$$nb" >/dev/null \
			|| exit 1; \
	done; rm -rf "$$d"

# Regenerate the .ipynb twins (no outputs) from the .py scripts that carry the diffs.
sync-notebooks: $(STAMP)
	$(BIN)/jupytext --update --to ipynb notebooks/[0-9]*.py

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_sins.py
	$(BIN)/python benchmarks/bench_navigate.py
	$(BIN)/python benchmarks/bench_sweep.py

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache

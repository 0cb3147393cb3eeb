# Every target bootstraps .venv by itself (fresh clone: only python3 and make needed).
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test lint pytest notebooks bench clean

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
	$(BIN)/python -m pytest -q

test: lint pytest

notebooks: $(STAMP)
	@for nb in notebooks/[0-9]*.py; do \
		[ -e "$$nb" ] || continue; \
		echo "== $$nb"; \
		MPLBACKEND=Agg BINSCAL_QUICK=$${BINSCAL_QUICK:-0} $(BIN)/python "$$nb" || exit 1; \
	done

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_sins.py

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache

# usv-swarm: `make demo` and `make test` work on a fresh machine that has only python3.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
RUNS ?= runs

.PHONY: demo test bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

# One stamp per install flavour, redone whenever pyproject.toml changes.
$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e .
	touch $@

$(VENV)/.installed-test: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[test]'
	touch $@

demo: $(VENV)/.installed
	BIN=$(BIN) RUNS=$(RUNS) sh scripts/demo.sh

test: $(VENV)/.installed-test
	$(BIN)/ruff check .
	$(BIN)/lint-imports
	$(BIN)/mypy
	$(BIN)/pytest

bench: $(VENV)/.installed
	$(BIN)/python bench/bench_model.py
	$(BIN)/python bench/bench_formation.py
	$(BIN)/python bench/bench_control.py
	$(BIN)/python bench/bench_zenoh.py
	$(BIN)/python bench/bench_processes.py
	$(BIN)/python bench/bench_sweep.py

clean:
	rm -rf $(VENV) $(RUNS) .pytest_cache .ruff_cache .import_linter_cache

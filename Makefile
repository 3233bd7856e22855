# usv-swarm: `make demo` and `make test` work on a fresh machine that has only python3.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
RUNS ?= runs

.PHONY: demo test bench native clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

# One stamp per install flavour, redone whenever pyproject.toml changes.
$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[native]'
	touch $@

$(VENV)/.installed-test: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[test]'
	touch $@

# The per-tick modules compiled with mypyc into build/native (scripts/build_native.py, vessel/native.py):
# nothing to do when the build matches the sources; without mypyc or a C compiler, or with
# USV_SWARM_PURE=1, it says so and everything runs as pure Python. demo, test and bench run it first.
native: | $(BIN)/python
	$(BIN)/python scripts/build_native.py

demo: $(VENV)/.installed
	$(BIN)/python scripts/build_native.py
	BIN=$(BIN) RUNS=$(RUNS) sh scripts/demo.sh

test: $(VENV)/.installed-test
	$(BIN)/python scripts/build_native.py
	$(BIN)/ruff check .
	$(BIN)/lint-imports
	$(BIN)/mypy
	$(BIN)/pytest

bench: $(VENV)/.installed
	$(BIN)/python scripts/build_native.py
	$(BIN)/python bench/bench_model.py
	$(BIN)/python bench/bench_formation.py
	$(BIN)/python bench/bench_control.py
	$(BIN)/python bench/bench_zenoh.py
	$(BIN)/python bench/bench_processes.py
	$(BIN)/python bench/bench_sweep.py

clean:
	rm -rf $(VENV) $(RUNS) build/native build/native.new .pytest_cache .ruff_cache .import_linter_cache

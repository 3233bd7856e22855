# usv-swarm: `make demo` and `make test` work on a fresh machine that has only python3.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
RUNS ?= runs
# The compiled wheel (`make fast`): a virtualenv of its own, so that $(VENV) stays pure Python.
FAST ?= .venv-fast
FAST_BIN := $(FAST)/bin
FAST_DIST := build/fast
# What setup.py needs to compile the wheel with mypyc (mypy's compiler); nothing else needs them.
FAST_BUILD_REQUIRES := 'mypy>=1.10' 'setuptools>=68' wheel
SOURCES := $(shell find vessel swarm formation_config sim_harness -name '*.py' -not -path '*/__pycache__/*')

.PHONY: demo test bench fast clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

# One stamp per install flavour, redone whenever pyproject.toml or setup.py changes.
$(VENV)/.installed: pyproject.toml setup.py | $(BIN)/python
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e .
	touch $@

$(VENV)/.installed-test: pyproject.toml setup.py | $(BIN)/python
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[test]'
	touch $@

demo: $(VENV)/.installed
	BIN=$(BIN) RUNS=$(RUNS) sh scripts/demo.sh

# pytest on two workers (pytest-xdist; one that runs out of tests takes some of the other's), each
# with its own share of the loopback ports (tests/conftest.py); the 30 slowest tests are listed last.
PYTEST_WORKERS ?= 2

test: $(VENV)/.installed-test
	$(BIN)/ruff check .
	$(BIN)/lint-imports
	$(BIN)/mypy
	$(BIN)/pytest -n $(PYTEST_WORKERS) --dist worksteal --durations=30

bench: $(VENV)/.installed
	$(BIN)/python bench/bench_model.py
	$(BIN)/python bench/bench_formation.py
	$(BIN)/python bench/bench_control.py
	$(BIN)/python bench/bench_zenoh.py
	$(BIN)/python bench/bench_processes.py
	$(BIN)/python bench/bench_sweep.py

# The per-tick modules (setup.py lists them) compiled with mypyc into a wheel of the same sources,
# installed non-editable into $(FAST): for sweep and benchmark machines; needs a C compiler and
# the Python headers, and a few minutes. Redone when a source changes. bench/same_results.py holds
# it to the pure tree bit for bit; bench/bench_engine.py times both.
fast: $(FAST)/.installed

$(FAST)/.installed: $(SOURCES) pyproject.toml setup.py
	test -x $(FAST_BIN)/python || $(PYTHON) -m venv $(FAST)
	$(FAST_BIN)/python -m pip install --quiet --disable-pip-version-check $(FAST_BUILD_REQUIRES)
	$(FAST_BIN)/python -m pip install --quiet --disable-pip-version-check .  # the dependencies (mypyc types against numpy's)
	@echo "fast: compiling the modules setup.py lists with mypyc (a few minutes)"
	rm -rf build
	USV_SWARM_MYPYC=1 MYPY_CACHE_DIR=build/mypy-cache $(FAST_BIN)/python -m pip wheel --quiet --disable-pip-version-check --no-build-isolation \
		--no-deps --wheel-dir $(FAST_DIST) .
	$(FAST_BIN)/python -m pip install --quiet --disable-pip-version-check --no-deps --force-reinstall $(FAST_DIST)/usv_swarm-*.whl
	touch $@

clean:
	rm -rf $(VENV) $(FAST) $(RUNS) build .pytest_cache .ruff_cache .import_linter_cache

# Two commands do everything on a fresh machine: `make run` and `make test` (both create .venv if missing).
VENV   ?= .venv
PY     := $(VENV)/bin/python
PINE   := $(VENV)/bin/pine
STAMP  := $(VENV)/.pine-installed
RAY    := $(VENV)/.pine-ray-installed
export MLFLOW_DISABLE_TELEMETRY := true
export OMP_NUM_THREADS := 1

.PHONY: install run test test-fast lint format bench bench-quick ui clean

# installing also compiles the numba kernels into their cache (pine.jit): the first run of a fresh checkout, and each
# test worker, would otherwise compile the same code (~20 s) before doing anything
$(STAMP): pyproject.toml
	@test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[dev]"
	$(PY) -m pine.jit
	@touch $(STAMP)

# the Ray launcher (hydra/launcher=ray) is an optional extra, heavy (~250 MB); the tests need it
$(RAY): $(STAMP)
	$(PY) -m pip install --quiet -e ".[dev,ray]"
	@touch $(RAY)

install: $(STAMP)

## run: the paper's simulation study (sec. 3) with the default config
run: $(STAMP)
	$(PINE) simulation-study

## lint: ruff (lint rules and formatting) and import-linter (the layers of src/pine, no import circle), both
## configured in pyproject.toml; part of make test
lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/lint-imports

## format: apply ruff's fixes and formatting
format: $(STAMP)
	$(VENV)/bin/ruff check --fix .
	$(VENV)/bin/ruff format .

# the suite on both cores: one pytest-xdist worker per core, each test file kept on one worker (its module
# fixtures built once); the slowest tests are listed so that a CI log shows where the time goes
PYTEST := $(PY) -m pytest -q -n 2 --dist loadfile --durations=15

## test: lint, then the whole suite (slow tests included; the issue's target: 2 min of pytest on a quiet 2-core machine)
test: lint $(RAY)
	$(PYTEST)

## test-fast: the edit loop, without the tests marked slow
test-fast: $(STAMP)
	$(PYTEST) -m "not slow"

# the benchmarks that check headline floors (exit 1 when one fails; the figures tests no longer assert on
# realistic workloads) and take --quick
CHECKED_BENCH := bench_finetune bench_lag_study bench_soak

## bench: every benchmark in benchmarks/ at full size (figures printed, floors checked; no test asserts wall time)
bench: $(STAMP)
	@for b in benchmarks/bench_*.py; do echo "== $$b"; $(PY) $$b || exit 1; done

## bench-quick: the benchmarks with floor checks, in their --quick mode (minutes)
bench-quick: $(STAMP)
	@for b in $(CHECKED_BENCH); do echo "== benchmarks/$$b.py --quick"; $(PY) benchmarks/$$b.py --quick || exit 1; done

## ui: the MLflow UI on the local store
ui: $(STAMP)
	$(VENV)/bin/mlflow ui --backend-store-uri sqlite:///$(CURDIR)/mlruns/mlflow.db --default-artifact-root $(CURDIR)/mlruns/artifacts --host 127.0.0.1 --port 5000

clean:
	rm -rf outputs multirun .pytest_cache

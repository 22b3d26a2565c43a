# xr1 — the two commands that matter: `make demo` and `make test`.
PY ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
export MUJOCO_GL ?= egl

.PHONY: install demo test test-fast lint bench clean

$(BIN)/xr1: pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e '.[dev,hf]'
	@touch $(BIN)/xr1

install: $(BIN)/xr1

demo: install
	$(BIN)/xr1 demo

# The whole suite (what CI runs), on two workers (pytest-xdist; the machine has 2 cores): about 10 minutes.
test: install
	$(BIN)/pytest -q -n 2 --durations=15

# Without the tests marked slow: about 3.5 minutes.
test-fast: install
	$(BIN)/pytest -q -n 2 -m 'not slow'

lint: install
	$(BIN)/ruff check xr1cli tests benchmarks
	$(BIN)/ruff format --check xr1cli tests benchmarks

bench: install
	$(BIN)/python benchmarks/run_all.py

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache demo_out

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

# The whole suite (what CI runs): 15-18 minutes on 2 cores (1,787 tests in 923-1,097 s on clean clones, 2026-12-25,
# nothing else running; 16.6-19.7 min with the install). One process: under pytest-xdist (-n 2) the real-time keyboard-teleop
# and Ctrl-C recording tests missed their timing on a busy machine.
test: install
	$(BIN)/pytest -q --durations=15

# Without the tests marked slow: about 3.5 minutes.
test-fast: install
	$(BIN)/pytest -q -m 'not slow'

lint: install
	$(BIN)/ruff check xr1cli tests benchmarks
	$(BIN)/ruff format --check xr1cli tests benchmarks

bench: install
	$(BIN)/python benchmarks/run_all.py

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache demo_out

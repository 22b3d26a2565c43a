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

# The whole suite (what CI runs): the tests without wall-clock deadlines on two workers (pytest-xdist), then the
# `realtime` ones (control loops, motor watchdogs, Ctrl-C mid-recording) in one process: beside a busy worker the
# keyboard-teleop and Ctrl-C recording tests missed their timing. From a clean clone on a 2-core VM: about 12
# minutes (5.5 + 6.3), plus 1.5 minutes of install.
test: install
	$(BIN)/pytest -q -n 2 --dist worksteal -m 'not realtime' --durations=15
	$(BIN)/pytest -q -m realtime --durations=5

# Without the tests marked slow.
test-fast: install
	$(BIN)/pytest -q -n 2 --dist worksteal -m 'not slow and not realtime'
	$(BIN)/pytest -q -m 'not slow and realtime'

lint: install
	$(BIN)/ruff check xr1cli tests benchmarks
	$(BIN)/ruff format --check xr1cli tests benchmarks

bench: install
	$(BIN)/python benchmarks/run_all.py

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache demo_out

# auvtrack: `make table2` reproduces the paper's Table 2; `make test` is what CI runs.
CARGO   ?= cargo
BIN     := target/release/auvtrack
RESULTS ?= results
JOBS    ?= $(shell nproc)
PYTHON  ?= python3
VENV    ?= .venv
PY      := $(VENV)/bin/python

.PHONY: build test lint bench smoke table2 table3 table4 notebooks pyenv clean

build:
	$(CARGO) build --release --locked

# Tests build in the release profile so that polars compiles once, for the binary and the tests.
test: pyenv
	$(CARGO) fmt --all -- --check
	$(CARGO) clippy --release --locked --all-targets -- -D warnings
	AUVTRACK_PYTHON=$(abspath $(PY)) $(CARGO) test --release --locked

bench: build
	$(BIN) bench env
	$(BIN) bench update
	$(BIN) bench replay

# The paper's sweep (resumable: a second call only reports), then the tables and figures.
table2: build
	$(BIN) run experiments/table2.toml --results $(RESULTS) --jobs $(JOBS)
	$(BIN) report $(RESULTS)/table2

smoke: build
	$(BIN) run experiments/smoke.toml --results $(RESULTS) --jobs $(JOBS)
	$(BIN) report $(RESULTS)/smoke

table3 table4: build
	$(BIN) report $(RESULTS)/table2

notebooks: pyenv
	$(PY) analysis/run_notebooks.py --results $(RESULTS)

# Python packages of the validation tests and the notebooks (pinned).
pyenv: $(VENV)/.installed
$(VENV)/.installed: analysis/requirements.txt
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -r analysis/requirements.txt
	touch $@

clean:
	$(CARGO) clean

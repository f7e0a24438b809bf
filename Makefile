# auvtrack: `make table2` reproduces the paper's Table 2; `make test` runs the tests, `make lint`
# the formatting and lint checks (CI runs both, .ci/run).
CARGO   ?= cargo
BIN     := target/release/auvtrack
RESULTS ?= results
JOBS    ?= $(shell nproc)
PYTHON  ?= python3
VENV    ?= .venv
PY      := $(VENV)/bin/python

.PHONY: build test lint crosscheck bench smoke table2 table3 table4 reports robustness sweeps ablations ablations-smoke notebooks pyenv clean

build:
	$(CARGO) build --release --locked

# Tests build in the release profile so that polars compiles once, for the binary and the tests.
test: pyenv
	AUVTRACK_PYTHON=$(abspath $(PY)) $(CARGO) test --release --locked --workspace
	$(PY) -m pip install --quiet --disable-pip-version-check ./python
	$(PY) -m pytest -q python/tests

# Before a commit (and in CI): rustfmt's layout and clippy's lints, warnings as errors. Not part of
# `make test`: clippy checks every dependency again (about 2 min on 2 cores) and tests nothing.
lint:
	$(CARGO) fmt --all -- --check
	$(CARGO) clippy --release --locked --workspace --all-targets -- -D warnings

# Stable-Baselines3 on this environment (needs PyTorch, ~5 GB, so not part of `make test` or CI):
# SB3's env checker, then analysis/sb3_crosscheck.py at CROSSCHECK_SEEDS x CROSSCHECK_EPISODES
# (by default 1 x 2 episodes, which only shows that it runs: SB3 learns from episode 500 on;
# results/sb3-crosscheck/ was 3 seeds x 1500 episodes, ~25 minutes of one core a run).
CROSSCHECK_SEEDS    ?= 1
CROSSCHECK_EPISODES ?= 2
crosscheck: pyenv build
	$(PY) -m pip install --quiet --disable-pip-version-check -r python/requirements-crosscheck.txt
	$(PY) -m pip install --quiet --disable-pip-version-check ./python
	$(PY) -m pytest -q python/tests-sb3
	$(PY) analysis/sb3_crosscheck.py $(RESULTS)/sb3-crosscheck-smoke --seeds $(CROSSCHECK_SEEDS) --episodes $(CROSSCHECK_EPISODES)
	$(BIN) report $(RESULTS)/sb3-crosscheck-smoke --summary

bench: build
	$(BIN) bench env
	$(BIN) bench update
	$(BIN) bench replay

# The paper's sweep (resumable: a second call only reports), then the tables and figures.
table2: build
	$(BIN) run experiments/table2.toml --results $(RESULTS) --jobs $(JOBS)
	$(BIN) report $(RESULTS)/table2 --set report.reproduction=true

# The open paper-scale sweeps one after the other (Table 2's 30-seed p = 0.25 column, the
# reward readings, then TD3 under four samplers, all f32; the completed ones skip their sealed
# runs and only cost a plan), niced, within one time budget of BUDGET minutes: each resumes where it stopped and ends
# cleanly (exit 0) at the deadline, so every call keeps every core busy until then and the next
# call, on this machine or another holding the records, goes on from there. A sweep with failed
# runs does not stop the next; the call exits with its status. They run a copy of the binary,
# so rebuilding meanwhile changes nothing under them. Afterwards: `git add` the sealed run
# directories and `auvtrack report DIR --sealed`.
BUDGET ?= 150
SWEEPS ?= table2-p025-seeds reward-readings sound-learners
SWEEP_BIN := target/sweep/auvtrack
sweeps: build
	mkdir -p $(dir $(SWEEP_BIN)) && cp $(BIN) $(SWEEP_BIN).new && mv $(SWEEP_BIN).new $(SWEEP_BIN)
	@at=$$(date -d "+$(BUDGET) minutes" +%Y-%m-%dT%H:%M:%S) && echo "deadline $$at" && status=0 && \
	for s in $(SWEEPS); do \
		nice -n 10 $(SWEEP_BIN) run experiments/$$s.toml --results $(RESULTS) --jobs $(JOBS) --deadline $$at || status=$$?; \
	done; exit $$status

# Ends with a short screen: the head of Table 2, where the tables and figures are, how to open
# a run in Foxglove (`auvtrack report $(RESULTS)/smoke` prints every table).
smoke: build
	$(BIN) run experiments/smoke.toml --results $(RESULTS) --jobs $(JOBS)
	$(BIN) report $(RESULTS)/smoke --summary
	@echo "make smoke: the paper's 9 cells (3 algorithms x 3 p) at smoke size, 1 seed x 12 episodes each, end to end:"
	@echo "the pipeline works on this machine; at this size the numbers are no result (make table2 is the paper's sweep: hours)."

table3 table4: build
	$(BIN) report $(RESULTS)/table2 --set report.reproduction=true

# Every study's tables and figures again from its run records, each with the report settings
# its README gives (its reference, its late stage), sealed runs only (a sweep may be writing
# beside them). From the committed records, on a machine with their CPU features, the files come
# out as committed (`git status results` shows nothing); a run sealed since is new, and the
# tables take it in. table2-early-start is an old report kept as it was (its README); the
# studies not listed have no runs of their own. A study without sealed runs yet is named and
# skipped.
reports: build
	@set -e; report() { d=$$1; shift; if ls $(RESULTS)/$$d/*/DONE $(RESULTS)/$$d/*/FAILED 2> /dev/null | grep -q .; then echo "report $$d $$*"; $(BIN) report $(RESULTS)/$$d --sealed "$$@" > /dev/null; else echo "$(RESULTS)/$$d: no records, skipped"; fi; }; \
	report table2 --set report.reproduction=true; \
	report table2 $(foreach s,0 1 2 3 4 5 6 7 8 9,--only seed=$(s)); \
	report ablation-alpha --set report.reference=variant=linear-1000; \
	report ablation-offset-b --set report.reference=replay.offset_b=1e-6; \
	report ddpg-collapse --set report.late_from=0.667 --set report.reference=variant=spec; \
	report precision --set report.late_from=0.667 --set report.reference=agent.precision=f32; \
	report samplers-400; \
	report sb3-crosscheck --set report.late_from=0.667; \
	report reward-readings --set report.reference=variant=spec; \
	report sound-learners --beside $(RESULTS)/table2; \
	report sound-learners --with $(RESULTS)/table2 --only env.p=0.25; \
	report fidelity --with $(RESULTS)/table2 --only env.p=0 --only algorithm=aerdpg --set report.distance=true; \
	report lap-decomposed --with $(RESULTS)/sound-learners --with $(RESULTS)/table2 --only env.p=0.25; \
	report fidelity --only variant=td3-norm --beside $(RESULTS)/table2 --set report.td3_as_paper=true --set report.reproduction=true; \
	report fidelity --only variant=td3-norm --beside $(RESULTS)/table2 --set report.td3_as_paper=true --set report.reproduction=true --set report.units=spec

# Beyond the paper (issue 46): the PD and every committed actor scored over perturbations of
# the environment, on common random numbers (evaluation only; resumes per controller; about
# 2 minutes of both cores of a Zen 3 for 221 controllers x 51 points x 10 episodes).
robustness: build
	$(BIN) robustness experiments/robustness.toml --results $(RESULTS) --jobs $(JOBS)

# The ablations of the notebooks: quick (tens of minutes) and smoke (CI) sizes.
ablations: build
	$(BIN) run experiments/ablation-alpha-quick.toml --results $(RESULTS) --jobs $(JOBS)
	$(BIN) run experiments/ablation-offset-b-quick.toml --results $(RESULTS) --jobs $(JOBS)

ablations-smoke: build
	$(BIN) run experiments/ablation-alpha-smoke.toml --results $(RESULTS) --jobs $(JOBS)
	$(BIN) run experiments/ablation-offset-b-smoke.toml --results $(RESULTS) --jobs $(JOBS)

# Reports both experiment directories (the notebooks read the per-run metrics it writes; by
# default the committed paper-scale ablations), then executes both notebooks headless against
# them; NB_OUT set: the executed copies go there, else
# the notebooks are updated in place (outputs included).
ALPHA_RESULTS  ?= $(RESULTS)/ablation-alpha
OFFSET_RESULTS ?= $(RESULTS)/ablation-offset-b
NB_OUT ?=
notebooks: pyenv build
	@for d in $(ALPHA_RESULTS) $(OFFSET_RESULTS); do [ -d $$d ] || { echo "$$d: no run records here; run 'make sweeps' (the paper-scale ablations, hours) or 'make ablations' with ALPHA_RESULTS=$(RESULTS)/ablation-alpha-quick OFFSET_RESULTS=$(RESULTS)/ablation-offset-b-quick (minutes)"; exit 1; }; done
	$(BIN) report $(ALPHA_RESULTS) --sealed --set report.reference=variant=linear-1000 > /dev/null
	$(BIN) report $(OFFSET_RESULTS) --sealed --set report.reference=replay.offset_b=1e-6 > /dev/null
	cd analysis && $(abspath $(PY)) run_notebooks.py ablation_alpha.ipynb $(abspath $(ALPHA_RESULTS)) $(if $(NB_OUT),--output $(abspath $(NB_OUT))/ablation_alpha.ipynb)
	cd analysis && $(abspath $(PY)) run_notebooks.py ablation_offset_b.ipynb $(abspath $(OFFSET_RESULTS)) $(if $(NB_OUT),--output $(abspath $(NB_OUT))/ablation_offset_b.ipynb)

# Python packages of the validation tests, the binding's tests and the notebooks (pinned; no
# PyTorch: `make crosscheck` adds it).
pyenv: $(VENV)/.installed
$(VENV)/.installed: analysis/requirements.txt python/requirements-test.txt
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -r analysis/requirements.txt -r python/requirements-test.txt
	touch $@

clean:
	$(CARGO) clean

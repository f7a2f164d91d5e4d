# panelflutter: `make` lists the targets.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.DEFAULT_GOAL := help
.PHONY: help install test test-all test-portable reproduce bench clean regression-update

help:  ## list the targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | awk -F':.*## ' '{printf "  %-10s %s\n", $$1, $$2}'

$(PY):
	$(PYTHON) -m venv $(VENV)

$(STAMP): pyproject.toml | $(PY)
	$(PY) -m pip install -e '.[dev]' || $(PY) -m pip install --no-build-isolation -e '.[dev]'  # offline fallback
	touch $(STAMP)

install: $(STAMP)  ## create .venv (if missing) and pip install -e '.[dev]' (re-runs when pyproject.toml changes)

test: install  ## fast test suite (not slow)
	$(VENV)/bin/pytest -q -m "not slow"

test-all: install  ## every test, slow ones included
	$(VENV)/bin/pytest -q

test-portable: install  ## every quick study under every round-off perturbation (BLAS threads, 1e-13 noise, renumbered DOF) vs its record
	$(PY) -m tests.regression.portable

reproduce: install  ## recompute the paper's figures (studies/run_all.py)
	@if [ -f studies/run_all.py ]; then $(PY) studies/run_all.py; \
	else echo "studies/run_all.py does not exist yet: nothing to reproduce"; fi

regression-update: install  ## recompute tests/regression/*.json from the quick studies and show what changed
	$(PY) -m tests.regression.regress update
	@git --no-pager diff --stat -- tests/regression || true

bench: install  ## benchmarks (bench/run_all.py); timings are informative, never pass/fail
	@if [ -f bench/run_all.py ]; then $(PY) bench/run_all.py; \
	else echo "bench/run_all.py does not exist yet: no benchmarks"; fi

clean:  ## remove caches and build leftovers (keeps .venv)
	rm -rf .flutter-cache .pytest_cache build dist *.egg-info
	find . -path ./$(VENV) -prune -o -name __pycache__ -type d -prune -exec rm -rf {} +

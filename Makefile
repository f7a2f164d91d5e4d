# panelflutter: `make` lists the targets.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
LOCK   := requirements.lock
#: pyNastran (Nastran decks of `flutter export`) and its pure-Python requirements, installed without its numpy<2 pin
NASTRAN := pyNastran==1.4.1 cpylog==1.6.0 docopt-ng==0.9.0 colorama==0.4.6

.DEFAULT_GOAL := help
.PHONY: help install test test-all test-portable docs reproduce reproduce-all reproduce-quick reproduce-campaign results bench clean regression-update lock table2

help:  ## list the targets
	@grep -E '^[a-z0-9-]+:.*## ' $(MAKEFILE_LIST) | awk -F':.*## ' '{printf "  %-10s %s\n", $$1, $$2}'

$(PY):
	$(PYTHON) -m venv $(VENV)

$(STAMP): pyproject.toml $(LOCK) Makefile | $(PY)
	$(PY) -m pip install -c $(LOCK) -e '.[dev]' || $(PY) -m pip install --no-build-isolation -c $(LOCK) -e '.[dev]'  # offline fallback
	$(PY) -m pip install --no-deps $(NASTRAN)  # pyNastran 1.4.1 declares numpy<2 but its BDF/F06 code runs on numpy 2 (panelflutter_cli/export/pynastran.py)
	$(VENV)/bin/flutter cache warm  # compile the numba kernels once (about 1.5 min of CPU), not in the first run
	touch $(STAMP)

install: $(STAMP)  ## create .venv (if missing) and pip install -e '.[dev]' pinned by requirements.lock (re-runs when pyproject.toml, the lock or this Makefile changes); pyNastran without its numpy<2 pin; compile the kernels

# The lock is rewritten only when the whole resolution succeeded; the throw-away venv is always removed.
lock:  ## re-resolve the ranges of pyproject.toml in a throw-away venv and rewrite requirements.lock (needs PyPI)
	@tmp=$$(mktemp -d) && trap 'rm -rf "$$tmp"' EXIT && \
	$(PYTHON) -m venv "$$tmp/venv" && \
	"$$tmp/venv/bin/python" -m pip install -q -e '.[dev]' && \
	plat=$$("$$tmp/venv/bin/python" -c 'import platform as p; print("Python", p.python_version() + ",", p.system(), p.machine())') && \
	{ echo "# Exact versions of the resolved dev environment (constraints for \`make install\`: pip install -c $(LOCK) -e '.[dev]')."; \
	  echo "# $$plat. Refresh with \`make lock\` (re-resolves the ranges of pyproject.toml in a throw-away venv)."; \
	  "$$tmp/venv/bin/python" -m pip freeze --exclude-editable | grep -v '^#' | grep -iv '^panelflutter'; } > "$$tmp/lock" && \
	mv "$$tmp/lock" $(LOCK) && echo "wrote $(LOCK) ($$(grep -c '==' $(LOCK)) packages); review with: git diff $(LOCK)"

test: install  ## fast test suite (not slow), on 2 pytest-xdist workers
	$(VENV)/bin/pytest -q -m "not slow" -n 2 --dist loadgroup

test-all: install  ## every test, slow ones included
	$(VENV)/bin/pytest -q

test-portable: install  ## every quick study under every round-off perturbation (BLAS threads, 1e-13 noise, renumbered DOF) vs its record
	$(PY) -m tests.regression.portable

docs: install  ## build the docs site into docs/_build/html (Sphinx + MyST; warnings are errors)
	$(VENV)/bin/sphinx-build -W --keep-going -q -b html docs docs/_build/html
	@echo "docs/_build/html/index.html"

reproduce: install  ## every figure and table of the paper, full mode (studies/out/; writes nothing else)
	$(PY) studies/run_all.py

reproduce-all: install  ## the paper's figures and tables and every study beyond the paper, full mode (studies/out/)
	$(PY) studies/run_all.py --all

reproduce-quick: install  ## the quick variant of every study (a few minutes; studies/out/)
	$(PY) studies/run_all.py --all --quick

reproduce-campaign: install  ## the studies with a campaign size at it: layout searches over 7 yaws, the whole yaw schedule (hours on 2 cores; studies/out/*_campaign.*)
	FLUTTER_CAMPAIGN=1 $(PY) studies/run_all.py --all layout_ robust_schedule

results: install  ## developers: commit the last `make reproduce-all` (studies/summary_full.json, studies/timings.json, README blocks)
	$(PY) studies/run_all.py --results
	@git --no-pager diff --stat -- README.md studies/summary_full.json studies/timings.json || true

regression-update: install  ## recompute tests/regression/*.json from the quick studies and show what changed
	$(PY) -m tests.regression.regress update
	@git --no-pager diff --stat -- tests/regression || true

table2: install  ## paper Table 2: bimorph static deflection (studies/table2_bimorph.py), printed as a table
	$(PY) studies/table2_bimorph.py

bench: install  ## benchmarks (bench/run_all.py); timings are informative, never pass/fail
	@if [ -f bench/run_all.py ]; then $(PY) bench/run_all.py; \
	else echo "bench/run_all.py does not exist yet: no benchmarks"; fi

clean:  ## remove caches and build leftovers (keeps .venv)
	rm -rf .flutter-cache .pytest_cache build dist *.egg-info
	find . -path ./$(VENV) -prune -o -name __pycache__ -type d -prune -exec rm -rf {} +

# lmslam: every target bootstraps its own virtual environment from pyproject.toml.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
# Real indoor maps live outside the repo: ../shared/data unless LMSLAM_DATA is set.
export LMSLAM_DATA ?= $(abspath ../shared/data)
QUICK ?=

.PHONY: venv test bench lint experiments experiments-quick fig-1 fig-3 fig-4 fig-5 table-1 table-2 marker-benefit robust-backend place-recognition aliasing clean

venv: $(STAMP)
$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[dev]'
	touch $(STAMP)

test: $(STAMP)
	$(PY) -m pytest

bench: $(STAMP)
	@for b in bench/bench_*.py; do echo "== $$b"; $(PY) $$b || exit 1; done

lint: $(STAMP)
	$(VENV)/bin/ruff check lmslam tests experiments bench
	$(VENV)/bin/mypy lmslam

experiments: $(STAMP)
	$(PY) -m experiments.run_all $(QUICK)

experiments-quick: $(STAMP)
	$(PY) -m experiments.run_all --quick

fig-1: $(STAMP)
	$(PY) -m experiments.run_all --only manhattan $(QUICK)
fig-3: fig-1  # one experiment draws both: `make fig-1 fig-3` runs it once
table-2: $(STAMP)
	$(PY) -m experiments.run_all --only crossval $(QUICK)
fig-4: $(STAMP)
	$(PY) -m experiments.run_all --only sensor_range $(QUICK)
fig-5: $(STAMP)
	$(PY) -m experiments.run_all --only victoria_park $(QUICK)
table-1: $(STAMP)
	$(PY) -m experiments.run_all --only real_robot $(QUICK)
marker-benefit: $(STAMP)
	$(PY) -m experiments.run_all --only marker_benefit $(QUICK)
robust-backend: $(STAMP)
	$(PY) -m experiments.run_all --only robust_backend $(QUICK)
place-recognition: $(STAMP)
	$(PY) -m experiments.run_all --only place_recognition $(QUICK)
aliasing: $(STAMP)
	$(PY) -m experiments.run_all --only aliasing $(QUICK)

clean:
	rm -rf $(VENV) results .pytest_cache

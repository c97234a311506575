# Two entry points for a fresh machine: `make demo` (set up, optimize and show the default gait)
# and `make test` (set up, run the default test suite).  Everything installs into .venv.
PYTHON ?= python3
VENV   ?= .venv
PY      = $(VENV)/bin/python
OUT    ?= out/demo

.PHONY: setup demo test test-slow lint bench docs clean

setup: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $@

demo: setup
	$(VENV)/bin/rollingknee demo --out $(OUT)

test: setup
	$(PY) -m pytest -q

test-slow: setup
	$(PY) -m pytest -q -m slow

lint: setup
	$(VENV)/bin/ruff check src tests benchmarks
	$(VENV)/bin/mypy

bench: setup
	$(PY) benchmarks/run.py

# Regenerate the README's pictures and tables (README, Running the studies, for the latest time
# on 2 cores).  Resumable (rerun after a kill: finished cases are reused; the robots table reuses
# HYDROïD's from out/studies); SCHEDULER=tcp://HOST:PORT runs the cases on a Dask cluster.
STUDY = $(VENV)/bin/rollingknee study --out out/studies $(if $(SCHEDULER),--scheduler $(SCHEDULER))
docs: setup
	$(PY) tools/make_model_figure.py
	$(VENV)/bin/rollingknee demo --quiet --out $(OUT)
	$(PY) tools/make_strip.py --gait $(OUT)/gait.json --out docs
	$(STUDY) all
	$(STUDY) profiles
	$(STUDY) transmission
	$(STUDY) families
	$(STUDY) regime
	$(STUDY) radii-map
	mkdir -p docs/studies && cp out/studies/speed/*.png out/studies/radii/*.png out/studies/knee/*.png out/studies/profiles/*.png out/studies/transmission/*.png out/studies/families/*.png out/studies/regime/*.png out/studies/radii-map/*.png docs/studies/
	$(PY) tools/robots_table.py --out out/robots --reuse out/studies $(if $(SCHEDULER),--scheduler $(SCHEDULER))

clean:
	rm -rf $(VENV) out build *.egg-info

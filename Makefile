# Two entry points for a fresh machine: `make demo` (set up, optimize and show the default gait)
# and `make test` (set up, run the default test suite).  Everything installs into .venv.
PYTHON ?= python3
VENV   ?= .venv
PY      = $(VENV)/bin/python
OUT    ?= out/demo

.PHONY: setup demo test test-slow lint bench docs clean lock

setup: $(VENV)/.installed

# constraints.txt: the exact versions the README's numbers were made with (rounding differs
# between releases, and an optimizer turns a last bit into another path); `make lock` re-pins
$(VENV)/.installed: pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -c constraints.txt -e '.[dev]'
	touch $@

lock: setup
	{ sed -n '1,2p' constraints.txt; $(PY) -m pip freeze --exclude-editable; } > constraints.txt.new
	mv constraints.txt.new constraints.txt

demo: setup
	$(VENV)/bin/rollingknee demo --out $(OUT)

test: setup
	$(PY) -m pytest -q

test-slow: setup
	$(PY) -m pytest -q -m slow

lint: setup
	$(VENV)/bin/ruff check src tests benchmarks tools
	$(VENV)/bin/mypy

bench: setup
	$(PY) benchmarks/run.py

# Regenerate the README's pictures and tables (README, Running the studies, for the latest time
# on 2 cores): tools/make_docs.py runs the steps side by side, logs in out/logs.  Resumable
# (rerun after a kill: finished cases are reused; the robots table reuses HYDROïD's from
# out/studies); SCHEDULER=tcp://HOST:PORT runs the cases on a Dask cluster.
docs: setup
	$(PY) tools/make_docs.py $(if $(SCHEDULER),--scheduler $(SCHEDULER))

clean:
	rm -rf $(VENV) out build *.egg-info

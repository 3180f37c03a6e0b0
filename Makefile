# Two set-up commands: `make demo` (the main job) and `make test` (the tests). Both create .venv
# and install what they need on a fresh machine; a second run skips the install (stamp file).
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
BENCH_STAMP := $(VENV)/.installed-bench
JOBS ?= 2
# one BLAS thread per process: small numpy operations inside 1 kHz callbacks run several times
# slower with a BLAS thread pool, and test workers already use both cores
export OPENBLAS_NUM_THREADS ?= 1
export OMP_NUM_THREADS ?= 1

.PHONY: demo test bench lint clean

$(PY):
	$(PYTHON) -m venv $(VENV)

$(STAMP): pyproject.toml | $(PY)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e ".[test,notebooks]"
	touch $@

$(BENCH_STAMP): $(STAMP)
	$(PY) -m pip install -q -e ".[test,notebooks,bench]"
	touch $@

demo: $(STAMP)
	mkdir -p out
	$(VENV)/bin/multiphase demo --record out/demo.html

lint: $(STAMP)
	$(VENV)/bin/ruff check .

test: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/pytest -q -n $(JOBS) --nbmake tests notebooks

bench: $(BENCH_STAMP)
	$(PY) benchmarks/run_all.py

clean:
	rm -rf $(VENV) .cache out .pytest_cache

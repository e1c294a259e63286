# All set-up happens here: `make demo` and `make test` work on a fresh machine.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
PIP    := $(PY) -m pip
STAMP  := $(VENV)/.graspgen-installed
PYTEST_ARGS ?=

# Tests and demos keep their caches out of $HOME and never reach the network.
export WANDB_MODE ?= disabled

.PHONY: install demo ablation test test-slow test-all bench lint clean

$(PY):
	$(PYTHON) -m venv $(VENV)

# torch first, from the constraints file (the CPU wheel on this machine), then the package.
$(STAMP): $(PY) pyproject.toml constraints.txt
	$(PIP) install -q -c constraints.txt torch
	$(PIP) install -q -c constraints.txt -e '.[dev]'
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/graspgen demo --out demo_out

ablation: $(STAMP)
	$(VENV)/bin/graspgen ablate --out ablation

test: $(STAMP)
	$(PY) -m pytest -q $(PYTEST_ARGS)

test-slow: $(STAMP)
	$(PY) -m pytest -q -m slow $(PYTEST_ARGS)

test-all: $(STAMP)
	$(PY) -m pytest -q -m '' $(PYTEST_ARGS)

bench: $(STAMP)
	@set -e; for f in benchmarks/bench_*.py; do echo "== $$f"; $(PY) $$f; done

lint: $(STAMP)
	$(VENV)/bin/ruff check graspgen tests benchmarks examples
	$(VENV)/bin/ruff format --check graspgen tests benchmarks examples

clean:
	rm -rf $(VENV) demo_out ablation .pytest_cache build

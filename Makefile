# All set-up happens here: `make demo` and `make test` work on a fresh machine.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
PIP    := $(PY) -m pip
STAMP  := $(VENV)/.graspgen-installed
PYTEST_ARGS ?=

# Tests and demos keep their caches out of $HOME and never reach the network.
export WANDB_MODE ?= disabled


NPM    ?= npm
# the Khronos glTF validator and three.js, which the GLB export is tested against (tests/js)
JS_TOOLS := tests/js/node_modules/.graspgen-installed

.PHONY: install demo demo-train default-model ablation test test-slow test-browser test-blender blender-tool test-all bench lint clean

$(PY):
	$(PYTHON) -m venv $(VENV)

# torch first, from the constraints file (the CPU wheel on this machine), then the package.
$(STAMP): $(PY) pyproject.toml constraints.txt
	$(PIP) install -q -c constraints.txt torch
	$(PIP) install -q -c constraints.txt -e '.[dev]'
	touch $(STAMP)

install: $(STAMP)

$(JS_TOOLS): tests/js/package.json tests/js/package-lock.json
	$(NPM) ci --prefix tests/js --no-audit --no-fund --silent
	touch $(JS_TOOLS)

# the shipped default model: generate, render and check motions for objects it never saw (~1 min)
demo: $(STAMP)
	$(VENV)/bin/graspgen demo --out demo_out

# train the three stages briefly from scratch, then generate, render and evaluate (~10 min)
demo-train: $(STAMP)
	$(VENV)/bin/graspgen demo-train --out demo_train_out

# retrain the shipped model (<= 2 h on 2 CPU cores; resumes) and install it into the package
default-model: $(STAMP)
	$(VENV)/bin/graspgen train-default --out default_model_run
	rm -rf graspgen/models/default && cp -r default_model_run/bundle graspgen/models/default

ablation: $(STAMP)
	$(VENV)/bin/graspgen ablate --out ablation

# GRASPGEN_REQUIRE_TOOLS: a test whose external checker (node, chromium) is missing fails instead of skipping.
test: $(STAMP) $(JS_TOOLS)
	GRASPGEN_REQUIRE_TOOLS=1 $(PY) -m pytest -q $(PYTEST_ARGS)

test-slow: $(STAMP) $(JS_TOOLS)
	GRASPGEN_REQUIRE_TOOLS=1 $(PY) -m pytest -q -m slow $(PYTEST_ARGS)

# the viewer and a GLB in three.js, in headless Chromium (Debian's package, installed when missing);
# their screenshots are docs/img/viewer.png (the README's) and docs/img/glb_three.png
BROWSER_STAMP := $(VENV)/.graspgen-browser-installed
$(BROWSER_STAMP): $(STAMP)
	@command -v chromium >/dev/null || { apt-get update -q && apt-get install -y -q chromium; } \
	  || { echo "make test-browser: install Debian's chromium (apt-get install chromium)" >&2; exit 1; }
	$(PIP) install -q -c constraints.txt -e '.[dev,browser]'
	touch $(BROWSER_STAMP)

test-browser: $(BROWSER_STAMP) $(JS_TOOLS)
	GRASPGEN_REQUIRE_TOOLS=1 GRASPGEN_VIEWER_SCREENSHOT=$(CURDIR)/docs/img/viewer.png \
	  GRASPGEN_GLB_SCREENSHOT=$(CURDIR)/docs/img/glb_three.png \
	  $(PY) -m pytest -q -m browser $(PYTEST_ARGS)

# the GLB and BVH imported by Blender itself (Debian's blender, installed when missing)
blender-tool:
	@command -v blender >/dev/null || { apt-get update -q && apt-get install -y -q --no-install-recommends blender python3-numpy; } \
	  || { echo "make test-blender: install Blender (apt-get install blender python3-numpy)" >&2; exit 1; }

test-blender: $(STAMP) blender-tool
	GRASPGEN_REQUIRE_TOOLS=1 $(PY) -m pytest -q -m blender $(PYTEST_ARGS)

test-all: $(BROWSER_STAMP) $(JS_TOOLS) blender-tool
	GRASPGEN_REQUIRE_TOOLS=1 $(PY) -m pytest -q -m '' $(PYTEST_ARGS)

bench: $(STAMP)
	@set -e; for f in benchmarks/bench_*.py; do echo "== $$f"; $(PY) $$f; done

lint: $(STAMP)
	$(VENV)/bin/ruff check graspgen tests benchmarks examples
	$(VENV)/bin/ruff format --check graspgen tests benchmarks examples

clean:
	rm -rf $(VENV) demo_out demo_train_out ablation .pytest_cache build tests/js/node_modules

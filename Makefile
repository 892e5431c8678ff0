# magcap: `make run` and `make test` do all the set-up on a fresh machine.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
OUT ?= out
ZENOH_PORT ?= 7447
UI_PORT ?= 8080

.PHONY: run test test-generic lint format bench report docs clean

# uv installs the same versions as pip (they read the same index) in half the time: its
# downloads and unpacking run in parallel.
$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet uv
	$(VENV)/bin/uv pip install --quiet --python $(PY) -e '.[test,docs]'
	touch $(STAMP)

# The backend (in the stomach phantom: what an operator rehearses) and the console, both on
# loopback; Ctrl-C stops both. SCENE=tank opens the paper's tank instead.
SCENE ?= stomach
run: $(STAMP)
	@trap 'kill $$srv $$app 2>/dev/null; wait 2>/dev/null' INT TERM EXIT; \
	$(PY) -m server --port $(ZENOH_PORT) --scene $(SCENE) & srv=$$!; \
	$(PY) -m app --port $(UI_PORT) --zenoh-port $(ZENOH_PORT) & app=$$!; \
	for i in $$(seq 1 120); do \
	  if $(PY) -c "import urllib.request as u; u.urlopen('http://127.0.0.1:$(UI_PORT)/', timeout=1)" 2>/dev/null; then break; fi; \
	  sleep 0.5; \
	done; \
	echo ""; echo "  magcap console: http://127.0.0.1:$(UI_PORT)  (backend on tcp/127.0.0.1:$(ZENOH_PORT); Ctrl-C stops both)"; echo ""; \
	wait $$srv $$app

# The physics and analysis reports (figures + metrics.json) under $(OUT)/.
report: $(STAMP)
	$(PY) -m sim.analysis sigma5 --out $(OUT)/sigma5
	$(PY) -m sim.analysis jfa-map --out $(OUT)/jfa-map --points 100
	$(PY) -m sim.experiments all --out $(OUT)/experiments

# After the kernels are compiled once, the tests run in parallel (pytest-xdist, TEST_JOBS
# workers; tests sharing a session fixture stay on one worker: tests/conftest.py), then those
# marked `realtime` (their claim is about wall-clock behaviour) one at a time on a quiet
# machine. Each stage prints its wall time; each phase lists its slowest tests.
TEST_JOBS ?= 2
STAGE := bash .ci/stage
PYTEST := $(PY) -m pytest --durations=40
test: $(STAMP)
	@$(STAGE) lint sh -c '$(PY) -m ruff check . && $(PY) -m ruff format --check .'
	@$(STAGE) warm-up $(PY) -m sim.warmup
	@$(STAGE) tests $(PYTEST) -n $(TEST_JOBS) --dist loadgroup -m "not realtime"
	@$(STAGE) tests-realtime $(PYTEST) -m realtime

# The whole suite with the compiled kernels built for a generic x86-64 CPU (no AVX, no FMA),
# in a cache of their own: a test tuned to one CPU's floating point shows itself here.
test-generic: $(STAMP)
	NUMBA_CPU_NAME=generic NUMBA_CACHE_DIR=$(CURDIR)/.cache/numba-generic $(MAKE) test

# The documentation site (docs/, mkdocs.yml) into site/; strict: a broken link, heading or API
# reference fails. `make test` builds it too (tests/test_docs.py).
docs: $(STAMP)
	$(PY) -m mkdocs build --strict

lint: $(STAMP)
	$(PY) -m ruff check .

format: $(STAMP)
	$(PY) -m ruff format .
	$(PY) -m ruff check --fix .

bench: $(STAMP)
	$(PY) -m bench --json

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache .cache site

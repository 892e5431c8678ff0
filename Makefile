# magcap: `make run` and `make test` do all the set-up on a fresh machine.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
OUT ?= out
ZENOH_PORT ?= 7447
UI_PORT ?= 8080

.PHONY: run test lint format bench report clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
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

test: $(STAMP)
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .
	$(PY) -m sim.warmup
	$(PY) -m pytest

lint: $(STAMP)
	$(PY) -m ruff check .

format: $(STAMP)
	$(PY) -m ruff format .
	$(PY) -m ruff check --fix .

bench: $(STAMP)
	$(PY) -m bench --json

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache

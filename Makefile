# Rowpilot: one-command set-up. `make run` installs into .venv/ (and node_modules/), builds the
# console and runs the server; `make test` installs and runs every check. Both work on a fresh
# machine with python3 >= 3.11 and Node.js with npm; the browser test needs Debian's chromium.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
EXAMPLE_FIELD := fields/wageningen-2008

.PHONY: install console run demo test lint bench clean browser

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $@

install: $(VENV)/.installed

node_modules/.installed: package.json package-lock.json
	npm ci --no-audit --no-fund
	touch $@

frontend/dist/index.html: node_modules/.installed vite.config.ts frontend/index.html frontend/tsconfig.json $(wildcard frontend/src/* frontend/src/api/*)
	npm run build

console: frontend/dist/index.html

run: install console
	$(BIN)/rowpilot serve --field $(EXAMPLE_FIELD)

demo: install
	$(BIN)/rowpilot field check $(EXAMPLE_FIELD)
	$(BIN)/rowpilot simulate $(EXAMPLE_FIELD)

lint: install
	$(BIN)/ruff check backend tests bench
	$(BIN)/ruff format --check backend tests bench
	$(BIN)/mypy

# The browser tests drive Debian's chromium: installed here when it is missing and we may (root
# with apt-get), else make stops at once with one line saying how.
browser:
	@command -v chromium >/dev/null 2>&1 || { \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium fonts-liberation; \
	  else \
	    echo "make test: the browser tests need Debian's chromium: run 'sudo apt-get install -y chromium fonts-liberation', then make test again" >&2; \
	    exit 1; \
	  fi; }

test: browser lint console
	$(BIN)/pytest
	npm test

bench: install console
	$(BIN)/python bench/bench_field.py
	$(BIN)/python bench/bench_route.py
	$(BIN)/python bench/bench_turns.py
	$(BIN)/python bench/bench_sim.py
	$(BIN)/python bench/bench_vision.py
	$(BIN)/python bench/bench_vision_cases.py
	$(BIN)/python bench/bench_server.py
	$(BIN)/python bench/bench_estop_under_load.py
	node bench/bench_replay.mjs

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache node_modules frontend/dist

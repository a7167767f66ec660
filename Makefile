# Rowpilot: one-command set-up. `make run` installs into .venv/ (and node_modules/), builds the
# console and runs the server; `make test` installs and runs every check. Both work on a fresh
# machine with python3 >= 3.11 and Node.js with npm; the browser test needs Debian's chromium.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
EXAMPLE_FIELD := fields/wageningen-2008

.PHONY: install console run demo test lint bench clean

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

test: lint console
	$(BIN)/pytest
	npm test

bench: install console
	$(BIN)/python bench/bench_field.py
	$(BIN)/python bench/bench_sim.py
	$(BIN)/python bench/bench_vision.py
	$(BIN)/python bench/bench_server.py
	node bench/bench_replay.mjs

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache node_modules frontend/dist

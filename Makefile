# Two-command quick start: `make serve` (install + run the service), `make test` (install + run every test).
# Installing is done once per change of pyproject.toml (stamp files in the venv), so `make serve` starts
# offline once installed: nothing is fetched when nothing changed. The install compiles the planner too.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
# stamps: the venv holds the runtime install / the install with the test and bench extras
INSTALLED := $(VENV)/.installed
INSTALLED_TEST := $(VENV)/.installed-test
# stamp: the planner's numba kernels are compiled into numba's on-disk cache (`pde-search warm-up`: about a
# minute on 2 cores, once per install and per change of a kernel's source), so that the first plan and a new
# worker start at once instead of compiling for minutes behind a queued plan
WARMED := $(VENV)/.warmed-up
KERNEL_SOURCES := $(shell grep -rl --include='*.py' numba pde_search 2>/dev/null)

.PHONY: serve test test-fast lint typecheck check install install-test warm-up bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(INSTALLED): pyproject.toml | $(BIN)/python
	$(BIN)/pip install --quiet -e .
	touch $@

# the test install is a superset of the runtime one: it satisfies both stamps
$(INSTALLED_TEST): pyproject.toml | $(BIN)/python
	$(BIN)/pip install --quiet -e '.[test,bench]'
	touch $(INSTALLED) $@

$(WARMED): $(INSTALLED) $(KERNEL_SOURCES)
	$(BIN)/pde-search warm-up
	touch $@

install: $(INSTALLED) $(WARMED)

install-test: $(INSTALLED_TEST) $(WARMED)

warm-up: $(WARMED)

serve: install
	$(BIN)/pde-search serve

test: install-test
	$(BIN)/python -m pytest -q

# the quick loop: the tests that start no server, browser, worker process or PostgreSQL (about 3 minutes)
test-fast: install-test
	$(BIN)/python -m pytest -q --ignore=tests/service

# ruff: pycodestyle, pyflakes, import order (pyproject.toml [tool.ruff])
lint: install-test
	$(BIN)/ruff check .

# mypy with the pydantic plugin on pde_search, app and worker (pyproject.toml [tool.mypy])
typecheck: install-test
	$(BIN)/mypy

check: lint typecheck

bench: install-test
	$(BIN)/python bench/speed.py

clean:
	rm -rf $(VENV)

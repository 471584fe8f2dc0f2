# Two-command quick start: `make serve` (install + run the service), `make test` (install + run every test).
# Installing is done once per change of pyproject.toml (stamp files in the venv), so `make serve` starts
# offline once installed: nothing is fetched when nothing changed.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
# stamps: the venv holds the runtime install / the install with the test and bench extras
INSTALLED := $(VENV)/.installed
INSTALLED_TEST := $(VENV)/.installed-test

.PHONY: serve test install install-test bench clean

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

install: $(INSTALLED)

install-test: $(INSTALLED_TEST)

serve: install
	$(BIN)/pde-search serve

test: install-test
	$(BIN)/python -m pytest -q

bench: install-test
	$(BIN)/python bench/speed.py

clean:
	rm -rf $(VENV)

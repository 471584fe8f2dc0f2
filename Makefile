# Two-command quick start: `make serve` (install + run the service), `make test` (install + run every test).
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin

.PHONY: serve test install install-test bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

install: $(BIN)/python
	$(BIN)/pip install --quiet -e .

install-test: $(BIN)/python
	$(BIN)/pip install --quiet -e '.[test,bench]'

serve: install
	$(BIN)/pde-search serve

test: install-test
	$(BIN)/python -m pytest -q

bench: install-test
	$(BIN)/python bench/speed.py

clean:
	rm -rf $(VENV)

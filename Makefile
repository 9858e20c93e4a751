# The README's two commands: `make run` and `make test`. Both create .venv on first use.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
PRESET ?= pointmaze-occupancy
ARGS ?=

.PHONY: run test test-all docs bench clean

$(BIN)/qdframe: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[dev]"
	touch $@

run: $(BIN)/qdframe
	$(BIN)/qdframe run $(PRESET) $(ARGS)

test: $(BIN)/qdframe
	$(BIN)/ruff check qdframe tests benchmarks plugins scripts
	$(BIN)/python -m pytest $(ARGS)

test-all: $(BIN)/qdframe
	$(BIN)/python -m pytest -m "" $(ARGS)

docs: $(BIN)/qdframe
	$(BIN)/mkdocs build --strict

bench: $(BIN)/qdframe
	$(BIN)/python benchmarks/generation_phases.py

clean:
	rm -rf $(VENV) site runs

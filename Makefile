# The README's two commands: `make run` and `make test`. Both create .venv on first use,
# installing the exact versions of constraints.txt; `make lock` refreshes that file.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
LOCK := constraints.txt
PRESET ?= pointmaze-occupancy
ARGS ?=
# pytest-xdist workers: test files are dealt out whole, so a module's fixtures and compiled
# programs stay in one process.
WORKERS ?= 2
PYTEST := $(BIN)/python -m pytest -n $(WORKERS) --dist loadfile
LINTED := qdframe tests benchmarks plugins scripts docs/notebooks

.PHONY: run test test-fast test-all test-extras docs docs-shots bench check-lock lock clean

$(BIN)/qdframe: pyproject.toml $(LOCK)
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet -c $(LOCK) --upgrade pip
	$(BIN)/python -m pip install --quiet -c $(LOCK) -e ".[dev]"
	touch $@

run: $(BIN)/qdframe
	$(BIN)/qdframe run $(PRESET) $(ARGS)

test: $(BIN)/qdframe
	$(BIN)/ruff check $(LINTED)
	$(BIN)/lint-imports
	$(PYTEST) --durations=15 $(ARGS)

# The unit tests, each component compiled at small sizes: no end-to-end runs, subprocesses or
# trainings to convergence (slow), no Brax physics (brax).
test-fast: $(BIN)/qdframe
	$(PYTEST) -m "not slow and not brax and not heavy" --durations=15 $(ARGS)

test-all: $(BIN)/qdframe
	$(PYTEST) -m "" $(ARGS)

# The tests of the optional extras' components (marked `extra`; skipped in .venv, which has no
# extras), in a venv of their own: the lock plus the extras' pinned packages. MuJoCo Playground
# brings MuJoCo Warp (400 MB), which is why it is not part of dev.
EXTRAS := .venv-extras
EXTRAS_LOCK := constraints-extras.txt

$(EXTRAS)/bin/qdframe: pyproject.toml $(LOCK) $(EXTRAS_LOCK)
	$(PYTHON) -m venv $(EXTRAS)
	$(EXTRAS)/bin/python -m pip install --quiet -c $(LOCK) -c $(EXTRAS_LOCK) --upgrade pip
	$(EXTRAS)/bin/python -m pip install --quiet -c $(LOCK) -c $(EXTRAS_LOCK) -e ".[dev,playground,ribs]"
	touch $@

test-extras: $(EXTRAS)/bin/qdframe
	$(EXTRAS)/bin/python -m pytest -n $(WORKERS) --dist loadfile -m extra --durations=10 $(ARGS)

docs: $(BIN)/qdframe
	$(BIN)/mkdocs build --strict

# The built site as headless Chromium shows it (Debian's chromium), one PNG per page in docs-shots/.
docs-shots: docs
	$(BIN)/python scripts/docs_screenshots.py --out docs-shots

bench: $(BIN)/qdframe
	$(BIN)/python benchmarks/generation_phases.py

# The installed packages are exactly the locked ones (no more, no fewer, same versions).
check-lock: $(BIN)/qdframe
	diff <(grep -v '^#' $(LOCK) | sort) <($(BIN)/python -m pip freeze --all --exclude-editable | sort)

# Newest releases that pyproject.toml admits, in a scratch venv; the lock is rewritten only if
# lint and the test suite pass on them.
lock:
	rm -rf .venv-lock
	$(PYTHON) -m venv .venv-lock
	.venv-lock/bin/python -m pip install --quiet --upgrade pip
	.venv-lock/bin/python -m pip install --quiet -e ".[dev]"
	.venv-lock/bin/ruff check $(LINTED)
	.venv-lock/bin/python -m pytest
	{ sed -n '/^#/p' $(LOCK); .venv-lock/bin/python -m pip freeze --all --exclude-editable; } > $(LOCK).new
	mv $(LOCK).new $(LOCK)
	rm -rf .venv-lock

clean:
	rm -rf $(VENV) $(EXTRAS) .venv-lock site docs-shots runs

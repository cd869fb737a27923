# Two entry points for a fresh machine; each creates .venv and installs what it needs first.
# python3.11 where there is one (what the project is tested on), else python3.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV ?= .venv
BIN := $(VENV)/bin
# Installed once: again only when pyproject.toml changes (make clean, or rm this, to force).
INSTALLED := $(VENV)/.installed

.PHONY: run test test-slow install lint bench clean

$(BIN)/activate:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --upgrade pip

$(INSTALLED): pyproject.toml | $(BIN)/activate
	$(BIN)/pip install -e ".[dev]"
	touch $@

install: $(INSTALLED)

# The main job: a short run on the default (paper) scenario.
run: $(INSTALLED)
	$(BIN)/python -m marl_uav.experiments.quickstart

# The default suite leaves out the tests marked slow (pyproject.toml's addopts); test-slow
# runs only those (the end-to-end sweeps, packaging, long training runs).
test: $(INSTALLED)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/python -m pytest -n 2 tests
	$(BIN)/mkdocs build --strict --site-dir $(VENV)/site

test-slow: $(INSTALLED)
	$(BIN)/python -m pytest -n 2 -m slow tests

bench: $(INSTALLED)
	$(BIN)/python -m marl_uav.bench.env

lint: $(INSTALLED)
	$(BIN)/ruff check . && $(BIN)/ruff format --check .

clean:
	rm -rf $(VENV) outputs multirun .pytest_cache

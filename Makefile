# Two entry points for a fresh machine; each creates .venv and installs what it needs first.
# python3.11 where there is one (what the project is tested on), else python3.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV ?= .venv
BIN := $(VENV)/bin

.PHONY: run test install lint bench clean

$(BIN)/activate:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --upgrade pip

install: $(BIN)/activate
	$(BIN)/pip install -e ".[dev]"

# The main job: a short run on the default (paper) scenario.
run: install
	$(BIN)/python -m marl_uav.quickstart

test: install
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -n 2 tests
	$(BIN)/mkdocs build --strict --site-dir $(VENV)/site

bench: install
	$(BIN)/python -m marl_uav.bench.env

lint: install
	$(BIN)/ruff check . && $(BIN)/ruff format --check .

clean:
	rm -rf $(VENV) outputs multirun .pytest_cache

# `make run`: set up .venv (if missing or older than pyproject.toml) and run the Galileo Monte Carlo.
# `make test`: set up .venv and run the test suite.
# `make lint`: ruff (lint and format) and the import contract (lint-imports), as .ci/run does.
PYTHON ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python

$(VENV)/.installed: pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $@

.PHONY: setup run test lint validate bench docs
setup: $(VENV)/.installed

run: setup
	$(PY) pipelines/run_mc.py $(ARGS)

test: setup
	$(PY) -m pytest -q -n 2 --dist loadfile $(ARGS)

lint: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/lint-imports

docs: setup
	$(PY) pipelines/docs.py

validate: setup
	$(PY) pipelines/validate.py $(ARGS)

bench: setup
	$(PY) pipelines/bench.py $(ARGS)

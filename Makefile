# trailnav — the two commands a newcomer runs: `make demo` and `make test`.
#
# Both create a virtual environment in .venv (Python 3.10+) and install trailnav into it.
# TORCH_SPEC pins the PyTorch that training and the tests install; the runtime does not need it.
# Override on the command line, e.g. `make test TORCH_SPEC='torch==2.5.1'`.

PYTHON ?= python3
VENV ?= .venv
TORCH_SPEC ?= torch==2.13.0
DEMO_OUT ?= demo_out

BIN := $(VENV)/bin
RUN_STAMP := $(VENV)/.trailnav-run
TEST_STAMP := $(VENV)/.trailnav-test

.PHONY: demo test lint install install-test clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(RUN_STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/pip install -e '.[runtime]'
	touch $@

$(TEST_STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/pip install '$(TORCH_SPEC)'
	$(BIN)/pip install -e '.[runtime,train,ros,dev]'
	touch $@ $(RUN_STAMP)

install: $(RUN_STAMP)

install-test: $(TEST_STAMP)

## make demo: install, then run the closed-loop garden demo; writes $(DEMO_OUT)/
demo: $(RUN_STAMP)
	$(BIN)/trailnav demo --out $(DEMO_OUT)

## make test: install what the tests need, then lint, type-check and run the suite
test: $(TEST_STAMP)
	$(BIN)/ruff check src tests
	$(BIN)/ruff format --check src tests
	$(BIN)/mypy
	$(BIN)/pytest -q

lint: $(TEST_STAMP)
	$(BIN)/ruff check src tests
	$(BIN)/ruff format --check src tests
	$(BIN)/mypy

clean:
	rm -rf $(VENV) $(DEMO_OUT) build *.egg-info src/*.egg-info

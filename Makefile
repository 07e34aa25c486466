# liegauge: the two commands a newcomer needs are `make study` and `make test`.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
OUT ?= out/study

.PHONY: all venv test test-slow study bench figures lint reliability clean

all: test

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install -q -e ".[test,dist]"
	touch $(STAMP)

venv: $(STAMP)

test: $(STAMP)
	$(BIN)/python -m pytest -q -n 2 --reliability-check=docs/reliability.md

test-slow: $(STAMP)
	$(BIN)/python -m pytest -q -n 2 -m slow

# docs/reliability.md: the table of bad inputs and faults, written by the tests that exercise them
reliability: $(STAMP)
	$(BIN)/python -m pytest -q -n 2 -m "fault and not slow" --reliability-doc=docs/reliability.md

study: $(STAMP)
	$(BIN)/liegauge study --out $(OUT)

figures: $(STAMP)
	$(BIN)/python -c "from liegauge.holonomy import plot_small_loop_holonomy as s, plot_horizontal_lift as h; s('docs/small_loop_holonomy.png'); h('docs/horizontal_lift.png')"

bench: $(STAMP)
	$(BIN)/python -m validation.benchmarks.run

lint: $(STAMP)
	$(BIN)/python -m pip install -q ruff
	$(BIN)/ruff check liegauge integrators validation tests

clean:
	rm -rf $(VENV) out .pytest_cache .hypothesis

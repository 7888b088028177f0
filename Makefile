# Two commands for a newcomer: `make demo` and `make test`. Both create (or reuse) .venv.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test lint evaluate bench wheel-check clean

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[dev]"
	@touch $(STAMP)

demo: $(STAMP)  ## film the embedded CMU clip with the paper's method -> out/demo/
	$(BIN)/dronecine film --out out/demo

test: $(STAMP)  ## lint, type-check and run the test suite
	$(BIN)/ruff check src tests tools
	$(BIN)/mypy
	$(BIN)/python -m pytest -n 2 --dist loadgroup

evaluate: $(STAMP)  ## Table I on ../shared/data/cmu (all four methods, quadrotor, seed 0)
	$(BIN)/dronecine evaluate ../shared/data/cmu --workers 2 --json out/table1.json

bench: $(STAMP)  ## planning-cycle time and simulation speed per vehicle
	$(BIN)/dronecine bench --json out/bench.json

wheel-check: $(STAMP)  ## the built wheel, installed in a fresh venv outside the checkout, films the embedded clip
	bash .ci/wheel-check

clean:
	rm -rf out .pytest_cache .ruff_cache

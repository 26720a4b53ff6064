# rrbot-lab: `make lab` runs the whole course on the embedded MuJoCo robot,
# `make test` runs the test suite. Both create .venv on first use.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
OUT    ?= lab-out

.PHONY: lab test lint bench clean ros-deps

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e '.[test]'
	bash scripts/link-system-ros.sh $(VENV)
	touch $(STAMP)

ros-deps:
	bash scripts/install-system-deps.sh

lab: ros-deps $(STAMP)
	$(BIN)/rrbot lab --out $(OUT)

test: ros-deps $(STAMP)
	$(BIN)/ruff check src tests benchmarks
	OPENBLAS_NUM_THREADS=1 $(BIN)/python -m pytest -q

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks

bench: $(STAMP)
	for b in benchmarks/bench_*.py; do OPENBLAS_NUM_THREADS=1 $(BIN)/python $$b || exit 1; done

clean:
	rm -rf $(VENV) $(OUT)

# One command each on a fresh clone: every target creates or updates .venv itself.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
TORCH  := torch==2.13.0

export SDL_VIDEODRIVER ?= dummy
export MPLBACKEND ?= Agg
export PYTHONHASHSEED ?= 0

.PHONY: setup demo test bench lint clean

setup: $(STAMP)

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet $(TORCH)
	$(BIN)/python -m pip install --quiet -e ".[fast,render,train,dev]"
	@touch $(STAMP)

demo: $(STAMP)
	$(BIN)/formation-env reproduce --out runs/thesis

test: $(STAMP)
	$(BIN)/python -m pytest -n 2 -q

bench: $(STAMP)
	$(BIN)/python -m benchmarks.run --out benchmarks/results.json

LINTED := formation_env baselines tests benchmarks $(wildcard train.py)

lint: $(STAMP)
	$(BIN)/ruff check $(LINTED)
	$(BIN)/ruff format --check $(LINTED)

clean:
	rm -rf $(VENV) runs .pytest_cache .hypothesis

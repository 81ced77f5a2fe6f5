# One command each on a fresh clone: every target creates or updates .venv itself.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
TORCH  := torch==2.13.0

export SDL_VIDEODRIVER ?= dummy
export MPLBACKEND ?= Agg
export PYTHONHASHSEED ?= 0

.PHONY: setup demo test bench lint mutate train-results clean

setup: $(STAMP)

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet $(TORCH)
	$(BIN)/python -m pip install --quiet -e ".[fast,render,train,dev,ray]" "$(TORCH)"
	$(BIN)/python -m formation_env.experiments.warmup
	@touch $(STAMP)

demo: $(STAMP)
	$(BIN)/formation-env reproduce --out runs/thesis

# The suite runs in a random order (pytest-randomly) so that no test leans on another's state
# or on a warm cache; the order is fixed by TEST_SEED and printed, so a failure replays with
# `make test TEST_SEED=<seed>`. Targeted runs may keep the file order with `-p no:randomly`.
TEST_SEED ?= 22

test: $(STAMP)
	@echo "test order: pytest-randomly seed $(TEST_SEED) (replay: make test TEST_SEED=$(TEST_SEED))"
	$(BIN)/python -m pytest -n 2 -q -p randomly -p no:cacheprovider --randomly-seed=$(TEST_SEED)

# The "bench" extra (VMAS, the optional reference) is installed here only, not by setup/test;
# naming $(TORCH) beside it keeps pip from replacing the installed torch.
BENCH_STAMP := $(VENV)/.installed-bench

$(BENCH_STAMP): $(STAMP) pyproject.toml
	$(BIN)/python -m pip install --quiet -e ".[bench]" "$(TORCH)"
	@touch $(BENCH_STAMP)

bench: $(BENCH_STAMP)
	$(BIN)/python -m benchmarks.run --out benchmarks/results.json
	$(BIN)/python -m benchmarks.sweep_scaling --out benchmarks/sweep_scaling.json --figure docs/figures/sweep_scaling.png

# The README's training results (not part of `make test`; ~45 min per task on one core, two
# tasks at a time on two cores): trains each task afresh into runs/<task>/, then copies the
# files the README cites into results/train/ and writes results/train/summary.md.
TRAIN_TASKS := join_near leave join_far

train-results: $(STAMP)
	for t in $(TRAIN_TASKS); do $(BIN)/python train.py --config configs/train/$$t.yaml --out runs/$$t --force --quiet || exit 1; done
	$(BIN)/python -m benchmarks.training_results $(addprefix runs/,$(TRAIN_TASKS)) --out results/train

LINTED := formation_env baselines tests benchmarks $(wildcard train.py)

lint: $(STAMP)
	$(BIN)/ruff check $(LINTED)
	$(BIN)/ruff format --check $(LINTED)

# Mutation testing of sim/, scenario/, config/, sensors/ and env.py ([tool.mutmut] in
# pyproject.toml): not part of `make test`. Starts afresh; writes the mutants that were not
# killed to mutants/survivors.txt (`mutmut show NAME` shows one) and prints the score per
# package. Killed counts timeouts and crashes; "no tests" mutants count as not killed.
MUTMUT_SCORE := awk -F'[.:]' '{p = ($$2 == "env") ? "env.py" : $$2; s = $$NF; sub(/^ +/, "", s); \
	n[p]++; N++; if (s ~ /^(killed|timeout|segfault)$$/) {k[p]++; K++}} \
	END {for (p in n) printf "%-9s %5d / %5d killed (%.0f%%)\n", p, k[p], n[p], 100 * k[p] / n[p]; \
	printf "%-9s %5d / %5d killed (%.0f%%)\n", "total", K, N, 100 * K / N}'

mutate: $(STAMP)
	rm -rf mutants
	NUMBA_DISABLE_JIT=1 FORMATION_ENV_LIDAR=numpy HYPOTHESIS_PROFILE=mutate \
		$(BIN)/mutmut run --max-children 2 > mutants.log 2>&1 || (tail -50 mutants.log; exit 1)
	$(BIN)/mutmut results > mutants/survivors.txt
	$(BIN)/mutmut results --all true | $(MUTMUT_SCORE)

clean:
	rm -rf $(VENV) runs mutants mutants.log .pytest_cache .hypothesis

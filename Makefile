# One command each on a fresh clone: every target creates or updates .venv itself.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
TORCH  := torch==2.13.0

export SDL_VIDEODRIVER ?= dummy
export MPLBACKEND ?= Agg
export PYTHONHASHSEED ?= 0

.PHONY: setup demo test docs bench lint mutate mutate-sample mutate-status train-results clean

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
	@# SB3_LOGDIR: stable-baselines3 makes a log folder in the temp dir for every model that trains
	@# without a logger; the suite's go to one folder that is removed afterwards
	logs=$$(mktemp -d) && SB3_LOGDIR=$$logs $(BIN)/python -m pytest -n 2 -q -p randomly -p no:cacheprovider --randomly-seed=$(TEST_SEED); status=$$?; rm -rf "$$logs"; exit $$status

# The documentation site (docs/, Sphinx + MyST + furo): warnings are errors, broken links and
# cross-references included; offline (no intersphinx). Output: docs/_build/html/index.html.
DOCS_STAMP := $(VENV)/.installed-docs
SPHINXOPTS ?= -W --keep-going -q -n

$(DOCS_STAMP): $(STAMP) pyproject.toml
	$(BIN)/python -m pip install --quiet -e ".[docs]" "$(TORCH)"
	@touch $(DOCS_STAMP)

docs: $(DOCS_STAMP)
	$(BIN)/python -m sphinx -b html $(SPHINXOPTS) docs docs/_build/html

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
TRAIN_TASKS := join_near leave join_far join_near_dagger join_far_dagger leave_interior_dagger

train-results: $(STAMP)
	for t in $(TRAIN_TASKS); do $(BIN)/python train.py --config configs/train/$$t.yaml --out runs/$$t --force --quiet || exit 1; done
	$(BIN)/python -m benchmarks.training_results $(addprefix runs/,$(TRAIN_TASKS)) --out results/train

LINTED := formation_env baselines tests benchmarks examples docs/conf.py docs/_ext $(wildcard train.py)

lint: $(STAMP)
	$(BIN)/ruff check $(LINTED)
	$(BIN)/ruff format --check $(LINTED)

# Mutation testing of formation_env/{sim,scenario,config,sensors,wrappers,integrations,
# experiments}, env.py, vector.py and baselines/ ([tool.mutmut] in pyproject.toml): not part of
# `make test`. Starts afresh (unless MUTANTS is given); writes the mutants that were not
# killed to mutants/survivors.txt (`mutmut show NAME` shows one) and prints the score per
# package. Killed counts timeouts and crashes; "no tests" mutants count as not killed, mutants
# not run ("not checked", after MUTANTS=...) are not counted.
MUTMUT_SCORE := awk '$$NF == "checked" {next} {name = $$1; sub(/:$$/, "", name); s = $$NF; split(name, q, "."); p = q[2]; \
	if (q[1] == "baselines") p = (p == "learned" || p == "thesis") ? "baselines/" p : "baselines"; \
	else if (p == "env" || p == "vector") p = p ".py"; \
	else if (p == "experiments" && q[3] == "benchmark") p = "experiments/benchmark"; \
	n[p]++; N++; if (s ~ /^(killed|timeout|segfault)$$/) {k[p]++; K++}} \
	END {for (p in n) printf "%-22s %5d / %5d killed (%.0f%%)\n", p, k[p], n[p], 100 * k[p] / n[p] | "sort"; \
	close("sort"); printf "%-22s %5d / %5d killed (%.0f%%)\n", "total", K, N, 100 * K / N}'

# MUTANTS="baselines.thesis.*" (mutant-name globs, quoted) reruns only those mutants and keeps the
# mutants/ folder (its mutants and test map) of an earlier run; a whole run takes hours.
MUTANTS ?=

mutate: $(STAMP)
	$(if $(MUTANTS),,rm -rf mutants)
	NUMBA_DISABLE_JIT=1 FORMATION_ENV_LIDAR=numpy HYPOTHESIS_PROFILE=mutate \
		$(BIN)/mutmut run --max-children 2 $(MUTANTS) > mutants.log 2>&1 || (tail -50 mutants.log; exit 1)
	$(BIN)/mutmut results | grep -v ': not checked$$' > mutants/survivors.txt || true
	$(BIN)/mutmut results --all true | $(MUTMUT_SCORE)

# The whole package's score from a seeded, stratified random sample of SAMPLE mutants:
# results/mutation/sample_<SAMPLE>_seed_<SAMPLE_SEED>/. 800 take several sessions on two cores;
# the verdicts so far are kept there in verdicts.json (committed), and a run in a fresh
# checkout goes on from them.
SAMPLE ?= 800
# 1: the measured draw; 0: the development draw whose survivors the tests were written from.
SAMPLE_SEED ?= 1

mutate-sample: $(STAMP)
	$(BIN)/python -m benchmarks.mutation_sample --size $(SAMPLE) --seed $(SAMPLE_SEED) --out results/mutation

mutate-status: $(STAMP)
	$(BIN)/python -m benchmarks.mutation_sample --size $(SAMPLE) --seed $(SAMPLE_SEED) --out results/mutation --status

clean:
	rm -rf $(VENV) runs mutants mutants.log .pytest_cache .hypothesis docs/_build docs/api/generated

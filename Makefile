# `make train` and `make test` each set up their own virtual environment first,
# from requirements.lock: the exact versions (and hashes) pi_jax is tested with.
# The interpreter: PYTHON=... if given, else the first of these that is Python >= 3.12 (jax 0.11
# and later need it; pyenv's versions count too, as its shims answer only for the active one).
PYTHON_CANDIDATES := python3.12 python3.13 python3.14 python3 \
	$(sort $(wildcard $(HOME)/.pyenv/versions/3.1[2-9]*/bin/python3))
is_python_312 = $(shell $(1) -c 'import sys; print(sys.version_info >= (3, 12))' 2> /dev/null)
ifndef PYTHON
PYTHON := $(firstword $(foreach p,$(PYTHON_CANDIDATES),$(if $(filter True,$(call is_python_312,$(p))),$(p))))
endif
VENV ?= .venv
BIN := $(VENV)/bin
LOCK := requirements.lock

.PHONY: setup train test test-fast lint results lock clean

$(BIN)/.installed: pyproject.toml $(LOCK)
	@test -n "$(PYTHON)" || { echo "pi_jax needs Python >= 3.12 and found none: install python3.12 (apt, pyenv \
	or uv python install 3.12) or name one with make PYTHON=/path/to/python3.12" >&2; exit 1; }
	$(PYTHON) -m venv --clear $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet --require-hashes --only-binary :all: -r $(LOCK)
	$(BIN)/pip install --quiet --no-deps -e .
	touch $@

setup: $(BIN)/.installed

train: setup
	$(BIN)/python train.py --env hopper --policy pi --seeds 5

# Two processes (pytest-xdist), each given whole files (their shared fixtures compile once), the
# slowest first (tests/conftest.py): a 2-core machine's both cores stay busy.
test: setup
	$(BIN)/python -m pytest -q -n 2 --dist loadfile --durations=10

# The edit loop: every test that neither compiles MJX nor starts a subprocess (seconds).
test-fast: setup
	$(BIN)/python -m pytest -q -m "not slow"

# ruff's linter and formatter, configured in pyproject.toml (`ruff format .` fixes the format).
lint: setup
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

# The results: the reports of the committed runs (docs/gym, docs/balanced: PI under the balanced
# preset beside the paper preset's SCN and MLP, docs/presets: both presets' PI together,
# docs/balanced_ablations: the LSTM branch trained alone and PI's wider and deeper LSTM under the balanced preset
# beside its PI and MLP, docs/gym_ablations: the paper's ablations on Gymnasium's tasks beside PI, docs/table1,
# docs/acktr, docs/acktr_gym (both ACKTR presets beside PPO on Hopper-v5 and HalfCheetah-v5), docs/ablations, docs/diagnosis: issue 28's short runs, compared over their updates 75-100,
# the Gymnasium tasks' bench: docs/gymnasium-tasks.md, and PPO's beside both ACKTRs': docs/acktr.md),
# their tables copied into the generated blocks of README.md (Table 1 on Gymnasium's tasks) and of
# docs/results.md (every campaign); tests/test_generated_blocks.py checks them. A Gymnasium cell
# counts once it is evaluated (its eval.json is written last).
ABLATIONS = $(wildcard results/ablations/*)
DIAGNOSIS = $(wildcard results/diagnosis/*)
evaluated = $(patsubst %/eval.json,%,$(wildcard $(1)/eval.json))
GYM = $(call evaluated,results/gym/*)
BALANCED = $(call evaluated,results/balanced/*-pi)
BALANCED_LSTM = $(call evaluated,results/balanced/*-lstm)
BALANCED_WIDER_DEEPER = $(call evaluated,results/balanced/*-pi-*)
GYM_ABLATIONS = $(call evaluated,results/gym_ablations/*)
ACKTR_GYM = $(call evaluated,results/acktr_gym/*) $(call evaluated,results/acktr_cont/*)
PPO_OF_ACKTR_GYM = $(filter %/Hopper-v5-pi %/Hopper-v5-mlp %/HalfCheetah-v5-pi %/HalfCheetah-v5-mlp,$(GYM))
BENCH = docs/results/bench-2026-12-18-gymnasium
BENCH_TASKS = hopper walker2d halfcheetah
BENCH_REST = docs/results/bench-2026-12-19-gymnasium
BENCH_REST_TASKS = reacher swimmer ant humanoid
BENCH_ACKTR = docs/results/bench-2026-12-19-acktr
results: setup
	$(BIN)/python -m pi_jax.bench --table $(BENCH_TASKS:%=$(BENCH)/%-pi.json) --out $(BENCH)/bench.md \
		--readme docs/gymnasium-tasks.md
	$(BIN)/python -m pi_jax.bench --table $(BENCH_REST_TASKS:%=$(BENCH_REST)/%-pi.json) --out $(BENCH_REST)/bench.md \
		--readme docs/gymnasium-tasks.md
	$(BIN)/python -m pi_jax.bench --table $(BENCH_ACKTR)/hopper-pi.json --out $(BENCH_ACKTR)/bench.md --readme docs/acktr.md
	$(if $(GYM),$(BIN)/python -m pi_jax.report $(GYM) --paper --out docs/gym --readme README.md --readme docs/results.md)
	$(if $(BALANCED),$(BIN)/python -m pi_jax.report $(BALANCED) $(filter %-scn %-mlp,$(GYM)) --paper --out docs/balanced \
		--readme docs/results.md)
	$(if $(BALANCED),$(BIN)/python -m pi_jax.report $(GYM) $(BALANCED) --out docs/presets --improvement pi \
		--improvement 'pi[balanced]' --readme docs/results.md)
	$(if $(BALANCED_LSTM),$(BIN)/python -m pi_jax.report $(BALANCED_LSTM:%-lstm=%-pi) $(BALANCED_LSTM) \
		$(BALANCED_LSTM:results/balanced/%-lstm=results/gym/%-mlp) $(BALANCED_WIDER_DEEPER) --out docs/balanced_ablations \
		--readme docs/results.md)
	$(if $(GYM_ABLATIONS),$(BIN)/python -m pi_jax.report $(GYM_ABLATIONS) --out docs/gym_ablations --readme docs/results.md)
	$(BIN)/python -m pi_jax.report results/table1/* --paper --out docs/table1 --readme docs/results.md --readme docs/stability.md
	$(BIN)/python -m pi_jax.report results/table1/brax-hopper-pi results/table1/brax-hopper-mlp results/acktr/* \
		--out docs/acktr --readme docs/results.md
	$(if $(strip $(ACKTR_GYM)),$(BIN)/python -m pi_jax.report $(PPO_OF_ACKTR_GYM) $(ACKTR_GYM) --out docs/acktr_gym --readme docs/results.md)
	$(foreach d,$(DIAGNOSIS),$(BIN)/python -m pi_jax.report $(d)/* --updates 75-100 --out docs/diagnosis/$(notdir $(d)) \
		--readme docs/stability.md;)
	$(if $(ABLATIONS),$(BIN)/python -m pi_jax.report results/table1/brax-hopper-pi results/table1/brax-walker2d-pi $(ABLATIONS) \
		--out docs/ablations --readme docs/results.md)

# Re-resolve the lock from pyproject.toml's ranges (the latest versions they allow,
# for every platform and Python >= 3.12). Needs uv (`pip install uv`).
lock:
	uv pip compile pyproject.toml --extra test --universal --generate-hashes \
		--custom-compile-command "make lock" --output-file $(LOCK)

clean:
	rm -rf $(VENV) build

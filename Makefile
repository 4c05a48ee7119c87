# Everything a fresh machine needs is installed by `make setup`, which `make demo` and `make test` call.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.setup-stamp

.PHONY: setup demo test lint bench model experiment robust-model clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	# torch first, by exact version, so nothing can pull a CUDA build.
	$(PY) -m pip install --quiet torch==2.13.0
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

setup: $(STAMP)

demo: setup
	$(PY) -m groundstation demo

test: setup
	$(PY) -m ruff check .
	$(PY) -m pytest -q

lint: setup
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .

bench: setup
	mkdir -p out/bench
	for b in benchmarks/*.py; do $(PY) $$b --json out/bench/$$(basename $$b .py).json || exit 1; done

model: setup
	$(PY) -m groundstation make-model

# The paper's protocol (docs/experiment.md), resumable: rerun to continue, e.g.
# make experiment EXPERIMENT_ARGS="--max-wall-time-s 3600". The default folder is the published
# reference run (finished: a rerun only rebuilds its report); a new run into a fresh folder:
# make experiment EXPERIMENT_DIR=experiments/mine
EXPERIMENT_ARGS ?=
EXPERIMENT_DIR ?= experiments/paper3
experiment: setup
	test -f out/data/synth_n500_s0/meta.json || $(PY) -m groundstation dataset synth --n 500 --seed 0 --out out/data/synth_n500_s0 --no-progress
	$(PY) -m bo_service experiment --out $(EXPERIMENT_DIR) $(EXPERIMENT_ARGS)

# The finished experiment's validated model, retrained bit for bit and installed for the companion
# (docs/experiment.md, "Shipping the better model"); refused until $(EXPERIMENT_DIR)/results.json exists.
robust-model: setup
	test -f out/data/synth_n500_s0/meta.json || $(PY) -m groundstation dataset synth --n 500 --seed 0 --out out/data/synth_n500_s0 --no-progress
	$(PY) -m bo_service ship --out $(EXPERIMENT_DIR) --to models/helipad_robust.pt

clean:
	rm -rf $(VENV) out .pytest_cache .ruff_cache

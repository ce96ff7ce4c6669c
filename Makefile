# Two commands on a fresh machine: `make run` and `make test`.
# Each creates .venv if missing and installs what it needs: torch first, pinned to the CPU
# build this machine's pip finds (any other torch spec pulls a CUDA build of several GB).

PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
TORCH_SPEC ?= torch==2.13.0
STAMP := $(VENV)/.installed

.PHONY: run test lint bench-sim bench-imm clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet "$(TORCH_SPEC)"
	$(BIN)/python -m pip install --quiet -e ".[train,plot,dev]"
	touch $@

# Until the service exists, the main job there is: simulate a small crowd and draw one run.
run: $(STAMP)
	$(BIN)/sfmgnet simulate --sims 20 --out data/demo.npz
	$(BIN)/sfmgnet plot-sim --data data/demo.npz --run 0 --out data/demo_run0.png

lint: $(STAMP)
	$(BIN)/ruff check .

test: lint
	$(BIN)/python -m pytest

bench-sim: $(STAMP)
	$(BIN)/python benchmarks/bench_simulate.py

bench-imm: $(STAMP)
	$(BIN)/python benchmarks/bench_imm.py

clean:
	rm -rf $(VENV) data .pytest_cache .ruff_cache

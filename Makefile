# Two commands on a fresh machine: `make run` and `make test`.
# Each creates .venv if missing and installs what it needs: `make run` only what serving needs
# (the `serve` extra, as the Dockerfile: no torch), `make test` everything, torch first, pinned
# to the CPU build this machine's pip finds (any other torch spec pulls a CUDA build of
# several GB).

PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
TORCH_SPEC ?= torch==2.13.0
STAMP := $(VENV)/.installed
SERVE_STAMP := $(VENV)/.installed-serve

.PHONY: run test test-fast lint bench-sim bench-imm bench-engine bench-service bench-planner bench-load \
	bench-ros \
	bench-fairness bench-ray \
	train-real loso \
	loso-modes loso-collisions loso-conditional loso-uncertainty loso-alone \
	export openapi clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet "$(TORCH_SPEC)"
	$(BIN)/python -m pip install --quiet -e ".[serve,train,export,plot,ros,scale,dev]"
	touch $@ $(SERVE_STAMP)

$(SERVE_STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[serve]"
	touch $@

# Serve the shipped model (models/sfmgnet.onnx): Swagger UI at http://127.0.0.1:8000/docs.
run: $(SERVE_STAMP)
	$(BIN)/sfmgnet serve --host 127.0.0.1 --port 8000 --model models/sfmgnet.onnx

lint: $(STAMP)
	$(BIN)/ruff check .

test: lint
	$(BIN)/python -m pytest

# Everything but the tests marked slow (more than a few seconds each: training, parity, real
# servers, browsers, load runs, the wheel install): for iteration.
test-fast: lint
	$(BIN)/python -m pytest -m "not slow"

bench-sim: $(STAMP)
	$(BIN)/python benchmarks/bench_simulate.py

bench-ray: $(STAMP)
	SFMGNET_DATA=$${SFMGNET_DATA:-../shared/datasets/opentraj} $(BIN)/python benchmarks/bench_ray.py

bench-imm: $(STAMP)
	$(BIN)/python benchmarks/bench_imm.py

bench-engine: $(STAMP)
	$(BIN)/python benchmarks/bench_engine.py

bench-service: $(STAMP)
	$(BIN)/python benchmarks/bench_service.py --seconds 15

# A planner's cycle over HTTP: plain, 5 modes, the robot's plan, 8 candidate plans.
bench-planner: $(STAMP)
	$(BIN)/python benchmarks/bench_planner.py

# ROS 2 bags against `make run`'s service: the eth and zara01 round trips, a 10 Hz bag at real
# time and as fast as answered (about 12 min on 2 busy cores).
bench-ros: $(STAMP)
	$(BIN)/python benchmarks/bench_ros_replay.py
# The largest requests the limits accept, back to back, against /healthz and a planner's
# 20-agent snapshots; the server's memory (docs/benchmarks.md, about 2 min).
bench-fairness: $(STAMP)
	$(BIN)/python benchmarks/bench_fairness.py --seconds 90

# Needs redis-server on PATH for the Redis rows; run it again with
# ARGS="--model models/sfmgnet-fast.onnx" for the fast graph.
bench-load: $(STAMP)
	$(BIN)/python benchmarks/bench_load.py --rate 200 --sessions 100 --seconds 60 $(ARGS)

# The shipped real-data model: trained on all three real scenes from the synthetic-trained
# modules (about 30 min on 2 cores), then `make export`.
REAL_SCENES ?= eth,zara01,univ
comma := ,
train-real: $(STAMP)
	$(BIN)/sfmgnet train --real-scenes $(REAL_SCENES) --init models/sfmgnet-synthetic.pt \
		--out models

# Leave one scene out: each scene scored by models trained on the others, three seeds each
# (mean ± sd in the tables; about 2 h on 2 cores). The fold models: runs/loso/<scene>/seed<k>/.
# `make loso LOSO_FLAGS=--resume` scores the fold models already there that were trained
# exactly as asked instead of training them again (after adding seeds, or a run cut short).
LOSO_SEEDS ?= 0,1,2
LOSO_FLAGS ?=
loso: $(STAMP)
	$(BIN)/sfmgnet train --real-scenes $(REAL_SCENES) --loso --init models/sfmgnet-synthetic.pt \
		--seeds $(LOSO_SEEDS) --jobs 2 --out runs/loso --json runs/loso.json $(LOSO_FLAGS)

# Several futures, leave one scene out (after `make loso`): each fold's model calibrated on its
# own training scenes, then scored with 5 modes on the scene it never saw (about 15 min).
loso-modes: $(STAMP)
	mkdir -p runs/loso-modes
	for scene in $(subst $(comma), ,$(REAL_SCENES)); do \
		$(BIN)/sfmgnet calibrate-modes --model runs/loso/$$scene/seed0/sfmgnet.pt && \
		$(BIN)/sfmgnet evaluate --scenes $$scene --model runs/loso/$$scene/seed0/sfmgnet.pt \
			--predictors cv,cv3,sfmgnet --modes 5 --json runs/loso-modes/$$scene.json || exit 1; \
	done

# Stated spreads and several futures, leave one scene out (after `make loso`): each fold's
# model's mode probabilities and covariances fitted on its own training scenes
# (`sfmgnet calibrate-modes`, then `sfmgnet calibrate-spread`, which fits the modes' variance
# scale and the cv-spread baseline's slope too), then NLL, ellipse coverage and 5 futures on
# the scene it never saw, and the reliability figure (about 40 min on 2 cores, two folds at
# once).
loso-uncertainty: $(STAMP)
	mkdir -p runs/loso-uncertainty
	for scene in $(subst $(comma), ,$(REAL_SCENES)); do \
		( $(BIN)/sfmgnet calibrate-modes --model runs/loso/$$scene/seed0/sfmgnet.pt && \
		  $(BIN)/sfmgnet calibrate-spread --model runs/loso/$$scene/seed0/sfmgnet.pt && \
		  $(BIN)/sfmgnet evaluate --scenes $$scene --model runs/loso/$$scene/seed0/sfmgnet.pt \
			--predictors cv,cv3,cv-spread,sfmgnet --modes 5 \
			--json runs/loso-uncertainty/$$scene.json \
			> runs/loso-uncertainty/$$scene.txt 2>&1 ) & \
		if [ $$scene = $(firstword $(subst $(comma), ,$(REAL_SCENES))) ]; then :; else wait; fi; \
	done; wait
	cat runs/loso-uncertainty/*.txt | grep -A 5 "^NLL\|^minADE"
	$(BIN)/sfmgnet plot-calibration runs/loso-uncertainty/*.json --out runs/loso-uncertainty/calibration.png

# One person alone, leave one scene out (after `make loso`): each fold's seed-0 model on the
# scene it never saw, every target alone in its snapshot with its own track's noise statistic
# and with the session's last 30 s pooled, beside the crowd (about 10 min on 2 cores).
loso-alone: $(STAMP)
	mkdir -p runs/loso-alone
	for scene in $(subst $(comma), ,$(REAL_SCENES)); do \
		$(BIN)/sfmgnet evaluate --scenes $$scene --model runs/loso/$$scene/seed0/sfmgnet.pt \
			--predictors cv,cv3,sfmgnet,sfmgnet-abr --alone \
			--json runs/loso-alone/$$scene.json | grep -A 4 "^ALONE" || exit 1; \
	done

# Trajnet++'s Col-I / Col-II beside ADE/FDE, leave one scene out (after `make loso`; ~4 min).
loso-collisions: $(STAMP)
	mkdir -p runs/loso-collisions
	for scene in $(subst $(comma), ,$(REAL_SCENES)); do \
		$(BIN)/sfmgnet evaluate --scenes $$scene --model runs/loso/$$scene/seed0/sfmgnet.pt \
			--predictors cv,cv3,sfmgnet-synthetic,sfmgnet \
			--json runs/loso-collisions/$$scene.json || exit 1; \
	done

# The conditional protocol, leave one scene out (after `make loso`): each fold model of each
# seed scored with and without a neighbour's true future, the forces-off model and the paper's
# synthetic one beside the first seed's; univ (26,181 conditioned targets, 75 people a scene)
# on every 16th start frame; then the ratios over the seeds (about 20 min).
loso-conditional: $(STAMP)
	mkdir -p runs/loso-conditional
	for scene in $(subst $(comma), ,$(REAL_SCENES)); do \
		stride=1; if [ $$scene = univ ]; then stride=16; fi; \
		for seed in $(subst $(comma), ,$(LOSO_SEEDS)); do \
			if [ $$seed = $(firstword $(subst $(comma), ,$(LOSO_SEEDS))) ]; then \
				extra=",sfmgnet-kinematic,sfmgnet-synthetic"; else extra=""; fi; \
			$(BIN)/sfmgnet evaluate --scenes $$scene \
				--model runs/loso/$$scene/seed$$seed/sfmgnet.pt \
				--predictors cv3,sfmgnet$$extra --condition nearest \
				--condition-stride $$stride \
				--json runs/loso-conditional/$$scene-seed$$seed.json || exit 1; \
		done; \
	done
	$(BIN)/sfmgnet conditional-table runs/loso-conditional/*.json

# Agent counts of the compiled buckets (IREE, generic x86-64): the latency path of one scene.
COMPILE_BUCKETS ?= 8,16,24,32

# Re-export the shipped weights (parity checked against torch; needs the data for eth).
export: $(STAMP)
	$(BIN)/sfmgnet export --model models/sfmgnet.pt --out models/sfmgnet.onnx \
		--compile-buckets $(COMPILE_BUCKETS)
	$(BIN)/sfmgnet export --model models/sfmgnet.pt --out models/sfmgnet-fast.onnx --evaluate-every 4 \
		--compile-buckets $(COMPILE_BUCKETS)

openapi: $(STAMP)
	$(BIN)/sfmgnet openapi --out openapi.yaml

clean:
	rm -rf $(VENV) data .pytest_cache .ruff_cache

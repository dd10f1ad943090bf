# pushaff — every target sets itself up; `make demo` and `make test` work on a fresh machine.
PY      ?= python3
VENV    := .venv
PYTHON  := $(VENV)/bin/python
STAMP   := $(VENV)/.setup-stamp
ARGS    ?=

.PHONY: help setup test test-slow lint bench demo eval datagen train replay sample-logs clean

help:  ## list the targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | awk -F':.*## ' '{printf "  %-10s %s\n", $$1, $$2}'

$(STAMP): pyproject.toml
	test -x $(PYTHON) || $(PY) -m venv $(VENV)
	$(PYTHON) -m pip install -q --upgrade pip
	$(PYTHON) -m pip install -q -e '.[dev]'
	touch $(STAMP)

setup: $(STAMP)  ## create .venv and install pushaff with its dependencies (idempotent)

test: setup  ## fast tests (slow ones excluded)
	$(PYTHON) -m pytest $(ARGS)

test-slow: setup  ## the slow tests too
	$(PYTHON) -m pytest -m "" $(ARGS)

# the packages mypy passes clean (pyproject's [tool.mypy]; the imports they follow too)
MYPY_PACKAGES ?= pushaff/core pushaff/objects pushaff/dynamics pushaff/data pushaff/perception pushaff/estimation
lint: setup  ## ruff, then mypy on $(MYPY_PACKAGES)
	$(VENV)/bin/ruff check pushaff datagen training evaluation tests benchmarks
	$(VENV)/bin/mypy $(MYPY_PACKAGES)

BASE ?=
bench: setup  ## timings against the budgets of docs/design.md §8 (BASE=<checkout>: side by side)
	$(PYTHON) benchmarks/bench_planning.py $(if $(BASE),--base $(BASE))
	$(PYTHON) benchmarks/bench_load.py $(if $(BASE),--base $(BASE))
	$(PYTHON) benchmarks/bench_harness.py $(if $(BASE),--base $(BASE))
	$(PYTHON) benchmarks/bench_perception.py
	$(PYTHON) benchmarks/bench_pushnet.py
	$(PYTHON) benchmarks/bench_sim.py
	$(PYTHON) benchmarks/bench_datagen.py
	$(PYTHON) benchmarks/bench_video.py
	$(PYTHON) benchmarks/bench_env.py

demo: setup  ## small closed-loop evaluation, the full system as system=best; prints the table
	$(PYTHON) -m evaluation.demo $(ARGS)

eval: setup  ## the recommended full system (system=best) on rig=sim at paper scale (60 trials)
	$(PYTHON) -m evaluation system=best rig=sim scale=paper $(ARGS)

datagen: setup  ## the annotated pybullet dataset at paper scale, 2 shards in parallel, merged
	$(PYTHON) -m datagen -m scale=paper shard=0,1 num_shards=2 hydra/launcher=joblib $(ARGS)
	$(PYTHON) -m datagen.merge data/pushaff_paper.h5 multirun/datagen/paper-seed0/shard*/dataset.h5
	$(PYTHON) -m datagen.inspect data/pushaff_paper.h5 --png data/pushaff_paper_grid.png

DATA ?= data/pushaff_paper.h5
train: setup  ## the segmentation, shape and affordance nets on $(DATA) (exports under outputs/train)
	$(PYTHON) -m training model=segmentation data=$(DATA) $(ARGS)
	$(PYTHON) -m training model=shape data=$(DATA) $(ARGS)
	$(PYTHON) -m training model=affordance data=$(DATA) $(ARGS)

LOGS ?= pushaff/assets/logs
replay: setup  ## replay the logged rig set $(LOGS) open loop: replay.csv, report.md (outputs/replay)
	$(PYTHON) -m evaluation.replay logs=$(LOGS) $(ARGS)

# the logged rig set, recorded through the hardware path (rig=hardware_sim) over each sim
# rig config of WORLDS (labelled simulated: pushaff/assets/logs/README.md). sim_real: the
# real_rig_full_system setting (objects=real_rig, goal_frame=start; perception with the
# segmentation fine-tuned on its look, which the logs name for the replay); sim: the test
# objects on the plain sim look.
WORLDS ?= sim_real sim
SAMPLE_TRIALS_sim ?= 1
SAMPLE_TRIALS_sim_real ?= 3
SAMPLE_ARGS_sim_real ?= objects=real_rig goal_frame=start
SAMPLE_DEPTH ?= 32FC1   # exact: a replay reproduces the online estimates (16UC1: smaller)
define record_world
	rm -rf outputs/sample_logs/$(1) $(LOGS)/hardware_sim-$(1)
	$(PYTHON) -m evaluation rig=hardware_sim +rig@rig.sim=$(1) estimation=ekf planner=ana contacts=3 task=real_rig trials=$(or $(SAMPLE_TRIALS_$(1)),2) $(SAMPLE_ARGS_$(1)) record=true record_depth=$(SAMPLE_DEPTH) hydra.run.dir=outputs/sample_logs/$(1) $(ARGS)
	mkdir -p $(LOGS)/hardware_sim-$(1)
	cp outputs/sample_logs/$(1)/logs/*.mcap outputs/sample_logs/$(1)/trials.csv $(LOGS)/hardware_sim-$(1)/

endef
sample-logs: setup  ## record the logged rig set on rig=hardware_sim over the sim rigs $(WORLDS)
	$(foreach w,$(WORLDS),$(call record_world,$(w)))

clean:  ## remove outputs (keeps .venv)
	rm -rf outputs multirun

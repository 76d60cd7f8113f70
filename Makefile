# One-command entry points. `make test` is what CI runs (.ci/run).
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(abspath $(VENV))/bin
REQS   := requirements.txt requirements-ros.txt requirements-dev.txt
STAMP  := $(VENV)/.installed-$(shell cat $(REQS) setup.py | cksum | cut -d' ' -f1)
PIP    := $(BIN)/python -m pip install --disable-pip-version-check -q

# DDS stays on this machine, in a domain of its own (docs/spec.md §4); callers may override both.
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
export ROS_DOMAIN_ID ?= $(shell echo $$(( $$$$ % 100 + 100 )))

comma := ,
KIND   ?= 6x6
RULE   ?= SSin
TRIALS ?= 20000

OLDEST := .venv-oldest

.PHONY: venv baselines robots build lint test test-quick test-oldest run experiment results results-robots \
  tune-deep-rl moonshot replication bench clean

# the baselines extra (requirements-baselines.txt: gymnasium, Stable-Baselines3, PyTorch)
BASELINES_STAMP := $(VENV)/.baselines-$(shell cat requirements-baselines.txt | cksum | cut -d' ' -f1)
RESULTS ?= runs/results

$(STAMP):
	$(PYTHON) -m venv $(VENV)
	$(PIP) $(addprefix -r ,$(REQS)) 2>&1 | grep -v "^WARNING: Location" || true
	$(BIN)/python -c "import rclpy, numba, scipy, matplotlib, scikit_posthocs, colcon_core"
	$(PIP) --no-deps -e .
	touch $@

venv: $(STAMP)

## baselines: install the baselines extra into the venv (pip install '.[baselines]')
baselines: $(BASELINES_STAMP)

$(BASELINES_STAMP): $(STAMP)
	$(PIP) -r requirements-baselines.txt 2>&1 | grep -v "^WARNING: Location" || true
	$(BIN)/python -c "import gymnasium, stable_baselines3, torch"
	touch $@

# the robots extra (requirements-robots.txt: example-robot-data's URDFs)
ROBOTS_STAMP := $(VENV)/.robots-$(shell cat requirements-robots.txt | cksum | cut -d' ' -f1)

## robots: install the robots extra into the venv (pip install '.[robots]', ~440 MB)
robots: $(ROBOTS_STAMP)

$(ROBOTS_STAMP): $(STAMP)
	$(PIP) -r requirements-robots.txt 2>&1 | grep -v "^WARNING: Location" || true
	$(BIN)/ssrl robots | grep -q "^panda: URDF"
	touch $@

## build: colcon build of the ament_python package into install/ (the `ros2 run` layout)
build: $(STAMP)
	PATH="$(BIN):$$PATH" AMENT_PREFIX_PATH="$(abspath $(VENV))" \
	  $(BIN)/colcon --log-base log build --paths . --build-base build --install-base install

## lint: ruff (ruff.toml: pyflakes, pycodestyle, isort, bugbear, blind except, pyupgrade, simplify)
lint: $(STAMP)
	$(BIN)/ruff check .

## test: set up, lint, build with colcon, run the whole suite (what CI runs), in
## $(TEST_WORKERS) pytest-xdist workers (each in a DDS domain of its own; 0: in this process).
## Three on two cores: the graph tests wait on DDS and paced runs, and a third worker takes
## that time (the suite on 2 cores, numba's cache warm: 2 workers 524 s, 3 506 s, 4 481 s)
TEST_WORKERS ?= 3
XDIST = -n $(TEST_WORKERS) --dist loadfile
test: lint build
	SSRL_INSTALL_BASE=install $(BIN)/python -m pytest -q $(XDIST) tests

## test-quick: for development (under 3 minutes): the ROS-free tests and one graph test
QUICK := tests/core tests/io tests/cli tests/report tests/sweep tests/benchmarks tests/test_packaging.py
test-quick: $(STAMP)
	$(BIN)/python -m pytest -q -x -p no:cacheprovider $(QUICK) \
	  "tests/nodes/test_graph.py::test_graph_equals_batch_engine[21x3]"

## test-oldest: the ROS-free tests with the oldest versions the requirements allow
## (constraints-oldest.txt: those of ROS 2 Jazzy on Ubuntu 24.04), in a venv of their own,
## with numba's disk cache of their own (the sources' __pycache__ holds the main venv's under
## the same file names: run beside `make test`, as CI does, each would overwrite the other's)
test-oldest:
	$(PYTHON) -m venv $(OLDEST)
	$(OLDEST)/bin/python -m pip install --disable-pip-version-check -q -c constraints-oldest.txt \
	  -r requirements.txt -r requirements-dev.txt 2>&1 | grep -v "^WARNING: Location" || true
	$(OLDEST)/bin/python -c "import numpy, numba; print('oldest: numpy', numpy.__version__, \
	  'numba', numba.__version__)"
	PYTHONPATH=$(CURDIR) NUMBA_CACHE_DIR=$(abspath $(OLDEST))/numba-cache \
	  $(OLDEST)/bin/python -m pytest -q -p no:cacheprovider $(XDIST) \
	  tests/core tests/io tests/cli tests/report tests/sweep tests/benchmarks tests/test_packaging.py

## run: the main job: the three-node graph on $(KIND) with $(RULE), $(TRIALS) trials, recorded to runs/*.mcap
run: $(STAMP)
	$(BIN)/bringup --kind $(KIND) --rule $(RULE) --trials $(TRIALS) --record $(ARGS)

## experiment: the paper's full protocol in the batch engine, into runs/paper/
experiment: $(STAMP)
	$(BIN)/ssrl experiment --out runs/paper $(ARGS)

## results: docs/results.md: the paper's layout, wide and the variants remap and wide_waist,
## the 8 rules and all the baselines (the 4 deep-RL ones on DEEP_RL_RUNS runs: about 2 h a
## layout on 2 busy cores; with RESULTS_BASELINES=constant,supervised,shuffled none: a few
## minutes), side by side
LAYOUTS ?= adjacent wide remap wide_waist
RESULTS_BASELINES ?= all
DEEP_RL_RUNS ?= 5
results: $(BASELINES_STAMP)
	@start=$$(date +%s); set -e; \
	for layout in $(LAYOUTS); do $(BIN)/ssrl experiment --out $(RESULTS)/$$layout \
	  --preset $$layout --force --baselines $(RESULTS_BASELINES) \
	  $(if $(filter all ppo% sac%,$(subst $(comma), ,$(RESULTS_BASELINES))),--baseline-runs $(DEEP_RL_RUNS)) \
	  $(ARGS); done; \
	$(BIN)/ssrl results $(addprefix $(RESULTS)/,$(LAYOUTS)) --doc docs/results.md; \
	echo "make results: $$(( $$(date +%s) - start )) s"

## results-robots: docs/results.md's tables of other arms: the UR5's DH table (6x6) and, with
## the robots extra, the Panda (6x7): the 8 rules, the constant and the supervised reference
## on 20 runs of the paper's layout (a few minutes)
results-robots: $(ROBOTS_STAMP)
	@start=$$(date +%s); set -e; \
	for arm in ur5:6x6 panda:6x7; do robot=$${arm%%:*}; kind=$${arm##*:}; \
	  $(BIN)/ssrl experiment --robot $$robot --kinds $$kind --runs 20 --force --quiet \
	    --baselines constant,supervised --out $(RESULTS)/$$robot; \
	  $(BIN)/ssrl results $(RESULTS)/$$robot --doc docs/results.md --block $$robot; done; \
	echo "make results-robots: $$(( $$(date +%s) - start )) s"

## moonshot: on each variant, a reading where an SS rule uses its input (it beats its shuffled
## twin and the constant, p < 0.01) and closes half the gap to the supervised reference:
## a screen of the rates, c_sigma, d, H and the options (seed 0, 10 runs, 3 kinds), then, on
## another seed, the neighbourhood of the screen's best on every kind and 50 runs
## (runs/moonshot/, docs/results.md)
MOON := $(BIN)/ssrl sweep --quiet --rules SSin,SSii,SSni,SSnn --baselines constant,supervised,shuffled
MOON_GRID := --grid eta_w=0.5,2,8,32 --grid eta_sigma=0.1,0.5 --grid c_sigma=0.5,1 \
  --grid discount=0.05,0.5 --grid hidden_units=0,20 --grid hidden_scale=mean,sum
MOON_NEAR := --hidden-scale sum --c-sigma 0.5 --discount 0.05 --grid eta_w=1,2,4 \
  --grid eta_sigma=0.05,0.1 --grid hidden_units=0,20
moonshot: $(STAMP)
	@start=$$(date +%s); set -e; \
	for layout in remap wide_waist; do \
	  $(MOON) --runs 10 --kinds 3x3,6x6,30x3 --preset $$layout $(MOON_GRID) \
	    --out runs/moonshot/$$layout; \
	  $(MOON) --runs 50 --seed 1 --preset $$layout $(MOON_NEAR) --out runs/moonshot/$${layout}_near; \
	done; \
	echo "make moonshot: $$(( $$(date +%s) - start )) s"

## tune-deep-rl: the deep-RL baselines' tuning grid on seed 1 (not evaluated), into runs/tuning/
## (tuning.md, tuning.csv; about 1 h on one core; ARGS=--resume continues it); its chosen
## settings are deep_rl.TUNED, the ppo_tuned and sac_tuned baselines
tune-deep-rl: $(BASELINES_STAMP)
	$(BIN)/python -m ssrl_ros.baselines.tuning --out runs/tuning $(ARGS)

## replication: the sweeps of docs/replication.md (readings of what the paper leaves open,
## each scored against its Table II), into runs/replication/, then its generated block
REPL := $(BIN)/ssrl sweep --runs 20 --quiet
R := runs/replication
replication: $(STAMP)
	@start=$$(date +%s); set -e; \
	$(REPL) --grid c_sigma=0.25,0.5,0.75,1,1.5,2 --grid preset=adjacent,opposite --out $(R)/c_sigma; \
	$(REPL) --c-sigma 1 --phase-a 0:0.25 --grid phase_b=0.25:0.5,0.375:0.625,0.5:0.75,0.75:1 \
	  --out $(R)/phase_b; \
	$(REPL) --c-sigma 1 --phase-a 0:0.125 --grid phase_b=0.125:0.25 --out $(R)/narrow; \
	$(REPL) --c-sigma 1 --phase-a 0:0.5 --grid phase_b=0.5:1 --out $(R)/wide; \
	$(REPL) --c-sigma 1 --grid hidden_units=0,5,10,20 --grid eta_hidden=0.1,0.5,1 --out $(R)/hidden; \
	$(REPL) --grid hidden_scale=mean,sum --grid hidden_error=noise,delta_w \
	  --grid hidden_units=0,5 --out $(R)/options; \
	$(REPL) --grid discount=0.5,0.2,0.05,0.01 --grid eta_sigma=0.25,0.5,1,2 --out $(R)/rates; \
	$(REPL) --grid eta_w=0.25,0.5,1,2 --grid eta_hidden=0.5,2 --out $(R)/eta_w; \
	$(REPL) --grid changing=all,waist,shoulder,elbow,waist+shoulder,waist+elbow,shoulder+elbow \
	  --out $(R)/changing; \
	$(REPL) --preset opposite --grid hidden_units=0,5 --grid hidden_scale=mean,sum \
	  --grid hidden_error=noise,delta_w --out $(R)/opposite_options; \
	$(REPL) --preset opposite --grid discount=0.5,0.05 --grid eta_sigma=0.5,2 \
	  --out $(R)/opposite_rates; \
	$(REPL) --c-sigma 0.75 --hidden-units 5 --grid eta_hidden=0.5,2 --grid eta_w=0.5,1 \
	  --out $(R)/combined; \
	for seed in 0 1 2; do $(BIN)/ssrl sweep --runs 50 --quiet --seed $$seed --grid c_sigma=0.75,1 \
	  --grid hidden_units=0,5 --grid eta_hidden=0.5,2 --out $(R)/confirm_seed$$seed; done; \
	$(BIN)/ssrl readings $(R)/* --doc docs/replication.md; \
	echo "make replication: $$(( $$(date +%s) - start )) s"

## bench: the performance measurements of docs/benchmarks.md, printed as one table
bench: $(STAMP)
	$(BIN)/python benchmarks/run.py $(ARGS)

clean:
	rm -rf $(VENV) $(OLDEST) build install log .pytest_cache

# One-command entry points. `make test` is what CI runs (.ci/run).
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(abspath $(VENV))/bin
REQS   := requirements.txt requirements-ros.txt requirements-dev.txt
STAMP  := $(VENV)/.installed-$(shell cat $(REQS) setup.py | cksum | cut -d' ' -f1)
PIP    := $(BIN)/python -m pip install --disable-pip-version-check -q

# DDS stays on this machine, in a domain of its own (SPEC §4); callers may override both.
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
export ROS_DOMAIN_ID ?= $(shell echo $$(( $$$$ % 100 + 100 )))

KIND   ?= 6x6
RULE   ?= SSin
TRIALS ?= 20000

.PHONY: venv build test run experiment bench clean

$(STAMP):
	$(PYTHON) -m venv $(VENV)
	$(PIP) $(addprefix -r ,$(REQS)) 2>&1 | grep -v "^WARNING: Location" || true
	$(BIN)/python -c "import rclpy, numba, scipy, matplotlib, scikit_posthocs, colcon_core"
	$(PIP) --no-deps -e .
	touch $@

venv: $(STAMP)

## build: colcon build of the ament_python package into install/ (the `ros2 run` layout)
build: $(STAMP)
	PATH="$(BIN):$$PATH" AMENT_PREFIX_PATH="$(abspath $(VENV))" \
	  $(BIN)/colcon --log-base log build --paths . --build-base build --install-base install

## test: set up, build with colcon, run the whole suite (what CI runs)
test: build
	SSRL_INSTALL_BASE=install $(BIN)/python -m pytest -q tests

## run: the main job: the three-node graph on $(KIND) with $(RULE), $(TRIALS) trials, recorded to runs/*.mcap
run: $(STAMP)
	$(BIN)/bringup --kind $(KIND) --rule $(RULE) --trials $(TRIALS) --record $(ARGS)

## experiment: the paper's full protocol in the batch engine, into runs/paper/
experiment: $(STAMP)
	$(BIN)/ssrl experiment --out runs/paper $(ARGS)

## bench: the performance measurements of docs/benchmarks.md, printed as one table
bench: $(STAMP)
	$(BIN)/python benchmarks/run.py $(ARGS)

clean:
	rm -rf $(VENV) build install log .pytest_cache

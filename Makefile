# One-command entry points. `make test` is what CI runs (.ci/run).
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-$(shell cat requirements.txt requirements-dev.txt setup.py | cksum | cut -d' ' -f1)
PIP    := $(BIN)/python -m pip install --disable-pip-version-check -q

# DDS stays on this machine, in a domain of its own (SPEC §4); users may override both.
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
export ROS_DOMAIN_ID ?= $(shell echo $$(( $$$$ % 100 + 100 )))

.PHONY: venv test experiment report clean

$(STAMP):
	$(PYTHON) -m venv $(VENV)
	$(PIP) -r requirements.txt -r requirements-dev.txt
	$(PIP) --no-deps -e .
	touch $@

venv: $(STAMP)

## test: create the venv, install, run the whole test suite
test: $(STAMP)
	$(BIN)/python -m pytest -q tests

## experiment: the paper's full protocol (6 kinds x 8 rules x 50 runs x 20 000 trials)
experiment: $(STAMP)
	$(BIN)/ssrl experiment --out runs/paper $(ARGS)

clean:
	rm -rf $(VENV) build install log .pytest_cache

# Every target builds .venv from scratch when it is missing; nothing relies on
# what happens to be installed on the machine.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test demo bench experiments lint venv clean

# The install is defined here and in pyproject.toml: a change to either reinstalls.
# MAVProxy (a test peer) goes in with --no-deps, without its GUI dependencies vtk and
# opencv-python (~1 GB); what its wp/arm/mode/cmdlong modules need (pymavlink, numpy,
# pyserial) comes with the project's [test] extras.
$(STAMP): pyproject.toml Makefile
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	$(BIN)/python -m pip install --quiet --no-deps 'MAVProxy>=1.8.70,<1.9'
	touch $(STAMP)

venv: $(STAMP)

run: $(STAMP)
	$(BIN)/uavplan run

test: $(STAMP)
	$(BIN)/python -m pytest

demo: $(STAMP)
	$(BIN)/uavplan demo

bench: $(STAMP)
	$(BIN)/python -m bench

experiments: $(STAMP)
	$(BIN)/python tools/experiments.py
	$(BIN)/python -m pytest -m slow -q

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/mypy planners missions sitl groundstation

clean:
	rm -rf $(VENV) .pytest_cache build *.egg-info

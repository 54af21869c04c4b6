# twincell: `make run` builds .venv on first use and runs the default scene;
# `make test` runs lint and the test suite.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test lint format clean firmware conveyor-sim

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/twincell run scenes/rv2fb_cell.toml

# The conveyor's firmware (.elf, .hex) and its emulator, in build/firmware/: Debian's
# gcc-avr, avr-libc, arduino-core-avr, simavr, libsimavr-dev, libsimavrparts1, libelf-dev.
firmware:
	$(MAKE) -s -C hardware/conveyor_firmware BUILD=$(CURDIR)/build/firmware

conveyor-sim:
	$(MAKE) -s -C hardware/conveyor_sim BUILD=$(CURDIR)/build/firmware

test: $(STAMP) firmware conveyor-sim
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/pytest -q

format: $(STAMP)
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

clean:
	rm -rf $(VENV) build *.egg-info

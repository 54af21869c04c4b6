# twincell: `make run` builds .venv on first use and runs the default scene;
# `make test` runs lint and the test suite.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test docs lint format clean firmware conveyor-sim stall-witness system-packages

$(STAMP): pyproject.toml
	@echo "twincell: installing into $(VENV) (first run, or pyproject.toml changed)"
	@$(PYTHON) -m venv $(VENV)
	@$(BIN)/pip install -qq --upgrade pip
	@$(BIN)/pip install -qq -e '.[test]'
	@touch $(STAMP)

run: $(STAMP)
	@$(BIN)/twincell run scenes/rv2fb_cell.toml

# The Debian packages the tests need (tools/system-packages.txt), installed when missing
# (as root or through sudo -n; otherwise it prints the command to run).
system-packages:
	@tools/system-packages

# The conveyor's firmware (.elf, .hex) and its emulator, in build/firmware/, built with
# the packages above.
firmware: system-packages $(STAMP)
	$(MAKE) -s -C hardware/conveyor_firmware BUILD=$(CURDIR)/build/firmware \
	  PYTHON=$(CURDIR)/$(BIN)/python

conveyor-sim: system-packages
	$(MAKE) -s -C hardware/conveyor_sim BUILD=$(CURDIR)/build/firmware

# The stall witness (C, libc only) the real-time loop's misses are judged by
# (hardware/stalls.py), in build/firmware/.
stall-witness:
	$(MAKE) -s -C hardware/stall_witness BUILD=$(CURDIR)/build/firmware

test: $(STAMP) firmware conveyor-sim stall-witness
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/pytest -q -n auto --dist loadgroup

# docs/scene-keys.md from the file readers (tools/scene_keys.py); the default job run,
# alone and synchronized with the emulators, and every figure of it in README.md and docs/
# written from those runs (tools/default_job_docs.py): 4 minutes.
docs: $(STAMP) firmware conveyor-sim stall-witness
	$(BIN)/python tools/scene_keys.py
	$(BIN)/python tools/default_job_docs.py

format: $(STAMP)
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

clean:
	rm -rf $(VENV) build *.egg-info

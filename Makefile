# Nightstand — every entry point a user or CI needs.  `make help` lists them.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: help setup test demo gen check-gen bench lint format clean soak firmware flash

help:
	@echo "make setup   create .venv and install nightstand with its test extra"
	@echo "make test    set up if needed, then run the whole test suite"
	@echo "make demo [SCENARIO=demo|chair] [BACKEND=python|avr] [ROBOT=cpython|micropython]   install the emulated home, run both gateways"
	@echo "make gen     regenerate generated code (C header/source, MicroPython codec, vectors)"
	@echo "make bench   run the benchmarks (each figure printed next to its baselines)"
	@echo "make lint    ruff format --check and ruff check"
	@echo "make soak    the long soak tests (marked slow)"
	@echo "make firmware                 build every board for every MCU (firmware/build/)"
	@echo "make flash BOARD=nightstand PORT=/dev/ttyACM0 [MCU=atmega328p] [PROGRAMMER=arduino] [BAUD=115200]"

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	@touch $@

setup: $(STAMP)

# The firmware-in-the-loop tests run the real ELFs: build them first (without the budget check,
# which has its own test).  Without gcc-avr the build fails and those tests say what to install.
# Two passes: everything else on TEST_JOBS workers (a file per worker), then the tests held to
# the wall clock (marked realtime in tests/conftest.py) by themselves.
TEST_JOBS ?= 4
test: $(STAMP)
	-@$(MAKE) -s -C firmware images
	$(PY) -m pytest -q -n $(TEST_JOBS) --dist loadfile -m "not slow and not realtime"
	$(PY) -m pytest -q -m "realtime and not slow"

soak: $(STAMP)
	$(PY) -m pytest -q -m slow -o addopts="-ra --strict-markers"

# The emulated home, installed as a person would (calibrate camera and bed, enrol), then the
# room and robot gateways as processes of their own (demo/run.py): out/demo/ holds summary.json,
# both gateways' logs and room.png.  SCENARIO=chair pushes a chair into the way; BACKEND=avr runs
# both boards' real firmware on simavr; ROBOT=micropython runs the robot gateway under the
# micropython unix port in a ROBOT_HEAP heap (host/robot/mpy_main.py).
SCENARIO ?= demo
BACKEND  ?= python
ROBOT    ?= cpython
ROBOT_HEAP ?= 256K
demo: $(STAMP)
ifeq ($(BACKEND),avr)
	$(MAKE) -s -C firmware images
endif
	$(PY) -m demo.run --scenario "$(SCENARIO)" --backend "$(BACKEND)" --robot "$(ROBOT)" \
		--robot-heap "$(ROBOT_HEAP)" --out out/demo

gen: $(STAMP)
	$(PY) -m protocol.codegen

check-gen: $(STAMP)
	$(PY) -m protocol.codegen --check

bench: $(STAMP)
	$(PY) -m bench

lint: $(STAMP)
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/ruff check .

format: $(STAMP)
	$(VENV)/bin/ruff format .
	$(VENV)/bin/ruff check --fix .

# The firmware has its own Makefile (AVR toolchain only, no Python needed to flash a board).
firmware:
	$(MAKE) -C firmware all

flash:
	$(MAKE) -C firmware flash BOARD="$(BOARD)" PORT="$(PORT)" MCU="$(MCU)" \
		PROGRAMMER="$(PROGRAMMER)" BAUD="$(BAUD)" BOARDTYPE="$(BOARDTYPE)" \
		BOOTLOADER="$(BOOTLOADER)" DRY_RUN="$(DRY_RUN)"

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .hypothesis firmware/build out

# Builds conveyor_firmware.ino for the Arduino Nano with Debian's AVR toolchain and
# Arduino core (packages gcc-avr, avr-libc, arduino-core-avr), without the Arduino IDE.
# `make -C hardware/conveyor_firmware BUILD=...` or, from the top, `make firmware`.

BUILD ?= ../../build/firmware
ROOT := $(abspath ../..)
PYTHON ?= python3
# The drive's numbers (drum, encoder, supply, PI): one file for the twin, the emulated
# board and this build, which makes drive.h from it.
DRIVE ?= $(ROOT)/scenes/drives/conveyor_belt.toml
CORE ?= /usr/share/arduino/hardware/arduino/avr/cores/arduino
VARIANT ?= /usr/share/arduino/hardware/arduino/avr/variants/eightanaloginputs
MCU := atmega328p
F_CPU := 16000000L

CC := avr-gcc
CXX := avr-g++
OBJCOPY := avr-objcopy
SIZE := avr-size

# EXTRA_DEFS: more -D flags (benchmarks/bench_board_sleep.py builds -DTWINCELL_BUSY_LOOP)
EXTRA_DEFS ?=
# DECIMAL_DIG: the 1.8.7 core's WString.cpp needs it and gcc-avr 5.4's C++ headers
# do not declare it.
DEFS := $(EXTRA_DEFS) -mmcu=$(MCU) -DF_CPU=$(F_CPU) -DARDUINO=10807 -DARDUINO_AVR_NANO \
	-DARDUINO_ARCH_AVR -DDECIMAL_DIG=__DECIMAL_DIG__
INCS := -I$(CORE) -I$(VARIANT) -I. -I$(BUILD)
OPT := -Os -ffunction-sections -fdata-sections -Wall
CFLAGS := $(DEFS) $(INCS) $(OPT) -std=gnu11
CXXFLAGS := $(DEFS) $(INCS) $(OPT) -std=gnu++11 -fno-exceptions -fno-threadsafe-statics \
	-fpermissive
ASFLAGS := $(DEFS) $(INCS) -x assembler-with-cpp
LDFLAGS := -mmcu=$(MCU) -Os -Wl,--gc-sections

CORE_C := $(wildcard $(CORE)/*.c)
CORE_CXX := $(wildcard $(CORE)/*.cpp)
CORE_S := $(wildcard $(CORE)/*.S)
CORE_OBJ := $(patsubst $(CORE)/%,$(BUILD)/core/%.o,$(CORE_C) $(CORE_CXX) $(CORE_S))

ELF := $(BUILD)/conveyor_firmware.elf
HEX := $(BUILD)/conveyor_firmware.hex

.PHONY: all check-toolchain
all: check-toolchain $(HEX)

check-toolchain:
	@command -v $(CXX) >/dev/null && test -d $(CORE) || { \
	  echo "firmware: needs Debian's gcc-avr, avr-libc and arduino-core-avr:"; \
	  echo "  sudo apt-get install gcc-avr avr-libc arduino-core-avr"; exit 1; }

$(BUILD)/core/%.c.o: $(CORE)/%.c
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -c $< -o $@

$(BUILD)/core/%.cpp.o: $(CORE)/%.cpp
	@mkdir -p $(dir $@)
	$(CXX) $(CXXFLAGS) -c $< -o $@

$(BUILD)/core/%.S.o: $(CORE)/%.S
	@mkdir -p $(dir $@)
	$(CC) $(ASFLAGS) -c $< -o $@

$(BUILD)/core.a: $(CORE_OBJ)
	avr-ar rcs $@ $^

$(BUILD)/drive.h: $(DRIVE) $(ROOT)/hardware/conveyor_drive.py drive_header.py
	@mkdir -p $(BUILD)
	PYTHONPATH=$(ROOT) $(PYTHON) drive_header.py $(DRIVE) > $@.tmp && mv $@.tmp $@

$(BUILD)/sketch.o: conveyor_firmware.ino config.h $(BUILD)/drive.h
	@mkdir -p $(BUILD)
	$(CXX) $(CXXFLAGS) -Wextra -x c++ -c $< -o $@

$(ELF): $(BUILD)/sketch.o $(BUILD)/core.a
	$(CC) $(LDFLAGS) -o $@ $^ -lm
	$(SIZE) $@

$(HEX): $(ELF)
	$(OBJCOPY) -O ihex -R .eeprom $< $@

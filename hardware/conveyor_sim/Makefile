# Builds conveyor_sim against Debian's simavr (packages simavr, libsimavr-dev,
# libsimavrparts1, libelf-dev). From the top: `make conveyor-sim`.
BUILD ?= ../../build/firmware
CFLAGS ?= -O2 -Wall -Wextra -std=gnu11

.PHONY: all check-toolchain
all: check-toolchain $(BUILD)/conveyor_sim

check-toolchain:
	@test -f /usr/include/simavr/sim_avr.h || { \
	  echo "conveyor_sim: needs Debian's simavr, libsimavr-dev, libsimavrparts1, libelf-dev:"; \
	  echo "  sudo apt-get install simavr libsimavr-dev libsimavrparts1 libelf-dev"; exit 1; }

$(BUILD)/conveyor_sim: conveyor_sim.c
	@mkdir -p $(BUILD)
	$(CC) $(CFLAGS) -I/usr/include/simavr -o $@ $< -lsimavr -lelf -lm

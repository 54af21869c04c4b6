# Builds stall_witness (plain C, libc and pthreads only). From the top: `make stall-witness`.
BUILD ?= ../../build/firmware
CFLAGS ?= -O2 -Wall -Wextra -std=gnu11

.PHONY: all
all: $(BUILD)/stall_witness

$(BUILD)/stall_witness: stall_witness.c
	@mkdir -p $(BUILD)
	$(CC) $(CFLAGS) -o $@ $< -lpthread

// twincell conveyor firmware: the numbers of the cell it drives.
// Units at this edge: micrometres, milliseconds, volts; the host converts to metres.
#pragma once

#define FW_NAME "twincell-conveyor"
#define FW_VERSION "2.0.0"
#define PROTOCOL_VERSION 2

#define SERIAL_BAUD 115200UL

// Pins (Arduino Nano). Encoder channels on the two external-interrupt pins.
#define PIN_ENC_A 2    // PD2, INT0
#define PIN_ENC_B 3    // PD3, INT1
#define PIN_DIR 8      // PB0 -> MD30B DIR
#define PIN_PWM 9      // PB1 = OC1A -> MD30B PWM
#define PIN_HOME 4     // PD4 <- home switch, normally closed to GND (open at home)

// PWM: Timer1 fast PWM with TOP = ICR1; 16 MHz / (PWM_TOP + 1) = 20 kHz, the MD30B's
// highest PWM frequency (Cytron's datasheet).
#define PWM_TOP 799

// The drive (SPEC section 9): E38S6 encoder counts per drum turn, the drum's radius, the
// MD30B's supply and the paper's PI, U7 = kp e7 + kI integral(e7) (e7 in metres, U7 in
// volts), come from scenes/drives/conveyor_belt.toml, the file the twin and the emulated
// board read too: the build makes drive.h from it; so do the motor's rule (the
// reference's largest speed and acceleration, the least time between reversals).
#include "drive.h"
#define INTEGRAL_LIMIT_M_S 0.08f  // anti-windup: |kI * integral| stays within SUPPLY_V

// Safety (ours). The position limits can be set by the host (LIM) while disabled.
#define DEFAULT_MIN_UM (-300000L)  // SPEC section 7: q7 in [-0.3, 0.4] m
#define DEFAULT_MAX_UM (400000L)
#define LIMIT_MARGIN_UM 5000L       // measured position past a limit by this: fault
#define SPEED_FAULT_UM_S 150000L    // measured speed above this: fault
#define WATCHDOG_MS 200UL           // no valid command for this long while enabled: stop
#define FOLLOW_LIMIT_UM 5000L       // |slewed reference - position| above this: fault
#define STALL_SPEED_UM_S 2000L      // saturated and slower than this (or the wrong way)...
#define STALL_MS 200UL              // ...for this long: stall fault (jammed belt, dead encoder)
#define ENCODER_ERROR_LIMIT 8       // illegal quadrature steps since the last C: fault
// Homing (H): off the switch if it is open, then towards -x at HOME_SPEED until it opens;
// the position there is 0. An open switch that does not close within HOME_RELEASE_UM (a
// broken wire, no switch) or a switch not reached within HOME_TRAVEL_UM is a fault.
#define HOME_SPEED_UM_S 10000.0f
#define HOME_RELEASE_UM 30000L
#define HOME_TRAVEL_UM 1000000L
// The MCU's own watchdog (avr/wdt.h): a loop that stops passing resets the board, whose
// pins then float to the driver's pull-downs (README, wiring).
#define MCU_WATCHDOG WDTO_120MS

#define CONTROL_PERIOD_US 1000UL    // the PI runs at 1 kHz
#define SPEED_WINDOW_MS 10          // speed from the counts over this window
#define LINE_MAX 40                 // longest accepted line, without the newline
#define OUT_MAX 63                  // longest line sent (the TX buffer's free space, empty)
#define RX_BYTES_PER_PASS 16        // bytes taken from the serial port per loop() pass

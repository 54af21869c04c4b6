// twincell conveyor firmware for the Arduino Nano (ATmega328P, 16 MHz).
//
// Reads the belt's encoder in quadrature on both external interrupts, closes the
// paper's PI position loop (U7 = kp e7 + kI integral e7, with anti-windup) at 1 kHz,
// drives the Cytron MD30B with PWM (Timer1, 20 kHz) and direction, and talks to the PC
// over the serial port in CRC-8 checked lines (protocol.md). The motor stops when the host
// falls silent, when the belt leaves its limits, runs too fast, falls too far behind its
// reference, stalls at full output, or the encoder makes errors. The host's reference is
// followed within the belt's acceleration and never reversed within the motor's least
// time between reversals (both from the drive file): no host can make the motor buzz.
// H homes the axis on its switch.
//
// Every pass of loop() takes a bounded number of received bytes and never waits to send
// (a reply that does not fit the send buffer is dropped and counted), so the control step
// and its checks run every millisecond whatever arrives on the line; the MCU's watchdog
// resets the board if loop() ever stops passing. The millisecond is Timer2's (CTC, exactly
// 1 kHz); between passes with nothing to do the MCU sleeps in idle mode until the next
// interrupt (the tick, a received byte, an encoder edge), so a pass begins within a few
// microseconds of what woke it.

#include <Arduino.h>
#include <avr/sleep.h>
#include <avr/wdt.h>
#include <stdlib.h>
#include <string.h>
#include <util/crc16.h>

#include "config.h"

// --- reset cause ---------------------------------------------------------------------

// MCUSR as the reset left it (bit 3: the watchdog), read before anything else runs; the
// watchdog is switched off there too, or after a watchdog reset it would stay on at its
// shortest timeout and reset the board again before setup() (an endless reset loop).
static uint8_t reset_cause __attribute__((section(".noinit")));

void early_init() __attribute__((naked, used, section(".init3")));
void early_init() {
  reset_cause = MCUSR;
  MCUSR = 0;
  wdt_disable();
}

// --- encoder -------------------------------------------------------------------------

// Quadrature: state = A | B << 1 runs 0, 1, 3, 2 forward. Index: previous state * 4 +
// new state; 0 for no change, 2 marks an impossible step (both channels changed).
static const int8_t QDEC[16] = {0, 1, -1, 2, -1, 0, 2, 1, 1, 2, 0, -1, 2, -1, 1, 0};

static volatile int32_t enc_counts = 0;
static volatile uint8_t enc_state = 0;
static volatile uint16_t enc_errors = 0;  // illegal steps since the last C

static void encoder_isr() {
  uint8_t s = (PIND >> 2) & 0x03;  // A on PD2, B on PD3
  int8_t d = QDEC[(enc_state << 2) | s];
  if (d == 2) {
    if (enc_errors < 65535U) enc_errors++;
  } else {
    enc_counts += d;
  }
  enc_state = s;
}

static int32_t read_counts() {
  noInterrupts();
  int32_t c = enc_counts;
  interrupts();
  return c;
}

static uint16_t read_encoder_errors() {
  noInterrupts();
  uint16_t e = enc_errors;
  interrupts();
  return e;
}

static const float UM_PER_COUNT = 2.0f * 3.14159265f * DRUM_RADIUS_UM / COUNTS_PER_REV;

// --- state ---------------------------------------------------------------------------

enum {
  FLAG_ENABLED = 1,
  FLAG_WATCHDOG = 2,
  FLAG_POSITION = 4,
  FLAG_SPEED = 8,
  FLAG_ENCODER = 16,
  FLAG_SATURATED = 32,
  FLAG_FOLLOWING = 64,
  FLAG_STALL = 128,
  FLAG_HOMING = 256,
  FLAG_HOMED = 512,
  FLAG_HOME_FAULT = 1024,
  FLAG_REVERSAL_WAIT = 2048,  // a reversal asked too soon after the last: held at rest
  FLAG_ACCEL_LIMIT = 4096,    // the reference's speed change cut to the belt's limit
};
static const uint16_t STOP_FAULTS = FLAG_WATCHDOG | FLAG_POSITION | FLAG_SPEED | FLAG_ENCODER |
                                    FLAG_FOLLOWING | FLAG_STALL | FLAG_HOME_FAULT;

static uint16_t flags = 0;
static bool enabled = false;
static int32_t min_um = DEFAULT_MIN_UM, max_um = DEFAULT_MAX_UM;
static int32_t ref_um = 0;    // the host's reference
static float cmd_um = 0.0f;   // the loop's: the reference as the motor's rule lets it go
static float cmd_v = 0.0f;    // its speed [um/s]
static int8_t run_dir = 0;    // the way it last moved at REVERSAL_SPEED_UM_S or more
static unsigned long dir_since_ms = 0;  // when that way began
// The host's reference as a line: from where the last had got to, to ref_um, over the
// host's period (the mean interval of its R lines; follow_reference)
static float seg_from_um = 0.0f;
static unsigned long seg_start_us = 0;  // when the line began (its R line came)
static bool seg_on = false;             // a line to follow (else: hold ref_um)
static float host_period_s = 0.0071f;
static uint16_t ref_seq = 0;
static float integral_m_s = 0.0f;
static int16_t pwm_permille = 0;
static int32_t pos_um = 0;
static int32_t speed_um_s = 0;
static unsigned long last_valid_ms = 0;
static uint16_t stall_periods = 0;  // control periods saturated without moving that way
static uint16_t replies_dropped = 0;
static uint16_t lines_refused = 0;

enum { HOME_IDLE, HOME_RELEASE, HOME_SEEK };
static uint8_t home_phase = HOME_IDLE;
static int32_t home_from_um = 0;  // where the phase began

// The switch is normally closed to ground: open (HIGH through the pull-up) at home, and
// also when its wire is broken, which homing then finds (it never closes).
static bool home_open() { return digitalRead(PIN_HOME) == HIGH; }

// --- motor output --------------------------------------------------------------------

static void pwm_setup() {
  pinMode(PIN_DIR, OUTPUT);
  pinMode(PIN_PWM, OUTPUT);
  digitalWrite(PIN_DIR, LOW);
  digitalWrite(PIN_PWM, LOW);
  // Timer1, mode 14: fast PWM, TOP = ICR1, no prescaler; OC1A disconnected until used.
  TCCR1A = _BV(WGM11);
  TCCR1B = _BV(WGM13) | _BV(WGM12) | _BV(CS10);
  ICR1 = PWM_TOP;
  OCR1A = 0;
}

// duty in [-1, 1]; 0 holds the PWM pin low (no glitch of fast PWM at OCR1A = 0).
static void motor_write(float duty) {
  if (duty > 1.0f) duty = 1.0f;
  if (duty < -1.0f) duty = -1.0f;
  digitalWrite(PIN_DIR, duty < 0.0f ? HIGH : LOW);
  uint16_t ocr = (uint16_t)(fabs(duty) * (PWM_TOP + 1) + 0.5f);
  if (ocr == 0) {
    TCCR1A &= ~_BV(COM1A1);
    PORTB &= ~_BV(PORTB1);
  } else {
    if (ocr > PWM_TOP) ocr = PWM_TOP + 1;  // OCR1A > TOP: constantly high
    OCR1A = ocr;
    TCCR1A |= _BV(COM1A1);
  }
  pwm_permille = (int16_t)(duty * 1000.0f + (duty < 0.0f ? -0.5f : 0.5f));
}

static void stop_motor() {
  enabled = false;
  integral_m_s = 0.0f;
  stall_periods = 0;
  home_phase = HOME_IDLE;
  flags &= ~(FLAG_ENABLED | FLAG_SATURATED | FLAG_HOMING);
  motor_write(0.0f);
}

// The motor on, holding where the belt stands (E1, H); the watchdog's clock starts.
static void start_motor() {
  ref_um = pos_um;
  cmd_um = pos_um;
  cmd_v = 0.0f;
  seg_from_um = pos_um;
  seg_on = false;
  flags &= ~(FLAG_REVERSAL_WAIT | FLAG_ACCEL_LIMIT);
  integral_m_s = 0.0f;
  enabled = true;
  flags |= FLAG_ENABLED;
  last_valid_ms = millis();
}

static void fault(uint16_t f) {
  flags |= f;
  stop_motor();
}

// --- control -------------------------------------------------------------------------

static int32_t speed_hist[SPEED_WINDOW_MS];
static uint8_t speed_idx = 0;

// The position here becomes 0 (the speed window shifted with it).
static void zero_position() {
  noInterrupts();
  enc_counts = 0;
  interrupts();
  for (uint8_t i = 0; i < SPEED_WINDOW_MS; i++) speed_hist[i] -= pos_um;
  pos_um = 0;
}

// One period of homing: the reference moved at HOME_SPEED; false when it ended (homed, or
// a fault) and the motor is off.
static bool home_step() {
  const float step = HOME_SPEED_UM_S * (CONTROL_PERIOD_US * 1e-6f);
  if (home_phase == HOME_RELEASE) {
    if (!home_open()) {
      home_phase = HOME_SEEK;
      home_from_um = pos_um;
    } else if (pos_um - home_from_um > HOME_RELEASE_UM) {
      fault(FLAG_HOME_FAULT);
      return false;
    } else {
      cmd_um += step;
    }
  }
  if (home_phase == HOME_SEEK) {
    if (home_open()) {
      zero_position();
      stop_motor();
      min_um = DEFAULT_MIN_UM;  // the host sets the limits in the new frame
      max_um = DEFAULT_MAX_UM;
      flags |= FLAG_HOMED;
      return false;
    }
    if (home_from_um - pos_um > HOME_TRAVEL_UM) {
      fault(FLAG_HOME_FAULT);
      return false;
    }
    cmd_um -= step;
  }
  ref_um = (int32_t)cmd_um;
  return true;
}

// The motor's rule (the drive file's, drive.h). The host's reference comes a step each
// of its periods; the loop runs from the last point it had to the new one over the
// host's period (measured: the mean interval of its R lines) and on at that speed until
// the next comes, and follows that line at its speed (closing what is left at most as fast as braking at
// half the limit stops it), its speed at most REF_SPEED_UM_S, changing at most
// ACCEL_MAX_UM_S2, and never reversing within REVERSAL_MIN_MS of the last reversal:
// asked sooner, it stops and waits at rest. Whatever the host sends (a bug, noise on the
// line), the motor cannot buzz. control/belt_rule.py is the twin's copy of these steps.

// The line goes on past the host's reference at its speed until the next comes (a period
// more at most): a reference a tick late finds the belt where a steady host has it.
static const float LINE_ON = 2.0f;

static float line_point(float f) { return seg_from_um + ((float)ref_um - seg_from_um) * f; }

// A new reference from the host (R): the line from where the last one had got to.
static void new_reference(int32_t r_um) {
  unsigned long now_us = micros();
  float age = (now_us - seg_start_us) * 1e-6f;
  if (seg_on && age > 0.002f && age < 0.05f) host_period_s += (age - host_period_s) * 0.125f;
  float f = seg_on ? age / host_period_s : 1.0f;
  seg_from_um = line_point(f > LINE_ON ? LINE_ON : f);
  seg_start_us = now_us;
  seg_on = true;
  ref_um = r_um;
}

static void follow_reference() {
  const float dt = CONTROL_PERIOD_US * 1e-6f;
  // (past 1: the line goes on, a period at most)
  float f = seg_on ? (micros() - seg_start_us) * 1e-6f / host_period_s : LINE_ON;
  float line_v = f < LINE_ON ? ((float)ref_um - seg_from_um) / host_period_s : 0.0f;
  float e = line_point(f > LINE_ON ? LINE_ON : f) - cmd_um;
  float close = sqrtf(ACCEL_MAX_UM_S2 * fabsf(e));  // braking at half the limit
  if (close > fabsf(e) / dt) close = fabsf(e) / dt;
  float want = e >= 0.0f ? line_v + close : line_v - close;
  if (want > REF_SPEED_UM_S) want = REF_SPEED_UM_S;
  if (want < -REF_SPEED_UM_S) want = -REF_SPEED_UM_S;
  unsigned long now = millis();
  if (run_dir != 0 && want * run_dir < 0.0f && now - dir_since_ms < REVERSAL_MIN_MS) {
    want = 0.0f;  // too soon to reverse: stop and wait
    flags |= FLAG_REVERSAL_WAIT;
  } else {
    flags &= ~FLAG_REVERSAL_WAIT;
  }
  const float dv = ACCEL_MAX_UM_S2 * dt;
  float v = want;
  if (v > cmd_v + dv) v = cmd_v + dv;
  if (v < cmd_v - dv) v = cmd_v - dv;
  // (a cut of more than a host's period's worth: it asked for more than the belt may do)
  if (fabsf(v - want) > ACCEL_MAX_UM_S2 * (host_period_s + 2.0f * dt)) {
    flags |= FLAG_ACCEL_LIMIT;
  } else {
    flags &= ~FLAG_ACCEL_LIMIT;
  }
  cmd_v = v;
  cmd_um += v * dt;
  if (fabsf(v) >= REVERSAL_SPEED_UM_S) {
    int8_t d = v > 0.0f ? 1 : -1;
    if (d != run_dir) {
      run_dir = d;
      dir_since_ms = now;
    }
  }
}

static void control_step() {
  int32_t counts = read_counts();
  pos_um = (int32_t)(counts * UM_PER_COUNT);
  // speed over the last SPEED_WINDOW_MS control periods
  int32_t old = speed_hist[speed_idx];
  speed_hist[speed_idx] = pos_um;
  speed_idx = (speed_idx + 1) % SPEED_WINDOW_MS;
  speed_um_s = (pos_um - old) * (1000L / SPEED_WINDOW_MS);
  if (read_encoder_errors() >= ENCODER_ERROR_LIMIT) {
    fault(FLAG_ENCODER);  // also while disabled: E1 is refused until C
    return;
  }

  if (!enabled) return;
  if (millis() - last_valid_ms > WATCHDOG_MS) {
    fault(FLAG_WATCHDOG);
    return;
  }
  // Homing moves in a frame not yet known: its travel bounds stand for the limits.
  if (home_phase != HOME_IDLE) {
    if (!home_step()) return;
  } else if (pos_um < min_um - LIMIT_MARGIN_UM || pos_um > max_um + LIMIT_MARGIN_UM) {
    fault(FLAG_POSITION);
    return;
  }
  if (speed_um_s > SPEED_FAULT_UM_S || speed_um_s < -SPEED_FAULT_UM_S) {
    fault(FLAG_SPEED);
    return;
  }
  if (home_phase == HOME_IDLE) {
    follow_reference();
  } else {
    cmd_um = ref_um;  // (homing moves its reference itself, at HOME_SPEED)
    cmd_v = 0.0f;
  }
  float e_um = cmd_um - pos_um;
  if (e_um > FOLLOW_LIMIT_UM || e_um < -FOLLOW_LIMIT_UM) {
    fault(FLAG_FOLLOWING);  // a dead encoder or a jam while the reference moves
    return;
  }
  float e_m = e_um * 1e-6f;
  float u = KP_V_PER_M * e_m + KI_V_PER_M_S * integral_m_s;
  bool saturated = u >= SUPPLY_V || u <= -SUPPLY_V;
  // Anti-windup: integrate only while the output is inside the supply, or when the
  // error drives it back in.
  if (!saturated || (u > 0.0f) != (e_m > 0.0f)) {
    integral_m_s += e_m * (CONTROL_PERIOD_US * 1e-6f);
    if (integral_m_s > INTEGRAL_LIMIT_M_S) integral_m_s = INTEGRAL_LIMIT_M_S;
    if (integral_m_s < -INTEGRAL_LIMIT_M_S) integral_m_s = -INTEGRAL_LIMIT_M_S;
  }
  if (saturated) {
    flags |= FLAG_SATURATED;
  } else {
    flags &= ~FLAG_SATURATED;
  }
  // Full output and the belt not moving that way: a jam, or an encoder that reads nothing
  // (the reference held still, so no following error grows).
  bool not_moving = u > 0.0f ? speed_um_s < STALL_SPEED_UM_S : speed_um_s > -STALL_SPEED_UM_S;
  if (saturated && not_moving) {
    if (++stall_periods > STALL_MS * 1000UL / CONTROL_PERIOD_US) {
      fault(FLAG_STALL);
      return;
    }
  } else {
    stall_periods = 0;
  }
  motor_write(u / SUPPLY_V);
}

// --- serial lines --------------------------------------------------------------------

// A body is at most OUT_MAX - 3 bytes (the longest, a state line, is 55: protocol.md),
// then '*', the CRC in two hex digits and the newline.
static char out_buf[OUT_MAX + 1];
static const size_t BODY_MAX = OUT_MAX - 3;

// CRC-8, polynomial x^8 + x^2 + x + 1 (0x07), from 0, not reflected (avr-libc's).
static uint8_t crc8(const char* s, size_t n) {
  uint8_t c = 0;
  for (size_t i = 0; i < n; i++) c = _crc8_ccitt_update(c, (uint8_t)s[i]);
  return c;
}

static const char HEX_DIGITS[] = "0123456789ABCDEF";

// Sends out_buf[0..n) as one framed line, or drops it (counted) when the send buffer has
// no room for all of it: the loop never waits for the line.
static void send_body(size_t n) {
  uint8_t c = crc8(out_buf, n);
  out_buf[n++] = '*';
  out_buf[n++] = HEX_DIGITS[c >> 4];
  out_buf[n++] = HEX_DIGITS[c & 0x0F];
  out_buf[n++] = '\n';
  if (Serial.availableForWrite() < (int)n) {
    if (replies_dropped < 65535U) replies_dropped++;
    return;
  }
  Serial.write((const uint8_t*)out_buf, n);
}

static size_t put_str(size_t n, const char* s) {
  while (*s && n < BODY_MAX) out_buf[n++] = *s++;
  return n;
}

static size_t put_int(size_t n, long v) {
  char tmp[12];
  ltoa(v, tmp, 10);
  out_buf[n++] = ',';
  return put_str(n, tmp);
}

static size_t put_uint(size_t n, unsigned long v) {
  char tmp[11];
  ultoa(v, tmp, 10);
  out_buf[n++] = ',';
  return put_str(n, tmp);
}

static void send_ok(const char* what) {
  size_t n = put_str(0, "K,");
  send_body(put_str(n, what));
}

static void send_error(const char* code) {
  if (lines_refused < 65535U) lines_refused++;
  size_t n = put_str(0, "E,");
  send_body(put_str(n, code));
}

// The boot line (tag B) and the version reply (V): the drum and encoder this image was
// built for, and the last reset's cause, for the host to check against its scene.
static void send_version(const char* tag) {
  size_t n = put_str(0, tag);
  n = put_str(n, "," FW_NAME "," FW_VERSION);
  n = put_int(n, PROTOCOL_VERSION);
  n = put_int(n, (long)(DRUM_RADIUS_UM + 0.5f));
  n = put_int(n, COUNTS_PER_REV);
  send_body(put_int(n, reset_cause));
}

static void send_diagnostics() {
  size_t n = put_str(0, "D");
  n = put_uint(n, read_encoder_errors());
  n = put_uint(n, replies_dropped);
  send_body(put_uint(n, lines_refused));
}

static void send_state() {
  size_t n = put_str(0, "S");
  n = put_int(n, ref_seq);
  n = put_uint(n, millis());  // unsigned: it wraps at 2^32 ms (49.7 days), never negative
  n = put_int(n, pos_um);
  n = put_int(n, speed_um_s);
  n = put_int(n, pwm_permille);
  send_body(put_int(n, flags));
}

// Splits body at commas into at most max_fields fields; returns the count.
static uint8_t split(char* body, char** fields, uint8_t max_fields) {
  uint8_t k = 0;
  fields[k++] = body;
  for (char* p = body; *p; p++) {
    if (*p == ',') {
      if (k == max_fields) return max_fields + 1;
      *p = '\0';
      fields[k++] = p + 1;
    }
  }
  return k;
}

// A decimal integer with an optional sign, within [lo, hi]; false when not.
static bool parse_int(const char* s, long lo, long hi, long* out) {
  if (*s == '\0') return false;
  const char* p = s;
  if (*p == '-') p++;
  if (*p == '\0' || strlen(p) > 9) return false;
  for (const char* q = p; *q; q++)
    if (*q < '0' || *q > '9') return false;
  long v = atol(s);
  if (v < lo || v > hi) return false;
  *out = v;
  return true;
}

static void handle_line(char* line, size_t len) {
  for (size_t i = 0; i < len; i++) {
    if (line[i] < 0x20 || line[i] > 0x7E) {  // printable ASCII only (a NUL too)
      send_error("SYN");
      return;
    }
  }
  char* star = (char*)memchr(line, '*', len);
  if (star == NULL || star + 3 != line + len) {
    send_error("SYN");
    return;
  }
  const char* hx = star + 1;
  const char* h1 = strchr(HEX_DIGITS, hx[0]);
  const char* h2 = strchr(HEX_DIGITS, hx[1]);
  if (hx[0] == '\0' || hx[1] == '\0' || h1 == NULL || h2 == NULL) {
    send_error("SYN");
    return;
  }
  uint8_t want = (uint8_t)(((h1 - HEX_DIGITS) << 4) | (h2 - HEX_DIGITS));
  size_t body_len = star - line;
  if (crc8(line, body_len) != want) {
    send_error("CHK");
    return;
  }
  *star = '\0';
  char* f[4];
  uint8_t nf = split(line, f, 3);
  long a, b;
  if (strcmp(f[0], "S") == 0 && nf == 1) {
    if (home_phase != HOME_IDLE) last_valid_ms = millis();  // the host watches the homing
    send_state();
  } else if (strcmp(f[0], "R") == 0) {
    if (nf != 3 || !parse_int(f[1], 0, 65535L, &a) || !parse_int(f[2], -999999999L, 999999999L, &b)) {
      send_error("SYN");
      return;
    }
    if (home_phase != HOME_IDLE) {
      send_error("STA");
      return;
    }
    if (b < min_um || b > max_um) {
      send_error("RNG");
      return;
    }
    ref_seq = (uint16_t)a;
    new_reference(b);
    last_valid_ms = millis();
    send_state();
  } else if (strcmp(f[0], "E1") == 0 && nf == 1) {
    if (enabled || (flags & STOP_FAULTS)) {  // enabled: it would reset the loop mid-move
      send_error("STA");
      return;
    }
    start_motor();
    send_ok("E1");
  } else if (strcmp(f[0], "H") == 0 && nf == 1) {
    if (enabled || (flags & STOP_FAULTS)) {
      send_error("STA");
      return;
    }
    flags &= ~FLAG_HOMED;
    home_from_um = pos_um;
    home_phase = home_open() ? HOME_RELEASE : HOME_SEEK;
    start_motor();
    flags |= FLAG_HOMING;
    send_ok("H");
  } else if (strcmp(f[0], "E0") == 0 && nf == 1) {
    stop_motor();
    send_ok("E0");
  } else if (strcmp(f[0], "C") == 0 && nf == 1) {
    if (enabled) {
      send_error("STA");
      return;
    }
    flags &= ~STOP_FAULTS;
    noInterrupts();
    enc_errors = 0;
    interrupts();
    send_ok("C");
  } else if (strcmp(f[0], "L") == 0) {
    if (nf != 3 || !parse_int(f[1], -999999999L, 999999999L, &a) ||
        !parse_int(f[2], -999999999L, 999999999L, &b)) {
      send_error("SYN");
      return;
    }
    if (a >= b) {
      send_error("RNG");
      return;
    }
    if (enabled) {
      send_error("STA");
      return;
    }
    min_um = a;
    max_um = b;
    send_ok("L");
  } else if (strcmp(f[0], "V") == 0 && nf == 1) {
    send_version("V");
  } else if (strcmp(f[0], "D") == 0 && nf == 1) {
    send_diagnostics();
  } else {
    send_error(nf > 3 ? "SYN" : "CMD");
  }
}

static char line_buf[LINE_MAX + 1];
static size_t line_len = 0;
static bool line_overflow = false;

// At most RX_BYTES_PER_PASS bytes and one line a pass: a flood of input cannot keep the
// loop from its control step (at 115200 baud 11.5 bytes arrive per millisecond; a pass
// without a line takes far less than one).
static void poll_serial() {
  for (uint8_t k = 0; k < RX_BYTES_PER_PASS && Serial.available() > 0; k++) {
    int c = Serial.read();
    if (c == '\n') {
      if (line_len > 0 && line_buf[line_len - 1] == '\r') line_len--;
      bool had_line = line_overflow || line_len > 0;
      if (line_overflow) {
        send_error("LEN");
      } else if (line_len > 0) {
        line_buf[line_len] = '\0';
        handle_line(line_buf, line_len);
      }
      line_len = 0;
      line_overflow = false;
      if (had_line) return;
    } else if (line_len < LINE_MAX) {
      line_buf[line_len++] = (char)c;
    } else {
      line_overflow = true;
    }
  }
}

// --- Arduino -------------------------------------------------------------------------

// Control ticks not yet run (Timer2's compare match, 1 kHz). A pass that ran long runs the
// ticks it missed one after another, as the control step's integral expects.
static volatile uint8_t control_ticks = 0;

ISR(TIMER2_COMPA_vect) {
  if (control_ticks < 255) control_ticks++;
}

// Timer2 in CTC mode: 16 MHz / 64 / (OCR2A + 1) = 1 kHz.
static_assert(F_CPU / 64UL * CONTROL_PERIOD_US / 1000000UL <= 256,
              "the control period does not fit Timer2 at a prescaler of 64");
static void tick_setup() {
  TCCR2A = _BV(WGM21);
  TCCR2B = _BV(CS22);
  OCR2A = (uint8_t)(F_CPU / 64UL / (1000000UL / CONTROL_PERIOD_US) - 1);
  TCNT2 = 0;
  TIMSK2 = _BV(OCIE2A);
}

// Idle sleep until the next interrupt, unless a tick or a received byte is waiting: the
// check and the sleep with interrupts off, and SEI's next instruction is SLEEP, so an
// interrupt that comes between them wakes it rather than being slept through.
static void idle() {
#ifdef TWINCELL_BUSY_LOOP  // (benchmarks/bench_board_sleep.py's yardstick: no sleep)
  return;
#endif
  set_sleep_mode(SLEEP_MODE_IDLE);
  noInterrupts();
  if (control_ticks == 0 && Serial.available() == 0) {
    sleep_enable();
    interrupts();
    sleep_cpu();
    sleep_disable();
  }
  interrupts();
}

void setup() {
  pwm_setup();
  pinMode(PIN_ENC_A, INPUT_PULLUP);
  pinMode(PIN_ENC_B, INPUT_PULLUP);
  pinMode(PIN_HOME, INPUT_PULLUP);
  enc_state = (PIND >> 2) & 0x03;
  attachInterrupt(digitalPinToInterrupt(PIN_ENC_A), encoder_isr, CHANGE);
  attachInterrupt(digitalPinToInterrupt(PIN_ENC_B), encoder_isr, CHANGE);
  Serial.begin(SERIAL_BAUD);
  send_version("B");
  tick_setup();
  wdt_enable(MCU_WATCHDOG);
}

void loop() {
  wdt_reset();
  poll_serial();
  if (control_ticks > 0) {
    noInterrupts();
    control_ticks--;
    interrupts();
    control_step();
  }
  idle();
}

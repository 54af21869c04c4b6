/*
 * conveyor_sim: the conveyor's real firmware on an emulated ATmega328P (simavr), with a
 * model of the MD30B driver, the gear motor, the belt and the encoder wired to its pins,
 * and its UART behind a pty that a serial client opens like the Nano's USB port.
 *
 *   conveyor_sim FIRMWARE.elf [--link PATH] [--speed F] [--x0 M] [--millis-addr A]
 *                [--home-x M] [model options]
 *
 * What is wired where (the firmware's config.h):
 *   PB1 = OC1A (Timer1 fast PWM, TOP = ICR1) and PB0 = DIR -> the driver's output voltage,
 *   read from the timer's registers and the port every model step (50 us);
 *   the belt's position -> encoder counts (2400 per drum turn) -> PD2 (A), PD3 (B) in
 *   quadrature, raised on the port's pin IRQs when the count changes;
 *   the home switch (--home-x M: normally closed to ground, open while the belt stands
 *   at or below M) -> PD4; without one, PD4 rests at the sketch's pull-up (open).
 * The motor: L di/dt = U - R i - K_w n w_drum, force n K_M i / r on the belt, the rotor's
 * inertia J_E n^2 / r^2 added to the belt's mass, viscous and (smoothed) Coulomb friction:
 * the twin's q7 drive (twin/drives.py), so the two can be compared.
 *
 * Like the Nano's DTR, a client configuring the port resets the MCU: the pty runs in
 * packet mode and the flush that every pyserial open() does shows up on the master side
 * (--no-dtr-reset: a board whose auto-reset is cut, which keeps its state between runs).
 * SIGUSR1 resets the MCU too (a board that resets mid-run); SIGUSR2 makes a burst of
 * encoder errors (illegal quadrature transitions). SIGTERM or SIGINT ends, and so does
 * stdin's end (the process that started it is gone, killed say). The MCU's
 * watchdog (simavr's) resets it as the chip's would.
 *
 * stdin, one command a line (the faults a wired board can have):
 *   encoder off | encoder on    the encoder's cable drops (both lines float to the
 *                               pull-ups, no more edges) or is back
 *   jam on | jam off            the belt is blocked (it stands, whatever the motor does)
 *   home_wire off | home_wire on  the home switch's wire breaks (PD4 open) or is mended
 *   uptime MS                   set the Arduino core's millis() (timer0_millis, at the
 *                               data address --millis-addr) to MS: a board up for days
 *   hang ADDR                   the sketch hangs: interrupts off and the program counter
 *                               to ADDR (a byte address in flash; avr-libc's
 *                               __stop_program, a jump to itself), the timers and the
 *                               PWM running on as they were, until the watchdog resets it
 *
 * stdout, one line each, flushed:
 *   PTY <slave path>                      once, when the port is ready
 *   RESET <emulated time s> <cause>       each MCU reset (open, signal, watchdog)
 *   WDT <emulated time s> <WDTCSR>        each change of the watchdog's control register
 *   M <t_s> <x_m> <v_m_s> <U_V> <i_A> <counts>   the model's truth, every --report-ms
 */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <getopt.h>
#include <math.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ioctl.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include <simavr/avr_extint.h>
#include <simavr/avr_ioport.h>
#include <simavr/avr_uart.h>
#include <simavr/sim_avr.h>
#include <simavr/sim_elf.h>

/* ATmega328P data-space addresses (datasheet, register summary). */
#define REG_PORTB 0x25
#define REG_DDRB 0x24
#define REG_TCCR1A 0x80
#define REG_ICR1L 0x86
#define REG_OCR1AL 0x88
#define BIT_COM1A1 7
#define REG_WDTCSR 0x60
#define PIN_DIR_BIT 0 /* PB0 */
#define PIN_PWM_BIT 1 /* PB1 */

#define MODEL_STEP_US 50
typedef struct {
	double R, L, K_M, K_w, J_E, gear, radius, mass, viscous, coulomb, supply, counts;
} motor_params_t;

/* Every number of the drive comes on the command line (from the drive's file,
 * scenes/drives/, through hardware/conveyor_emulator.py): none is kept here. */
static motor_params_t P;

static avr_t *avr;
static int master_fd = -1, slave_fd = -1;
static volatile sig_atomic_t quit_flag = 0, reset_flag = 0, glitch_flag = 0;
static int encoder_cut = 0, jammed = 0, dtr_reset = 1;
static int home_wired = 0, home_wire_ok = 1, home_level = -1;
static double home_x = 0.0;
static long millis_addr = -1;       /* timer0_millis in the data space, when given */
static long long uptime_pending = -1; /* an `uptime` command not yet written */

/* the model's state */
static double x_m, v_m_s, i_A, u_V;
static long counts_out;      /* the count the encoder's pins show */
static avr_irq_t *pin_a, *pin_b, *pin_home;

/* UART: bytes for the MCU (from the pty) and from it (to the pty) */
static uint8_t rx_q[4096];
static size_t rx_head, rx_tail;
static uint8_t tx_q[4096];
static size_t tx_len;
static int uart_xon = 1;
static avr_irq_t *uart_in;

static void on_signal(int sig) {
	if (sig == SIGUSR1)
		reset_flag = 1;
	else if (sig == SIGUSR2)
		glitch_flag = 1;
	else
		quit_flag = 1;
}

static avr_cycle_count_t cycle_base; /* cycles before the last reset, if it zeroed them */

static double emu_time(void) { return (double)(cycle_base + avr->cycle) / avr->frequency; }

static void sleep_skip(avr_t *a, avr_cycle_count_t how_long) {
	(void)a;
	(void)how_long;
}

/* --- encoder ---------------------------------------------------------------------- */

static const uint8_t GRAY[4] = {0, 1, 3, 2}; /* state = A | B << 1, forward order */

static void encoder_pins(long count) {
	uint8_t s = GRAY[((count % 4) + 4) % 4];
	avr_raise_irq(pin_a, s & 1);
	avr_raise_irq(pin_b, (s >> 1) & 1);
}

/* simavr makes an input pin read as its pull-up when the firmware writes PORTD (simavr
 * issue 432), but the encoder's output stage drives the line: right after such a write
 * the encoder's levels are put back on the pins that lost them. */
#define REG_PIND 0x29
static int home_pin_level(void) {
	return (home_wired && home_wire_ok && x_m > home_x) ? 0 : 1; /* closed: low */
}

static void home_switch(void) {
	int lv = home_pin_level();
	if (lv != home_level) {
		home_level = lv;
		avr_raise_irq(pin_home, lv);
	}
}

static avr_cycle_count_t encoder_restore(avr_t *a, avr_cycle_count_t when, void *param) {
	(void)a;
	(void)when;
	(void)param;
	if (((avr->data[REG_PIND] >> 4) & 1) != home_pin_level()) {
		avr_raise_irq(pin_home, !home_pin_level());
		avr_raise_irq(pin_home, home_pin_level());
	}
	uint8_t s = GRAY[((counts_out % 4) + 4) % 4];
	uint8_t lv[2] = {s & 1, (s >> 1) & 1};
	avr_irq_t *pins[2] = {pin_a, pin_b};
	for (int k = 0; k < 2; k++) {
		if (((avr->data[REG_PIND] >> (2 + k)) & 1) != lv[k]) {
			avr_raise_irq(pins[k], !lv[k]);
			avr_raise_irq(pins[k], lv[k]);
		}
	}
	return 0;
}

static void on_portd_write(avr_irq_t *irq, uint32_t value, void *param) {
	(void)irq;
	(void)value;
	(void)param;
	avr_cycle_timer_register(avr, 1, encoder_restore, NULL);
}

/* Encoder errors, as noise on the cable makes them: both lines flip at once, a step the
 * quadrature sequence never takes, and back; the count the pins show is unchanged. */
#define GLITCHES 20
static void encoder_glitch(void) {
	for (int k = 0; k < GLITCHES; k++) {
		encoder_pins(counts_out + 2); /* both lines at once: no instruction between */
		for (int i = 0; i < 200; i++)  /* the pin-change interrupts run */
			avr_run(avr);
		encoder_pins(counts_out);
		for (int i = 0; i < 200; i++)
			avr_run(avr);
	}
	printf("GLITCH %d\n", GLITCHES);
	fflush(stdout);
}

static void encoder_follow(void) {
	if (encoder_cut) return; /* the lines rest at the pull-ups' level */
	double m_per_count = 2.0 * M_PI * P.radius / P.counts;
	long target = (long)floor(x_m / m_per_count);
	/* one quadrature step at a time, as a real encoder's edges come */
	while (counts_out != target) {
		counts_out += counts_out < target ? 1 : -1;
		encoder_pins(counts_out);
	}
}

/* --- motor and belt --------------------------------------------------------------- */

static double driver_voltage(void) {
	uint8_t *d = avr->data;
	uint8_t portb = d[REG_PORTB], ddrb = d[REG_DDRB];
	if (!(ddrb & (1 << PIN_PWM_BIT))) return 0.0; /* PWM pin not driven: MD30B off */
	double duty;
	if (d[REG_TCCR1A] & (1 << BIT_COM1A1)) {
		unsigned top = d[REG_ICR1L] | (d[REG_ICR1L + 1] << 8);
		unsigned ocr = d[REG_OCR1AL] | (d[REG_OCR1AL + 1] << 8);
		duty = top ? (double)ocr / (top + 1.0) : 0.0;
		if (duty > 1.0) duty = 1.0;
	} else {
		duty = (portb & (1 << PIN_PWM_BIT)) ? 1.0 : 0.0;
	}
	double sign = (portb & (1 << PIN_DIR_BIT)) ? -1.0 : 1.0;
	return sign * duty * P.supply;
}

static void model_step(double h) {
	u_V = driver_voltage();
	double emf_per_v = P.K_w * P.gear / P.radius; /* back EMF per belt speed [V s/m] */
	double i_ss = (u_V - emf_per_v * v_m_s) / P.R;
	double decay = exp(-h * P.R / P.L);
	i_A = i_ss + (i_A - i_ss) * decay;
	double force = P.gear * P.K_M * i_A / P.radius;
	double friction = P.viscous * v_m_s + P.coulomb * tanh(v_m_s / 1e-3);
	double m_eff = P.mass + P.J_E * P.gear * P.gear / (P.radius * P.radius);
	v_m_s += h * (force - friction) / m_eff;
	if (jammed) v_m_s = 0.0; /* blocked: the drum stands, the motor's current rises */
	x_m += h * v_m_s;
	encoder_follow();
	home_switch();
}

static avr_cycle_count_t model_timer(avr_t *a, avr_cycle_count_t when, void *param) {
	(void)a;
	(void)param;
	model_step(MODEL_STEP_US * 1e-6);
	return when + (avr_cycle_count_t)MODEL_STEP_US * avr->frequency / 1000000;
}

/* --- UART <-> pty ----------------------------------------------------------------- */

static void uart_feed(void) {
	while (uart_xon && rx_head != rx_tail) {
		uint8_t b = rx_q[rx_tail];
		rx_tail = (rx_tail + 1) % sizeof rx_q;
		avr_raise_irq(uart_in, b);
	}
}

static void on_uart_out(avr_irq_t *irq, uint32_t value, void *param) {
	(void)irq;
	(void)param;
	if (tx_len < sizeof tx_q) tx_q[tx_len++] = (uint8_t)value; /* else: nobody reads */
}

static void on_xon(avr_irq_t *irq, uint32_t value, void *param) {
	(void)irq;
	(void)value;
	(void)param;
	uart_xon = 1;
	uart_feed();
}

static void on_xoff(avr_irq_t *irq, uint32_t value, void *param) {
	(void)irq;
	(void)value;
	(void)param;
	uart_xon = 0;
}

static void open_pty(const char *link) {
	master_fd = posix_openpt(O_RDWR | O_NOCTTY);
	if (master_fd < 0 || grantpt(master_fd) || unlockpt(master_fd)) {
		perror("conveyor_sim: pty");
		exit(2);
	}
	const char *name = ptsname(master_fd);
	/* Held open here so the master never sees a hang-up between clients; raw, or the
	 * line discipline would echo the board's output back into it. */
	slave_fd = open(name, O_RDWR | O_NOCTTY);
	struct termios t;
	tcgetattr(slave_fd, &t);
	cfmakeraw(&t);
	tcsetattr(slave_fd, TCSANOW, &t);
	int one = 1;
	ioctl(master_fd, TIOCPKT, &one); /* flushes by the client show up here */
	fcntl(master_fd, F_SETFL, fcntl(master_fd, F_GETFL) | O_NONBLOCK);
	if (link) {
		unlink(link);
		if (symlink(name, link)) perror("conveyor_sim: symlink");
	}
	printf("PTY %s\n", name);
	fflush(stdout);
}

/* --- MCU reset -------------------------------------------------------------------- */

static avr_cycle_count_t last_cycle;

/* After any reset (ours, or the MCU's watchdog inside simavr): the reset dropped the
 * cycle timers; and an external-interrupt pin resting low before the sketch configures it
 * would be polled every cycle. */
static void after_reset(avr_cycle_count_t before, const char *cause) {
	if (avr->cycle < before) cycle_base += before - avr->cycle;
	last_cycle = avr->cycle;
	avr_extint_set_strict_lvl_trig(avr, 0, 0);
	avr_extint_set_strict_lvl_trig(avr, 1, 0);
	avr_cycle_timer_register_usec(avr, MODEL_STEP_US, model_timer, NULL);
	encoder_pins(counts_out);
	home_level = -1;
	home_switch();
	rx_head = rx_tail = 0;
	uart_xon = 1;
	printf("RESET %.6f %s\n", emu_time(), cause);
	fflush(stdout);
}

static void mcu_reset(const char *cause) {
	avr_cycle_count_t before = avr->cycle;
	avr_reset(avr);
	after_reset(before, cause);
}

/* The model's timer is in simavr's list. Not avr_cycle_timer_status: it answers "1 +
 * cycles left", which is 0 for a timer one cycle overdue, and a sleeping MCU's run ends one
 * cycle past the event it skipped to. (Debian's simavr 1.6 keeps the list linked.) */
static int model_timer_registered(void) {
	for (avr_cycle_timer_slot_p t = avr->cycle_timers.timer; t; t = t->next)
		if (t->timer == model_timer && t->param == NULL) return 1;
	return 0;
}

/* A reset simavr made itself (the watchdog): the model's timer is gone. */
static void check_reset(void) {
	if (!model_timer_registered()) after_reset(last_cycle, "watchdog");
	last_cycle = avr->cycle;
}

/* --- stdin commands --------------------------------------------------------------- */

static char cmd_buf[128];
static size_t cmd_len;

static void run_command(const char *line) {
	long long v;
	if (!strcmp(line, "encoder off")) {
		encoder_cut = 1;
		avr_raise_irq(pin_a, 1);
		avr_raise_irq(pin_b, 1);
	} else if (!strcmp(line, "encoder on")) {
		encoder_cut = 0;
		encoder_pins(counts_out);
	} else if (!strcmp(line, "home_wire off")) {
		home_wire_ok = 0;
		home_switch();
	} else if (!strcmp(line, "home_wire on")) {
		home_wire_ok = 1;
		home_switch();
	} else if (!strcmp(line, "jam on")) {
		jammed = 1;
	} else if (!strcmp(line, "jam off")) {
		jammed = 0;
	} else if (sscanf(line, "uptime %lld", &v) == 1 && millis_addr >= 0 && v >= 0) {
		uptime_pending = v;
	} else if (sscanf(line, "hang %lli", &v) == 1 && v >= 0 && v < (long long)avr->flashend &&
	           !(v & 1)) {
		avr->sreg[S_I] = 0;
		avr->pc = (avr_flashaddr_t)v;
		/* awake, spinning there: an MCU left asleep with its interrupts off would be
		 * taken by simavr for a program at its end, and the emulation would stop */
		avr->state = cpu_Running;
	} else {
		fprintf(stderr, "conveyor_sim: unknown command: %s\n", line);
		return;
	}
	printf("DONE %s\n", line);
	fflush(stdout);
}

static void stdin_poll(void) {
	char buf[128];
	ssize_t n = read(STDIN_FILENO, buf, sizeof buf);
	if (n == 0) { /* the host's end closed: it is gone (killed, say), and nobody will stop us */
		fprintf(stderr, "conveyor_sim: stdin closed: its host is gone; ending\n");
		quit_flag = 1;
		return;
	}
	for (ssize_t k = 0; k < n; k++) {
		if (buf[k] == '\n') {
			cmd_buf[cmd_len] = '\0';
			run_command(cmd_buf);
			cmd_len = 0;
		} else if (cmd_len < sizeof cmd_buf - 1) {
			cmd_buf[cmd_len++] = buf[k];
		}
	}
}

/* millis() copies timer0_millis with interrupts off: written only while they are on, the
 * sketch never reads half an old and half a new value. */
static void uptime_write(void) {
	if (uptime_pending < 0 || !avr->sreg[S_I]) return;
	uint32_t v = (uint32_t)uptime_pending;
	for (int k = 0; k < 4; k++) avr->data[millis_addr + k] = (v >> (8 * k)) & 0xFF;
	uptime_pending = -1;
}

static void pty_poll(void) {
	uint8_t buf[512];
	for (;;) {
		ssize_t n = read(master_fd, buf, sizeof buf);
		if (n <= 0) break;
		if (buf[0] != TIOCPKT_DATA) {
			/* a control packet: the client flushed the port (open, reset_input_buffer) */
			if (buf[0] & TIOCPKT_FLUSHREAD) { /* tcflush(TCIFLUSH): what open() does */
				tx_len = 0;
				if (dtr_reset) mcu_reset("port opened");
			}
			continue;
		}
		for (ssize_t k = 1; k < n; k++) {
			size_t next = (rx_head + 1) % sizeof rx_q;
			if (next == rx_tail) break; /* full: dropped, as a real FIFO would */
			rx_q[rx_head] = buf[k];
			rx_head = next;
		}
	}
	uart_feed();
	if (tx_len) {
		ssize_t n = write(master_fd, tx_q, tx_len);
		if (n > 0) {
			memmove(tx_q, tx_q + n, tx_len - n);
			tx_len -= n;
		} else if (n < 0 && errno == EAGAIN) {
			tx_len = 0; /* the client's queue is full: nobody is reading */
		}
	}
}

/* --- main ------------------------------------------------------------------------- */

static double wall_now(void) {
	struct timespec ts;
	clock_gettime(CLOCK_MONOTONIC, &ts);
	return ts.tv_sec + ts.tv_nsec * 1e-9;
}

static void usage(void) {
	fprintf(stderr,
	        "usage: conveyor_sim FIRMWARE.elf [--link PATH] [--speed F] [--report-ms N] [--x0 M]\n"
	        "       [--R OHM] [--L H] [--KM NM_A] [--Kw VS_RAD] [--JE KGM2] [--gear N]\n"
	        "       [--radius M] [--mass KG] [--viscous NS_M] [--coulomb N] [--supply V]\n"
	        "       [--counts N]  (the drive's numbers are all required but --JE, friction)\n"
	        "       [--millis-addr A]  (timer0_millis's data address, for the uptime command)\n"
	        "       [--no-dtr-reset]  (opening the port does not reset the MCU)\n"
	        "       [--home-x M]  (a home switch, open while the belt is at or below M)\n"
	        "  --speed F: emulated seconds per wall second (1 = real time, 0 = unthrottled)\n");
}

int main(int argc, char **argv) {
	const char *link = NULL;
	double speed = 1.0, report_s = 0.02;
	static struct option opts[] = {
		{"link", 1, 0, 'l'},    {"speed", 1, 0, 's'}, {"report-ms", 1, 0, 'r'},
		{"x0", 1, 0, 'x'},      {"R", 1, 0, 'R'},     {"L", 1, 0, 'L'},
		{"KM", 1, 0, 'K'},      {"Kw", 1, 0, 'w'},    {"JE", 1, 0, 'J'},
		{"gear", 1, 0, 'g'},    {"radius", 1, 0, 'a'}, {"mass", 1, 0, 'm'},
		{"viscous", 1, 0, 'v'}, {"coulomb", 1, 0, 'c'}, {"supply", 1, 0, 'u'},
		{"counts", 1, 0, 'n'},  {"millis-addr", 1, 0, 'A'}, {"no-dtr-reset", 0, 0, 'D'},
		{"home-x", 1, 0, 'H'},
		{"help", 0, 0, 'h'},    {0, 0, 0, 0},
	};
	int c;
	while ((c = getopt_long(argc, argv, "", opts, NULL)) != -1) {
		double v = optarg ? atof(optarg) : 0.0;
		switch (c) {
		case 'l': link = optarg; break;
		case 's': speed = v; break;
		case 'r': report_s = v * 1e-3; break;
		case 'x': x_m = v; break;
		case 'R': P.R = v; break;
		case 'L': P.L = v; break;
		case 'K': P.K_M = v; break;
		case 'w': P.K_w = v; break;
		case 'J': P.J_E = v; break;
		case 'g': P.gear = v; break;
		case 'a': P.radius = v; break;
		case 'm': P.mass = v; break;
		case 'v': P.viscous = v; break;
		case 'c': P.coulomb = v; break;
		case 'u': P.supply = v; break;
		case 'n': P.counts = v; break;
		case 'A': millis_addr = strtol(optarg, NULL, 0); break;
		case 'D': dtr_reset = 0; break;
		case 'H': home_wired = 1; home_x = v; break;
		case 'h': usage(); return 0;
		default: usage(); return 2;
		}
	}
	if (optind != argc - 1 || P.R <= 0 || P.L <= 0 || P.radius <= 0 || P.gear <= 0 ||
	    P.K_M <= 0 || P.K_w <= 0 || P.mass <= 0 || P.supply <= 0 || P.counts < 4) {
		usage();
		return 2;
	}
	elf_firmware_t fw;
	memset(&fw, 0, sizeof fw);
	if (elf_read_firmware(argv[optind], &fw)) {
		fprintf(stderr, "conveyor_sim: cannot read %s\n", argv[optind]);
		return 2;
	}
	/* Arduino ELFs carry no MCU section: the Nano's, by hand */
	strcpy(fw.mmcu, "atmega328p");
	fw.frequency = 16000000;
	avr = avr_make_mcu_by_name(fw.mmcu);
	if (!avr) return 2;
	avr_init(avr);
	avr_load_firmware(avr, &fw);
	avr->log = 0;
	/* A sleeping MCU skips to its next event; this loop paces emulated time to the wall's
	 * (simavr's own callback would usleep too, and the emulation would fall behind) */
	avr->sleep = sleep_skip;

	pin_a = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('D'), IOPORT_IRQ_PIN2);
	pin_b = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('D'), IOPORT_IRQ_PIN3);
	pin_home = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('D'), IOPORT_IRQ_PIN4);
	avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('D'), IOPORT_IRQ_REG_PORT),
	                        on_portd_write, NULL);
	uart_in = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
	avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT),
	                        on_uart_out, NULL);
	avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XON),
	                        on_xon, NULL);
	avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XOFF),
	                        on_xoff, NULL);
	double m_per_count = 2.0 * M_PI * P.radius / P.counts;
	counts_out = (long)floor(x_m / m_per_count);

	signal(SIGINT, on_signal);
	signal(SIGTERM, on_signal);
	signal(SIGUSR1, on_signal);
	signal(SIGUSR2, on_signal);
	signal(SIGPIPE, SIG_IGN);
	if (millis_addr >= 0 && (unsigned long)millis_addr + 4 > avr->ramend + 1UL) {
		fprintf(stderr, "conveyor_sim: --millis-addr %ld is outside the data space\n", millis_addr);
		return 2;
	}
	fcntl(STDIN_FILENO, F_SETFL, fcntl(STDIN_FILENO, F_GETFL) | O_NONBLOCK);
	open_pty(link);
	mcu_reset("power on");
	unsigned last_wdtcsr = 0x100;

	double wall0 = wall_now(), emu0 = emu_time(), next_report = 0.0;
	while (!quit_flag) {
		/* at most 0.25 ms of the MCU's time between looks at the line and the clock: 4000
		 * instructions awake, a few events asleep (each run skips to the next) */
		avr_cycle_count_t until = avr->cycle + avr->frequency / 4000;
		for (int k = 0; k < 4000 && avr->cycle < until; k++) {
			int state = avr_run(avr);
			if (state == cpu_Done || state == cpu_Crashed) {
				fprintf(stderr, "conveyor_sim: the MCU stopped (state %d)\n", state);
				quit_flag = 1;
				break;
			}
			if (avr->cycle < last_cycle || !(k & 63)) check_reset();
			uptime_write();
		}
		check_reset();
		if (avr->data[REG_WDTCSR] != last_wdtcsr) {
			last_wdtcsr = avr->data[REG_WDTCSR];
			printf("WDT %.6f %u\n", emu_time(), last_wdtcsr);
			fflush(stdout);
		}
		stdin_poll();
		pty_poll();
		if (reset_flag) {
			reset_flag = 0;
			mcu_reset("signal");
		}
		if (glitch_flag) {
			glitch_flag = 0;
			encoder_glitch();
		}
		double t = emu_time();
		if (t >= next_report) {
			next_report = t + report_s;
			printf("M %.6f %.9f %.9f %.4f %.5f %ld\n", t, x_m, v_m_s, u_V, i_A, counts_out);
			fflush(stdout);
		}
		if (speed > 0) {
			double ahead = (t - emu0) / speed - (wall_now() - wall0);
			if (ahead > 2e-4) {
				struct timespec ts = {0, (long)(ahead * 1e9)};
				nanosleep(&ts, NULL);
			} else if (ahead < -0.1) {
				wall0 += -ahead - 0.1; /* fell behind: do not race to catch up */
			}
		}
	}
	if (link) unlink(link);
	return 0;
}

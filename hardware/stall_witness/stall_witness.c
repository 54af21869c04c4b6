/* stall_witness: when did this machine not run a top-priority thread?
 *
 *   stall_witness OUT [--interval-us N] [--threshold-us N] [--priority P]
 *
 * One thread per online CPU, pinned to it, under SCHED_FIFO at P (default 99, above every
 * thread of the project's), its memory locked, wakes on the monotonic clock every N us
 * (default 1000) at absolute times. A wake later than the threshold (default 1000 us) is a
 * stall: nothing inside the machine at a lower priority could have held it off (a
 * hypervisor that took the virtual CPU away, a non-preemptible stretch of the kernel), and
 * it is written to OUT as one line, one write(2) each:
 *
 *   S <cpu> <from> <to>      the thread should have run at <from> and ran at <to> [s]
 *
 * on CLOCK_MONOTONIC (Python's time.monotonic). After it has set up every thread it writes
 * "R <cpus> <priority>" ("R <cpus> -1" where the OS refused SCHED_FIFO: then nothing it
 * says is evidence); then "A <t>" once a second, the time it has watched up to. It ends
 * when its parent ends (PR_SET_PDEATHSIG), or on SIGTERM / SIGINT / a closed stdin.
 *
 * This is cyclictest's measurement (rt-tests), kept to what the lockstep loop needs: the
 * stretches of time, not a histogram. */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <pthread.h>
#include <sched.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/prctl.h>
#include <time.h>
#include <unistd.h>

static int out_fd = -1;
static long interval_ns = 1000000, threshold_ns = 1000000;
static int priority = 99;
static volatile sig_atomic_t quit_flag = 0;

static void on_signal(int sig) {
	(void)sig;
	quit_flag = 1;
}

static double secs(const struct timespec *t) { return (double)t->tv_sec + t->tv_nsec * 1e-9; }

static long diff_ns(const struct timespec *a, const struct timespec *b) {
	return (a->tv_sec - b->tv_sec) * 1000000000L + (a->tv_nsec - b->tv_nsec);
}

static void add_ns(struct timespec *t, long ns) {
	t->tv_nsec += ns;
	while (t->tv_nsec >= 1000000000L) {
		t->tv_nsec -= 1000000000L;
		t->tv_sec++;
	}
}

static void say(const char *line) {
	size_t n = strlen(line);
	if (write(out_fd, line, n) != (ssize_t)n) quit_flag = 1;
}

static void *watch(void *arg) {
	long cpu = (long)arg;
	struct timespec next, now, alive;
	char line[96];
	clock_gettime(CLOCK_MONOTONIC, &next);
	alive = next;
	while (!quit_flag) {
		add_ns(&next, interval_ns);
		while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, NULL) == EINTR)
			if (quit_flag) return NULL;
		clock_gettime(CLOCK_MONOTONIC, &now);
		if (diff_ns(&now, &next) > threshold_ns) {
			snprintf(line, sizeof line, "S %ld %.9f %.9f\n", cpu, secs(&next), secs(&now));
			say(line);
			next = now; /* the grid starts again: no burst of wakes to catch up */
		}
		if (cpu == 0 && diff_ns(&now, &alive) >= 1000000000L) {
			alive = now;
			snprintf(line, sizeof line, "A %.9f\n", secs(&now));
			say(line);
		}
	}
	return NULL;
}

static void *stdin_closed(void *arg) {
	(void)arg;
	char buf[64];
	while (read(STDIN_FILENO, buf, sizeof buf) > 0) {
	}
	quit_flag = 1;
	return NULL;
}

int main(int argc, char **argv) {
	if (argc < 2 || argv[1][0] == '-') {
		fprintf(stderr,
		        "usage: stall_witness OUT [--interval-us N] [--threshold-us N] [--priority P]\n");
		return 2;
	}
	for (int i = 2; i + 1 < argc; i += 2) {
		long v = strtol(argv[i + 1], NULL, 10);
		if (!strcmp(argv[i], "--interval-us") && v > 0) interval_ns = v * 1000;
		else if (!strcmp(argv[i], "--threshold-us") && v > 0) threshold_ns = v * 1000;
		else if (!strcmp(argv[i], "--priority") && v >= 1 && v <= 99) priority = (int)v;
		else {
			fprintf(stderr, "stall_witness: bad option %s %s\n", argv[i], argv[i + 1]);
			return 2;
		}
	}
	out_fd = open(argv[1], O_WRONLY | O_CREAT | O_TRUNC | O_APPEND, 0644);
	if (out_fd < 0) {
		fprintf(stderr, "stall_witness: %s: %s\n", argv[1], strerror(errno));
		return 1;
	}
	prctl(PR_SET_PDEATHSIG, SIGTERM);
	signal(SIGTERM, on_signal);
	signal(SIGINT, on_signal);
	mlockall(MCL_CURRENT | MCL_FUTURE);
	long cpus = sysconf(_SC_NPROCESSORS_ONLN);
	if (cpus < 1) cpus = 1;
	pthread_t threads[256];
	if (cpus > 256) cpus = 256;
	int fifo = 1;
	for (long c = 0; c < cpus; c++) {
		pthread_attr_t attr;
		pthread_attr_init(&attr);
		pthread_attr_setstacksize(&attr, 64 * 1024);
		cpu_set_t set;
		CPU_ZERO(&set);
		CPU_SET((int)c, &set);
		pthread_attr_setaffinity_np(&attr, sizeof set, &set);
		struct sched_param p = {.sched_priority = priority};
		pthread_attr_setinheritsched(&attr, PTHREAD_EXPLICIT_SCHED);
		pthread_attr_setschedpolicy(&attr, SCHED_FIFO);
		pthread_attr_setschedparam(&attr, &p);
		if (pthread_create(&threads[c], &attr, watch, (void *)c) != 0) {
			/* SCHED_FIFO refused: watch at normal priority, and say so */
			fifo = 0;
			pthread_attr_setinheritsched(&attr, PTHREAD_INHERIT_SCHED);
			if (pthread_create(&threads[c], &attr, watch, (void *)c) != 0) {
				fprintf(stderr, "stall_witness: no thread for CPU %ld\n", c);
				return 1;
			}
		}
		pthread_attr_destroy(&attr);
	}
	char line[64];
	snprintf(line, sizeof line, "R %ld %d\n", cpus, fifo ? priority : -1);
	say(line);
	pthread_t reader;
	pthread_create(&reader, NULL, stdin_closed, NULL);
	pthread_detach(reader);
	for (long c = 0; c < cpus; c++) pthread_join(threads[c], NULL);
	return 0;
}

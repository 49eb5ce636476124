/*
 * The host build of the board: the portable core on this machine's pseudo-terminals.
 *
 *   armlab-board --bus PATH [--legacy] [--no-axis] [--axis-start MM] [--nv FILE]
 *                [--reply-timeout-us N] [--seed N]
 *
 * opens a new pty for the PC, PATH (the simulated servos' pty, or an adapter) as the
 * servo bus, prints the PC side's path as its first line, and runs the core until
 * SIGTERM or SIGINT (exit 0). The simulated axis starts at --axis-start mm (default
 * 100); --seed seeds its sensor's noise (default 13). A bad argument: one line on
 * stderr, exit 2; a device that cannot be opened, or a bus that hangs up: exit 1.
 */
#define _XOPEN_SOURCE 700

#include "board.h"
#include "hal.h"
#include "posix_hal.h"

#include <errno.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* the bridge's wait: a simulator on a busy host answers in ms, not us; kept below a
 * host's own timeout (armlab's 10 ms margin) so that its next packet, sent when it has
 * given up, finds the board listening */
#define HOST_REPLY_TIMEOUT_US 8000u
#define BUSY_WAIT_US 100u             /* a pass's wait while a reply or status is due */
#define AXIS_MIN_MM 10.0              /* the simulated axis' mechanical stops */
#define AXIS_MAX_MM 210.0

static volatile sig_atomic_t stopping;

static void on_signal(int signum)
{
    (void)signum;
    stopping = 1;
}

struct options {
    struct board_config board;
    struct posix_hal_config hal;
};

static int usage(const char *why, const char *what)
{
    fprintf(stderr, "armlab-board: %s%s%s\n"
            "usage: armlab-board --bus PATH [--legacy] [--no-axis] [--axis-start MM] "
            "[--nv FILE] [--reply-timeout-us N] [--seed N]\n", why, what ? ": " : "",
            what ? what : "");
    return 2;
}

/* a whole decimal number in lo..hi, else -1 */
static int number(const char *text, unsigned long long lo, unsigned long long hi,
                  unsigned long long *out)
{
    char *end;
    errno = 0;
    if (text[0] < '0' || text[0] > '9')
        return -1;
    unsigned long long v = strtoull(text, &end, 10);
    if (errno || *end || v < lo || v > hi)
        return -1;
    *out = v;
    return 0;
}

static int parse_value(const char *name, const char *value, struct options *o)
{
    unsigned long long n;
    if (strcmp(name, "--bus") == 0) {
        o->hal.bus_path = value;
    } else if (strcmp(name, "--nv") == 0) {
        o->hal.nv_path = value;
    } else if (strcmp(name, "--axis-start") == 0) {
        char *end;
        double mm = strtod(value, &end);
        if (*end || !(mm >= AXIS_MIN_MM && mm <= AXIS_MAX_MM))
            return usage("--axis-start must be a length in 10..210 mm; got", value);
        o->hal.axis_start = mm * 1e-3;
    } else if (strcmp(name, "--reply-timeout-us") == 0) {
        if (number(value, 1, 10000000, &n) != 0)
            return usage("--reply-timeout-us must be a whole number of us in "
                         "1..10000000; got", value);
        o->board.reply_timeout_us = (uint32_t)n;
    } else if (strcmp(name, "--seed") == 0) {
        if (number(value, 0, UINT64_MAX, &n) != 0)
            return usage("--seed must be a whole number >= 0; got", value);
        o->hal.seed = (uint64_t)n;
    } else {
        return usage("unknown option", name);
    }
    return 0;
}

static int parse(int argc, char **argv, struct options *o)
{
    for (int i = 1; i < argc; i++) {
        const char *arg = argv[i];
        if (strcmp(arg, "--legacy") == 0) {
            o->board.mode = BOARD_LEGACY;
        } else if (strcmp(arg, "--no-axis") == 0) {
            o->board.has_axis = 0;
        } else if (strncmp(arg, "--", 2) == 0 && strcmp(arg, "--help") != 0) {
            if (i + 1 >= argc)
                return usage("a value is missing after", arg);
            int bad = parse_value(arg, argv[++i], o);
            if (bad)
                return bad;
        } else {
            return usage("unexpected argument", arg);
        }
    }
    if (o->hal.bus_path == NULL)
        return usage("--bus PATH is required (the servo bus's device)", NULL);
    return 0;
}

static void catch_signals(void)
{
    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;        /* no SA_RESTART: a wait ends at once */
    sigemptyset(&sa.sa_mask);
    sigaction(SIGTERM, &sa, NULL);
    sigaction(SIGINT, &sa, NULL);
}

int main(int argc, char **argv)
{
    struct options o = {{BOARD_DEVICE, 1, HOST_REPLY_TIMEOUT_US},
                        {NULL, NULL, 0.100, 13}};
    int bad = parse(argc, argv, &o);
    if (bad)
        return bad;
    catch_signals();
    char path[256], error[512];
    if (posix_hal_open(&o.hal, path, sizeof path, error, sizeof error) != 0) {
        fprintf(stderr, "armlab-board: %s\n", error);
        posix_hal_close();
        return 1;
    }
    board_init(&o.board);
    printf("%s\n", path);
    fflush(stdout);
    /* board_step idles (hal_idle) when it has nothing pending; while a reply or a
     * delayed status is due, a shorter wait keeps the return delay to ~0.1 ms */
    while (!stopping && !posix_hal_bus_lost()) {
        board_step();
        if (board_busy())
            posix_hal_wait_us(BUSY_WAIT_US);
    }
    posix_hal_close();
    if (!stopping) {
        fprintf(stderr, "armlab-board: the servo bus %s hung up\n", o.hal.bus_path);
        return 1;
    }
    return 0;
}

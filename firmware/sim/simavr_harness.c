/*
 * armlab-board-simavr: the board's ATmega2560 image on simavr, in the loop.
 *
 *   armlab-board-simavr --bus PATH --image ELF [--legacy] [--no-axis] [--axis-start MM]
 *                       [--trace FILE]
 *
 * The PC side is a new pseudo-terminal (its path is the first stdout line); the servo
 * bus is PATH (the simulated servos' pty). Both links run at the baud the firmware sets,
 * byte by byte in simulated cycles, and the simulation never runs ahead of the wall
 * clock, since the servos on PATH answer in real time. The SRF05's echo comes from the
 * simulated axis (axis_plant.h), which the L293D's pins drive; the gripper's pulses are
 * measured in cycles. --legacy and --no-axis fit the board's jumpers (D22, D23 to GND). --trace FILE writes JSON lines: the gripper's width when it
 * changes, the axis at every measurement, and each READ of ID 100's reply latency in
 * cycles (from the instruction's last stop bit to the status's first start bit).
 * Runs until SIGTERM or SIGINT, then exits 0.
 */
#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include <sim_elf.h>

#include "simavr_harness.h"

#define IO_PERIOD (50u * CYCLES_PER_US)     /* the fds are served every 50 us simulated */
#define MAX_LEAD_NS 200000L                 /* simulated time may lead the wall by this */
#define MAX_DEBT_NS 50000000L               /* a stall longer than this is not caught up */

struct harness H;
static volatile sig_atomic_t stopping;

static void usage(const char *why)
{
    fprintf(stderr, "armlab-board-simavr: %s\nusage: armlab-board-simavr --bus PATH "
            "--image ELF [--legacy] [--no-axis] [--axis-start MM] [--trace FILE]\n", why);
    exit(2);
}

void trace_line(const char *fmt, ...)
{
    if (!H.trace) {
        return;
    }
    va_list ap;
    va_start(ap, fmt);
    vfprintf(H.trace, fmt, ap);
    va_end(ap);
    fputc('\n', H.trace);
    fflush(H.trace);
}

static void logger(avr_t *avr, const int level, const char *format, va_list ap)
{
    if (!avr || avr->log >= level) {
        vfprintf(stderr, format, ap);           /* stdout carries only the pty's path */
    }
}

static void make_raw(int fd)
{
    struct termios tio;
    if (tcgetattr(fd, &tio) == 0) {
        cfmakeraw(&tio);
        tcsetattr(fd, TCSANOW, &tio);
    }
}

/* A new pty for the PC side. Its slave stays open here: while no slave fd is open a
 * read on the master fails with EIO. */
static int open_pc_pty(char *path, size_t size)
{
    int master = posix_openpt(O_RDWR | O_NOCTTY);
    if (master < 0 || grantpt(master) != 0 || unlockpt(master) != 0) {
        return -1;
    }
    const char *name = ptsname(master);
    if (!name || strlen(name) >= size) {
        return -1;
    }
    strcpy(path, name);
    int slave = open(path, O_RDWR | O_NOCTTY);
    if (slave < 0) {
        return -1;
    }
    make_raw(slave);
    fcntl(master, F_SETFL, fcntl(master, F_GETFL) | O_NONBLOCK);
    return master;
}

static int open_bus(const char *path)
{
    int fd = open(path, O_RDWR | O_NOCTTY | O_NONBLOCK);
    if (fd >= 0) {
        make_raw(fd);
    }
    return fd;
}

/* -- the run ---------------------------------------------------------------------- */

static void on_signal(int sig)
{
    (void)sig;
    stopping = 1;
}

static int64_t wall_ns(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (int64_t)t.tv_sec * 1000000000LL + t.tv_nsec;
}

/* Held (the servos are thinking): wait up to 100 us for their bytes; the wall time
 * spent is not owed by the simulation afterwards. */
static int64_t hold_wait(void)
{
    int64_t start = wall_ns();
    struct pollfd fd = {.fd = H.bus.fd, .events = POLLIN};
    struct timespec wait = {.tv_sec = 0, .tv_nsec = 100000};
    ppoll(&fd, 1, &wait, NULL);
    return wall_ns() - start;
}

/* Never ahead of the wall clock: while simulated time leads, wait on the fds (a byte
 * arriving ends the wait). A long stall behind is forgiven, not run off in a burst. */
static void pace(int64_t *origin)
{
    int64_t sim = (int64_t)(H.avr->cycle * 1000u / (HZ / 1000000u));
    int64_t lead = sim - (wall_ns() - *origin);
    if (lead < -MAX_DEBT_NS) {
        *origin += -lead - MAX_DEBT_NS;
    } else if (lead > MAX_LEAD_NS) {
        struct pollfd fds[2] = {{.fd = H.pc.fd, .events = POLLIN},
                                {.fd = H.bus.fd, .events = POLLIN}};
        struct timespec wait = {.tv_sec = 0, .tv_nsec = lead};
        ppoll(fds, 2, &wait, NULL);
    }
}

static int run(void)
{
    int64_t origin = wall_ns(), start = origin;
    avr_cycle_count_t next_io = 0;
    while (!stopping) {
        if (watch_holding()) {
            link_poll(&H.bus);
            origin += hold_wait();
            continue;
        }
        int state = avr_run(H.avr);
        if (state == cpu_Done || state == cpu_Crashed) {
            fprintf(stderr, "armlab-board-simavr: the firmware stopped (%s)\n",
                    state == cpu_Done ? "done" : "crashed");
            return 1;
        }
        if (H.avr->cycle >= next_io) {
            next_io = H.avr->cycle + IO_PERIOD;
            link_poll(&H.pc);
            link_poll(&H.bus);
            pace(&origin);
        }
    }
    fprintf(stderr, "armlab-board-simavr: %.3f s simulated in %.3f s; bytes lost: PC %u, "
            "bus %u\n", (double)H.avr->cycle / HZ, (double)(wall_ns() - start) / 1e9,
            H.pc.dropped, H.bus.dropped);
    return 0;
}

static avr_t *load(const char *image)
{
    elf_firmware_t firmware;
    memset(&firmware, 0, sizeof firmware);
    if (elf_read_firmware(image, &firmware) != 0) {
        usage("cannot read the --image ELF file");
    }
    avr_t *avr = avr_make_mcu_by_name("atmega2560");
    if (!avr || avr_init(avr) != 0) {
        usage("simavr has no atmega2560 core");
    }
    firmware.frequency = HZ;
    firmware.vcc = firmware.avcc = firmware.aref = 5000;
    avr_load_firmware(avr, &firmware);
    avr->log = LOG_WARNING;
    return avr;
}

struct options {
    const char *bus, *image, *trace;
    double axis_start_mm;
};

static struct options parse(int argc, char **argv)
{
    struct options o = {.axis_start_mm = 100.0};
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        bool more = i + 1 < argc;
        if (!strcmp(a, "--bus") && more) {
            o.bus = argv[++i];
        } else if (!strcmp(a, "--image") && more) {
            o.image = argv[++i];
        } else if (!strcmp(a, "--trace") && more) {
            o.trace = argv[++i];
        } else if (!strcmp(a, "--axis-start") && more) {
            char *end;
            o.axis_start_mm = strtod(argv[++i], &end);
            if (*end || !(o.axis_start_mm >= 0.0 && o.axis_start_mm <= 300.0)) {
                usage("--axis-start must be a length in mm, 0..300");
            }
        } else if (!strcmp(a, "--legacy")) {
            H.legacy = true;
        } else if (!strcmp(a, "--no-axis")) {
            H.no_axis = true;
        } else {
            fprintf(stderr, "armlab-board-simavr: unknown or incomplete option %s\n", a);
            usage("bad command line");
        }
    }
    if (!o.bus || !o.image) {
        usage("--bus PATH and --image ELF are required");
    }
    return o;
}

static void setup_link(struct link *link, const char *name, char uart, int fd,
                       uint16_t ubrr, uint16_t ucsra)
{
    link->name = name;
    link->uart = uart;
    link->fd = fd;
    link->ubrr_reg = ubrr;
    link->ucsra_reg = ucsra;
    link->avr = H.avr;
    link_attach(link);
}

int main(int argc, char **argv)
{
    struct options o = parse(argc, argv);
    avr_global_logger_set(logger);
    int bus = open_bus(o.bus);
    if (bus < 0) {
        fprintf(stderr, "armlab-board-simavr: --bus %s: %s\n", o.bus, strerror(errno));
        return 2;
    }
    if (o.trace && !(H.trace = fopen(o.trace, "w"))) {
        fprintf(stderr, "armlab-board-simavr: --trace %s: %s\n", o.trace, strerror(errno));
        return 2;
    }
    H.avr = load(o.image);
    struct axis_plant_config axis;
    axis_plant_defaults(&axis);
    axis.start = o.axis_start_mm / 1000.0;
    axis_plant_init(&H.plant, &axis);
    char path[128];
    int pc = open_pc_pty(path, sizeof path);
    if (pc < 0) {
        fprintf(stderr, "armlab-board-simavr: cannot open a pty: %s\n", strerror(errno));
        return 2;
    }
    setup_link(&H.pc, "PC", '0', pc, REG_UBRR0L, REG_UCSR0A);
    setup_link(&H.bus, "bus", '1', bus, REG_UBRR1L, REG_UCSR1A);
    H.pc.on_rx = watch_pc_rx;
    H.pc.on_tx = watch_pc_tx;
    H.bus.on_tx = watch_bus_tx;
    H.bus.gate = pins_bus_transmitting;
    pins_attach();
    signal(SIGTERM, on_signal);
    signal(SIGINT, on_signal);
    printf("%s\n", path);
    fflush(stdout);
    return run();
}

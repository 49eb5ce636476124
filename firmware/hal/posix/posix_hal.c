/*
 * The host build's hardware layer (posix_hal.h): pseudo-terminals, the monotonic clock,
 * the simulated axis, NV storage in memory or a file.
 */
#define _XOPEN_SOURCE 700

#include "posix_hal.h"

#include "axis_plant.h"
#include "hal.h"

#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <sys/select.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

/* hal_micros starts this close below its wrap (2 s), so every run crosses it */
#define CLOCK_START (UINT32_MAX - 2000000u + 1u)
#define IDLE_US 1000u        /* hal_idle's longest wait: the core's idle timers are >= 1 ms */
#define WRITE_BUDGET_MS 100  /* a PC that takes nothing for this long loses the bytes */
#define INPUT_SIZE 512

struct input {
    int fd;
    uint8_t data[INPUT_SIZE];
    size_t head, tail;       /* bytes data[head..tail) not yet handed to the core */
};

static struct input pc = {-1, {0}, 0, 0};
static struct input bus = {-1, {0}, 0, 0};
static int pc_slave = -1;    /* held open so the master never reads EIO */
static int nv_fd = -1;
static int bus_lost;
static uint8_t nv[POSIX_NV_SIZE];
static uint64_t clock_zero;  /* monotonic us at open */
static struct axis_plant axis;
static uint64_t axis_time;   /* monotonic us the plant has been stepped to */
static uint64_t echo_end;    /* monotonic us the last echo ends */
static int32_t echo_width = -1;
static uint16_t gripper_us;
static int led_on;

static uint64_t monotonic_us(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000u + (uint64_t)ts.tv_nsec / 1000u;
}

/* 8 data bits, no parity, no echo, no line editing, signals or byte translation */
static int make_raw(int fd)
{
    struct termios t;
    if (tcgetattr(fd, &t) != 0)
        return -1;
    t.c_iflag &= ~(tcflag_t)(IGNBRK | BRKINT | PARMRK | ISTRIP | INLCR | IGNCR | ICRNL
                             | IXON | IXOFF | IXANY | INPCK);
    t.c_oflag &= ~(tcflag_t)OPOST;
    t.c_cflag &= ~(tcflag_t)(CSIZE | PARENB | CSTOPB);
    t.c_cflag |= CS8 | CREAD | CLOCAL;
    t.c_lflag &= ~(tcflag_t)(ECHO | ECHONL | ICANON | ISIG | IEXTEN);
    t.c_cc[VMIN] = 1;
    t.c_cc[VTIME] = 0;
    return tcsetattr(fd, TCSANOW, &t);
}

static int open_pc(char *path, size_t cap)
{
    int master = posix_openpt(O_RDWR | O_NOCTTY);
    if (master < 0)
        return -1;
    const char *name = NULL;
    if (grantpt(master) == 0 && unlockpt(master) == 0)
        name = ptsname(master);
    if (name != NULL && strlen(name) < cap) {
        strcpy(path, name);
        pc_slave = open(name, O_RDWR | O_NOCTTY);
    }
    if (pc_slave < 0 || make_raw(pc_slave) != 0
        || fcntl(master, F_SETFL, O_NONBLOCK) != 0) {
        close(master);
        return -1;
    }
    pc.fd = master;
    return 0;
}

static int open_bus(const char *path)
{
    bus.fd = open(path, O_RDWR | O_NOCTTY | O_NONBLOCK);
    if (bus.fd < 0)
        return -1;
    if (isatty(bus.fd) && make_raw(bus.fd) != 0)
        return -1;
    return 0;
}

/* the image from the file (a short or new file: the rest blank), written back whole so
 * that every later single-byte write lands inside it */
static int open_nv(const char *path)
{
    memset(nv, 0xFF, sizeof nv);
    if (path == NULL)
        return 0;
    nv_fd = open(path, O_RDWR | O_CREAT, 0644);
    if (nv_fd < 0)
        return -1;
    ssize_t got = pread(nv_fd, nv, sizeof nv, 0);
    if (got < 0)
        return -1;
    if ((size_t)got < sizeof nv) {
        memset(nv + got, 0xFF, sizeof nv - (size_t)got);
        if (pwrite(nv_fd, nv, sizeof nv, 0) != (ssize_t)sizeof nv)
            return -1;
    }
    return 0;
}

int posix_hal_open(const struct posix_hal_config *config, char *pc_path, size_t path_cap,
                   char *error, size_t error_cap)
{
    clock_zero = monotonic_us();
    struct axis_plant_config plant;
    axis_plant_defaults(&plant);
    plant.start = config->axis_start;
    plant.seed = config->seed;
    axis_plant_init(&axis, &plant);
    axis_time = clock_zero;
    if (open_bus(config->bus_path) != 0) {
        snprintf(error, error_cap, "cannot open the servo bus %s: %s", config->bus_path,
                 strerror(errno));
        return -1;
    }
    if (open_nv(config->nv_path) != 0) {
        snprintf(error, error_cap, "cannot use the NV file %s: %s", config->nv_path,
                 strerror(errno));
        return -1;
    }
    if (open_pc(pc_path, path_cap) != 0) {
        snprintf(error, error_cap, "cannot open a pseudo-terminal for the PC: %s",
                 strerror(errno));
        return -1;
    }
    return 0;
}

int posix_hal_bus_lost(void)
{
    return bus_lost;
}

void posix_hal_close(void)
{
    int *fds[] = {&pc.fd, &pc_slave, &bus.fd, &nv_fd};
    for (size_t i = 0; i < sizeof fds / sizeof fds[0]; i++) {
        if (*fds[i] >= 0)
            close(*fds[i]);
        *fds[i] = -1;
    }
}

/* -- clock ---------------------------------------------------------------------------- */
uint32_t hal_micros(void)
{
    return (uint32_t)(monotonic_us() - clock_zero) + CLOCK_START;
}

/* -- links ------------------------------------------------------------------------------ */
/* refill an empty input from its fd; EIO or end of file on the bus: its other side has
 * closed (a pty's master gone), and the loop ends */
static void fill(struct input *in, int is_bus)
{
    if (in->head < in->tail || in->fd < 0 || (is_bus && bus_lost))
        return;
    in->head = in->tail = 0;
    ssize_t got = read(in->fd, in->data, sizeof in->data);
    if (got > 0)
        in->tail = (size_t)got;
    else if (is_bus && (got == 0 || errno == EIO))
        bus_lost = 1;
}

static int next_byte(struct input *in, int is_bus)
{
    fill(in, is_bus);
    return in->head < in->tail ? in->data[in->head++] : -1;
}

void posix_hal_wait_us(uint32_t us)
{
    fd_set fds;
    FD_ZERO(&fds);
    /* bytes already read wait for the core, which takes them when it is ready (the
     * PC's next packet while a reply is awaited, a late reply never): only a link with
     * nothing waiting is watched, so a full one does not turn the wait into a spin */
    if (pc.head == pc.tail)
        FD_SET(pc.fd, &fds);
    if (!bus_lost && bus.head == bus.tail)
        FD_SET(bus.fd, &fds);
    int top = pc.fd > bus.fd ? pc.fd : bus.fd;
    struct timespec wait = {(time_t)(us / 1000000u), (long)(us % 1000000u) * 1000L};
    /* what arrived is read now: a hung-up bus stays readable, and only its read tells */
    if (pselect(top + 1, &fds, NULL, NULL, &wait, NULL) > 0) {
        if (FD_ISSET(pc.fd, &fds))
            fill(&pc, 0);
        if (!bus_lost && FD_ISSET(bus.fd, &fds))
            fill(&bus, 1);
    }
}

void hal_idle(void)
{
    posix_hal_wait_us(IDLE_US);
}

/* all of data to a non-blocking fd; what it does not take within the budget is lost,
 * as on a wire nobody listens to */
static void write_all(int fd, const uint8_t *data, uint16_t n)
{
    int waited = 0;
    while (n > 0 && fd >= 0) {
        ssize_t put = write(fd, data, n);
        if (put > 0) {
            data += put;
            n = (uint16_t)(n - put);
            continue;
        }
        if (put < 0 && errno != EAGAIN && errno != EINTR)
            return;
        struct pollfd p = {fd, POLLOUT, 0};
        if (waited >= WRITE_BUDGET_MS)
            return;
        poll(&p, 1, 10);
        waited += 10;
    }
}

void hal_pc_begin(uint32_t baud)
{
    (void)baud;              /* a pty carries bytes at any rate */
}

int hal_pc_read(void)
{
    return next_byte(&pc, 0);
}

void hal_pc_write(const uint8_t *data, uint16_t n)
{
    write_all(pc.fd, data, n);
}

static speed_t speed_of(uint32_t baud)
{
    static const struct { uint32_t baud; speed_t code; } codes[] = {
        {9600, B9600}, {19200, B19200}, {38400, B38400}, {57600, B57600},
        {115200, B115200}, {230400, B230400},
#ifdef B1000000
        {500000, B500000}, {1000000, B1000000}, {2000000, B2000000},
#endif
    };
    for (size_t i = 0; i < sizeof codes / sizeof codes[0]; i++)
        if (codes[i].baud == baud)
            return codes[i].code;
    return B0;
}

void hal_bus_begin(uint32_t baud)
{
    struct termios t;
    speed_t code = speed_of(baud);
    /* a real adapter takes the standard rates; a pty ignores them, so failing is fine */
    if (code != B0 && bus.fd >= 0 && tcgetattr(bus.fd, &t) == 0) {
        cfsetispeed(&t, code);
        cfsetospeed(&t, code);
        tcsetattr(bus.fd, TCSANOW, &t);
    }
}

int hal_bus_read(void)
{
    return next_byte(&bus, 1);
}

void hal_bus_write(const uint8_t *data, uint16_t n)
{
    write_all(bus.fd, data, n);
    if (bus.fd >= 0 && isatty(bus.fd))
        tcdrain(bus.fd);     /* the last stop bit gone before the line is released */
}

/* -- gripper, axis, sonar ---------------------------------------------------------------- */
void hal_gripper_pulse(uint16_t width_us)
{
    gripper_us = width_us;
}

static void step_axis(void)
{
    uint64_t now = monotonic_us();
    axis_plant_advance(&axis, (double)(now - axis_time) * 1e-6);
    axis_time = now;
}

void hal_motor(int16_t drive)
{
    step_axis();
    axis_plant_drive(&axis, drive);
}

void hal_sonar_trigger(void)
{
    step_axis();
    double width = axis_plant_echo(&axis) * 1e6;
    echo_width = (int32_t)lround(width);
    echo_end = axis_time + (uint64_t)echo_width;
}

int32_t hal_sonar_echo_us(void)
{
    if (echo_width < 0 || monotonic_us() < echo_end)
        return -1;
    return echo_width;
}

/* -- supply, LED, NV ----------------------------------------------------------------------- */
uint8_t hal_supply_decivolts(void)
{
    return 120;              /* the 12 V supply, steady */
}

void hal_led(bool on)
{
    led_on = on;
}

uint8_t hal_nv_read(uint16_t address)
{
    return address < POSIX_NV_SIZE ? nv[address] : 0xFF;
}

void hal_nv_write(uint16_t address, uint8_t value)
{
    if (address >= POSIX_NV_SIZE || nv[address] == value)
        return;
    nv[address] = value;
    if (nv_fd >= 0 && pwrite(nv_fd, &value, 1, address) != 1)
        fprintf(stderr, "armlab-board: cannot write the NV file: %s\n", strerror(errno));
}

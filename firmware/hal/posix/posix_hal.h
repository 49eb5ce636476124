/*
 * The host build's hardware layer (hal.h on a POSIX machine), and how its main sets it
 * up before board_init():
 *
 * - PC link: a new pseudo-terminal; the PC opens its slave's path. The program keeps a
 *   slave descriptor open itself, so the master never reads EIO while no PC is
 *   connected, and the next PC finds the same path.
 * - Servo bus: the device at a given path (the simulated servos' pty, or a real
 *   adapter), raw 8N1; hal_bus_begin sets its speed where the device has one.
 * - Clock: CLOCK_MONOTONIC in microseconds, started 2 s before the 2^32 wrap, so every
 *   run crosses the wrap the core must survive.
 * - Axis: the simulated axis (sim/axis_plant.h), moved by hal_motor and measured by
 *   the sonar calls, stepped by the clock.
 * - NV storage: 4096 bytes (the ATmega2560's EEPROM), in memory or in a file that
 *   keeps them between runs.
 */
#ifndef ARMLAB_POSIX_HAL_H
#define ARMLAB_POSIX_HAL_H

#include <stddef.h>
#include <stdint.h>

#define POSIX_NV_SIZE 4096u

struct posix_hal_config {
    const char *bus_path;      /* the servo bus's device */
    const char *nv_path;       /* NULL: NV storage in memory, blank at start */
    double axis_start;         /* m, the simulated axis' length at power-up */
    uint64_t seed;             /* the simulated sensor's noise */
};

/* Open both links and the NV file; the PC side's path into pc_path. On failure returns
 * -1 with a one-line reason in error. */
int posix_hal_open(const struct posix_hal_config *config, char *pc_path, size_t path_cap,
                   char *error, size_t error_cap);
/* Wait until a byte arrives on a link whose bytes read so far the core has taken, or
 * us microseconds (hal_idle waits 1 ms). */
void posix_hal_wait_us(uint32_t us);
/* 1 once the servo bus has hung up (its other side closed): the loop should end. */
int posix_hal_bus_lost(void);
void posix_hal_close(void);

#endif

/*
 * Helpers of the axis, gripper and legacy tests: the board's registers through READ and
 * WRITE packets from the PC, the clock run in 100 us passes, a power cycle that keeps
 * the NV storage.
 */
#ifndef ARMLAB_AXIS_TEST_UTIL_H
#define ARMLAB_AXIS_TEST_UTIL_H

#include <stdint.h>

#include "board.h"
#include "board_util.h"
#include "mock_hal.h"
#include "protocol.h"
#include "table.h"

#define AXIS_TEST_ID 100u
#define AXIS_TEST_PASS_US 100u

/* The value of a size-byte register, read by a READ packet; -1 if no status came. */
static inline long axis_read(uint8_t address, uint8_t size)
{
    uint8_t params[2], out[UTIL_CAP];
    uint16_t n;
    params[0] = address;
    params[1] = size;
    (void)util_pc(out);
    util_instruction(AXIS_TEST_ID, INST_READ, params, 2);
    n = util_pc(out);
    if (n != 6u + size)
        return -1;
    return size == 1 ? out[5] : (long)(out[5] | (unsigned)out[6] << 8);
}

/* A WRITE of value (size bytes) at address; the status's error byte, -1 if none came. */
static inline int axis_write(uint8_t address, uint16_t value, uint8_t size)
{
    uint8_t params[3], out[UTIL_CAP];
    params[0] = address;
    params[1] = (uint8_t)(value & 0xFFu);
    params[2] = (uint8_t)(value >> 8);
    (void)util_pc(out);
    util_instruction(AXIS_TEST_ID, INST_WRITE, params, (uint8_t)(1u + size));
    return util_pc(out) == 6u ? out[4] : -1;
}

/* The main loop for us microseconds of the mock's clock, one pass per 100 us. */
static inline void axis_run_us(uint32_t us)
{
    uint32_t t;
    for (t = 0; t < us; t += AXIS_TEST_PASS_US) {
        board_step();
        mock_advance_us(AXIS_TEST_PASS_US);
    }
}

/* Power off and on in `mode`: the NV storage and the clock are kept. */
static inline void axis_power_cycle_in(uint8_t mode, uint8_t has_axis)
{
    struct board_config config;
    config.mode = mode;
    config.has_axis = has_axis;
    config.reply_timeout_us = 0;
    board_init(&config);
}

static inline void axis_power_cycle(uint8_t has_axis)
{
    axis_power_cycle_in(BOARD_DEVICE, has_axis);
}

#endif

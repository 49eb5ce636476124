/*
 * Helpers the core's tests share: a board on the mock machine, packets to it, the bytes
 * it sends back.
 */
#ifndef ARMLAB_BOARD_UTIL_H
#define ARMLAB_BOARD_UTIL_H

#include <stdint.h>

#include "board.h"
#include "mock_hal.h"
#include "protocol.h"

/* mock_reset, then board_init in device mode (has_axis, the default reply timeout). */
void util_boot(uint8_t has_axis);
/* board_step until it is not busy (at most `passes`), the clock still. */
void util_settle(void);
/* Feed bytes from the PC and settle. */
void util_send(const uint8_t *data, uint16_t n);
/* An instruction packet (encoded here) from the PC, settled. */
void util_instruction(uint8_t id, uint8_t code, const uint8_t *params, uint8_t n);
/* Bytes the board sent to the PC / onto the bus since the last call. */
uint16_t util_pc(uint8_t *out);
uint16_t util_bus(uint8_t *out);

#define UTIL_CAP 2048u

#endif

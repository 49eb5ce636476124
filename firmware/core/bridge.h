/*
 * The bridge: instruction packets for other IDs go to the servo bus whole; the status
 * coming back is forwarded to the PC once whole, which ends the wait. Broadcasts and
 * SYNC_WRITE expect no reply; a missing reply ends the wait silently after the reply
 * timeout (counted from the end of the instruction, or of the last reply byte heard).
 * Bytes from the bus while nothing is awaited are dropped.
 */
#ifndef ARMLAB_BRIDGE_H
#define ARMLAB_BRIDGE_H

#include <stdbool.h>
#include <stdint.h>

#include "protocol.h"

#define BRIDGE_DEFAULT_TIMEOUT_US 3000u

void bridge_init(uint32_t reply_timeout_us);        /* 0: the default */

/* Raw bytes onto the servo bus (half duplex: the HAL drives and releases the line).
 * Legacy mode uses it too. */
void bridge_send(const uint8_t *packet, uint16_t n);

/* Forward an instruction packet and wait for `replies` status packets (0: none). */
void bridge_forward(const struct packet *p, uint8_t replies, uint32_t now_us);

/* One pass: bus bytes into the reply decoder, a whole reply to the PC, the timeout.
 * Returns true while a reply is still awaited. */
bool bridge_poll(uint32_t now_us);

/* A broadcast BULK_READ: forwarded, then each listed ID's status in the list's order;
 * the board answers its own entries itself (device_bulk_status). */
void bridge_forward_bulk(const struct packet *p, uint8_t own_id, uint32_t now_us);

bool bridge_waiting(void);

#endif

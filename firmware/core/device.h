/*
 * The board as a Protocol 1.0 device (ID 100 by default, model number 2816): the
 * instructions on its control table, with a servo's semantics.
 *
 * - READ answers any range inside the table (reserved addresses read 0); a count of 0 or
 *   a range past the end answers RANGE and no data.
 * - WRITE and REG_WRITE are all or nothing (table_check); ACTION commits the registered
 *   write, checked again; RESET answers first (with the old ID), then restores the
 *   factory table (ID 100 and the baud rate too).
 * - A wrong parameter count, an unknown instruction, SYNC_WRITE or BULK_READ addressed
 *   to the board's ID answer the INSTRUCTION bit.
 * - The status return level decides what is answered: 0 PING only, 1 PING and READ,
 *   2 everything. Broadcasts are never answered.
 * - The status leaves return_delay x 2 us after the instruction's last byte; a new baud
 *   rate is applied to both links after that status has been sent.
 */
#ifndef ARMLAB_DEVICE_H
#define ARMLAB_DEVICE_H

#include <stdbool.h>
#include <stdint.h>

#include "protocol.h"

#define DEVICE_STATUS_MAX (TABLE_SIZE + 6u)    /* the longest status: a READ of the table */

void device_init(uint8_t has_axis, uint32_t now_us);  /* power-up: EEPROM from storage */
uint8_t device_id(void);

/* An instruction for the board's ID (broadcast false) or for everyone (true), whose last
 * byte arrived at rx_us. A status, if one is due, leaves through device_poll. */
void device_handle(const struct packet *p, bool broadcast, uint32_t rx_us);

/* The board's portions of a broadcast SYNC_WRITE (a malformed one is ignored). */
void device_sync_write(const struct packet *p, uint32_t now_us);

/* The board's answer to its entry in a BULK_READ (the INSTRUCTION bit: the board does not
 * know the instruction), sent now; nothing at status return level 0. */
void device_bulk_status(uint32_t now_us);

/* Send a status whose return delay has passed, then a pending baud change. Returns true
 * while either is still pending. */
bool device_poll(uint32_t now_us);
bool device_pending(void);

uint32_t device_baud(void);         /* 2 000 000 / (baud register + 1) */

#endif

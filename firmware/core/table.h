/*
 * The board's control table: its memory, its write rules and its non-volatile copy.
 *
 * The registers, their ranges and factory values are generated from armlab's
 * control_tables.toml (control_table_gen.h). Two-byte registers are little-endian.
 * Addresses below TABLE_EEPROM_END are EEPROM: kept in non-volatile storage, restored
 * only by RESET; the rest is RAM, back to its defaults at power-up.
 *
 * A write is all or nothing: it is checked register by register before anything is
 * stored (table_check), and a write covering one byte of a two-byte register is checked
 * as that register's new value. While the lock register is 1, only addresses 24..35 are
 * writable, until a power cycle.
 *
 * Non-volatile layout: bytes 0..23 the EEPROM area, bytes 24..25 the signature A5 13,
 * byte 26 the checksum ~(sum of bytes 0..25) & 0xFF. A missing signature, a bad checksum
 * or a stored value outside its register's range gives the factory values. The read-only
 * model number and firmware version (0..2) always come from this firmware.
 */
#ifndef ARMLAB_TABLE_H
#define ARMLAB_TABLE_H

#include <stdbool.h>
#include <stdint.h>

#include "control_table_gen.h"

#define TABLE_LOCK_START 24u        /* [start, end) writable while locked */
#define TABLE_LOCK_END 36u
#define TABLE_NV_SIGNATURE0 0xA5u
#define TABLE_NV_SIGNATURE1 0x13u
#define TABLE_NV_BYTES 27u          /* EEPROM area, signature, checksum */

/* Error bits of a status packet (bit 7 is always 0). */
#define ERR_INPUT_VOLTAGE 0x01u
#define ERR_ANGLE_LIMIT 0x02u
#define ERR_OVERHEATING 0x04u
#define ERR_RANGE 0x08u
#define ERR_CHECKSUM 0x10u
#define ERR_OVERLOAD 0x20u
#define ERR_INSTRUCTION 0x40u

extern uint8_t table_mem[TABLE_SIZE];

uint16_t table_get16(uint8_t address);               /* the two bytes at address */
void table_put16(uint8_t address, uint16_t value);   /* store two bytes at address */

void table_factory(void);           /* the whole table to its factory values */
void table_ram_defaults(void);      /* RAM registers to their defaults (power-up) */

/* Error bits a write of n bytes at address would earn (0: it may be committed):
 * RANGE for a range past the table's end, a locked, reserved or read-only address or a
 * value outside its register's range; then the axis' own checks (axis_check). */
uint8_t table_check(uint8_t address, const uint8_t *data, uint16_t n);
/* Store a checked write and keep the non-volatile copy when it touches the EEPROM area. */
void table_commit(uint8_t address, const uint8_t *data, uint16_t n);

bool table_nv_load(void);           /* EEPROM area from storage; false: factory values */
void table_nv_save(void);           /* the EEPROM area to storage (changed bytes only) */

#endif

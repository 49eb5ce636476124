/*
 * The control table's memory and rules (table.h).
 */
#define TABLE_GEN_DEFINE_ARRAYS
#include "table.h"

#include "axis.h"
#include "hal.h"

uint8_t table_mem[TABLE_SIZE];

#define NV_SIGNATURE_AT TABLE_EEPROM_END
#define NV_CHECKSUM_AT (TABLE_EEPROM_END + 2u)
#define MODEL_BYTES 3u              /* model number, firmware version: this firmware's */

uint16_t table_get16(uint8_t address)
{
    if (address + 1u >= TABLE_SIZE) {
        return address < TABLE_SIZE ? table_mem[address] : 0;
    }
    return (uint16_t)(table_mem[address] | (uint16_t)table_mem[address + 1u] << 8);
}

void table_put16(uint8_t address, uint16_t value)
{
    if (address + 1u >= TABLE_SIZE) {
        return;
    }
    table_mem[address] = (uint8_t)(value & 0xFFu);
    table_mem[address + 1u] = (uint8_t)(value >> 8);
}

void table_factory(void)
{
    uint8_t a;
    for (a = 0; a < TABLE_SIZE; a++) {
        table_mem[a] = table_factory_image[a];
    }
}

void table_ram_defaults(void)
{
    uint8_t a;
    for (a = TABLE_EEPROM_END; a < TABLE_SIZE; a++) {
        table_mem[a] = table_factory_image[a];
    }
}

/* RANGE unless every register touched by [start, end) of `image` is writable and in range. */
static uint8_t check_ranges(const uint8_t *image, uint8_t start, uint8_t end)
{
    uint8_t a = start;
    while (a < end) {
        const struct table_register *r;
        uint16_t v;
        if (table_cover[a] == TABLE_RESERVED) {
            return ERR_RANGE;
        }
        r = &table_registers[table_cover[a]];
        if (!r->writable) {
            return ERR_RANGE;
        }
        v = r->size == 1 ? image[r->address]
                         : (uint16_t)(image[r->address] | (uint16_t)image[r->address + 1u] << 8);
        if (v < r->lo || v > r->hi) {
            return ERR_RANGE;
        }
        a = (uint8_t)(r->address + r->size);
    }
    return 0;
}

uint8_t table_check(uint8_t address, const uint8_t *data, uint16_t n)
{
    uint8_t trial[TABLE_SIZE];
    uint16_t end = (uint16_t)(address + n);
    uint8_t a;
    uint8_t err;
    if (end > TABLE_SIZE) {
        return ERR_RANGE;
    }
    if (table_mem[REG_LOCK] && (address < TABLE_LOCK_START || end > TABLE_LOCK_END)) {
        return ERR_RANGE;
    }
    for (a = 0; a < TABLE_SIZE; a++) {
        trial[a] = table_mem[a];
    }
    for (a = 0; a < n; a++) {
        trial[address + a] = data[a];
    }
    err = check_ranges(trial, address, (uint8_t)end);
    return err ? err : axis_check(trial, address, (uint8_t)end);
}

void table_commit(uint8_t address, const uint8_t *data, uint16_t n)
{
    uint16_t i;
    if ((uint16_t)(address + n) > TABLE_SIZE) {
        return;                     /* table_check refuses it; never write past the end */
    }
    for (i = 0; i < n; i++) {
        table_mem[address + i] = data[i];
    }
    if (address < TABLE_EEPROM_END) {
        table_nv_save();
    }
}

/* ~(sum of the EEPROM area and the signature) & 0xFF, over `image` or storage. */
static uint8_t nv_checksum(const uint8_t *image)
{
    uint8_t sum = 0;
    uint8_t a;
    for (a = 0; a < NV_CHECKSUM_AT; a++) {
        sum = (uint8_t)(sum + (image ? image[a] : hal_nv_read(a)));
    }
    return (uint8_t)~sum;
}

/* Every writable EEPROM register of `image` inside its range (reserved bytes may be anything). */
static bool eeprom_in_range(const uint8_t *image)
{
    uint8_t i;
    for (i = 0; i < TABLE_REGISTER_COUNT; i++) {
        const struct table_register *r = &table_registers[i];
        if (r->writable && r->address < TABLE_EEPROM_END
            && check_ranges(image, r->address, (uint8_t)(r->address + r->size)) != 0) {
            return false;
        }
    }
    return true;
}

bool table_nv_load(void)
{
    uint8_t image[TABLE_SIZE];
    uint8_t a;
    table_factory();
    if (hal_nv_read(NV_SIGNATURE_AT) != TABLE_NV_SIGNATURE0
        || hal_nv_read(NV_SIGNATURE_AT + 1u) != TABLE_NV_SIGNATURE1
        || hal_nv_read(NV_CHECKSUM_AT) != nv_checksum(0)) {
        return false;
    }
    for (a = 0; a < TABLE_SIZE; a++) {
        image[a] = (a >= MODEL_BYTES && a < TABLE_EEPROM_END) ? hal_nv_read(a) : table_mem[a];
    }
    /* a stored value no WRITE could have put there: not ours, keep the factory values */
    if (!eeprom_in_range(image)) {
        return false;
    }
    for (a = MODEL_BYTES; a < TABLE_EEPROM_END; a++) {
        table_mem[a] = image[a];
    }
    return true;
}

void table_nv_save(void)
{
    uint8_t image[NV_CHECKSUM_AT];
    uint8_t a;
    for (a = 0; a < TABLE_EEPROM_END; a++) {
        image[a] = table_mem[a];
    }
    image[NV_SIGNATURE_AT] = TABLE_NV_SIGNATURE0;
    image[NV_SIGNATURE_AT + 1u] = TABLE_NV_SIGNATURE1;
    for (a = 0; a < NV_CHECKSUM_AT; a++) {
        hal_nv_write(a, image[a]);      /* the HAL skips bytes that already hold the value */
    }
    hal_nv_write(NV_CHECKSUM_AT, nv_checksum(image));
}

/*
 * The board's Protocol 1.0 device (device.h).
 */
#include "device.h"

#include "axis.h"
#include "gripper.h"
#include "hal.h"
#include "table.h"

static struct {
    uint8_t has_axis;
    uint8_t status[DEVICE_STATUS_MAX];
    uint8_t status_len;             /* 0: no status pending */
    uint32_t status_rx_us;          /* the instruction's last byte */
    uint32_t status_delay_us;
    bool baud_pending;              /* the baud register changed: apply after the status */
    bool registered;                /* a REG_WRITE waits for ACTION */
    uint8_t reg_address;
    uint8_t reg_n;
    uint8_t reg_data[TABLE_SIZE];
} dev;

uint32_t device_baud(void)
{
    return 2000000UL / ((uint32_t)table_mem[REG_BAUD_RATE] + 1u);
}

uint8_t device_id(void)
{
    return table_mem[REG_ID];
}

/* What power-up and RESET set from the board's state, after the table's values. */
static void power_up(uint32_t now_us)
{
    dev.registered = false;
    table_mem[REG_PRESENT_VOLTAGE] = hal_supply_decivolts();
    hal_led(table_mem[REG_LED] != 0);
    axis_init(dev.has_axis, now_us);
    gripper_update();
}

void device_init(uint8_t has_axis, uint32_t now_us)
{
    dev.has_axis = has_axis;
    dev.status_len = 0;
    dev.baud_pending = false;
    (void)table_nv_load();          /* factory values when storage holds no valid table */
    table_ram_defaults();
    power_up(now_us);
}

/* WRITE (and ACTION's commit, and SYNC_WRITE's portion): check, store, react. */
static uint8_t write(uint8_t address, const uint8_t *data, uint8_t n, uint32_t now_us)
{
    uint8_t baud = table_mem[REG_BAUD_RATE];
    uint8_t err = table_check(address, data, n);
    if (err) {
        return err;
    }
    table_commit(address, data, n);
    if (table_mem[REG_BAUD_RATE] != baud) {
        dev.baud_pending = true;
    }
    hal_led(table_mem[REG_LED] != 0);
    axis_written(address, (uint8_t)(address + n), now_us);
    gripper_update();
    return 0;
}

static uint8_t reg_write(uint8_t address, const uint8_t *data, uint8_t n)
{
    uint8_t i;
    uint8_t err = table_check(address, data, n);
    if (err) {
        return err;                 /* the earlier registered write, if any, stays */
    }
    for (i = 0; i < n; i++) {       /* n <= TABLE_SIZE: table_check refused longer */
        dev.reg_data[i] = data[i];
    }
    dev.reg_address = address;
    dev.reg_n = n;
    dev.registered = true;
    return 0;
}

static uint8_t action(uint32_t now_us)
{
    if (!dev.registered) {
        return 0;
    }
    dev.registered = false;         /* checked again: the table may have changed */
    return write(dev.reg_address, dev.reg_data, dev.reg_n, now_us);
}

/* Queue a status packet (error bits, data) to leave after the return delay. */
static void queue_status(uint8_t error, const uint8_t *data, uint8_t n, uint32_t rx_us)
{
    if (n > TABLE_SIZE) {
        n = TABLE_SIZE;
    }
    dev.status_len = (uint8_t)proto_encode(dev.status, device_id(), error, data, n);
    dev.status_rx_us = rx_us;
    dev.status_delay_us = 2u * (uint32_t)table_mem[REG_RETURN_DELAY];
}

/* READ: the error bits; the data is table_mem[address..address+count) when 0. */
static uint8_t read(uint8_t address, uint8_t count, uint32_t now_us)
{
    uint16_t end = (uint16_t)(address + count);
    if (count == 0 || end > TABLE_SIZE) {
        return ERR_RANGE;
    }
    if (address <= REG_PRESENT_VOLTAGE && end > REG_PRESENT_VOLTAGE) {
        table_mem[REG_PRESENT_VOLTAGE] = hal_supply_decivolts();
    }
    axis_refresh(address, (uint8_t)end, now_us);
    return 0;
}

/* The status return level an instruction's status needs. */
static uint8_t level_needed(uint8_t code)
{
    return code == INST_PING ? 0 : code == INST_READ ? 1 : 2;
}

static void reset(const struct packet *p, bool broadcast, uint32_t rx_us)
{
    uint8_t err = p->n ? ERR_INSTRUCTION : 0;
    uint8_t baud = table_mem[REG_BAUD_RATE];
    if (!broadcast && table_mem[REG_STATUS_RETURN_LEVEL] >= 2) {
        queue_status(err, 0, 0, rx_us);     /* with the old ID, before the reset */
    }
    if (err) {
        return;
    }
    table_factory();
    table_nv_save();
    power_up(rx_us);
    if (table_mem[REG_BAUD_RATE] != baud) {
        dev.baud_pending = true;
    }
}

void device_handle(const struct packet *p, bool broadcast, uint32_t rx_us)
{
    uint8_t err;
    uint8_t count = 0;
    const uint8_t *data = 0;
    switch (p->code) {
    case INST_READ:
        err = p->n == 2 ? read(p->params[0], p->params[1], rx_us) : ERR_INSTRUCTION;
        if (!err) {
            data = &table_mem[p->params[0]];
            count = p->params[1];
        }
        break;
    case INST_WRITE:
        err = p->n >= 2 ? write(p->params[0], &p->params[1], (uint8_t)(p->n - 1u), rx_us)
                        : ERR_INSTRUCTION;
        break;
    case INST_PING:
        err = p->n ? ERR_INSTRUCTION : 0;
        break;
    case INST_REG_WRITE:
        err = p->n >= 2 ? reg_write(p->params[0], &p->params[1], (uint8_t)(p->n - 1u))
                        : ERR_INSTRUCTION;
        break;
    case INST_ACTION:
        err = p->n ? ERR_INSTRUCTION : action(rx_us);
        break;
    case INST_RESET:
        reset(p, broadcast, rx_us);
        return;
    default:
        err = ERR_INSTRUCTION;      /* unknown, or SYNC_WRITE / BULK_READ to one ID */
        break;
    }
    if (broadcast || level_needed(p->code) > table_mem[REG_STATUS_RETURN_LEVEL]) {
        return;
    }
    queue_status(err, data, count, rx_us);
}

void device_sync_write(const struct packet *p, uint32_t now_us)
{
    uint16_t k;
    uint8_t length;
    uint16_t step;
    uint8_t id = device_id();       /* a portion may change it: the packet's own ID holds */
    if (p->n < 2) {
        return;
    }
    length = p->params[1];
    step = (uint16_t)(length + 1u);
    if (length == 0 || (uint16_t)(p->n - 2u) % step != 0) {
        return;
    }
    for (k = 2; k + step <= p->n; k = (uint16_t)(k + step)) {
        if (p->params[k] == id) {
            (void)write(p->params[0], &p->params[k + 1u], length, now_us);
        }
    }
}

void device_bulk_status(uint32_t now_us)
{
    uint8_t out[6];
    (void)now_us;
    if (table_mem[REG_STATUS_RETURN_LEVEL] < 1) {
        return;
    }
    hal_pc_write(out, proto_encode(out, device_id(), ERR_INSTRUCTION, 0, 0));
}

bool device_pending(void)
{
    return dev.status_len != 0 || dev.baud_pending;
}

bool device_poll(uint32_t now_us)
{
    if (dev.status_len != 0) {
        if ((uint32_t)(now_us - dev.status_rx_us) < dev.status_delay_us) {
            return true;
        }
        hal_pc_write(dev.status, dev.status_len);
        dev.status_len = 0;
    }
    if (dev.baud_pending) {
        dev.baud_pending = false;
        hal_pc_begin(device_baud());
        hal_bus_begin(device_baud());
    }
    return false;
}

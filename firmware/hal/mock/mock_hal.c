/*
 * The mock machine (mock_hal.h): the clock moves only when a test moves it, the links
 * are byte queues, the sonar's echo is scripted, NV storage is an array.
 */
#include "mock_hal.h"

#include "hal.h"

#ifdef __AVR__
#define MOCK_QUEUE 256u             /* the AVR build only proves the core compiles */
#define MOCK_NV 64u
#else
#define MOCK_QUEUE 65536u
#define MOCK_NV 4096u
#endif

struct queue {
    uint8_t data[MOCK_QUEUE];
    uint32_t head;                  /* next byte out */
    uint32_t count;
};

static struct {
    uint32_t now;
    struct queue pc_in, pc_out, bus_in, bus_out;
    uint32_t pc_baud, bus_baud;
    int32_t echo_us;
    uint32_t triggers;
    uint32_t trigger_at;
    int16_t motor;
    uint16_t gripper;
    uint8_t supply;
    uint8_t led;
    uint8_t nv[MOCK_NV];
} m;

static void q_clear(struct queue *q) { q->head = 0; q->count = 0; }

static void q_put(struct queue *q, const uint8_t *data, uint16_t n)
{
    uint16_t i;
    for (i = 0; i < n && q->count < MOCK_QUEUE; i++) {   /* full: the rest is lost */
        q->data[(q->head + q->count) % MOCK_QUEUE] = data[i];
        q->count++;
    }
}

static int q_get(struct queue *q)
{
    int c;
    if (q->count == 0) {
        return -1;
    }
    c = q->data[q->head];
    q->head = (q->head + 1u) % MOCK_QUEUE;
    q->count--;
    return c;
}

static uint16_t q_take(struct queue *q, uint8_t *out, uint16_t cap)
{
    uint16_t n = 0;
    int c;
    while (n < cap && (c = q_get(q)) >= 0) {
        out[n++] = (uint8_t)c;
    }
    return n;
}

void mock_reset(void)
{
    uint32_t a;
    m.now = 0;
    q_clear(&m.pc_in); q_clear(&m.pc_out); q_clear(&m.bus_in); q_clear(&m.bus_out);
    m.pc_baud = m.bus_baud = 0;
    m.echo_us = 1000;
    m.triggers = 0;
    m.trigger_at = 0;
    m.motor = 0;
    m.gripper = 0;
    m.supply = 120;
    m.led = 0;
    for (a = 0; a < MOCK_NV; a++) {
        m.nv[a] = 0xFF;
    }
}

void mock_advance_us(uint32_t us) { m.now += us; }
uint32_t mock_now_us(void) { return m.now; }
void mock_pc_feed(const uint8_t *data, uint16_t n) { q_put(&m.pc_in, data, n); }
uint16_t mock_pc_take(uint8_t *out, uint16_t cap) { return q_take(&m.pc_out, out, cap); }
void mock_bus_feed(const uint8_t *data, uint16_t n) { q_put(&m.bus_in, data, n); }
uint16_t mock_bus_take(uint8_t *out, uint16_t cap) { return q_take(&m.bus_out, out, cap); }
uint32_t mock_pc_baud(void) { return m.pc_baud; }
uint32_t mock_bus_baud(void) { return m.bus_baud; }
void mock_set_echo_us(int32_t width_us) { m.echo_us = width_us; }
uint32_t mock_triggers(void) { return m.triggers; }
int16_t mock_motor(void) { return m.motor; }
uint16_t mock_gripper_us(void) { return m.gripper; }
void mock_set_supply(uint8_t decivolts) { m.supply = decivolts; }
uint8_t mock_led(void) { return m.led; }
uint8_t mock_nv_peek(uint16_t address) { return address < MOCK_NV ? m.nv[address] : 0xFF; }

void mock_nv_poke(uint16_t address, uint8_t value)
{
    if (address < MOCK_NV) {
        m.nv[address] = value;
    }
}

/* -- hal.h ------------------------------------------------------------------------- */
uint32_t hal_micros(void) { return m.now; }
void hal_idle(void) {}
void hal_pc_begin(uint32_t baud) { m.pc_baud = baud; }
int hal_pc_read(void) { return q_get(&m.pc_in); }
void hal_pc_write(const uint8_t *data, uint16_t n) { q_put(&m.pc_out, data, n); }
void hal_bus_begin(uint32_t baud) { m.bus_baud = baud; }
int hal_bus_read(void) { return q_get(&m.bus_in); }
void hal_bus_write(const uint8_t *data, uint16_t n) { q_put(&m.bus_out, data, n); }
void hal_gripper_pulse(uint16_t width_us) { m.gripper = width_us; }
void hal_motor(int16_t drive) { m.motor = drive; }

void hal_sonar_trigger(void)
{
    m.triggers++;
    m.trigger_at = m.now;
}

int32_t hal_sonar_echo_us(void)
{
    if (m.triggers == 0 || m.echo_us < 0 || (m.now - m.trigger_at) < (uint32_t)m.echo_us) {
        return -1;
    }
    return m.echo_us;
}

uint8_t hal_supply_decivolts(void) { return m.supply; }
void hal_led(bool on) { m.led = on ? 1u : 0u; }
uint8_t hal_nv_read(uint16_t address) { return mock_nv_peek(address); }
void hal_nv_write(uint16_t address, uint8_t value) { mock_nv_poke(address, value); }

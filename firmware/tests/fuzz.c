/*
 * The parser fuzz: seeded random bytes (at least the count given, default 10 M), then
 * random valid and corrupted instruction packets, from the PC and from the bus, through
 * board_step on the mock machine. Built with ASan/UBSan (make asan / make fuzz): any
 * out-of-bounds access or undefined behaviour aborts. It also checks that the board never
 * wedges: 101 ms after the last byte, nothing is pending any more.
 *
 *     build/asan/fuzz [BYTES [SEED]]
 */
#include <stdio.h>
#include <stdlib.h>

#include "board.h"
#include "mock_hal.h"
#include "protocol.h"

static uint32_t rng_state;

static uint32_t rnd(void)          /* xorshift32: seeded, the same run every time */
{
    rng_state ^= rng_state << 13;
    rng_state ^= rng_state >> 17;
    rng_state ^= rng_state << 5;
    return rng_state;
}

static uint8_t out[4096];
static unsigned long wedged;

static void boot(void)
{
    struct board_config config;
    config.mode = BOARD_DEVICE;
    config.has_axis = (uint8_t)(rnd() & 1u);
    config.reply_timeout_us = (rnd() & 3u) ? 0 : rnd() % 20000u;
    mock_reset();
    board_init(&config);
}

/* Bytes biased toward FF and small values, so headers and short lengths are common. */
static uint8_t noisy_byte(void)
{
    uint32_t r = rnd();
    switch (r & 7u) {
    case 0: case 1: return 0xFF;
    case 2: return (uint8_t)((r >> 8) & 7u);
    case 3: return 100;
    default: return (uint8_t)(r >> 8);
    }
}

static void drain(void)
{
    while (mock_pc_take(out, sizeof out) == sizeof out) {
    }
    while (mock_bus_take(out, sizeof out) == sizeof out) {
    }
}

/* No more input; the clock moves past every timeout: the board works off what the links
 * hold (one bridged packet per timeout at worst) and then nothing may stay pending. */
static void check_not_wedged(void)
{
    int k;
    for (k = 0; k < 5000; k++) {
        mock_advance_us(101000);
        board_step();
        drain();
        if (!board_busy()) {
            board_step();               /* queued bytes not yet read start a packet */
            if (!board_busy()) {
                return;
            }
        }
    }
    wedged++;
}

static void random_bytes(unsigned long total)
{
    uint8_t chunk[300];
    unsigned long fed = 0;
    while (fed < total) {
        uint16_t n = (uint16_t)(1u + rnd() % sizeof chunk);
        uint16_t i;
        for (i = 0; i < n; i++) {
            chunk[i] = noisy_byte();
        }
        if (rnd() & 1u) {
            mock_pc_feed(chunk, n);
        } else {
            mock_bus_feed(chunk, n);
        }
        fed += n;
        mock_advance_us(rnd() % 400u);
        board_step();
        board_step();
        if ((rnd() & 255u) == 0) {
            check_not_wedged();
        }
        if ((rnd() & 4095u) == 0) {
            boot();
        }
        drain();
    }
}

static const uint8_t codes[] = { INST_PING, INST_READ, INST_WRITE, INST_REG_WRITE,
                                 INST_ACTION, INST_RESET, INST_SYNC_WRITE, INST_BULK_READ,
                                 0x07, 0x00 };
static const uint8_t ids[] = { 100, 100, 100, 1, 2, PROTO_BROADCAST, 0, 253, 0xFF };

static void random_packets(unsigned long count)
{
    uint8_t params[PROTO_MAX_PARAMS];
    uint8_t wire[PROTO_MAX_PACKET];
    unsigned long k;
    for (k = 0; k < count; k++) {
        uint8_t n = (uint8_t)((rnd() & 3u) ? rnd() % 8u : rnd() % (PROTO_MAX_PARAMS + 1u));
        uint8_t i;
        uint16_t len;
        for (i = 0; i < n; i++) {
            params[i] = (rnd() & 1u) ? (uint8_t)(rnd() % 50u) : (uint8_t)rnd();
        }
        len = proto_encode(wire, ids[rnd() % sizeof ids], codes[rnd() % sizeof codes],
                           params, n);
        if ((rnd() & 7u) == 0) {
            wire[rnd() % len] ^= (uint8_t)(1u + rnd() % 255u);      /* corrupted */
        }
        if ((rnd() & 3u) == 0) {
            mock_bus_feed(wire, len);           /* a reply, or noise, from the bus */
        } else {
            mock_pc_feed(wire, len);
        }
        mock_advance_us(rnd() % 4000u);
        board_step();
        board_step();
        if ((rnd() & 63u) == 0) {
            check_not_wedged();
        }
        if ((rnd() & 1023u) == 0) {
            boot();
        }
        drain();
    }
}

int main(int argc, char **argv)
{
    unsigned long bytes = argc > 1 ? strtoul(argv[1], 0, 10) : 10000000UL;
    unsigned long packets = bytes / 20u;
    rng_state = argc > 2 ? (uint32_t)strtoul(argv[2], 0, 10) : 0x13A5u;
    if (rng_state == 0) {
        rng_state = 1;
    }
    boot();
    random_bytes(bytes);
    random_packets(packets);
    check_not_wedged();
    printf("fuzz: %lu random bytes, %lu random packets, %lu wedged\n", bytes, packets,
           wedged);
    return wedged ? 1 : 0;
}

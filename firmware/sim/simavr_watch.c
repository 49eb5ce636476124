/*
 * What the harness watches on the links, with a small Protocol 1.0 framer on each:
 *
 * - the PC's instructions: a READ addressed to the board (ID 100) starts a latency
 *   measurement, from its last stop bit to the first start bit the board sends back,
 *   traced in cycles;
 * - the board's packets to the servos: one that expects a status holds simulated time
 *   while armlab's simulated servos (Python, on a pty, in wall time) think. Real servos
 *   answer within their return delay (at most 508 us); the simulated ones take a few
 *   milliseconds of wall time on a busy machine, longer than the board's 3 ms reply
 *   timeout. So 1 ms of simulated time after the instruction, the simulation stops
 *   until the servos' first byte arrives, or until HOLD_WALL_NS have passed (then it
 *   runs on, and the board times out as it would with the servo missing).
 */
#include <time.h>

#include "simavr_harness.h"

#define BOARD_ID 100
#define BROADCAST 0xFE
#define READ_DATA 0x02
#define HOLD_AFTER (1000u * CYCLES_PER_US)  /* simulated time a servo gets before the hold */
#define HOLD_WALL_NS 4000000LL              /* the longest hold: the host's reply timeout
                                               (~10 ms) must still cover the board's own
                                               3 ms wait for a missing servo after it */

struct framer {
    uint8_t buf[260];                       /* FF FF ID LEN INSTR P.. CHK: at most 259 */
    unsigned n;
};

/* One byte in; true when it completed a packet with a good checksum (then buf[2] is
 * the ID, buf[4] the instruction). Resynchronises on FF FF as a servo does. */
static bool framer_push(struct framer *f, uint8_t value)
{
    if (f->n < 2u) {
        f->n = value == 0xFF ? f->n + 1u : 0u;
        return false;
    }
    if (f->n == 2u && value == 0xFF) {
        return false;                       /* FF FF FF: still the header */
    }
    f->buf[f->n++] = value;
    if (f->n < 5u || f->n < 4u + f->buf[3]) {
        return false;
    }
    unsigned sum = 0;
    for (unsigned i = 2; i + 1u < f->n; i++) {
        sum += f->buf[i];
    }
    f->n = 0;
    return (uint8_t)~sum == value;
}

static struct {
    struct framer pc, bus;
    bool read_pending;
    avr_cycle_count_t read_end;
    bool hold_armed;
    avr_cycle_count_t hold_from;
    uint32_t hold_mark;                     /* the bus's received-byte count then */
    int64_t hold_since;                     /* wall ns the hold began; 0: not yet */
} W;

void watch_pc_rx(uint8_t value, avr_cycle_count_t end)
{
    if (framer_push(&W.pc, value)) {
        W.read_pending = W.pc.buf[2] == BOARD_ID && W.pc.buf[4] == READ_DATA;
        W.read_end = end;
    }
}

void watch_pc_tx(const struct tx_byte *byte)
{
    if (W.read_pending && byte->start >= W.read_end) {
        W.read_pending = false;
        trace_line("{\"cycle\": %llu, \"read_latency_cycles\": %llu}",
                   (unsigned long long)byte->start,
                   (unsigned long long)(byte->start - W.read_end));
    }
}

void watch_bus_tx(const struct tx_byte *byte)
{
    if (framer_push(&W.bus, byte->value) && W.bus.buf[2] != BROADCAST) {
        W.hold_armed = true;
        W.hold_from = byte->end + HOLD_AFTER;
        W.hold_mark = H.bus.rx_head;
        W.hold_since = 0;
    }
}

static int64_t wall_now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (int64_t)t.tv_sec * 1000000000LL + t.tv_nsec;
}

bool watch_holding(void)
{
    if (!W.hold_armed || H.avr->cycle < W.hold_from) {
        return false;
    }
    if (H.bus.rx_head != W.hold_mark) {
        W.hold_armed = false;               /* the servo's first byte is in */
        return false;
    }
    int64_t now = wall_now();
    if (W.hold_since == 0) {
        W.hold_since = now;
    }
    if (now - W.hold_since > HOLD_WALL_NS) {
        W.hold_armed = false;               /* nobody: let the board time out */
        return false;
    }
    return true;
}

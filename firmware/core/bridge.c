/*
 * The bridge between the PC link and the servo bus (bridge.h).
 */
#include "bridge.h"

#include "device.h"
#include "hal.h"

#define BULK_MAX ((PROTO_MAX_PARAMS - 1u) / 3u)     /* entries of one BULK_READ */

static struct {
    uint32_t timeout_us;
    uint8_t replies;                /* statuses still awaited (0: not waiting) */
    uint32_t since_us;              /* end of the instruction, or the last reply byte */
    uint16_t heard;                 /* bytes heard for the awaited status */
    struct decoder rx;
    struct packet reply;
    uint8_t wire[PROTO_MAX_PACKET];
    uint8_t own_id;                 /* a BULK_READ's entries the board answers itself */
    uint8_t bulk_ids[BULK_MAX];
    uint8_t bulk_n;                 /* entries of the BULK_READ in progress (0: none) */
    uint8_t bulk_next;
} br;

void bridge_init(uint32_t reply_timeout_us)
{
    br.timeout_us = reply_timeout_us ? reply_timeout_us : BRIDGE_DEFAULT_TIMEOUT_US;
    br.replies = 0;
    br.bulk_n = 0;
    decoder_init(&br.rx);
}

void bridge_send(const uint8_t *packet, uint16_t n)
{
    hal_bus_write(packet, n);
}

bool bridge_waiting(void)
{
    return br.replies != 0;
}

/* Drop what the bus sent before this instruction: it answers nothing we asked. */
static void flush_bus(void)
{
    while (hal_bus_read() >= 0) {
    }
    decoder_reset(&br.rx);
}

void bridge_forward(const struct packet *p, uint8_t replies, uint32_t now_us)
{
    flush_bus();
    bridge_send(br.wire, proto_encode(br.wire, p->id, p->code, p->params, p->n));
    br.replies = replies;
    br.bulk_n = 0;
    br.heard = 0;
    br.since_us = hal_micros();     /* the write returns once the last stop bit has left */
    (void)now_us;
}

void bridge_forward_bulk(const struct packet *p, uint8_t own_id, uint32_t now_us)
{
    uint8_t k;
    uint8_t n = 0;
    bridge_forward(p, 0, now_us);
    if (p->n < 4 || (p->n - 1u) % 3u != 0) {
        return;                     /* malformed: nobody answers */
    }
    for (k = 1; k + 2u < p->n && n < BULK_MAX; k = (uint8_t)(k + 3u)) {
        br.bulk_ids[n++] = p->params[k + 1u];
    }
    br.own_id = own_id;
    br.bulk_n = n;
    br.bulk_next = 0;
    br.replies = n;
}

/* One awaited status is settled (forwarded or timed out): on to the next. */
static void settle(uint32_t now_us)
{
    br.replies--;
    br.since_us = now_us;
    br.heard = 0;
    if (br.bulk_n) {
        br.bulk_next++;
    }
    if (!br.replies) {
        br.bulk_n = 0;
        decoder_reset(&br.rx);
    }
}

/* In a BULK_READ, answer the board's own entries that are due now. */
static void own_bulk_entries(uint32_t now_us)
{
    while (br.replies && br.bulk_n && br.bulk_next < br.bulk_n
           && br.bulk_ids[br.bulk_next] == br.own_id) {
        device_bulk_status(now_us);
        settle(now_us);
    }
}

bool bridge_poll(uint32_t now_us)
{
    int c;
    own_bulk_entries(now_us);
    while ((c = hal_bus_read()) >= 0) {
        if (!br.replies) {
            continue;               /* nothing awaited: dropped */
        }
        if (br.heard <= PROTO_MAX_PACKET) {
            br.heard++;             /* a reply on its way holds the wait open; a bus */
            br.since_us = now_us;   /* that babbles for longer than one packet does not */
        }
        decoder_push(&br.rx, (uint8_t)c, now_us);
        while (br.replies && decoder_next(&br.rx, &br.reply)) {
            hal_pc_write(br.wire, proto_encode(br.wire, br.reply.id, br.reply.code,
                                               br.reply.params, br.reply.n));
            settle(now_us);
            own_bulk_entries(now_us);
        }
    }
    if (br.replies && (uint32_t)(now_us - br.since_us) >= br.timeout_us) {
        settle(now_us);             /* silent: the host times out as without a board */
        own_bulk_entries(now_us);
    }
    return br.replies != 0;
}

/*
 * Protocol 1.0 framing (protocol.h). The decoder keeps at most one candidate packet and
 * runs the same hunt as armlab's Python decoder over what it holds after every byte, so
 * any split of a stream into chunks gives the same packets.
 *
 * Once the held bytes start with a header the hunt accepts (FF FF, an ID other than FF,
 * LEN >= 2), nothing but the checksum can change its verdict until the packet is whole:
 * the decoder remembers that (end) and sums the bytes as they come, so a byte of a
 * packet in progress costs a few cycles, not a pass over what is held (on the
 * ATmega2560 a byte arrives every 160 cycles at 1 Mbps). Any drop forgets it.
 */
#include "protocol.h"

uint8_t proto_checksum(const uint8_t *body, uint16_t n)
{
    uint8_t sum = 0;
    uint16_t i;
    for (i = 0; i < n; i++) {
        sum = (uint8_t)(sum + body[i]);
    }
    return (uint8_t)~sum;
}

void decoder_init(struct decoder *d)
{
    d->len = 0;
    d->end = 0;
    d->last_us = 0;
    d->skipped = 0;
    d->bad_checksums = 0;
}

void decoder_reset(struct decoder *d)
{
    d->skipped += d->len;
    d->len = 0;
    d->end = 0;
}

/* Drop the first k held bytes (k <= len). */
static void drop(struct decoder *d, uint16_t k)
{
    uint16_t i;
    if (k == 0) {
        return;                     /* nothing to drop: no pass over the held bytes */
    }
    for (i = k; i < d->len; i++) {
        d->buf[i - k] = d->buf[i];
    }
    d->len = (uint16_t)(d->len - k);
    d->end = 0;                     /* the header moved: check it again */
}

void decoder_push(struct decoder *d, uint8_t byte, uint32_t now_us)
{
    d->last_us = now_us;
    if (d->len >= PROTO_MAX_PACKET) {
        /* cannot happen when decoder_next is drained first; never write past the end */
        decoder_reset(d);
    }
    if (d->end != 0 && d->len < d->end) {
        d->sum = (uint8_t)(d->sum + byte);
    }
    d->buf[d->len++] = byte;
}

/* The first bytes of a header: FF, FF, an ID other than FF. */
static bool header_prefix(const struct decoder *d)
{
    return d->buf[0] == 0xFF && (d->len < 2 || d->buf[1] == 0xFF)
           && (d->len < 3 || d->buf[2] != 0xFF);
}

bool decoder_append(struct decoder *d, uint8_t byte)
{
    uint16_t len = d->len;
    if (d->end != 0) {
        if ((uint16_t)(len + 1u) >= d->end) {
            return false;               /* the last byte: the checksum's verdict */
        }
        d->sum = (uint8_t)(d->sum + byte);
    } else if (len == 0) {
        if (byte != 0xFF) {
            d->skipped++;               /* what the hunt does with it */
            return true;
        }
    } else if (len > 3 || !header_prefix(d)
               || (len == 1 && byte != 0xFF) || (len == 2 && byte == 0xFF)
               || (len == 3 && byte < 2)) {
        return false;                   /* the hunt decides */
    } else if (len == 3) {
        d->end = (uint16_t)(byte + 4u);
        d->sum = (uint8_t)(d->buf[2] + byte);
    }
    d->buf[len] = byte;                 /* len < 4, or len + 1 < end <= PROTO_MAX_PACKET */
    d->len = (uint16_t)(len + 1u);
    return true;
}

bool decoder_expire(struct decoder *d, uint32_t now_us)
{
    if (d->len == 0 || (uint32_t)(now_us - d->last_us) <= PROTO_STALL_US) {
        return false;
    }
    decoder_reset(d);
    return true;
}

/* Skip to the first FF FF; a lone trailing FF is kept (it may start a header). */
static bool find_header(struct decoder *d)
{
    uint16_t i;
    for (i = 0; i + 1u < d->len; i++) {
        if (d->buf[i] == 0xFF && d->buf[i + 1u] == 0xFF) {
            d->skipped += i;
            drop(d, i);
            return true;
        }
    }
    i = (d->len > 0 && d->buf[d->len - 1u] == 0xFF) ? (uint16_t)(d->len - 1u) : d->len;
    d->skipped += i;
    drop(d, i);
    return false;
}

/* The checked header's packet length; the sum of what is held of it from the ID on. */
static void checked(struct decoder *d, uint16_t end)
{
    uint16_t i;
    uint16_t n = d->len < end ? d->len : end;
    uint8_t sum = 0;
    for (i = 2; i < n; i++) {
        sum = (uint8_t)(sum + d->buf[i]);
    }
    d->sum = sum;
    d->end = end;
}

/* The held packet is whole and its header checked: true if its checksum is right (the
 * sum of ID .. checksum is then FF). */
static bool whole_and_good(const struct decoder *d)
{
    return d->sum == 0xFFu;
}

static void take(struct decoder *d, struct packet *out, uint16_t end)
{
    uint16_t i;
    out->id = d->buf[2];
    out->code = d->buf[4];
    out->n = (uint8_t)(d->buf[3] - 2u);
    for (i = 0; i < out->n; i++) {
        out->params[i] = d->buf[5u + i];
    }
    drop(d, end);
}

bool decoder_next(struct decoder *d, struct packet *out)
{
    for (;;) {
        uint16_t end;
        if (d->end != 0) {                  /* the fast path: a packet on its way */
            end = d->end;
            if (d->len < end) {
                return false;
            }
        } else {
            if (!find_header(d) || d->len < 4) {
                return false;
            }
            if (d->buf[2] == 0xFF) {        /* FF FF FF: the header starts one byte later */
                d->skipped++;
                drop(d, 1);
                continue;
            }
            if (d->buf[3] < 2) {
                d->skipped += 2;
                drop(d, 2);
                continue;
            }
            end = (uint16_t)(d->buf[3] + 4u);
            checked(d, end);
            if (d->len < end) {
                return false;
            }
        }
        if (!whole_and_good(d)) {
            d->bad_checksums++;
            d->skipped++;
            drop(d, 1);                     /* resynchronise on the next FF FF */
            continue;
        }
        take(d, out, end);
        return true;
    }
}

uint16_t proto_encode(uint8_t *out, uint8_t id, uint8_t code, const uint8_t *params,
                      uint8_t n)
{
    uint16_t i;
    if (n > PROTO_MAX_PARAMS) {
        n = PROTO_MAX_PARAMS;               /* LEN is one byte: never more */
    }
    out[0] = 0xFF;
    out[1] = 0xFF;
    out[2] = id;
    out[3] = (uint8_t)(n + 2u);
    out[4] = code;
    for (i = 0; i < n; i++) {
        out[5u + i] = params[i];
    }
    out[5u + n] = proto_checksum(&out[2], (uint16_t)(n + 3u));
    return (uint16_t)(n + 6u);
}

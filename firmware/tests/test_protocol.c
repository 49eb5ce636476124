/*
 * Protocol 1.0 framing: the manual's byte vectors (checksums worked by hand in the
 * comments) and the decoder's resynchronisation rules, fed whole and byte by byte.
 */
#include "check.h"
#include "protocol.h"

/* Decode `n` bytes fed one at a time; the packets' IDs in ids[], their count returned. */
static uint8_t decode_ids(const uint8_t *data, uint16_t n, uint8_t *ids, struct decoder *d)
{
    struct packet p;
    uint8_t found = 0;
    uint16_t i;
    decoder_init(d);
    for (i = 0; i < n; i++) {
        decoder_push(d, data[i], 0);
        while (decoder_next(d, &p)) {
            ids[found++] = p.id;
        }
    }
    return found;
}

static void checksum_of_manual_ping(void)
{
    /* PING ID 1: ~(01 + 02 + 01) = ~04 = FB */
    static const uint8_t body[] = { 0x01, 0x02, 0x01 };
    CHECK_EQ(proto_checksum(body, 3), 0xFB);
}

static void encode_manual_packets(void)
{
    /* READ ID 1, address 0x2B, 1 byte: ~(01+04+02+2B+01 = 0x33) = CC */
    static const uint8_t read_t[] = { 0xFF, 0xFF, 0x01, 0x04, 0x02, 0x2B, 0x01, 0xCC };
    /* its status, data 0x20: ~(01+03+00+20 = 0x24) = DB */
    static const uint8_t status[] = { 0xFF, 0xFF, 0x01, 0x03, 0x00, 0x20, 0xDB };
    /* broadcast WRITE of ID 1 at address 3: ~(FE+04+03+03+01 = 0x109 -> 09) = F6 */
    static const uint8_t write_id[] = { 0xFF, 0xFF, 0xFE, 0x04, 0x03, 0x03, 0x01, 0xF6 };
    static const uint8_t p_read[] = { 0x2B, 0x01 };
    static const uint8_t p_data[] = { 0x20 };
    static const uint8_t p_id[] = { 0x03, 0x01 };
    uint8_t out[PROTO_MAX_PACKET];
    CHECK_BYTES(out, proto_encode(out, 1, INST_READ, p_read, 2), read_t);
    CHECK_BYTES(out, proto_encode(out, 1, 0, p_data, 1), status);
    CHECK_BYTES(out, proto_encode(out, PROTO_BROADCAST, INST_WRITE, p_id, 2), write_id);
}

static void decode_manual_read(void)
{
    static const uint8_t read_t[] = { 0xFF, 0xFF, 0x01, 0x04, 0x02, 0x2B, 0x01, 0xCC };
    struct decoder d;
    struct packet p;
    uint16_t i;
    decoder_init(&d);
    for (i = 0; i < sizeof read_t; i++) {
        CHECK(!decoder_next(&d, &p));
        decoder_push(&d, read_t[i], 0);
    }
    CHECK(decoder_next(&d, &p));
    CHECK_EQ(p.id, 1);
    CHECK_EQ(p.code, INST_READ);
    CHECK_EQ(p.n, 2);
    CHECK_EQ(p.params[0], 0x2B);
    CHECK_EQ(p.params[1], 0x01);
    CHECK_EQ(d.len, 0);
}

static void garbage_before_header_is_skipped(void)
{
    static const uint8_t s[] = { 0x00, 0xFF, 0x12, 0xFF, 0xFF, 0x01, 0x02, 0x01, 0xFB };
    struct decoder d;
    uint8_t ids[8];
    CHECK_EQ(decode_ids(s, sizeof s, ids, &d), 1);
    CHECK_EQ(ids[0], 1);
    CHECK_EQ(d.skipped, 3);
}

static void triple_ff_starts_one_later(void)
{
    static const uint8_t s[] = { 0xFF, 0xFF, 0xFF, 0x01, 0x02, 0x01, 0xFB };
    struct decoder d;
    uint8_t ids[8];
    CHECK_EQ(decode_ids(s, sizeof s, ids, &d), 1);
    CHECK_EQ(ids[0], 1);
    CHECK_EQ(d.skipped, 1);
}

static void length_below_two_drops_the_header(void)
{
    /* FF FF 05 01: LEN 1 drops FF FF; 05 01 are then skipped hunting the next header */
    static const uint8_t s[] = { 0xFF, 0xFF, 0x05, 0x01, 0xFF, 0xFF, 0x01, 0x02, 0x01, 0xFB };
    struct decoder d;
    uint8_t ids[8];
    CHECK_EQ(decode_ids(s, sizeof s, ids, &d), 1);
    CHECK_EQ(d.skipped, 4);
}

static void bad_checksum_resynchronises_inside(void)
{
    /* a candidate FF FF 01 06 swallows a PING of ID 2 (~(02+02+01) = FA); its checksum
     * over 01 06 FF FF 02 02 01 (sum 0x20C -> 0C, ~ = F3) is not FA: one byte dropped,
     * the hunt finds the PING inside */
    static const uint8_t s[] = { 0xFF, 0xFF, 0x01, 0x06, 0xFF, 0xFF, 0x02, 0x02, 0x01, 0xFA };
    struct decoder d;
    uint8_t ids[8];
    CHECK_EQ(decode_ids(s, sizeof s, ids, &d), 1);
    CHECK_EQ(ids[0], 2);
    CHECK_EQ(d.bad_checksums, 1);
}

static void two_packets_from_one_byte(void)
{
    /* after the bad candidate is dropped, two whole PINGs (IDs 2, 3) sit in the buffer:
     * candidate FF FF 01 0A needs 14 bytes; ~(03+02+01) = F9 */
    static const uint8_t s[] = { 0xFF, 0xFF, 0x01, 0x0A, 0xFF, 0xFF, 0x02, 0x02, 0x01, 0xFA,
                                 0xFF, 0xFF, 0x03, 0x02, 0x01, 0xF9 };
    struct decoder d;
    uint8_t ids[8];
    CHECK_EQ(decode_ids(s, sizeof s, ids, &d), 2);
    CHECK_EQ(ids[0], 2);
    CHECK_EQ(ids[1], 3);
}

static void longest_packet_fits(void)
{
    uint8_t wire[PROTO_MAX_PACKET];
    uint8_t params[PROTO_MAX_PARAMS];
    struct decoder d;
    struct packet p;
    uint16_t i, n;
    for (i = 0; i < PROTO_MAX_PARAMS; i++) {
        params[i] = (uint8_t)i;
    }
    n = proto_encode(wire, 7, INST_WRITE, params, PROTO_MAX_PARAMS);
    CHECK_EQ(n, 259);
    CHECK_EQ(wire[3], 255);
    decoder_init(&d);
    for (i = 0; i < n; i++) {
        decoder_push(&d, wire[i], 0);
    }
    CHECK(decoder_next(&d, &p));
    CHECK_EQ(p.n, PROTO_MAX_PARAMS);
    CHECK_EQ(p.params[252], 252);
}

static void stalled_partial_is_dropped(void)
{
    struct decoder d;
    decoder_init(&d);
    decoder_push(&d, 0xFF, 1000);
    decoder_push(&d, 0xFF, 2000);
    CHECK(!decoder_expire(&d, 2000 + PROTO_STALL_US));
    CHECK_EQ(d.len, 2);
    CHECK(decoder_expire(&d, 2001 + PROTO_STALL_US));
    CHECK_EQ(d.len, 0);
    decoder_push(&d, 0xFF, 0xFFFFFF00u);                /* across the clock's wrap */
    CHECK(!decoder_expire(&d, 0x00000100u));
    CHECK(decoder_expire(&d, 0xFFFFFF00u + PROTO_STALL_US + 1u));
}

/* A stream made to hit every rule: FF runs, LEN 0/1/2 and long, good and bad checksums. */
static uint8_t stream_byte(uint32_t *x)
{
    uint8_t r;
    *x = *x * 1103515245u + 12345u;
    r = (uint8_t)(*x >> 16);
    if (r < 90) return 0xFF;
    if (r < 110) return (uint8_t)(r & 7u);      /* small LENs and instructions */
    return (uint8_t)(*x >> 8);
}

/* decoder_append (the board's fast path) then push and next when it declines: the same
 * packets, the same skipped and bad-checksum counts, the same held bytes as push and
 * next after every byte. */
static void fast_path_decodes_as_the_hunt(void)
{
    struct decoder slow, fast;
    struct packet ps, pf;
    uint32_t x = 13;
    uint32_t i;
    uint32_t packets = 0;
    decoder_init(&slow);
    decoder_init(&fast);
    for (i = 0; i < 400000u; i++) {
        uint8_t b = stream_byte(&x);
        if (i % 97u == 0u) {                 /* a whole good packet now and then */
            uint8_t params[3] = { (uint8_t)i, 2, 0xFF };
            uint8_t pkt[PROTO_MAX_PACKET];
            uint16_t k, n = proto_encode(pkt, (uint8_t)(x >> 24) % 0xFEu, INST_READ, params,
                                         (uint8_t)(i % 4u));
            for (k = 0; k < n; k++) {
                decoder_push(&slow, pkt[k], 0);
                if (!decoder_append(&fast, pkt[k])) {
                    decoder_push(&fast, pkt[k], 0);
                }
                while (decoder_next(&slow, &ps)) {
                    packets++;
                    CHECK(decoder_next(&fast, &pf) && pf.id == ps.id && pf.n == ps.n);
                }
                CHECK(!decoder_next(&fast, &pf));
            }
        }
        bool got_s, got_f;
        decoder_push(&slow, b, 0);
        if (!decoder_append(&fast, b)) {
            decoder_push(&fast, b, 0);
        }
        do {
            got_s = decoder_next(&slow, &ps);
            got_f = decoder_next(&fast, &pf);   /* false after an append, as promised */
            if (!CHECK_EQ(got_s, got_f)) {
                return;
            }
            if (got_s) {
                packets++;
                if (!CHECK(ps.id == pf.id && ps.code == pf.code && ps.n == pf.n)) {
                    return;
                }
                check_bytes(pf.params, pf.n, ps.params, ps.n, "params", __FILE__, __LINE__);
            }
        } while (got_s);
        if (!CHECK(slow.len == fast.len && slow.skipped == fast.skipped
                   && slow.bad_checksums == fast.bad_checksums)) {
            return;
        }
        if (!check_bytes(fast.buf, fast.len, slow.buf, slow.len, "held", __FILE__, __LINE__)) {
            return;
        }
    }
    CHECK(packets > 1000u);
}

void suite_test_protocol(void)
{
    RUN(checksum_of_manual_ping);
    RUN(encode_manual_packets);
    RUN(decode_manual_read);
    RUN(garbage_before_header_is_skipped);
    RUN(triple_ff_starts_one_later);
    RUN(length_below_two_drops_the_header);
    RUN(bad_checksum_resynchronises_inside);
    RUN(two_packets_from_one_byte);
    RUN(longest_packet_fits);
    RUN(stalled_partial_is_dropped);
    RUN(fast_path_decodes_as_the_hunt);
}

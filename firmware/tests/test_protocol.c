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
}

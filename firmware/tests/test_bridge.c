/*
 * The bridge and the main loop: packets for other IDs go to the bus whole, the reply
 * comes back (also split across passes), the timeout, broadcasts, SYNC_WRITE and
 * BULK_READ with the board's own portions, every split of a stream into chunks, stalled
 * partial packets, oversized lengths and garbage.
 */
#include "board_util.h"
#include "check.h"
#include "table.h"

static uint8_t out[UTIL_CAP];

/* PING ID 1 (~04 = FB) and its status (~03 = FC) */
static const uint8_t PING1[] = { 0xFF, 0xFF, 0x01, 0x02, 0x01, 0xFB };
static const uint8_t PONG1[] = { 0xFF, 0xFF, 0x01, 0x02, 0x00, 0xFC };
static const uint8_t PING100[] = { 0xFF, 0xFF, 0x64, 0x02, 0x01, 0x98 };
static const uint8_t PONG100[] = { 0xFF, 0xFF, 0x64, 0x02, 0x00, 0x99 };

static void forward_and_reply(void)
{
    util_boot(1);
    util_send(PING1, sizeof PING1);
    CHECK_BYTES(out, util_bus(out), PING1);
    CHECK(board_busy());
    mock_bus_feed(PONG1, sizeof PONG1);
    util_settle();
    CHECK_BYTES(out, util_pc(out), PONG1);
    CHECK(!board_busy());
}

static void reply_split_across_passes(void)
{
    util_boot(1);
    util_send(PING1, sizeof PING1);
    mock_bus_feed(PONG1, 3);
    mock_advance_us(2000);
    board_step();
    CHECK_EQ(util_pc(out), 0);
    mock_advance_us(2000);                      /* past 3 ms after the instruction, but */
    mock_bus_feed(&PONG1[3], 3);                /* bytes of the reply are arriving */
    board_step();
    CHECK_BYTES(out, util_pc(out), PONG1);
}

static void missing_reply_times_out(void)
{
    util_boot(1);
    util_send(PING1, sizeof PING1);
    mock_pc_feed(PING100, sizeof PING100);      /* the host's next packet waits */
    mock_advance_us(2999);
    board_step();
    CHECK(board_busy());
    CHECK_EQ(util_pc(out), 0);
    mock_advance_us(1);
    util_settle();
    CHECK_BYTES(out, util_pc(out), PONG100);    /* silently gave up, then went on */
    mock_bus_feed(PONG1, sizeof PONG1);         /* too late: nothing awaits it */
    util_settle();
    CHECK_EQ(util_pc(out), 0);
}

static void timeout_from_config(void)
{
    struct board_config config = { BOARD_DEVICE, 1, 50000 };
    mock_reset();
    board_init(&config);
    util_send(PING1, sizeof PING1);
    mock_advance_us(49999);
    board_step();
    CHECK(board_busy());
    mock_advance_us(1);
    board_step();
    CHECK(!board_busy());
}

static void bus_noise_while_idle_is_dropped(void)
{
    util_boot(1);
    mock_bus_feed(PONG1, sizeof PONG1);
    util_settle();
    CHECK_EQ(util_pc(out), 0);
    util_send(PING1, sizeof PING1);
    mock_bus_feed(PONG1, sizeof PONG1);
    util_settle();
    CHECK_BYTES(out, util_pc(out), PONG1);
}

static void babbling_bus_does_not_wedge(void)
{
    uint8_t zeros[64] = { 0 };
    int k;
    util_boot(1);
    util_send(PING1, sizeof PING1);
    for (k = 0; k < 20; k++) {                  /* 1280 bytes, never a packet */
        mock_bus_feed(zeros, sizeof zeros);
        mock_advance_us(640);
        board_step();
    }
    CHECK(!board_busy());
}

static void broadcast_acted_on_and_forwarded(void)
{
    /* broadcast WRITE LED = 1: FF FF FE 04 03 19 01 E0 (~(FE+04+03+19+01 = 0x11F)) */
    static const uint8_t w[] = { 0xFF, 0xFF, 0xFE, 0x04, 0x03, 0x19, 0x01, 0xE0 };
    util_boot(1);
    util_send(w, sizeof w);
    CHECK_BYTES(out, util_bus(out), w);
    CHECK_EQ(util_pc(out), 0);
    CHECK_EQ(table_mem[REG_LED], 1);
    CHECK(!board_busy());
}

static void sync_write_portion_for_the_board(void)
{
    /* at 30, 4 bytes: ID 1 (goal 512, speed 100), ID 100 (goal 500 = F4 01, speed 0) */
    static const uint8_t p[] = { 30, 4, 1, 0x00, 0x02, 0x64, 0x00, 100, 0xF4, 0x01, 0, 0 };
    static const uint8_t bad[] = { 30, 4, 100, 0xF4, 0x01, 0 };   /* one byte short */
    uint8_t wire[PROTO_MAX_PACKET];
    uint16_t n;
    util_boot(1);
    util_instruction(PROTO_BROADCAST, INST_SYNC_WRITE, p, sizeof p);
    n = proto_encode(wire, PROTO_BROADCAST, INST_SYNC_WRITE, p, sizeof p);
    CHECK(check_bytes(out, util_bus(out), wire, n, "bus", __FILE__, __LINE__));
    CHECK_EQ(table_get16(REG_PRISMATIC_GOAL), 500);
    CHECK_EQ(util_pc(out), 0);
    CHECK(!board_busy());
    table_put16(REG_PRISMATIC_GOAL, 300);
    util_instruction(PROTO_BROADCAST, INST_SYNC_WRITE, bad, sizeof bad);
    CHECK_EQ(table_get16(REG_PRISMATIC_GOAL), 300);  /* malformed: ignored, forwarded */
    CHECK(util_bus(out) > 0);
}

static void bulk_read_in_order(void)
{
    /* entries (count, ID, address): 2@1, 2@100, 2@2; the board answers INSTRUCTION */
    static const uint8_t p[] = { 0x00, 2, 1, 36, 2, 100, 36, 2, 2, 36 };
    static const uint8_t pong2[] = { 0xFF, 0xFF, 0x02, 0x02, 0x00, 0xFB };  /* ~04 */
    static const uint8_t want[] = { 0xFF, 0xFF, 0x01, 0x02, 0x00, 0xFC,
                                    0xFF, 0xFF, 0x64, 0x02, 0x40, 0x59,
                                    0xFF, 0xFF, 0x02, 0x02, 0x00, 0xFB };
    util_boot(1);
    util_instruction(PROTO_BROADCAST, INST_BULK_READ, p, sizeof p);
    CHECK(board_busy());
    mock_bus_feed(PONG1, sizeof PONG1);
    board_step();
    mock_bus_feed(pong2, sizeof pong2);
    util_settle();
    CHECK_BYTES(out, util_pc(out), want);
}

static void oversized_length_is_bridged_whole(void)
{
    uint8_t params[PROTO_MAX_PARAMS] = { 0 };
    uint8_t wire[PROTO_MAX_PACKET];
    uint16_t n;
    util_boot(1);
    n = proto_encode(wire, 1, INST_WRITE, params, PROTO_MAX_PARAMS);
    util_send(wire, n);
    CHECK(check_bytes(out, util_bus(out), wire, n, "bus", __FILE__, __LINE__));
    mock_advance_us(3000);
    util_settle();
    util_instruction(100, INST_WRITE, params, PROTO_MAX_PARAMS);   /* 252 bytes at 0 */
    CHECK_EQ(util_pc(out), 6);
    CHECK_EQ(out[4], ERR_RANGE);
}

static void stalled_partial_packet(void)
{
    util_boot(1);
    util_send(PING100, 4);
    mock_advance_us(100001);                    /* more than 100 ms: dropped */
    util_send(&PING100[4], 2);
    CHECK_EQ(util_pc(out), 0);
    CHECK(!board_busy());
    util_send(PING100, 4);
    mock_advance_us(100000);                    /* exactly 100 ms: kept */
    util_send(&PING100[4], 2);
    CHECK_BYTES(out, util_pc(out), PONG100);
}

static void a_long_wait_does_not_age_what_arrived(void)
{
    /* a bad candidate FF FF 05 08 (12 bytes, checksum ~09 = F6, not FF) holds a PING of 1
     * and the header of a PING of 100: the PING of 1 is bridged, and FF FF stays held
     * while the board waits 150 ms for the reply; the rest of the PING of 100 was in the
     * link all along, so it completes the packet when the wait ends */
    static const uint8_t s[] = { 0xFF, 0xFF, 0x05, 0x08, 0xFF, 0xFF, 0x01, 0x02, 0x01, 0xFB,
                                 0xFF, 0xFF, 0x64, 0x02, 0x01, 0x98 };
    struct board_config config = { BOARD_DEVICE, 1, 150000 };
    mock_reset();
    board_init(&config);
    util_send(s, sizeof s);
    CHECK_BYTES(out, util_bus(out), PING1);
    mock_advance_us(150000);
    util_settle();
    CHECK_BYTES(out, util_pc(out), PONG100);
}

/* garbage, a PING of 100, a bad checksum, a READ of 100, FF FF FF, a LEN of 1, PING 100 */
static const uint8_t STREAM[] = {
    0x00, 0x13, 0xFF, 0xFF, 0x64, 0x02, 0x01, 0x98,
    0xFF, 0xFF, 0x64, 0x02, 0x01, 0x97,
    0xFF, 0xFF, 0x64, 0x04, 0x02, 0x19, 0x01, 0x7B,   /* READ LED: ~(64+04+02+19+01 = 84) */
    0xFF, 0xFF, 0xFF, 0x64, 0x02, 0x01, 0x98,
    0xFF, 0xFF, 0x01, 0x01, 0xFF, 0xFF, 0x64, 0x02, 0x01, 0x98,
};
/* three PONGs and the READ's status (LED 0: FF FF 64 03 00 00 98, ~67) */
static const uint8_t REPLIES[] = {
    0xFF, 0xFF, 0x64, 0x02, 0x00, 0x99,
    0xFF, 0xFF, 0x64, 0x03, 0x00, 0x00, 0x98,
    0xFF, 0xFF, 0x64, 0x02, 0x00, 0x99,
    0xFF, 0xFF, 0x64, 0x02, 0x00, 0x99,
};

/* Feed STREAM cut at the positions whose bits are set in `cuts`; the replies. */
static uint16_t replies_for_split(uint32_t cuts, uint8_t *got)
{
    uint16_t from = 0;
    uint16_t i;
    util_boot(1);
    for (i = 1; i <= sizeof STREAM; i++) {
        if (i == sizeof STREAM || (cuts >> (i % 32u)) & 1u) {
            mock_pc_feed(&STREAM[from], (uint16_t)(i - from));
            util_settle();
            mock_advance_us(50);
            from = i;
        }
    }
    return util_pc(got);
}

static void every_split_of_a_stream(void)
{
    uint32_t cuts;
    uint16_t a, b;
    unsigned bad = 0;
    for (cuts = 0; cuts < (1u << 16); cuts += 7u) {          /* a spread of many splits */
        bad += !check_bytes(out, replies_for_split(cuts, out), REPLIES, sizeof REPLIES,
                            "split", __FILE__, __LINE__);
        if (bad > 3) {
            return;
        }
    }
    for (a = 1; a < sizeof STREAM; a++) {                    /* every cut in two and three */
        for (b = a; b < sizeof STREAM; b++) {
            uint16_t n;
            util_boot(1);
            mock_pc_feed(STREAM, a);
            util_settle();
            mock_pc_feed(&STREAM[a], (uint16_t)(b - a));
            util_settle();
            mock_pc_feed(&STREAM[b], (uint16_t)(sizeof STREAM - b));
            util_settle();
            n = util_pc(out);
            bad += !check_bytes(out, n, REPLIES, sizeof REPLIES, "3 chunks", __FILE__, __LINE__);
            if (bad > 3) {
                return;
            }
        }
    }
}

static void garbage_then_answers(void)
{
    uint8_t junk[512];
    uint32_t x = 12345;
    uint16_t i;
    util_boot(1);
    for (i = 0; i < sizeof junk; i++) {
        x = x * 1103515245u + 12345u;
        junk[i] = (uint8_t)(x >> 24);
        if (junk[i] == 0xFF) {
            junk[i] = 0;                        /* no header: pure garbage */
        }
    }
    util_send(junk, sizeof junk);
    CHECK_EQ(util_pc(out), 0);
    CHECK_EQ(util_bus(out), 0);
    util_send(PING100, sizeof PING100);
    CHECK_BYTES(out, util_pc(out), PONG100);
}

void suite_test_bridge(void)
{
    RUN(forward_and_reply);
    RUN(reply_split_across_passes);
    RUN(missing_reply_times_out);
    RUN(timeout_from_config);
    RUN(bus_noise_while_idle_is_dropped);
    RUN(babbling_bus_does_not_wedge);
    RUN(broadcast_acted_on_and_forwarded);
    RUN(sync_write_portion_for_the_board);
    RUN(bulk_read_in_order);
    RUN(oversized_length_is_bridged_whole);
    RUN(stalled_partial_packet);
    RUN(a_long_wait_does_not_age_what_arrived);
    RUN(every_split_of_a_stream);
    RUN(garbage_then_answers);
}

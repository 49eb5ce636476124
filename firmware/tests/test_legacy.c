/*
 * Legacy mode: the founding document's byte protocol. Each command's instruction packet
 * is written out byte by byte here (checksum = ~(ID + LEN + INSTR + params) & 0xFF), the
 * servo bytes come back 8 at a time, and one exchange is on the bus at a time.
 */
#include "axis_test_util.h"
#include "check.h"

static void boot_legacy(void)
{
    mock_reset();
    axis_power_cycle_in(BOARD_LEGACY, 1);
}

/* PC bytes in, one pass of the main loop; the bytes the board put on the bus. */
static uint16_t command(const uint8_t *data, uint16_t n, uint8_t *bus)
{
    mock_pc_feed(data, n);
    board_step();
    return util_bus(bus);
}

static void links_at_the_documents_rates(void)
{
    boot_legacy();
    CHECK_EQ(mock_pc_baud(), 115200);
    CHECK_EQ(mock_bus_baud(), 1000000);
}

static void read_present_position(void)
{
    static const uint8_t p[] = { 'P' }, u[] = { 'U' };
    static const uint8_t read1[] = { 0xFF, 0xFF, 0x01, 0x04, 0x02, 0x24, 0x02, 0xD2 };
    static const uint8_t read6[] = { 0xFF, 0xFF, 0x06, 0x04, 0x02, 0x24, 0x02, 0xCD };
    uint8_t bus[UTIL_CAP];
    uint16_t n;
    boot_legacy();
    n = command(p, 1, bus);
    CHECK_BYTES(bus, n, read1);
    mock_advance_us(3000u);                     /* no servo answered: the bus is free */
    n = command(u, 1, bus);
    CHECK_BYTES(bus, n, read6);
}

static void write_goal_and_speed(void)
{
    static const uint8_t cmd[] = { 0x03, 0x00, 0x02, 0x64, 0x00 };
    static const uint8_t want[] = { 0xFF, 0xFF, 0x03, 0x07, 0x03, 0x1E,
                                    0x00, 0x02, 0x64, 0x00, 0x6E };
    uint8_t bus[UTIL_CAP];
    uint16_t n;
    boot_legacy();
    n = command(cmd, sizeof cmd, bus);
    CHECK_BYTES(bus, n, want);
}

static void sync_write_of_six_servos(void)
{
    uint8_t cmd[25], want[38], bus[UTIL_CAP];
    uint16_t n, k, j, sum = 0;
    boot_legacy();
    cmd[0] = 0x08;
    for (k = 0; k < 24; k++)
        cmd[1 + k] = (uint8_t)(0x10 + k);
    want[0] = want[1] = 0xFF;
    want[2] = 0xFE;                             /* broadcast */
    want[3] = 34;                               /* 2 + 2 + 6 x (ID + 4) */
    want[4] = 0x83;
    want[5] = 0x1E;
    want[6] = 4;
    for (k = 0; k < 6; k++) {
        want[7 + 5 * k] = (uint8_t)(k + 1);
        for (j = 0; j < 4; j++)
            want[8 + 5 * k + j] = (uint8_t)(0x10 + 4 * k + j);
    }
    for (k = 2; k < 37; k++)
        sum = (uint16_t)(sum + want[k]);
    want[37] = (uint8_t)~sum;
    n = command(cmd, sizeof cmd, bus);
    CHECK_BYTES(bus, n, want);
    n = command(cmd, 1, bus);                   /* no reply awaited: the next goes out */
    CHECK_EQ(n, 0);
    n = command(cmd + 1, 24, bus);
    CHECK_EQ(n, 38);
}

/* Bytes that start no command are skipped; a command may arrive in pieces. */
static void skipped_bytes_and_split_commands(void)
{
    static const uint8_t head[] = { 0x00, 0xFF, 'A', 0x09, 0x02, 0x10 };
    static const uint8_t tail[] = { 0x00, 0x20, 0x00 };
    static const uint8_t want[] = { 0xFF, 0xFF, 0x02, 0x07, 0x03, 0x1E,
                                    0x10, 0x00, 0x20, 0x00, 0xA5 };
    uint8_t bus[UTIL_CAP];
    uint16_t n;
    boot_legacy();
    n = command(head, sizeof head, bus);
    CHECK_EQ(n, 0);
    n = command(tail, sizeof tail, bus);
    CHECK_BYTES(bus, n, want);
}

/* A level-2 servo's 6-byte write status waits in the buffer: the next read's reply goes
 * out as 6 old bytes and 2 new ones (why the legacy board needs level 1). */
static void servo_bytes_forwarded_8_at_a_time(void)
{
    static const uint8_t write_status[] = { 0xFF, 0xFF, 0x01, 0x02, 0x00, 0xFC };
    static const uint8_t read_status[] = { 0xFF, 0xFF, 0x01, 0x04, 0x00, 0x00, 0x02, 0xF8 };
    static const uint8_t chunk[] = { 0xFF, 0xFF, 0x01, 0x02, 0x00, 0xFC, 0xFF, 0xFF };
    uint8_t pc[UTIL_CAP];
    uint16_t n;
    boot_legacy();
    mock_bus_feed(write_status, sizeof write_status);
    board_step();
    CHECK_EQ(util_pc(pc), 0);
    mock_bus_feed(read_status, sizeof read_status);
    board_step();
    n = util_pc(pc);
    CHECK_BYTES(pc, n, chunk);
    mock_bus_feed(read_status, 2);              /* 6 + 2 more: the next chunk */
    board_step();
    CHECK_EQ(util_pc(pc), 8);
}

/* After a read the next command waits for the servo's status (or 3 ms of quiet). */
static void one_exchange_at_a_time(void)
{
    static const uint8_t two[] = { 'P', 'Q' };
    static const uint8_t status[] = { 0xFF, 0xFF, 0x01, 0x04, 0x00, 0x00, 0x02, 0xF8 };
    uint8_t bus[UTIL_CAP], pc[UTIL_CAP];
    uint16_t n;
    boot_legacy();
    n = command(two, sizeof two, bus);
    CHECK_EQ(n, 8);                             /* servo 1's read only */
    CHECK_EQ(bus[2], 1);
    mock_advance_us(500u);
    mock_bus_feed(status, sizeof status);
    n = command(two, 0, bus);
    CHECK_EQ(util_pc(pc), 8);
    CHECK_EQ(n, 8);                             /* then servo 2's */
    CHECK_EQ(bus[2], 2);
    n = command(two, 1, bus);                   /* no reply from servo 2 */
    CHECK_EQ(n, 0);
    mock_advance_us(2900u);
    CHECK_EQ(command(two, 0, bus), 0);
    mock_advance_us(100u);
    CHECK_EQ(command(two, 0, bus), 8);
}

static void gripper_degrees(void)
{
    static const uint8_t full[] = { 0x07, 180 }, closed[] = { 0x07, 0 }, past[] = { 0x07, 200 };
    uint8_t bus[UTIL_CAP];
    boot_legacy();
    CHECK_EQ(mock_gripper_us(), 1500);          /* 90 degrees from power-up */
    CHECK_EQ(command(full, 2, bus), 0);         /* nothing on the bus */
    CHECK_EQ(mock_gripper_us(), 2400);
    command(closed, 2, bus);
    CHECK_EQ(mock_gripper_us(), 600);
    command(past, 2, bus);                      /* the byte is not checked: 600 + 2000 */
    CHECK_EQ(mock_gripper_us(), 2600);
}

/* No command reaches the axis: it holds the length it had at power-up. */
static void axis_holds_its_power_up_length(void)
{
    boot_legacy();
    axis_run_us(100000u);
    CHECK_EQ(mock_motor(), 0);
    mock_set_echo_us(990);                      /* pushed 1.7 mm shorter: driven back */
    axis_run_us(40000u);
    CHECK(mock_motor() > 0);
}

static uint32_t lcg(uint32_t *seed)
{
    *seed = *seed * 1664525u + 1013904223u;
    return *seed;
}

/* Random bytes from the PC and the servos, in random chunks (run under ASan by `make
 * asan`): every servo byte reaches the PC, 8 at a time, and nothing wedges: once the
 * PC's bytes are used up and any command left open is filled (24 bytes that start none),
 * a read goes out. */
static void random_bytes_never_wedge_it(void)
{
    static const uint8_t zeros[24] = { 0 };
    uint8_t chunk[64], out[UTIL_CAP];
    uint32_t seed = 0x1313u, bus_bytes = 0, pc_bytes = 0, k;
    uint16_t n, j;
    boot_legacy();
    for (k = 0; k < 20000u; k++) {
        uint32_t r = lcg(&seed);
        n = (uint16_t)((r >> 8) % ((r & 0x10000u) ? sizeof chunk : 16u));
        for (j = 0; j < n; j++)
            chunk[j] = (uint8_t)(lcg(&seed) >> 24);
        if (r & 0x10000u) {
            mock_bus_feed(chunk, n);
            bus_bytes += n;
        } else {
            mock_pc_feed(chunk, n);
        }
        board_step();
        mock_advance_us(4000u);                 /* past the 3 ms wait: one exchange a pass */
        pc_bytes += util_pc(out);
        (void)util_bus(out);
    }
    k = 0;
    do {                                        /* the PC's backlog, until a quiet pass */
        board_step();
        mock_advance_us(4000u);
    } while (util_bus(out) != 0 && ++k < 100000u);
    CHECK(k < 100000u);
    CHECK_EQ(pc_bytes + util_pc(out), bus_bytes / 8u * 8u);
    mock_pc_feed(zeros, sizeof zeros);
    board_step();
    mock_advance_us(4000u);
    (void)util_bus(out);
    CHECK_EQ(command((const uint8_t *)"P", 1, out), 8);
}

void suite_test_legacy(void)
{
    RUN(links_at_the_documents_rates);
    RUN(read_present_position);
    RUN(write_goal_and_speed);
    RUN(sync_write_of_six_servos);
    RUN(skipped_bytes_and_split_commands);
    RUN(servo_bytes_forwarded_8_at_a_time);
    RUN(one_exchange_at_a_time);
    RUN(gripper_degrees);
    RUN(axis_holds_its_power_up_length);
    RUN(random_bytes_never_wedge_it);
}

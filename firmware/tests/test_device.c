/*
 * The ID-100 device through board_step on the mock machine: replies as byte vectors
 * worked by hand (checksum ~(ID + LEN + ERR + params) in the comments), every error path,
 * lock, REG_WRITE/ACTION, RESET, status return levels, return delay, baud, NV storage.
 */
#include "board_util.h"
#include "check.h"
#include "table.h"

#define ID 0x64

static uint8_t out[UTIL_CAP];

/* WRITE one byte at address to the board. */
static void write1(uint8_t address, uint8_t value)
{
    uint8_t p[2];
    p[0] = address;
    p[1] = value;
    util_instruction(ID, INST_WRITE, p, 2);
}

static void read_table(uint8_t address, uint8_t count)
{
    uint8_t p[2];
    p[0] = address;
    p[1] = count;
    util_instruction(ID, INST_READ, p, 2);
}

static const uint8_t OK[] = { 0xFF, 0xFF, 0x64, 0x02, 0x00, 0x99 };      /* ~0x66 */
static const uint8_t RANGE[] = { 0xFF, 0xFF, 0x64, 0x02, 0x08, 0x91 };   /* ~0x6E */
static const uint8_t INSTR[] = { 0xFF, 0xFF, 0x64, 0x02, 0x40, 0x59 };   /* ~0xA6 */

static void ping_is_answered(void)
{
    /* FF FF 64 02 01 98: ~(64+02+01 = 67) = 98 */
    static const uint8_t ping[] = { 0xFF, 0xFF, 0x64, 0x02, 0x01, 0x98 };
    util_boot(1);
    util_send(ping, sizeof ping);
    CHECK_BYTES(out, util_pc(out), OK);
    CHECK_EQ(util_bus(out), 0);                 /* its own packets stay off the bus */
}

static void read_model_number(void)
{
    /* FF FF 64 04 02 00 02 93 (~6C); reply 2816 = 0x0B00: FF FF 64 04 00 00 0B 8C (~73) */
    static const uint8_t read_t[] = { 0xFF, 0xFF, 0x64, 0x04, 0x02, 0x00, 0x02, 0x93 };
    static const uint8_t reply[] = { 0xFF, 0xFF, 0x64, 0x04, 0x00, 0x00, 0x0B, 0x8C };
    util_boot(1);
    util_send(read_t, sizeof read_t);
    CHECK_BYTES(out, util_pc(out), reply);
}

static void read_eeprom_defaults(void)
{
    /* ID 100, baud 1, delay 0, limits 200 (C8 00) and 2000 (D0 07), pulses 600 (58 02)
     * and 2400 (60 09), 11 bytes from address 3:
     * 64+0D+00 +64+01+00+C8+00+D0+07+58+02+60+09 = 0x338 -> ~38 = C7 */
    static const uint8_t reply[] = { 0xFF, 0xFF, 0x64, 0x0D, 0x00, 0x64, 0x01, 0x00, 0xC8,
                                     0x00, 0xD0, 0x07, 0x58, 0x02, 0x60, 0x09, 0xC7 };
    util_boot(1);
    read_table(3, 11);
    CHECK_BYTES(out, util_pc(out), reply);
}

static void read_errors(void)
{
    uint8_t one = 0;
    util_boot(1);
    read_table(0, 0);                           /* a count of 0 */
    CHECK_BYTES(out, util_pc(out), RANGE);
    read_table(47, 2);                          /* past the end (48) */
    CHECK_BYTES(out, util_pc(out), RANGE);
    read_table(200, 1);
    CHECK_BYTES(out, util_pc(out), RANGE);
    util_instruction(ID, INST_READ, &one, 1);   /* one parameter */
    CHECK_BYTES(out, util_pc(out), INSTR);
}

static void write_led(void)
{
    /* FF FF 64 04 03 19 01 7A: ~(64+04+03+19+01 = 85) = 7A */
    static const uint8_t w[] = { 0xFF, 0xFF, 0x64, 0x04, 0x03, 0x19, 0x01, 0x7A };
    util_boot(1);
    util_send(w, sizeof w);
    CHECK_BYTES(out, util_pc(out), OK);
    CHECK_EQ(table_mem[REG_LED], 1);
    CHECK_EQ(mock_led(), 1);
}

static void write_refusals(void)
{
    static const uint8_t span[] = { 24, 1, 2 };          /* torque ok, LED 2 out of range */
    static const uint8_t past[] = { 47, 1, 1 };          /* past the end */
    util_boot(1);
    write1(14, 0);                              /* reserved */
    CHECK_BYTES(out, util_pc(out), RANGE);
    write1(0, 1);                               /* read-only model number */
    CHECK_BYTES(out, util_pc(out), RANGE);
    write1(42, 1);                              /* read-only voltage */
    CHECK_BYTES(out, util_pc(out), RANGE);
    write1(16, 3);                              /* status return level above 2 */
    CHECK_BYTES(out, util_pc(out), RANGE);
    write1(47, 0);                              /* lock takes only 1 */
    CHECK_BYTES(out, util_pc(out), RANGE);
    util_instruction(ID, INST_WRITE, span, sizeof span);
    CHECK_BYTES(out, util_pc(out), RANGE);
    CHECK_EQ(table_mem[REG_TORQUE_ENABLE], 0);  /* all or nothing */
    util_instruction(ID, INST_WRITE, past, sizeof past);
    CHECK_BYTES(out, util_pc(out), RANGE);
    util_instruction(ID, INST_WRITE, span, 1);  /* an address and no data */
    CHECK_BYTES(out, util_pc(out), INSTR);
}

static void half_register_write(void)
{
    util_boot(1);
    write1(7, 0x10);                            /* lower limit 0x10C8 = 4296 > 2000 */
    CHECK_BYTES(out, util_pc(out), RANGE);
    write1(6, 0xF4);                            /* lower limit 0x00F4 = 244 */
    CHECK_BYTES(out, util_pc(out), OK);
    CHECK_EQ(table_get16(REG_PRISMATIC_LOWER_LIMIT), 244);
}

static void lock_keeps_24_to_35(void)
{
    static const uint8_t goal[] = { 34, 45 };
    util_boot(1);
    write1(47, 1);
    CHECK_BYTES(out, util_pc(out), OK);
    write1(25, 1);
    CHECK_BYTES(out, util_pc(out), OK);
    util_instruction(ID, INST_WRITE, goal, 2);
    CHECK_BYTES(out, util_pc(out), OK);
    write1(5, 10);                              /* EEPROM while locked */
    CHECK_BYTES(out, util_pc(out), RANGE);
    write1(47, 1);                              /* the lock itself */
    CHECK_BYTES(out, util_pc(out), RANGE);
    CHECK_EQ(table_mem[REG_RETURN_DELAY], 0);
}

static void reg_write_and_action(void)
{
    static const uint8_t led[] = { 25, 1 };
    static const uint8_t bad[] = { 25, 7 };
    util_boot(1);
    util_instruction(ID, INST_ACTION, 0, 0);    /* nothing registered: fine */
    CHECK_BYTES(out, util_pc(out), OK);
    util_instruction(ID, INST_REG_WRITE, led, 2);
    CHECK_BYTES(out, util_pc(out), OK);
    CHECK_EQ(table_mem[REG_LED], 0);
    util_instruction(ID, INST_REG_WRITE, bad, 2);   /* refused; the first one stays */
    CHECK_BYTES(out, util_pc(out), RANGE);
    util_instruction(PROTO_BROADCAST, INST_ACTION, 0, 0);
    CHECK_EQ(util_pc(out), 0);                  /* broadcasts are never answered */
    CHECK_EQ(table_mem[REG_LED], 1);
    util_instruction(ID, INST_ACTION, led, 1);  /* ACTION takes no parameters */
    CHECK_BYTES(out, util_pc(out), INSTR);
}

static void action_checks_again(void)
{
    static const uint8_t delay[] = { 5, 9 };
    util_boot(1);
    util_instruction(ID, INST_REG_WRITE, delay, 2);
    CHECK_BYTES(out, util_pc(out), OK);
    write1(47, 1);                              /* locked since: EEPROM refused */
    (void)util_pc(out);
    util_instruction(ID, INST_ACTION, 0, 0);
    CHECK_BYTES(out, util_pc(out), RANGE);
    CHECK_EQ(table_mem[REG_RETURN_DELAY], 0);
}

static void instruction_errors(void)
{
    uint8_t p = 0;
    util_boot(1);
    util_instruction(ID, INST_PING, &p, 1);
    CHECK_BYTES(out, util_pc(out), INSTR);
    util_instruction(ID, 0x07, 0, 0);           /* unknown */
    CHECK_BYTES(out, util_pc(out), INSTR);
    util_instruction(ID, INST_SYNC_WRITE, 0, 0);
    CHECK_BYTES(out, util_pc(out), INSTR);
    util_instruction(ID, INST_BULK_READ, 0, 0);
    CHECK_BYTES(out, util_pc(out), INSTR);
    util_instruction(ID, INST_RESET, &p, 1);    /* refused: nothing reset */
    CHECK_BYTES(out, util_pc(out), INSTR);
}

static void reset_answers_with_the_old_id(void)
{
    /* FF FF 05 02 00 F8: ~(05+02 = 07) = F8 */
    static const uint8_t ok5[] = { 0xFF, 0xFF, 0x05, 0x02, 0x00, 0xF8 };
    util_boot(1);
    write1(REG_RETURN_DELAY, 0);
    write1(REG_LED, 1);
    write1(REG_ID, 5);
    (void)util_pc(out);
    util_instruction(5, INST_RESET, 0, 0);
    CHECK_BYTES(out, util_pc(out), ok5);
    CHECK_EQ(table_mem[REG_ID], 100);
    CHECK_EQ(table_mem[REG_LED], 0);
    CHECK_EQ(mock_nv_peek(3), 100);             /* storage holds the factory table too */
}

static void status_return_levels(void)
{
    static const uint8_t ping_ok[] = { 0xFF, 0xFF, 0x64, 0x02, 0x00, 0x99 };
    util_boot(1);
    write1(REG_STATUS_RETURN_LEVEL, 1);         /* no status: level 1 answers READ only */
    CHECK_EQ(util_pc(out), 0);
    write1(REG_LED, 1);
    CHECK_EQ(util_pc(out), 0);
    read_table(REG_LED, 1);
    CHECK_EQ(util_pc(out), 7);
    util_instruction(ID, INST_RESET, 0, 0);     /* level 1: RESET is not answered */
    CHECK_EQ(util_pc(out), 0);
    write1(REG_STATUS_RETURN_LEVEL, 0);
    CHECK_EQ(util_pc(out), 0);
    read_table(REG_LED, 1);
    CHECK_EQ(util_pc(out), 0);
    util_instruction(ID, INST_PING, 0, 0);
    CHECK_BYTES(out, util_pc(out), ping_ok);
}

static void return_delay_on_the_clock(void)
{
    util_boot(1);
    write1(REG_RETURN_DELAY, 10);               /* 20 us */
    CHECK_EQ(util_pc(out), 0);
    CHECK(board_busy());
    mock_advance_us(19);
    board_step();
    CHECK_EQ(util_pc(out), 0);
    mock_advance_us(1);
    board_step();
    CHECK_BYTES(out, util_pc(out), OK);
    CHECK(!board_busy());
}

static void baud_changes_after_the_status(void)
{
    util_boot(1);
    CHECK_EQ(mock_pc_baud(), 1000000);
    write1(REG_RETURN_DELAY, 5);
    mock_advance_us(10);
    util_settle();
    (void)util_pc(out);
    write1(REG_BAUD_RATE, 3);                   /* 2 000 000 / 4 = 500 000 */
    CHECK_EQ(util_pc(out), 0);
    CHECK_EQ(mock_pc_baud(), 1000000);          /* the status still to leave at the old */
    mock_advance_us(10);
    board_step();
    CHECK_BYTES(out, util_pc(out), OK);
    CHECK_EQ(mock_pc_baud(), 500000);
    CHECK_EQ(mock_bus_baud(), 500000);
}

static void nv_survives_power_up(void)
{
    struct board_config config = { BOARD_DEVICE, 1, 0 };
    util_boot(1);
    write1(REG_ID, 7);
    write1(REG_LED, 1);
    CHECK_EQ(mock_nv_peek(3), 7);
    CHECK_EQ(mock_nv_peek(24), 0xA5);
    CHECK_EQ(mock_nv_peek(25), 0x13);
    board_init(&config);                        /* power cycle: NV kept, RAM defaults */
    CHECK_EQ(table_mem[REG_ID], 7);
    CHECK_EQ(table_mem[REG_LED], 0);
}

/* Program storage as a host would: EEPROM bytes, signature, checksum. */
static void program_nv(const uint8_t *eeprom, uint8_t checksum_delta)
{
    uint8_t sum = 0xA5 + 0x13;
    uint8_t a;
    for (a = 0; a < 24; a++) {
        mock_nv_poke(a, eeprom[a]);
        sum = (uint8_t)(sum + eeprom[a]);
    }
    mock_nv_poke(24, 0xA5);
    mock_nv_poke(25, 0x13);
    mock_nv_poke(26, (uint8_t)(~sum + checksum_delta));
}

static void nv_programmed_before_power_up(void)
{
    struct board_config config = { BOARD_DEVICE, 1, 0 };
    uint8_t eeprom[24] = { 0x00, 0x0B, 0x01, 42, 3, 0, 0xC8, 0, 0xD0, 7, 0x58, 2, 0x60, 9,
                           0xFF, 0xFF, 1 };
    mock_reset();
    program_nv(eeprom, 0);
    board_init(&config);
    CHECK_EQ(table_mem[REG_ID], 42);
    CHECK_EQ(table_mem[REG_STATUS_RETURN_LEVEL], 1);
    CHECK_EQ(mock_pc_baud(), 500000);
    mock_reset();
    program_nv(eeprom, 1);                      /* a bad checksum: factory values */
    board_init(&config);
    CHECK_EQ(table_mem[REG_ID], 100);
    mock_reset();
    eeprom[16] = 9;                             /* a level no WRITE could store */
    program_nv(eeprom, 0);
    board_init(&config);
    CHECK_EQ(table_mem[REG_ID], 100);
}

static void voltage_from_the_supply(void)
{
    util_boot(1);
    mock_set_supply(117);
    read_table(REG_PRESENT_VOLTAGE, 1);
    CHECK_EQ(util_pc(out), 7);
    CHECK_EQ(out[5], 117);
}

void suite_test_device(void)
{
    RUN(ping_is_answered);
    RUN(read_model_number);
    RUN(read_eeprom_defaults);
    RUN(read_errors);
    RUN(write_led);
    RUN(write_refusals);
    RUN(half_register_write);
    RUN(lock_keeps_24_to_35);
    RUN(reg_write_and_action);
    RUN(action_checks_again);
    RUN(instruction_errors);
    RUN(reset_answers_with_the_old_id);
    RUN(status_return_levels);
    RUN(return_delay_on_the_clock);
    RUN(baud_changes_after_the_status);
    RUN(nv_survives_power_up);
    RUN(nv_programmed_before_power_up);
    RUN(voltage_from_the_supply);
}

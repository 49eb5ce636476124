/* Helpers the core's tests share (board_util.h). */
#include "board_util.h"

void util_boot(uint8_t has_axis)
{
    struct board_config config;
    config.mode = BOARD_DEVICE;
    config.has_axis = has_axis;
    config.reply_timeout_us = 0;
    mock_reset();
    board_init(&config);
}

void util_settle(void)
{
    int k;
    board_step();
    for (k = 0; k < 1000 && board_busy(); k++) {
        board_step();
    }
}

void util_send(const uint8_t *data, uint16_t n)
{
    mock_pc_feed(data, n);
    util_settle();
}

void util_instruction(uint8_t id, uint8_t code, const uint8_t *params, uint8_t n)
{
    uint8_t buf[PROTO_MAX_PACKET];
    util_send(buf, proto_encode(buf, id, code, params, n));
}

uint16_t util_pc(uint8_t *out) { return mock_pc_take(out, UTIL_CAP); }
uint16_t util_bus(uint8_t *out) { return mock_bus_take(out, UTIL_CAP); }

/*
 * The ATmega2560 board's program: the hardware up, the mode from the D22 jumper (to GND:
 * the founding document's byte protocol), the prismatic axis fitted, then the core's
 * main loop forever.
 */
#include "avr_hal.h"
#include "board.h"

int main(void)
{
    hal_avr_init();
    struct board_config config = {
        .mode = hal_avr_legacy_jumper() ? BOARD_LEGACY : BOARD_DEVICE,
        .has_axis = 1,
        .reply_timeout_us = 0,      /* the core's default: 3 ms beyond the wire time */
    };
    board_init(&config);
    for (;;) {
        board_step();
    }
}

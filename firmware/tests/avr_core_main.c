/* The core on the mock machine as an AVR program (make avr-core): it proves the core
 * compiles and links for the ATmega2560; the board's real image uses hal/avr instead. */
#include "board.h"
#include "mock_hal.h"

int main(void)
{
    struct board_config config = { BOARD_DEVICE, 1, 0 };
    mock_reset();
    board_init(&config);
    for (;;) {
        board_step();
        mock_advance_us(100);
    }
}

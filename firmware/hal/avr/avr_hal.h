/*
 * What the ATmega2560 build adds to hal.h: bringing the machine up, the two jumpers
 * (legacy mode, no axis), and the receive rings' dropped-byte counters (a ring never overruns into
 * memory: a byte arriving at a full ring is dropped and counted).
 */
#ifndef ARMLAB_AVR_HAL_H
#define ARMLAB_AVR_HAL_H

#include <stdbool.h>
#include <stdint.h>

void hal_avr_init(void);            /* pins, the clock and capture timer, the ADC; then
                                       interrupts on. The links open in hal_*_begin. */
bool hal_avr_legacy_jumper(void);   /* D22 held to GND at power-up */
bool hal_avr_axis_fitted(void);     /* D23 open (not held to GND) */
uint16_t hal_avr_pc_dropped(void);  /* PC bytes lost to a full receive ring */
uint16_t hal_avr_bus_dropped(void); /* bus bytes lost to a full receive ring */

/* internal: the pieces hal_avr_init brings up, one per source file */
void avr_timers_init(void);
void avr_board_io_init(void);

#endif

/*
 * The mock hardware layer: a scripted machine for the core's unit tests and for the
 * shared library (build/lib/libarmlab_board.so) that the differential tests drive
 * from Python with ctypes. Time moves only when a test moves it.
 */
#ifndef ARMLAB_MOCK_HAL_H
#define ARMLAB_MOCK_HAL_H

#include <stdint.h>

void mock_reset(void);                       /* clock 0, links empty, NV blank (0xFF),
                                                motor 0, no pulses, supply 12.0 V,
                                                sonar echo 1000 us */
void mock_advance_us(uint32_t us);           /* the clock moves on */
uint32_t mock_now_us(void);

void mock_pc_feed(const uint8_t *data, uint16_t n);    /* bytes from the PC */
uint16_t mock_pc_take(uint8_t *out, uint16_t cap);     /* bytes the board sent to the PC */
void mock_bus_feed(const uint8_t *data, uint16_t n);   /* bytes from the servos */
uint16_t mock_bus_take(uint8_t *out, uint16_t cap);    /* bytes the board sent to them */
uint32_t mock_pc_baud(void);                 /* the last hal_pc_begin's baud (0: none) */
uint32_t mock_bus_baud(void);

void mock_set_echo_us(int32_t width_us);     /* each trigger's echo, ending width_us after
                                                the trigger; -1: no echo ever */
uint32_t mock_triggers(void);                /* triggers so far */
int16_t mock_motor(void);                    /* the last hal_motor drive */
uint16_t mock_gripper_us(void);              /* the last hal_gripper_pulse width */
void mock_set_supply(uint8_t decivolts);
uint8_t mock_led(void);

uint8_t mock_nv_peek(uint16_t address);
void mock_nv_poke(uint16_t address, uint8_t value);   /* as if programmed before power-up */

#endif

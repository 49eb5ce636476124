/*
 * The board's hardware layer: everything the portable core needs from a machine.
 *
 * Three implementations: hal/posix (the host build: pseudo-terminals, the monotonic
 * clock, a simulated axis), hal/avr (the ATmega2560 board) and hal/mock (unit tests and
 * the shared library the differential tests load). The core calls nothing else.
 *
 * No call blocks for long: a write returns once its bytes are sent (or queued), a read
 * returns -1 when nothing has arrived. Times are microseconds of hal_micros(), which
 * wraps at 2^32 (about 71 minutes): the core only ever takes differences.
 */
#ifndef ARMLAB_HAL_H
#define ARMLAB_HAL_H

#include <stdbool.h>
#include <stdint.h>

/* -- clock ------------------------------------------------------------------------- */
uint32_t hal_micros(void);          /* free-running microseconds */
void hal_idle(void);                /* nothing to do this pass: the host may sleep briefly */

/* -- the PC link (8N1) ------------------------------------------------------------- */
void hal_pc_begin(uint32_t baud);
int hal_pc_read(void);              /* the next received byte 0..255, or -1 */
void hal_pc_write(const uint8_t *data, uint16_t n);

/* -- the servo bus: half duplex, one direction signal for the TTL and RS-485 drivers -- */
void hal_bus_begin(uint32_t baud);
int hal_bus_read(void);             /* the next received byte 0..255, or -1 */
/* Drive the line, send n bytes, wait until the last stop bit has left, release the line
 * (the direction signal back to receive): no byte of a reply sent right after is lost. */
void hal_bus_write(const uint8_t *data, uint16_t n);

/* -- gripper: a hobby servo on 50 Hz pulses ---------------------------------------- */
void hal_gripper_pulse(uint16_t width_us);   /* 0 = no pulses (the PWM off) */

/* -- prismatic axis: the micromotor on an L293D ------------------------------------ */
/* drive in -255..255: the sign is the direction (+ lengthens the axis), the magnitude
 * the enable pin's PWM duty (255 = full on); 0 = both inputs low (free-running stop). */
void hal_motor(int16_t drive);

/* -- SRF05 ultrasonic sensor ------------------------------------------------------- */
void hal_sonar_trigger(void);       /* a >= 10 us trigger pulse; the echo is captured */
/* The echo pulse's width (us) once it has ended since the last trigger, else -1
 * (still waiting; the SRF05 gives up after about 30 ms with no object). */
int32_t hal_sonar_echo_us(void);

/* -- supply voltage, LED ----------------------------------------------------------- */
uint8_t hal_supply_decivolts(void); /* the 12 V supply in 0.1 V */
void hal_led(bool on);

/* -- non-volatile storage (EEPROM): a blank byte reads 0xFF ------------------------- */
uint8_t hal_nv_read(uint16_t address);
void hal_nv_write(uint16_t address, uint8_t value);   /* writes only if it differs */

#endif

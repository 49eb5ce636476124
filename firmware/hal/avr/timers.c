/*
 * The ATmega2560's timers: the microsecond clock and the SRF05's echo capture share
 * Timer4, the gripper's pulses are Timer1's, the L293D's enable PWM is Timer3's.
 *
 * Timer4 runs free at F_CPU / 8 (0.5 us a tick, 16 bits: an overflow every 32.768 ms);
 * the clock is its overflows and its count, so it wraps at 2^32 us as hal.h says. Its
 * input capture (ICP4, D49) timestamps both edges of the echo in hardware: the width
 * is exact to the tick whatever the main loop is doing. An echo is at most ~30 ms (the
 * SRF05 gives up), inside one wrap of the 16-bit count, so the difference is safe.
 * Its compare B wakes the idle CPU every 200 us.
 */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/atomic.h>
#include <util/delay.h>

#include "avr_hal.h"
#include "hal.h"
#include "pins.h"

#define GRIP_TOP 39999u             /* 20 ms at 0.5 us a tick: 50 Hz */
#define WAKE_TICKS 400u             /* 200 us at 0.5 us a tick */

enum sonar_state { SONAR_IDLE, SONAR_RISE, SONAR_FALL, SONAR_DONE };

static volatile uint32_t t4_base_us;   /* the clock at the count's last wrap: overflows
                                           x 32768 us, kept as such so that hal_micros
                                           adds rather than shifts (a 32-bit shift by 15
                                           is a 105-cycle loop on the AVR) */
static volatile uint8_t sonar_state;
static volatile uint16_t echo_start;
static volatile uint16_t echo_ticks;

ISR(TIMER4_OVF_vect)
{
    t4_base_us += 0x8000u;
}

/* The idle wake-up: hal_idle sleeps until an interrupt, and this one comes every
 * 200 us so that the core's clock-driven work (the 20 ms sonar tick) is never late by
 * more than that. */
ISR(TIMER4_COMPB_vect)
{
    OCR4B += WAKE_TICKS;
}

ISR(TIMER4_CAPT_vect)
{
    uint16_t t = ICR4;
    if (sonar_state == SONAR_RISE) {
        echo_start = t;
        TCCR4B &= (uint8_t)~PIN_BIT(ICES4);     /* now the falling edge */
        TIFR4 = PIN_BIT(ICF4);                  /* changing the edge may raise ICF */
        sonar_state = SONAR_FALL;
    } else if (sonar_state == SONAR_FALL) {
        echo_ticks = (uint16_t)(t - echo_start);
        sonar_state = SONAR_DONE;
        TIMSK4 &= (uint8_t)~PIN_BIT(ICIE4);
    }
}

void avr_timers_init(void)
{
    TCCR4A = 0;                                         /* normal mode */
    TCCR4B = PIN_BIT(ICNC4) | PIN_BIT(CS41);            /* noise canceller, F_CPU / 8 */
    OCR4B = WAKE_TICKS;
    TIMSK4 = PIN_BIT(TOIE4) | PIN_BIT(OCIE4B);
    ECHO_DDR &= (uint8_t)~ECHO_BIT;
    ECHO_PORT &= (uint8_t)~ECHO_BIT;
    TRIG_DDR |= TRIG_BIT;
    TRIG_PORT &= (uint8_t)~TRIG_BIT;

    GRIP_DDR |= GRIP_BIT;
    ICR1 = GRIP_TOP;                /* TOP before the mode: simavr takes it only then */
    TCCR1A = PIN_BIT(WGM11);                            /* fast PWM, TOP = ICR1 (mode 14) */
    TCCR1B = PIN_BIT(WGM13) | PIN_BIT(WGM12) | PIN_BIT(CS11);

    EN_DDR |= EN_BIT;
    IN_DDR |= IN1_BIT | IN2_BIT;
    TCCR3A = PIN_BIT(WGM30);                            /* fast PWM 8 bit (mode 5) */
    TCCR3B = PIN_BIT(WGM32) | PIN_BIT(CS31) | PIN_BIT(CS30);   /* / 64: 976 Hz */
    hal_motor(0);
    hal_gripper_pulse(0);
}

uint32_t hal_micros(void)
{
    uint32_t base;
    uint16_t count;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        count = TCNT4;
        base = t4_base_us;
        if ((TIFR4 & PIN_BIT(TOV4)) && count < 0x8000u) {
            base += 0x8000u;                            /* wrapped, not yet counted */
        }
    }
    return base + (uint32_t)(count >> 1);
}

void hal_sonar_trigger(void)
{
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        sonar_state = SONAR_RISE;
        TCCR4B |= PIN_BIT(ICES4);
        TIFR4 = PIN_BIT(ICF4);
        TIMSK4 |= PIN_BIT(ICIE4);
    }
    TRIG_PORT |= TRIG_BIT;
    _delay_us(12);                                      /* the SRF05 wants >= 10 us */
    TRIG_PORT &= (uint8_t)~TRIG_BIT;
}

int32_t hal_sonar_echo_us(void)
{
    uint8_t state;
    uint16_t ticks;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { state = sonar_state; ticks = echo_ticks; }
    if (state != SONAR_DONE) {
        return -1;
    }
    return (int32_t)((ticks + 1u) / 2u);               /* 0.5 us ticks, half up */
}

void hal_gripper_pulse(uint16_t width_us)
{
    if (width_us == 0) {
        TCCR1A &= (uint8_t)~(PIN_BIT(COM1A1) | PIN_BIT(COM1A0));
        PORTB &= (uint8_t)~GRIP_BIT;
        return;
    }
    uint32_t ticks = 2ul * width_us;
    if (ticks > GRIP_TOP - 1u) {
        ticks = GRIP_TOP - 1u;
    }
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { OCR1A = (uint16_t)ticks; }   /* 16-bit: TEMP */
    TCCR1A |= PIN_BIT(COM1A1);                          /* high from BOTTOM to OCR1A */
}

/* + lengthens the axis: IN1 high, IN2 low. The enable's duty is |drive| / 256 (OCR3A =
 * |drive| - 1 in fast PWM); 255 holds it high, 0 low with both inputs low (coasting). */
void hal_motor(int16_t drive)
{
    uint16_t magnitude = (uint16_t)(drive < 0 ? -drive : drive);
    if (magnitude > 255u) {
        magnitude = 255u;
    }
    if (magnitude == 0u || magnitude == 255u) {
        TCCR3A &= (uint8_t)~(PIN_BIT(COM3A1) | PIN_BIT(COM3A0));
        if (magnitude) {
            EN_PORT |= EN_BIT;
        } else {
            EN_PORT &= (uint8_t)~EN_BIT;
        }
    } else {
        ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { OCR3A = (uint16_t)(magnitude - 1u); }
        TCCR3A |= PIN_BIT(COM3A1);
    }
    uint8_t in = IN_PORT & (uint8_t)~(IN1_BIT | IN2_BIT);
    if (magnitude && drive > 0) {
        in |= IN1_BIT;
    } else if (magnitude) {
        in |= IN2_BIT;
    }
    IN_PORT = in;
}

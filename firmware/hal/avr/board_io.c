/*
 * The ATmega2560's small things: the supply voltage on A0, the EEPROM, the LED and the
 * jumpers (legacy mode, no axis).
 */
#include <avr/eeprom.h>
#include <avr/interrupt.h>
#include <avr/io.h>

#include "avr_hal.h"
#include "hal.h"
#include "pins.h"

#define NV_SIZE 4096u               /* the ATmega2560's EEPROM */

static uint8_t supply_dv;

/* 0.1 V from a 10-bit reading against AVcc (5 V) through the divider:
 * V = adc * 5 / 1024 * (R_HIGH + R_LOW) / R_LOW, in integers, half up. */
static uint8_t decivolts(uint16_t adc)
{
    uint32_t num = (uint32_t)adc * 50u * ((SUPPLY_R_HIGH_OHM + SUPPLY_R_LOW_OHM) / 100u);
    uint32_t den = 1024u * (SUPPLY_R_LOW_OHM / 100u);
    uint32_t dv = (num + den / 2u) / den;
    return (uint8_t)(dv > 255u ? 255u : dv);
}

void avr_board_io_init(void)
{
    JUMPER_DDR &= (uint8_t)~(JUMPER_BIT | NO_AXIS_BIT);
    JUMPER_PORT |= JUMPER_BIT | NO_AXIS_BIT;            /* pull-ups: open reads high (the
                                                           ADC's first conversion below
                                                           gives it 100 us to settle) */
    ADMUX = PIN_BIT(REFS0);                             /* AVcc reference, ADC0 */
    ADCSRB = 0;
    ADCSRA = PIN_BIT(ADEN) | PIN_BIT(ADPS2) | PIN_BIT(ADPS1) | PIN_BIT(ADPS0) |
             PIN_BIT(ADSC);                             /* 125 kHz ADC clock; first */
    while (ADCSRA & PIN_BIT(ADSC)) {
    }
    supply_dv = decivolts(ADC);
    ADCSRA |= PIN_BIT(ADSC);

    LED_DDR |= LED_BIT;
    LED_PORT &= (uint8_t)~LED_BIT;
}

/* A conversion takes 104 us: each call takes the finished one and starts the next, so a
 * READ of the supply register never waits for the ADC. */
uint8_t hal_supply_decivolts(void)
{
    if (!(ADCSRA & PIN_BIT(ADSC))) {
        supply_dv = decivolts(ADC);
        ADCSRA |= PIN_BIT(ADSC);
    }
    return supply_dv;
}

void hal_led(bool on)
{
    if (on) {
        LED_PORT |= LED_BIT;
    } else {
        LED_PORT &= (uint8_t)~LED_BIT;
    }
}

bool hal_avr_legacy_jumper(void)
{
    return !(JUMPER_PIN & JUMPER_BIT);
}

bool hal_avr_axis_fitted(void)
{
    return (JUMPER_PIN & NO_AXIS_BIT) != 0;
}

uint8_t hal_nv_read(uint16_t address)
{
    if (address >= NV_SIZE) {
        return 0xFF;
    }
    return eeprom_read_byte((const uint8_t *)(uintptr_t)address);
}

void hal_nv_write(uint16_t address, uint8_t value)
{
    if (address < NV_SIZE) {
        eeprom_update_byte((uint8_t *)(uintptr_t)address, value);   /* only if it differs */
    }
}

void hal_avr_init(void)
{
    cli();
    avr_timers_init();
    avr_board_io_init();
    sei();
}

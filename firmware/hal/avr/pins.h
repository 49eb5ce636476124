/*
 * The board's pins on the Arduino Mega 2560 (ATmega2560 at 16 MHz), in one place.
 *
 *   PC link      USART0: D0 RX0 (PE0), D1 TX0 (PE1), the Mega's USB serial chip
 *   servo bus    USART1: D19 RX1 (PD2), D18 TX1 (PD3)
 *   direction    D2  (PE4): high = transmit (74HC241 enables, MAX485 DE and /RE)
 *   gripper      D11 (PB5, OC1A): Timer1, 50 Hz, 0.5 us steps
 *   L293D        EN1 D5 (PE3, OC3A, Timer3 PWM), IN1 D7 (PH4), IN2 D8 (PH5)
 *   SRF05        trigger D4 (PG5), echo D49 (PL0, ICP4: Timer4 input capture)
 *   supply       A0 (ADC0) through a 22k / 6.8k divider from the 12 V supply
 *   LED          D13 (PB7)
 *   legacy mode  D22 (PA0) jumpered to GND; open (internal pull-up) = device mode
 *   no axis      D23 (PA1) jumpered to GND: no prismatic axis fitted (the boards of the
 *                arms without one); open = the SCARA's board with its axis
 */
#ifndef ARMLAB_AVR_PINS_H
#define ARMLAB_AVR_PINS_H

#include <avr/io.h>

#define PIN_BIT(n) ((uint8_t)(1u << (n)))

#define DIR_PORT   PORTE
#define DIR_DDR    DDRE
#define DIR_BIT    PIN_BIT(PE4)

#define GRIP_DDR   DDRB
#define GRIP_BIT   PIN_BIT(PB5)

#define EN_PORT    PORTE
#define EN_DDR     DDRE
#define EN_BIT     PIN_BIT(PE3)
#define IN_PORT    PORTH
#define IN_DDR     DDRH
#define IN1_BIT    PIN_BIT(PH4)
#define IN2_BIT    PIN_BIT(PH5)

#define TRIG_PORT  PORTG
#define TRIG_DDR   DDRG
#define TRIG_BIT   PIN_BIT(PG5)
#define ECHO_PORT  PORTL
#define ECHO_DDR   DDRL
#define ECHO_BIT   PIN_BIT(PL0)

#define LED_PORT   PORTB
#define LED_DDR    DDRB
#define LED_BIT    PIN_BIT(PB7)

#define JUMPER_PORT PORTA
#define JUMPER_DDR  DDRA
#define JUMPER_PIN  PINA
#define JUMPER_BIT  PIN_BIT(PA0)
#define NO_AXIS_BIT PIN_BIT(PA1)

/* The supply divider: A0 sees supply * R_LOW / (R_HIGH + R_LOW), AVcc (5 V) reference. */
#define SUPPLY_R_HIGH_OHM 22000UL
#define SUPPLY_R_LOW_OHM   6800UL

#endif

/*
 * The harness's pins: the bus direction (D2), the gripper's pulses (OC1A), the L293D
 * (EN1 on OC3A, IN1, IN2) driving the simulated axis, the SRF05 (trigger D4, echo on
 * ICP4) measuring it, the supply on A0 and the jumpers on D22 (legacy) and D23 (no axis).
 *
 * Times are simulated cycles. The timers' compare outputs are read from the timers'
 * own IRQs, not the port pins': simavr re-sends every output pin of a port on any write
 * to it, which would put false edges on a PWM pin whenever its neighbours change.
 */
#include <avr_adc.h>
#include <avr_extint.h>
#include <avr_ioport.h>
#include <avr_timer.h>
#include <sim_cycle_timers.h>

#include "simavr_harness.h"

#define PLANT_TICK (HZ / 1000u)             /* the axis moves on every 1 ms */
#define GRIP_SILENT (40u * HZ / 1000u)      /* no pulse for 40 ms: the PWM is off */
#define TRIGGER_MIN (10u * CYCLES_PER_US)   /* the SRF05's shortest trigger */
#define BURST (200u * CYCLES_PER_US)        /* its 40 kHz burst before the echo rises */
#define SUPPLY_MV 12000u                    /* the 12 V supply ... */
#define A0_MV (SUPPLY_MV * 6800u / 28800u)  /* ... through the 22k / 6.8k divider */

static struct {
    bool dir;                               /* D2: the bus transceivers transmit */
    avr_cycle_count_t grip_rise, grip_last;
    bool grip_high;
    uint64_t grip_traced;                   /* the last traced width in cycles (0: off) */
    avr_cycle_count_t en_rise, en_fall, en_period, en_high;
    avr_cycle_count_t trig_rise;
    bool trig_high, echo_busy;
    avr_irq_t *echo;
} P;

bool pins_bus_transmitting(void)
{
    return P.dir;
}

static avr_irq_t *port_irq(char port, int bit)
{
    return avr_io_getirq(H.avr, AVR_IOCTL_IOPORT_GETIRQ(port), bit);
}

static void on_dir(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    bool high = value & 1u;
    if (P.dir && !high) {
        link_cut(&H.bus);
    }
    P.dir = high;
}

/* -- gripper: OC1A's edges; a width traced when it changes by more than 1/2 us ------- */

static void on_grip(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    avr_cycle_count_t now = H.avr->cycle;
    bool high = value & 1u;
    if (high && !P.grip_high) {
        P.grip_rise = now;
    } else if (!high && P.grip_high && P.grip_rise) {
        uint64_t width = now - P.grip_rise;
        P.grip_last = now;
        uint64_t diff = width > P.grip_traced ? width - P.grip_traced : P.grip_traced - width;
        if (diff > CYCLES_PER_US / 2u) {
            P.grip_traced = width;
            trace_line("{\"cycle\": %llu, \"gripper_cycles\": %llu, \"gripper_us\": %.3f}",
                       (unsigned long long)now, (unsigned long long)width,
                       (double)width / CYCLES_PER_US);
        }
    }
    P.grip_high = high;
}

/* -- L293D: EN1's duty from OC3A's edges (or the pin's level when the PWM is off) ---- */

static void on_en(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    avr_cycle_count_t now = H.avr->cycle;
    if (value & 1u) {
        if (P.en_rise && P.en_fall > P.en_rise) {
            P.en_period = now - P.en_rise;
            P.en_high = P.en_fall - P.en_rise;
        }
        P.en_rise = now;
    } else {
        P.en_fall = now;
    }
}

static int16_t motor_drive(void)
{
    const uint8_t *data = H.avr->data;
    int duty;
    if (data[REG_TCCR3A] & 0x80u) {                 /* COM3A1: EN1 is the PWM */
        duty = P.en_period ? (int)((P.en_high * 255u + P.en_period / 2u) / P.en_period) : 0;
    } else {
        duty = (data[REG_PORTE] & 0x08u) ? 255 : 0;  /* PE3 held */
    }
    bool in1 = data[REG_PORTH] & 0x10u, in2 = data[REG_PORTH] & 0x20u;
    if (in1 == in2) {
        return 0;                                   /* brake or coast: no drive */
    }
    return (int16_t)(in1 ? duty : -duty);
}

static avr_cycle_count_t plant_tick(avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)param;
    axis_plant_drive(&H.plant, motor_drive());
    axis_plant_advance(&H.plant, (double)PLANT_TICK / HZ);
    if (P.grip_traced && avr->cycle - P.grip_last > GRIP_SILENT) {
        P.grip_traced = 0;
        trace_line("{\"cycle\": %llu, \"gripper_cycles\": 0, \"gripper_us\": 0}",
                   (unsigned long long)avr->cycle);
    }
    return when + PLANT_TICK;
}

/* -- SRF05: a trigger's fall starts the burst; the echo's width is the plant's -------- */

static avr_cycle_count_t echo_fall(avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)avr;
    (void)when;
    (void)param;
    avr_raise_irq(P.echo, 0);
    P.echo_busy = false;
    return 0;
}

static avr_cycle_count_t echo_rise(avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)param;
    double echo = axis_plant_echo(&H.plant);
    avr_cycle_count_t width = (avr_cycle_count_t)(echo * HZ + 0.5);
    avr_raise_irq(P.echo, 1);
    avr_cycle_timer_register(avr, width ? width : 1, echo_fall, NULL);
    trace_line("{\"cycle\": %llu, \"axis_mm\": %.3f, \"echo_us\": %.3f, \"drive\": %d}",
               (unsigned long long)when, axis_plant_length(&H.plant) * 1e3, echo * 1e6,
               H.plant.drive);
    return 0;
}

static void on_trigger(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    avr_cycle_count_t now = H.avr->cycle;
    bool high = value & 1u;
    if (high && !P.trig_high) {
        P.trig_rise = now;
    } else if (!high && P.trig_high && !P.echo_busy && now - P.trig_rise >= TRIGGER_MIN) {
        P.echo_busy = true;
        avr_cycle_timer_register(H.avr, BURST, echo_rise, NULL);
    }
    P.trig_high = high;
}

void pins_attach(void)
{
    /* The firmware uses no external interrupt, but simavr polls a low INTn pin every
     * cycle (level mode is the reset default): D2, the direction pin, is INT4 and low
     * while receiving. Edge semantics for all of them keep the simulation fast. */
    for (uint8_t i = 0; i < 8; i++) {
        avr_extint_set_strict_lvl_trig(H.avr, i, 0);
    }
    avr_irq_register_notify(port_irq('E', 4), on_dir, NULL);
    avr_irq_register_notify(avr_io_getirq(H.avr, AVR_IOCTL_TIMER_GETIRQ('1'),
                                          TIMER_IRQ_OUT_COMP + 0), on_grip, NULL);
    avr_irq_register_notify(avr_io_getirq(H.avr, AVR_IOCTL_TIMER_GETIRQ('3'),
                                          TIMER_IRQ_OUT_COMP + 0), on_en, NULL);
    avr_irq_register_notify(port_irq('G', 5), on_trigger, NULL);
    P.echo = port_irq('L', 0);
    avr_raise_irq(avr_io_getirq(H.avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_ADC0), A0_MV);
    if (H.legacy || H.no_axis) {        /* jumpers hold D22 (legacy), D23 (no axis) low */
        avr_ioport_external_t jumpers = {.name = 'A', .value = 0u,
                                         .mask = (H.legacy ? 1u : 0u) | (H.no_axis ? 2u : 0u)};
        avr_ioctl(H.avr, AVR_IOCTL_IOPORT_SET_EXTERNAL('A'), &jumpers);
    }
    avr_cycle_timer_register(H.avr, PLANT_TICK, plant_tick, NULL);
}

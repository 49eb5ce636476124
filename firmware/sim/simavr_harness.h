/*
 * The simavr harness's parts, shared between its files: the two UART links (the PC's
 * pty, the servo bus's pty), the pins (direction, gripper, L293D, SRF05, supply, jumper)
 * and the trace. One thread: everything runs between simavr's instructions, timed in
 * simulated cycles of the 16 MHz ATmega2560.
 */
#ifndef ARMLAB_SIMAVR_HARNESS_H
#define ARMLAB_SIMAVR_HARNESS_H

#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>

#include <sim_avr.h>
#include <sim_irq.h>

#include "axis_plant.h"

#define HZ 16000000u                /* the board's crystal */
#define CYCLES_PER_US (HZ / 1000000u)
#define LINK_QUEUE 8192u            /* bytes a link holds each way (a power of two) */

/* The ATmega2560's registers the harness reads (data-space addresses, its datasheet) */
#define REG_UCSR0A 0xC0
#define REG_UBRR0L 0xC4
#define REG_UCSR1A 0xC8
#define REG_UBRR1L 0xCC
#define REG_TCCR3A 0x90
#define REG_PORTE 0x2E
#define REG_PORTH 0x102

struct tx_byte {
    uint8_t value;
    avr_cycle_count_t start, end;   /* its start bit's first cycle, its stop bit's last */
};

/* One UART on a file descriptor: bytes read from the fd wait here and enter the UART
 * one frame time apart; the UART's bytes leave for the fd once their stop bit would
 * have ended on the wire. */
struct link {
    const char *name;
    char uart;                      /* '0', '1' */
    int fd;
    uint16_t ubrr_reg, ucsra_reg;
    avr_t *avr;
    avr_irq_t *input;
    bool xoff;
    bool rx_pumping;
    avr_cycle_count_t rx_free;      /* when the receive line is idle again */
    uint8_t rx[LINK_QUEUE];
    uint32_t rx_head, rx_tail;
    struct tx_byte tx[LINK_QUEUE];
    uint32_t tx_head, tx_tail;
    avr_cycle_count_t tx_free;
    bool (*gate)(void);             /* the bus: the direction pin, true = transmitting */
    void (*on_rx)(uint8_t value, avr_cycle_count_t end);   /* a byte went in */
    void (*on_tx)(const struct tx_byte *byte);             /* a byte came out */
    uint32_t dropped;               /* bytes the direction pin or a full queue lost */
};

struct harness {
    avr_t *avr;
    struct link pc, bus;
    struct axis_plant plant;
    FILE *trace;
    bool legacy;                    /* --legacy: the D22 jumper fitted */
    bool no_axis;                   /* --no-axis: the D23 jumper fitted */
};

extern struct harness H;

/* links (simavr_links.c) */
avr_cycle_count_t link_frame_cycles(const struct link *link);
void link_attach(struct link *link);
void link_poll(struct link *link);          /* read the fd, flush finished bytes */
void link_cut(struct link *link);           /* the line released: unfinished bytes lost */

/* pins (simavr_pins.c) */
void pins_attach(void);
bool pins_bus_transmitting(void);

/* what passes on the links (simavr_watch.c): the READ latency, the hold for the servos */
void watch_pc_rx(uint8_t value, avr_cycle_count_t end);
void watch_pc_tx(const struct tx_byte *byte);
void watch_bus_tx(const struct tx_byte *byte);
bool watch_holding(void);                   /* simulated time waits for the servos now */

/* the trace (simavr_harness.c): one JSON object a line, flushed */
void trace_line(const char *fmt, ...) __attribute__((format(printf, 1, 2)));

#endif

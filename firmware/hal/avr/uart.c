/*
 * The two USARTs of the ATmega2560: USART0 the PC link, USART1 the half-duplex servo bus.
 *
 * Receiving is interrupt driven into bounded rings, so no byte is lost while the core is
 * busy (a bus write, a PC write); a byte that finds its ring full is dropped and counted,
 * never written past the ring. The PC side also sends from a ring (the UDRE interrupt),
 * so a long status to the PC does not hold up the bridge; the bus side sends in place,
 * because the direction pin may drop only after the last stop bit (TXC).
 *
 * The transmitters are never disabled on the way to a new baud: the link is idle by then,
 * and a disabled transmitter's UDRE flag stays clear under simavr until a byte is sent.
 *
 * Baud: U2X always (8 samples a bit), UBRR = F_CPU / (8 baud) - 1 rounded: 1 Mbps is
 * exact (UBRR 1), 115200 is 117647 (UBRR 16, +2.1 %, inside the receivers' tolerance).
 */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>
#include <util/atomic.h>

#include "avr_hal.h"
#include "hal.h"
#include "pins.h"

#define PC_RX_SIZE 1024u            /* four whole packets of the longest kind */
#define PC_TX_SIZE 512u
#define BUS_RX_SIZE 512u

/* A byte ring: the interrupt side moves one index, the main side the other. 16-bit
 * indices are not atomic on an 8-bit core, so the main side reads the other index with
 * interrupts held off. Sizes are powers of two; every index is masked before use. */
struct ring {
    volatile uint16_t head;         /* next write */
    volatile uint16_t tail;         /* next read */
    volatile uint16_t dropped;
};

static uint8_t pc_rx_data[PC_RX_SIZE];
static uint8_t pc_tx_data[PC_TX_SIZE];
static uint8_t bus_rx_data[BUS_RX_SIZE];
static struct ring pc_rx, pc_tx, bus_rx;
static uint32_t pc_baud;            /* the PC link's baud since hal_pc_begin; 0: closed */

static inline void ring_push_isr(struct ring *r, uint8_t *data, uint16_t size, uint8_t b)
{
    uint16_t head = r->head;        /* one load of each volatile index */
    uint16_t next = (uint16_t)((head + 1u) & (size - 1u));
    if (next == r->tail) {
        r->dropped++;
        return;
    }
    data[head & (size - 1u)] = b;
    r->head = next;
}

/* One interrupt-free stretch for both indices (the receive side's per-byte cost counts:
 * at 1 Mbps a byte comes every 160 cycles). */
static int ring_pop(struct ring *r, const uint8_t *data, uint16_t size)
{
    int b = -1;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        uint16_t tail = r->tail;
        if (r->head != tail) {
            b = data[tail & (size - 1u)];
            r->tail = (uint16_t)((tail + 1u) & (size - 1u));
        }
    }
    return b;
}

static uint16_t ubrr_for(uint32_t baud)
{
    if (baud == 0) {
        baud = 1000000UL;
    }
    uint32_t div = (F_CPU / 8u + baud / 2u) / baud;
    if (div < 1u) {
        div = 1u;
    }
    if (div > 4096u) {
        div = 4096u;               /* UBRR is 12 bits: the slowest is 488 baud */
    }
    return (uint16_t)(div - 1u);
}

/* -- PC link ---------------------------------------------------------------------- */

ISR(USART0_RX_vect)
{
    uint8_t status = UCSR0A;
    uint8_t b = UDR0;
    if (status & (PIN_BIT(FE0) | PIN_BIT(DOR0))) {
        pc_rx.dropped++;           /* a framing error or a hardware overrun */
    }
    ring_push_isr(&pc_rx, pc_rx_data, PC_RX_SIZE, b);
}

ISR(USART0_UDRE_vect)
{
    if (pc_tx.head == pc_tx.tail) {
        UCSR0B &= (uint8_t)~PIN_BIT(UDRIE0);
        return;
    }
    UDR0 = pc_tx_data[pc_tx.tail & (PC_TX_SIZE - 1u)];
    pc_tx.tail = (uint16_t)((pc_tx.tail + 1u) & (PC_TX_SIZE - 1u));
}

/* Everything queued for the PC has left: the ring is empty, the data register has moved
 * its byte on, and then two frames' time at the old baud for the shift register (TXC
 * alone cannot say it: it may stand from a gap between two earlier bytes). */
static void pc_drain(void)
{
    for (;;) {
        uint16_t head, tail;
        ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { head = pc_tx.head; tail = pc_tx.tail; }
        if (head == tail) {
            break;
        }
    }
    if (pc_baud == 0) {
        return;                    /* never opened */
    }
    while (!(UCSR0A & PIN_BIT(UDRE0))) {
    }
    uint32_t frames_us = 2u * (10000000UL / pc_baud + 1u);
    uint32_t start = hal_micros();
    while ((uint32_t)(hal_micros() - start) < frames_us) {
    }
}

void hal_pc_begin(uint32_t baud)
{
    pc_drain();                    /* a status still leaving goes out at the old baud */
    UBRR0 = ubrr_for(baud);
    UCSR0A = PIN_BIT(U2X0) | PIN_BIT(TXC0);
    UCSR0C = PIN_BIT(UCSZ01) | PIN_BIT(UCSZ00);                 /* 8N1 */
    UCSR0B = PIN_BIT(RXCIE0) | PIN_BIT(RXEN0) | PIN_BIT(TXEN0);
    pc_baud = baud ? baud : 1000000UL;
}

int hal_pc_read(void)
{
    return ring_pop(&pc_rx, pc_rx_data, PC_RX_SIZE);
}

void hal_pc_write(const uint8_t *data, uint16_t n)
{
    for (uint16_t i = 0; i < n; i++) {
        uint16_t next = (uint16_t)((pc_tx.head + 1u) & (PC_TX_SIZE - 1u));
        for (;;) {                 /* a full ring waits for the interrupt to make room */
            uint16_t tail;
            ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { tail = pc_tx.tail; }
            if (next != tail) {
                break;
            }
        }
        pc_tx_data[pc_tx.head & (PC_TX_SIZE - 1u)] = data[i];
        ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
            pc_tx.head = next;
            UCSR0B |= PIN_BIT(UDRIE0);
        }
    }
}

uint16_t hal_avr_pc_dropped(void)
{
    uint16_t n;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { n = pc_rx.dropped; }
    return n;
}

/* Nothing to do: sleep (idle mode: the timers, the USARTs and their interrupts run on)
 * until an interrupt, a received byte or the 200 us wake-up. A byte that came in since
 * the core last looked keeps it awake; sei and sleep run back to back, so an interrupt
 * between the check and the sleep still wakes it. */
void hal_idle(void)
{
    set_sleep_mode(SLEEP_MODE_IDLE);
    cli();
    if (pc_rx.head == pc_rx.tail && bus_rx.head == bus_rx.tail) {
        sleep_enable();
        sei();
        sleep_cpu();
        sleep_disable();
    }
    sei();
}

/* -- servo bus -------------------------------------------------------------------- */

ISR(USART1_RX_vect)
{
    uint8_t status = UCSR1A;
    uint8_t b = UDR1;
    if (status & (PIN_BIT(FE1) | PIN_BIT(DOR1))) {
        bus_rx.dropped++;
    }
    ring_push_isr(&bus_rx, bus_rx_data, BUS_RX_SIZE, b);
}

void hal_bus_begin(uint32_t baud)
{
    DIR_DDR |= DIR_BIT;
    DIR_PORT &= (uint8_t)~DIR_BIT;                              /* receive */
    UBRR1 = ubrr_for(baud);
    UCSR1A = PIN_BIT(U2X1) | PIN_BIT(TXC1);
    UCSR1C = PIN_BIT(UCSZ11) | PIN_BIT(UCSZ10);
    UCSR1B = PIN_BIT(RXCIE1) | PIN_BIT(RXEN1) | PIN_BIT(TXEN1);
}

int hal_bus_read(void)
{
    return ring_pop(&bus_rx, bus_rx_data, BUS_RX_SIZE);
}

/* TXC says the line is idle only if it was cleared before the last byte went into the
 * data register and nothing was shifting then: so the last byte waits for the line to be
 * idle (TXC of the bytes before it), clears TXC and goes; TXC then marks its stop bit. */
void hal_bus_write(const uint8_t *data, uint16_t n)
{
    if (n == 0) {
        return;
    }
    DIR_PORT |= DIR_BIT;
    for (uint16_t i = 0; i < n; i++) {
        while (!(UCSR1A & PIN_BIT(UDRE1))) {
        }
        if (i + 1u == n && i > 0u) {
            while (!(UCSR1A & PIN_BIT(TXC1))) {
            }
        }
        UCSR1A = PIN_BIT(U2X1) | PIN_BIT(TXC1);   /* writing 1 clears TXC */
        UDR1 = data[i];
    }
    while (!(UCSR1A & PIN_BIT(TXC1))) {
    }
    DIR_PORT &= (uint8_t)~DIR_BIT;
}

uint16_t hal_avr_bus_dropped(void)
{
    uint16_t n;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { n = bus_rx.dropped; }
    return n;
}

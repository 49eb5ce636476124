/*
 * The harness's UART links: a simavr UART on a file descriptor, timed by the UART's own
 * baud in simulated cycles.
 *
 * Receive: bytes read from the fd enter the UART one frame (10 bits, 8N1) apart, the
 * way they would arrive on the wire, and only while the UART has room (its XON/XOFF).
 * Transmit: simavr reports a byte when the firmware writes the data register; the byte
 * really starts when the line is free and ends a frame later. It is written to the fd
 * only then, and a byte the line dropped before its end (the direction pin released
 * early) is lost, as on the bus.
 */
#include <errno.h>
#include <string.h>
#include <unistd.h>

#include <avr_uart.h>
#include <sim_cycle_timers.h>

#include "simavr_harness.h"

#define MASK (LINK_QUEUE - 1u)

avr_cycle_count_t link_frame_cycles(const struct link *link)
{
    const uint8_t *data = link->avr->data;
    uint32_t ubrr = data[link->ubrr_reg] | ((uint32_t)(data[link->ubrr_reg + 1] & 0x0F) << 8);
    uint32_t per_bit = (ubrr + 1u) * 8u;
    if (!(data[link->ucsra_reg] & 0x02)) {
        per_bit *= 2u;                          /* U2X off: 16 samples a bit */
    }
    return (avr_cycle_count_t)per_bit * 10u;    /* start, 8 data, stop */
}

static avr_cycle_count_t rx_pump(avr_t *avr, avr_cycle_count_t when, void *param)
{
    struct link *link = param;
    (void)avr;
    if (link->rx_head == link->rx_tail) {
        link->rx_pumping = false;
        return 0;
    }
    avr_cycle_count_t frame = link_frame_cycles(link);
    if (link->xoff) {
        return when + frame;                    /* the UART is full: try a frame later */
    }
    uint8_t value = link->rx[link->rx_tail & MASK];
    link->rx_tail++;
    link->rx_free = when + frame;
    avr_raise_irq(link->input, value);
    if (link->on_rx) {
        link->on_rx(value, when + frame);
    }
    return when + frame;
}

static void on_xon(struct avr_irq_t *irq, uint32_t value, void *param)
{
    struct link *link = param;
    (void)irq;
    (void)value;
    link->xoff = false;
}

static void on_xoff(struct avr_irq_t *irq, uint32_t value, void *param)
{
    struct link *link = param;
    (void)irq;
    link->xoff = value != 0;
}

static void on_output(struct avr_irq_t *irq, uint32_t value, void *param)
{
    struct link *link = param;
    (void)irq;
    avr_cycle_count_t now = link->avr->cycle;
    if ((link->gate && !link->gate()) || link->tx_head - link->tx_tail >= LINK_QUEUE) {
        link->dropped++;                        /* driven nowhere, or nowhere to put it */
        return;
    }
    struct tx_byte *b = &link->tx[link->tx_head & MASK];
    b->value = (uint8_t)value;
    b->start = now > link->tx_free ? now : link->tx_free;
    b->end = b->start + link_frame_cycles(link);
    link->tx_free = b->end;
    link->tx_head++;
    if (link->on_tx) {
        link->on_tx(b);
    }
}

void link_attach(struct link *link)
{
    avr_t *avr = link->avr;
    uint32_t flags = 0;                         /* no console echo, no poll sleeping */
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS(link->uart), &flags);
    avr_irq_t *irq = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ(link->uart), UART_IRQ_INPUT);
    link->input = irq;
    avr_irq_register_notify(irq + UART_IRQ_OUTPUT, on_output, link);
    avr_irq_register_notify(irq + UART_IRQ_OUT_XON, on_xon, link);
    avr_irq_register_notify(irq + UART_IRQ_OUT_XOFF, on_xoff, link);
}

static void read_fd(struct link *link)
{
    uint8_t chunk[512];
    for (;;) {
        uint32_t room = LINK_QUEUE - (link->rx_head - link->rx_tail);
        if (room == 0) {
            return;                             /* the rest waits in the fd */
        }
        ssize_t n = read(link->fd, chunk, room < sizeof chunk ? room : sizeof chunk);
        if (n <= 0) {
            return;                             /* EAGAIN, or EIO with no peer yet */
        }
        bool deaf = link->gate && link->gate();   /* its own transmitter has the line */
        for (ssize_t i = 0; i < n && !deaf; i++) {
            link->rx[link->rx_head & MASK] = chunk[i];
            link->rx_head++;
        }
        if (deaf) {
            link->dropped += (uint32_t)n;       /* the transceiver is transmitting */
        }
    }
}

static void start_pump(struct link *link)
{
    if (link->rx_pumping || link->rx_head == link->rx_tail) {
        return;
    }
    avr_cycle_count_t now = link->avr->cycle;
    avr_cycle_count_t wait = link->rx_free > now ? link->rx_free - now : 1;
    link->rx_pumping = true;
    avr_cycle_timer_register(link->avr, wait, rx_pump, link);
}

static void flush_tx(struct link *link)
{
    avr_cycle_count_t now = link->avr->cycle;
    uint8_t out[512];
    size_t n = 0;
    while (link->tx_tail != link->tx_head && n < sizeof out) {
        const struct tx_byte *b = &link->tx[link->tx_tail & MASK];
        if (b->end > now) {
            break;
        }
        out[n++] = b->value;
        link->tx_tail++;
    }
    size_t done = 0;
    while (done < n) {
        ssize_t w = write(link->fd, out + done, n - done);
        if (w <= 0) {
            link->dropped += (uint32_t)(n - done);   /* nobody reading: the pty is full */
            return;
        }
        done += (size_t)w;
    }
}

void link_poll(struct link *link)
{
    read_fd(link);
    start_pump(link);
    flush_tx(link);
}

void link_cut(struct link *link)
{
    avr_cycle_count_t now = link->avr->cycle;
    while (link->tx_head != link->tx_tail) {
        const struct tx_byte *b = &link->tx[(link->tx_head - 1u) & MASK];
        if (b->end <= now) {
            break;
        }
        link->tx_head--;                        /* its stop bit never made it out */
        link->dropped++;
        fprintf(stderr, "armlab-board-simavr: %s byte 0x%02X cut by the direction pin\n",
                link->name, b->value);
    }
    if (link->tx_free > now) {
        link->tx_free = now;
    }
}

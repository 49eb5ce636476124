/*
 * The main loop (board.h): PC bytes into the decoder, each whole packet to the board's
 * device, to the servo bus, or to both (broadcasts); the bridge's reply, the delayed
 * status and the axis every pass. While a reply or a delayed status is pending, the PC's
 * next bytes wait in the link: the bus is half duplex and the host waits too.
 */
#include "board.h"

#include "axis.h"
#include "bridge.h"
#include "device.h"
#include "hal.h"
#include "legacy.h"
#include "protocol.h"

#define LEGACY_PC_BAUD 115200UL
#define LEGACY_BUS_BAUD 1000000UL
/* The axis' step after a reading (its 32-bit divisions: ~4 000 cycles on the AVR, a
 * quarter of a millisecond) waits while a packet from the PC is on its way, for at most
 * this long after its last byte, and while the board's status waits to leave, so that
 * it does not land between a READ and its reply. The sensor's echo is timed by the
 * hardware meanwhile; the reading is only taken later. */
#define AXIS_DEFER_US 3000UL

static struct {
    struct board_config config;
    struct decoder pc;
    struct packet packet;
    bool paused;                    /* not reading the PC: a reply or a status pending */
    uint32_t paused_us;             /* since when */
} bd;

void board_init(const struct board_config *config)
{
    uint32_t now = hal_micros();
    bd.config = *config;
    decoder_init(&bd.pc);
    bd.paused = false;
    bridge_init(config->reply_timeout_us);
    device_init(config->has_axis, now);
    if (config->mode == BOARD_LEGACY) {
        hal_pc_begin(LEGACY_PC_BAUD);
        hal_bus_begin(LEGACY_BUS_BAUD);
        legacy_init();
    } else {
        hal_pc_begin(device_baud());
        hal_bus_begin(device_baud());
    }
}

/* One whole instruction packet from the PC, whose last byte arrived at now_us. */
static void dispatch(const struct packet *p, uint32_t now_us)
{
    uint8_t own = device_id();
    if (p->id == own) {
        device_handle(p, false, now_us);
    } else if (p->id != PROTO_BROADCAST) {
        bridge_forward(p, 1, now_us);
    } else if (p->code == INST_BULK_READ) {
        bridge_forward_bulk(p, own, now_us);
    } else {
        /* the board acts on it and so do the servos; nobody answers */
        if (p->code == INST_SYNC_WRITE) {
            device_sync_write(p, now_us);
        } else {
            device_handle(p, true, now_us);
        }
        bridge_forward(p, 0, now_us);
    }
    (void)device_poll(hal_micros());  /* a status without delay leaves at once */
}

static bool waiting(void)
{
    return bridge_waiting() || device_pending();
}

/* PC bytes until a packet leaves something pending or the link is empty. A partial
 * packet ages only while the board listens: the bytes that arrived while it waited for
 * a reply are in the link, on time, and are read as soon as the wait ends. A packet is
 * timed when its last byte has been taken, not at the pass's start: on a slow machine
 * (the AVR) bytes still arrive during the pass, and a return delay counted from before
 * the last byte arrived would let the status leave early. The bytes inside a packet
 * take the decoder's fast path, untimed (at 1 Mbps a byte comes every 160 cycles of the
 * ATmega2560, less than a clock reading and a decoder pass); the partial packet's age
 * counts from the end of the drain, which is no earlier than its last byte. */
static void pc_input(uint32_t now_us)
{
    bool appended = false;
    if (waiting()) {
        return;
    }
    if (bd.paused) {
        bd.pc.last_us += now_us - bd.paused_us;
        bd.paused = false;
    }
    (void)decoder_expire(&bd.pc, now_us);
    for (;;) {
        int c;
        if (decoder_next(&bd.pc, &bd.packet)) {
            now_us = bd.pc.last_us;             /* when its last byte was taken */
            dispatch(&bd.packet, now_us);
            if (waiting()) {
                bd.paused = true;
                bd.paused_us = now_us;
                return;
            }
            continue;
        }
        do {
            c = hal_pc_read();
            if (c < 0) {
                if (appended) {
                    bd.pc.last_us = hal_micros();
                }
                return;
            }
            appended = true;
        } while (decoder_append(&bd.pc, (uint8_t)c));
        decoder_push(&bd.pc, (uint8_t)c, hal_micros());
    }
}

static bool axis_deferred(uint32_t now_us)
{
    return device_pending()
           || (bd.pc.len != 0 && (uint32_t)(now_us - bd.pc.last_us) < AXIS_DEFER_US);
}

void board_step(void)
{
    uint32_t now = hal_micros();
    if (bd.config.mode == BOARD_LEGACY || !axis_deferred(now)) {
        axis_step(now);
    }
    if (bd.config.mode == BOARD_LEGACY) {
        legacy_step(now);
        return;
    }
    (void)bridge_poll(now);
    (void)device_poll(now);
    pc_input(now);
    if (!board_busy()) {
        hal_idle();
    }
}

bool board_busy(void)
{
    return bd.pc.len != 0 || bridge_waiting() || device_pending();
}

/*
 * Legacy mode: the founding document's PC -> board byte protocol, for hosts that still
 * speak it. Commands are raw bytes, no framing, no checksum:
 *
 *   'P'..'U'         READ_DATA of the present position (0x24, 2 bytes), servo 1..6
 *   0x01..0x06 +4    WRITE_DATA of goal L, H, speed L, H at 0x1E, servo 1..6
 *   0x07 +1          the gripper's angle in degrees (90 at power-up; the byte is not
 *                    checked, as the document's firmware does not)
 *   0x08 +24         one SYNC_WRITE at 0x1E, 4 bytes each, servos 1..6 in order, to 0xFE
 *
 * Any other first byte is skipped: the document's dispatch has no default branch. Every
 * byte the servos send goes into one buffer, forwarded to the PC 8 bytes at a time (a
 * position read's status), so the servos must answer at status return level 1.
 *
 * The half-duplex bus carries one exchange at a time: after a READ or WRITE the next
 * command waits (its bytes stay in the PC link) until the servo's status is in or the
 * bus has been quiet for the bridge's default reply timeout, so a reply is never talked
 * over. The document's board has no command for the prismatic axis: legacy mode switches
 * the torque on at power-up (the gripper pulses from the start, as the document's
 * firmware does), so the axis holds the length it had at power-up.
 */
#include "legacy.h"

#include "bridge.h"
#include "gripper.h"
#include "hal.h"
#include "protocol.h"
#include "table.h"

#define SERVOS 6u
#define RECORD 4u                   /* goal L, H, speed L, H */
#define GOAL_ADDRESS 0x1Eu
#define POSITION_ADDRESS 0x24u
#define POSITION_LENGTH 2u
#define GRIPPER_COMMAND 0x07u
#define SYNC_COMMAND 0x08u
#define GRIPPER_START 90u           /* degrees at power-up */
#define CHUNK 8u                    /* the main loop forwards servo bytes 8 at a time */
#define READ_STATUS 8u              /* bytes of a position read's status */
#define WRITE_STATUS 6u             /* bytes of a write's status (level 2) */

static struct {
    uint8_t command;                /* the command byte collecting its parameters, 0: none */
    uint8_t need;                   /* parameter bytes it takes */
    uint8_t have;
    uint8_t payload[SERVOS * RECORD];
    uint8_t fifo[CHUNK];            /* servo bytes not yet forwarded */
    uint8_t held;
    uint8_t expect;                 /* status bytes awaited before the next command, 0: none */
    uint32_t heard_at;              /* us of the last byte sent or heard in the exchange */
    uint8_t packet[PROTO_MAX_PACKET];
    uint8_t params[2 + SERVOS * (1 + RECORD)];
} lg;

/* Parameter bytes command byte c takes, or -1 if c starts no command. */
static int payload_of(uint8_t c)
{
    if (c >= 'P' && c <= 'U')
        return 0;
    if (c >= 1 && c <= SERVOS)
        return RECORD;
    if (c == GRIPPER_COMMAND)
        return 1;
    if (c == SYNC_COMMAND)
        return SERVOS * RECORD;
    return -1;
}

static void send(uint8_t id, uint8_t code, uint8_t n, uint8_t expect)
{
    uint16_t len = proto_encode(lg.packet, id, code, lg.params, n);
    bridge_send(lg.packet, len);
    lg.expect = expect;
    lg.heard_at = hal_micros();     /* the packet has left: the servo's turn */
}

static void sync_write(void)
{
    uint8_t k, j, *p = lg.params;
    *p++ = GOAL_ADDRESS;
    *p++ = RECORD;
    for (k = 0; k < SERVOS; k++) {
        *p++ = (uint8_t)(k + 1);
        for (j = 0; j < RECORD; j++)
            *p++ = lg.payload[k * RECORD + j];
    }
    send(PROTO_BROADCAST, INST_SYNC_WRITE, (uint8_t)(p - lg.params), 0);
}

static void run(uint8_t c)
{
    uint8_t j;
    if (c >= 'P' && c <= 'U') {
        lg.params[0] = POSITION_ADDRESS;
        lg.params[1] = POSITION_LENGTH;
        send((uint8_t)(c - 'P' + 1), INST_READ, 2, READ_STATUS);
    } else if (c >= 1 && c <= SERVOS) {
        lg.params[0] = GOAL_ADDRESS;
        for (j = 0; j < RECORD; j++)
            lg.params[1 + j] = lg.payload[j];
        send(c, INST_WRITE, 1 + RECORD, WRITE_STATUS);
    } else if (c == GRIPPER_COMMAND) {
        table_mem[REG_GRIPPER_GOAL] = lg.payload[0];
        gripper_update();
    } else {
        sync_write();
    }
}

/* One byte from the PC into the command reader; a completed command runs. */
static void feed(uint8_t byte)
{
    int need;
    if (!lg.command) {
        need = payload_of(byte);
        if (need < 0)
            return;                 /* starts no command: skipped */
        lg.command = byte;
        lg.need = (uint8_t)need;
        lg.have = 0;
    } else if (lg.have < sizeof lg.payload) {
        lg.payload[lg.have++] = byte;
    }
    if (lg.have >= lg.need) {
        uint8_t c = lg.command;
        lg.command = 0;
        run(c);
    }
}

/* Servo bytes into the buffer, out to the PC 8 at a time; the exchange's end. */
static void listen(uint32_t now_us)
{
    int b;
    while ((b = hal_bus_read()) >= 0) {
        if (lg.held < CHUNK)
            lg.fifo[lg.held++] = (uint8_t)b;
        if (lg.held == CHUNK) {
            hal_pc_write(lg.fifo, CHUNK);
            lg.held = 0;
        }
        if (lg.expect) {
            lg.expect--;
            lg.heard_at = now_us;
        }
    }
    if (lg.expect && now_us - lg.heard_at >= BRIDGE_DEFAULT_TIMEOUT_US)
        lg.expect = 0;              /* no (more) reply: the bus is free */
}

void legacy_init(void)
{
    lg.command = lg.need = lg.have = 0;
    lg.held = lg.expect = 0;
    /* the document's board has no torque command: the gripper pulses from power-up */
    table_mem[REG_TORQUE_ENABLE] = 1;
    table_mem[REG_GRIPPER_GOAL] = GRIPPER_START;
    gripper_update();
}

void legacy_step(uint32_t now_us)
{
    int b;
    listen(now_us);
    while (!lg.expect && (b = hal_pc_read()) >= 0)
        feed((uint8_t)b);
}

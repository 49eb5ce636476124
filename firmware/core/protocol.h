/*
 * Dynamixel Protocol 1.0 framing, as bytes: a streaming decoder and the encoders.
 *
 * Packet: FF FF ID LEN CODE P1..Pn CK, LEN = n + 2, CK = ~(ID + LEN + CODE + sum P) & 0xFF;
 * CODE is the instruction (instruction packets) or the error byte (status packets).
 * The longest packet is 259 bytes (LEN 255).
 *
 * The decoder resynchronises exactly as armlab.bus.protocol.Decoder does: it skips bytes
 * until FF FF; on FF FF FF the header starts one byte later; a LEN below 2 drops the two
 * header bytes; a bad checksum drops one byte and hunts again in what it holds (no reply:
 * a servo that cannot frame a packet stays quiet). A partial packet whose last byte is
 * older than 100 ms is dropped (decoder_expire), as a servo does.
 */
#ifndef ARMLAB_PROTOCOL_H
#define ARMLAB_PROTOCOL_H

#include <stdbool.h>
#include <stdint.h>

#define PROTO_MAX_PACKET 259u           /* FF FF ID LEN(255) ... CK */
#define PROTO_MAX_PARAMS 253u           /* LEN - 2 */
#define PROTO_BROADCAST 0xFEu
#define PROTO_STALL_US 100000u          /* a partial packet older than this is dropped */

enum proto_instruction {
    INST_PING = 0x01, INST_READ = 0x02, INST_WRITE = 0x03, INST_REG_WRITE = 0x04,
    INST_ACTION = 0x05, INST_RESET = 0x06, INST_SYNC_WRITE = 0x83, INST_BULK_READ = 0x92
};

struct packet {
    uint8_t id;
    uint8_t code;                       /* instruction, or a status's error byte */
    uint8_t n;                          /* parameter bytes */
    uint8_t params[PROTO_MAX_PARAMS];
};

struct decoder {
    uint16_t len;                       /* bytes held that do not yet form a packet */
    uint16_t end;                       /* the held header's packet length once checked
                                           (FF FF, ID not FF, LEN >= 2); 0: not checked */
    uint8_t sum;                        /* while end != 0: buf[2..min(len, end)) summed */
    uint32_t last_us;                   /* when the last byte was pushed */
    uint32_t skipped;                   /* bytes discarded while hunting */
    uint32_t bad_checksums;
    uint8_t buf[PROTO_MAX_PACKET];      /* last: the fields above sit at small offsets,
                                           which the AVR reaches in one instruction */
};

uint8_t proto_checksum(const uint8_t *body, uint16_t n);   /* ~sum & 0xFF of the body */

void decoder_init(struct decoder *d);
/* One received byte at now_us. Call decoder_next until it returns false before the next
 * push: a push never overflows then (the buffer holds less than one whole packet). */
void decoder_push(struct decoder *d, uint8_t byte, uint32_t now_us);
bool decoder_next(struct decoder *d, struct packet *out);  /* the next whole packet */

/* The fast path for a byte that leaves the hunt's verdict as it was: inside a packet
 * whose header is checked and which the byte does not complete, or a header's next byte
 * (FF, FF, an ID, a LEN of 2 or more), or a stray byte before any header (skipped).
 * True: done (decoder_next would return false; the caller keeps last_us). False
 * (nothing done): push it with decoder_push, then call decoder_next. */
bool decoder_append(struct decoder *d, uint8_t byte);
/* Drop a partial packet whose last byte is older than PROTO_STALL_US; true if dropped. */
bool decoder_expire(struct decoder *d, uint32_t now_us);
void decoder_reset(struct decoder *d);

/* Encode into out (PROTO_MAX_PACKET bytes); returns the packet's length. */
uint16_t proto_encode(uint8_t *out, uint8_t id, uint8_t code, const uint8_t *params,
                      uint8_t n);

#endif

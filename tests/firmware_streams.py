"""Seeded byte streams from a host to the controller board, for the firmware's differential
test: every instruction the board knows (and some it does not), valid and invalid, to
the board's ID, to other IDs and to broadcast, mixed with bad checksums, garbage, headers
with impossible lengths, and cut into chunks anywhere.

A stream is a function of ``(seed, index, axis, stalls)`` alone (``random.Random``), so a
failing stream is rebuilt from its index. Two restrictions keep both sides' futures the
same, and are stated here because they are deliberate:

- the baud-rate register is only ever written 1 (the bus's own rate, 1 Mbps) or 255
  (refused, out of range): after a real change the Python device stops hearing the bus
  while the firmware goes on listening at the new rate (its own test covers that);
- with the axis fitted, a READ never returns the live axis registers (36..41 and 46:
  the sensor's reading, the motor's speed, moving), which come from the sensor and the
  control loop on one side and from the closed-form motion on the other.
"""

from __future__ import annotations

import itertools
import random
from dataclasses import dataclass

from armlab.bus.control_table import BOARD_ID, board_table
from armlab.bus.protocol import BROADCAST_ID, Instruction, checksum

__all__ = ["LIVE_AXIS", "Stream", "legacy_stream", "stream"]

TABLE = board_table()
SIZE = TABLE.size
WRITABLE = tuple(r for r in TABLE.registers if r.writable)
LIVE_AXIS = frozenset((36, 37, 38, 39, 40, 41, 46))
ADDR_ID, ADDR_BAUD = 3, 4
BAUD_SAFE = (1, 255)              # the bus's own rate, or a refused value
NEW_IDS = (7, 42, 101)            # IDs a stream may move the board to
OTHER_IDS = (0, 1, 2, 3, 4, 5, 6, 7, 42, 99, 101, 200, 253)
STALL_CHANCE = 0.04               # per chunk boundary, in the streams with stalls

_PING, _READ, _WRITE = int(Instruction.PING), int(Instruction.READ), int(Instruction.WRITE)
_REG_WRITE, _ACTION, _RESET = (int(Instruction.REG_WRITE), int(Instruction.ACTION),
                               int(Instruction.RESET))
_SYNC_WRITE, _BULK_READ = int(Instruction.SYNC_WRITE), int(Instruction.BULK_READ)


@dataclass(frozen=True)
class Stream:
    """The chunks the host writes, in order; ``stalls``: indices of the chunks that come
    after a pause longer than the 100 ms a partial packet survives."""

    chunks: tuple[bytes, ...]
    stalls: frozenset[int]

    @property
    def data(self) -> bytes:
        return b"".join(self.chunks)

    def describe(self) -> str:
        """One line per chunk, hex, stalls marked: what a failure prints."""
        return "\n".join(f"  {'(stall) ' if i in self.stalls else ''}{c.hex(' ')}"
                         for i, c in enumerate(self.chunks))


def frame(servo_id: int, code: int, params: bytes) -> bytes:
    """Any packet, even one the encoders refuse (LEN is taken modulo 256 by the caller)."""
    body = bytes((servo_id, (len(params) + 2) & 0xFF, code)) + params
    return b"\xff\xff" + body + bytes((checksum(body),))


class _Random(random.Random):
    """``random.Random`` with a cheaper ``randint`` (a stream draws hundreds)."""

    def randint(self, a: int, b: int) -> int:
        return a + int(self.random() * (b - a + 1))


class _Writer:
    """The packets of one stream; ``ids`` are the IDs the board may have by now."""

    def __init__(self, rng: _Random, axis: bool):
        self.rng = rng
        self.axis = axis
        self.ids = [BOARD_ID]
        self.next = b""             # a packet that must follow the last one

    # -- addresses ----------------------------------------------------------------------
    def target(self) -> int:
        r = self.rng.random()
        if r < 0.72:
            return BOARD_ID if r < 0.55 else self.rng.choice(self.ids)
        return BROADCAST_ID if r < 0.85 else self.rng.choice(OTHER_IDS)

    def value(self, lo: int, hi: int) -> int:
        """Mostly inside [lo, hi], often at its edges, sometimes just outside."""
        rng = self.rng
        r = rng.random()
        if r < 0.55:
            return rng.randint(lo, hi)
        if r < 0.8:
            return rng.choice((lo, hi))
        return rng.choice((lo - 1, hi + 1, rng.randint(0, 0xFFFF)))

    def registers(self) -> tuple[int, bytes]:
        """A run of 1..3 writable registers (or a random range): address, data."""
        rng = self.rng
        if rng.random() < 0.2:
            address = rng.choice((rng.randint(0, SIZE + 2), rng.randint(0, 255)))
            return address, rng.randbytes(rng.randint(1, 8))
        k = rng.randrange(len(WRITABLE))
        regs = WRITABLE[k:k + rng.randint(1, 3)]
        address = regs[0].address
        data = bytearray(b"\0" * (regs[-1].end - address))
        for reg in regs:
            assert reg.lo is not None and reg.hi is not None
            v = self.value(reg.lo, reg.hi) & (0xFF if reg.size == 1 else 0xFFFF)
            data[reg.address - address:reg.end - address] = v.to_bytes(reg.size, "little")
        if rng.random() < 0.15:          # one byte of a two-byte register, or one less
            if rng.random() < 0.5:
                address, data = address + 1, data[1:]
            else:
                data = data[:-1]
        return address, bytes(data) or b"\0"

    def safe(self, address: int, data: bytes) -> bytes:
        """Keep the baud at 1 Mbps (module docstring); note the IDs the board may take."""
        out = bytearray(data)
        if address <= ADDR_BAUD < address + len(out):
            out[ADDR_BAUD - address] = self.rng.choice(BAUD_SAFE)
        if address <= ADDR_ID < address + len(out):
            v = out[ADDR_ID - address]
            if v <= 253 and v != BOARD_ID and v not in NEW_IDS:     # > 253 is refused
                v = BOARD_ID if self.rng.random() < 0.5 else self.rng.choice(NEW_IDS)
            if v in NEW_IDS and v not in self.ids:
                self.ids.append(v)
            out[ADDR_ID - address] = v
        return bytes(out)

    # -- instructions -------------------------------------------------------------------
    def ping(self, to: int) -> bytes:
        extra = b"\x01" if self.rng.random() < 0.1 else b""
        return frame(to, _PING, extra)

    def read(self, to: int) -> bytes:
        rng = self.rng
        r = rng.random()
        if r < 0.08:
            return frame(to, _READ, rng.randbytes(rng.choice((0, 1, 3))))
        while True:
            if r < 0.75:
                address = rng.randint(0, SIZE - 1)
                count = rng.randint(1, SIZE - address)
            else:
                address, count = rng.randint(0, 255), rng.choice((0, 1, 2, 60, 255))
            if not self.axis or address + count > SIZE or count == 0 or not (
                    LIVE_AXIS & set(range(address, address + count))):
                return frame(to, _READ, bytes((address, count)))
            r = rng.random()

    def setting(self) -> tuple[int, bytes]:
        """A write that changes how the board behaves: its ID, lock, status return level,
        return delay, torque, the axis' limits narrowed (then a goal meets ANGLE_LIMIT)."""
        rng = self.rng
        k = rng.randrange(6)
        if k == 5:
            return 3, bytes((rng.choice(NEW_IDS),))     # safe() notes it
        if k == 0:
            return 47, b"\x01"
        if k == 1:
            return 16, bytes((rng.randint(0, 3),))
        if k == 2:
            return 5, bytes((rng.randint(0, 254),))
        if k == 3:
            return 24, bytes((rng.randint(0, 1),))
        lower, upper = sorted((rng.randint(200, 2000), rng.randint(200, 2000)))
        goal = rng.choice((lower - 1, upper + 1, rng.randint(200, 2000)))
        self.next = frame(BOARD_ID, _WRITE, bytes((30,)) + goal.to_bytes(2, "little"))
        return 6, lower.to_bytes(2, "little") + upper.to_bytes(2, "little")

    def write(self, to: int, code: int = _WRITE) -> bytes:
        rng = self.rng
        r = rng.random()
        if r < 0.06:
            return frame(to, code, rng.randbytes(rng.randint(0, 1)))
        if r < 0.3:
            address, data = self.setting()
        else:
            address, data = self.registers()
        return frame(to, code, bytes((address,)) + self.safe(address, data))

    def action(self, to: int) -> bytes:
        return frame(to, _ACTION, b"\x00" if self.rng.random() < 0.1 else b"")

    def reset(self, to: int) -> bytes:
        return frame(to, _RESET, b"\x00" if self.rng.random() < 0.15 else b"")

    def sync_write(self) -> bytes:
        rng = self.rng
        if rng.random() < 0.12:           # malformed: too short, L = 0, a ragged tail
            bad = (bytes((30,)), bytes((30, 0, BOARD_ID)),
                   bytes((30, 2, BOARD_ID, 1, 2, 5, 1)))
            return frame(BROADCAST_ID, _SYNC_WRITE, rng.choice(bad))
        address, data = self.registers()
        ids = rng.sample((BOARD_ID, *self.ids[1:], 1, 2, 3, 4, 5, 6), rng.randint(1, 4))
        params = bytearray((address & 0xFF, len(data)))
        for servo_id in ids:
            part = data if rng.random() < 0.6 else rng.randbytes(len(data))
            params += bytes((servo_id,)) + self.safe(address, part)
        return frame(BROADCAST_ID, _SYNC_WRITE, bytes(params[:253]))

    def bulk_read(self, to: int) -> bytes:
        rng = self.rng
        items = bytearray((0,))
        for servo_id in rng.sample((BOARD_ID, 1, 2, 3), rng.randint(1, 3)):
            items += bytes((rng.randint(1, 4), servo_id, rng.randint(0, 50)))
        return frame(to, _BULK_READ, bytes(items))

    def unknown(self, to: int) -> bytes:
        code = self.rng.choice((0x00, 0x07, 0x08, 0x55, 0x83, 0xFF))
        return frame(to, code, self.rng.randbytes(self.rng.randint(0, 3)))

    # -- not packets --------------------------------------------------------------------
    def damaged(self) -> bytes:
        """A valid packet with one byte changed (mostly the checksum)."""
        p = bytearray(self.packet())
        k = len(p) - 1 if self.rng.random() < 0.6 else self.rng.randrange(2, len(p))
        p[k] ^= self.rng.randint(1, 255)
        return bytes(p)

    def garbage(self) -> bytes:
        rng = self.rng
        return bytes(0xFF if b < 77 else b for b in rng.randbytes(rng.randint(1, 24)))

    def odd_header(self) -> bytes:
        """FF FF FF, LEN 0/1, LEN longer than what follows, the longest packet."""
        rng = self.rng
        r = rng.random()
        if r < 0.25:
            return b"\xff" + self.packet()
        if r < 0.45:
            return bytes((0xFF, 0xFF, BOARD_ID, rng.randint(0, 1)))
        if r < 0.75:
            return bytes((0xFF, 0xFF, BOARD_ID, rng.randint(200, 255), _WRITE))
        code = rng.choice((_WRITE, _READ, _SYNC_WRITE))
        return frame(BOARD_ID if code != _SYNC_WRITE else BROADCAST_ID, code,
                     rng.randbytes(253))

    def packet(self) -> bytes:
        rng = self.rng
        r = rng.random()
        if r < 0.32:
            return self.write(self.target(), _WRITE if rng.random() < 0.75 else _REG_WRITE)
        if r < 0.52:
            return self.read(self.target())
        if r < 0.60:
            return self.ping(self.target())
        if r < 0.68:
            return self.action(self.target())
        if r < 0.71:
            return self.reset(self.target())
        if r < 0.86:
            return self.sync_write()
        if r < 0.92:
            return self.bulk_read(rng.choice((BROADCAST_ID, BOARD_ID)))
        return self.unknown(self.target())

    def item(self) -> bytes:
        if self.next:
            out, self.next = self.next, b""
            return out
        r = self.rng.random()
        if r < 0.80:
            return self.packet()
        if r < 0.88:
            return self.damaged()
        if r < 0.95:
            return self.garbage()
        return self.odd_header()


def _chunks(rng: _Random, data: bytes) -> tuple[bytes, ...]:
    """Cut anywhere: whole, a few random cuts, or byte by byte for a short stretch."""
    r = rng.random()
    if r < 0.25 or len(data) < 2:
        return (data,)
    if r < 0.9:
        cuts = sorted(rng.sample(range(1, len(data)), min(len(data) - 1, rng.randint(1, 6))))
    else:
        start = rng.randrange(len(data))
        cuts = list(range(max(start, 1), min(start + 12, len(data))))
    edges = [0, *cuts, len(data)]
    return tuple(data[a:b] for a, b in itertools.pairwise(edges) if b > a)


def stream(seed: int, index: int, *, axis: bool, stalls: bool) -> Stream:
    """Stream number ``index`` of the sequence ``seed`` (module docstring)."""
    rng = _Random(seed * 1_000_003 + index * 2 + (1 if axis else 0))
    writer = _Writer(rng, axis)
    data = b"".join(writer.item() for _ in range(rng.randint(1, 8)))
    chunks = _chunks(rng, data)
    paused = frozenset(i for i in range(1, len(chunks))
                       if stalls and rng.random() < STALL_CHANCE)
    return Stream(chunks, paused)


# -- the legacy byte protocol ('P'..'U', 0x01..0x08) ------------------------------------

def _legacy_command(rng: _Random) -> bytes:
    """One command of the founding document's protocol, or a byte that starts none."""
    r = rng.random()
    if r < 0.4:
        return bytes((rng.choice(b"PQRSTU"),))
    if r < 0.65:
        return bytes((rng.randint(1, 6),)) + _record(rng)
    if r < 0.75:
        return bytes((7, rng.randint(0, 180) if rng.random() < 0.9 else rng.randint(181, 255)))
    if r < 0.9:
        return b"\x08" + b"".join(_record(rng) for _ in range(6))
    return bytes((rng.choice((0x00, 0x09, 0x41, 0x4F, 0x56, 0xFF)),))


def _record(rng: _Random) -> bytes:
    """Goal L, H, speed L, H: inside 0..1023 mostly, anything sometimes."""
    if rng.random() < 0.15:
        return rng.randbytes(4)
    return rng.randint(0, 1023).to_bytes(2, "little") + rng.randint(0, 1023).to_bytes(2, "little")


def legacy_stream(seed: int, index: int) -> Stream:
    """Legacy stream number ``index`` of the sequence ``seed``: 1..10 commands, cut
    anywhere (no stalls: the protocol has no timeout)."""
    rng = _Random(seed * 1_000_003 + index * 2 + 1_000_000_000)
    data = b"".join(_legacy_command(rng) for _ in range(rng.randint(1, 10)))
    return Stream(_chunks(rng, data), frozenset())

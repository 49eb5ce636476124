"""The firmware's C core against armlab's Python board device, byte for byte.

The same seeded streams (tests/firmware_streams.py: every instruction, valid and not, to
the board, to other IDs and to broadcast, bad checksums, garbage, impossible lengths, cut
into chunks anywhere) go into

- the C core on the mock machine (``make -C firmware lib``, tests/firmware_lib.py), fresh
  from power-up for every stream, and
- a fresh :class:`~armlab.bus.sim.bus.SimBus` holding only the board at ID 100 (the model's
  joints stripped of their servos), unpaced, on a virtual clock,

and what each sends the PC must be the same bytes. What the C board puts on the servo bus
must be the bytes of every whole packet addressed to another ID or to broadcast, in order
(nobody answers there: a bridged instruction ends in the reply timeout).

The two machines start alike, honestly: the Python board programs its EEPROM (limits,
gripper pulses) from the model at power-up; the C board reads its EEPROM from NV storage,
so the mock's NV is programmed with the Python board's EEPROM bytes first, as a host
programs a real board; the supply reads the model's supply voltage on both.

Two boards: without the axis (the PUMA's: every register deterministic) and with it (the
SCARA's). With the axis, the Python clock is frozen (the closed-form axis never moves)
and, BY DESIGN, no stream reads the live axis registers 36..41 and 46 (the sensor's
length and echo, the motor's speed, moving): they come from the mock's echo and the PI
loop on one side and from the noisy closed-form sensor on the other, and the axis is
tested in the loop instead. Its goal register starts at the present length on both: the
Python axis is put at 34.3 mm and the mock's echo is 200 µs (200 × 343 / 2 / 100 = 343
tenths of a mm); the firmware sets it from its first reading, which it is let take
before the host's first byte. Streams with a stall (a pause over 100 ms that drops a partial packet)
run on the board without the axis.

The baud rate is the one thing the two do not share: the Python device stops hearing the
bus after a change, the firmware switches both its links and goes on. The random
streams keep the baud at 1 Mbps; the change has its own test.
"""

from __future__ import annotations

import dataclasses
import time
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass

import pytest

from armlab.bus.control_table import BOARD_ID
from armlab.bus.protocol import (
    BROADCAST_ID,
    Decoder,
    ErrorBit,
    Packet,
    encode_ping,
    encode_read,
    encode_status,
    encode_write,
    le16,
)
from armlab.bus.sim.board import board_axis
from armlab.bus.sim.bus import STALL_TIMEOUT, SimBus
from armlab.bus.sim.clock import VirtualClock
from armlab.bus.sim.options import SimOptions
from armlab.model import RobotModel, load_model
from firmware_lib import FIRMWARE, LIB_PATH, MockBoard, nv_image
from firmware_streams import LIVE_AXIS, Stream, stream
from firmware_testutils import build

SEED = 13
FAST_STREAMS = 1000          # per board: the unmarked run, 2 000 streams
FULL_STREAMS = 50_000        # per board: the slow run, 100 000 streams
AXIS_LENGTH = 0.0343         # m: the SCARA's axis at power-up
ECHO_US = 200                # the mock's echo for that length
REPLY_TIMEOUT_US = 2000      # the C bridge's wait for a status that never comes
GAP_US = 1000                # between chunks (well under the 100 ms a partial survives)
STALL_US = 200_000           # a stall (well over 100 ms)
SHOWN = 3                    # mismatches printed in full


def servoless(model: RobotModel) -> RobotModel:
    """``model`` with no servo on any joint: its SimBus holds the board alone."""
    joints = tuple(dataclasses.replace(j, servo=None) for j in model.joints)
    return dataclasses.replace(model, joints=joints)


@dataclass(frozen=True)
class Side:
    """What one machine sent: to the PC, and onto the servo bus."""

    pc: bytes
    bus: bytes


class Reference:
    """The Python side of one board (module docstring)."""

    def __init__(self, model: RobotModel):
        self.model = servoless(model)
        axis = board_axis(self.model)
        self.axis = axis is not None
        self.pose = self.model.home.copy()
        if axis is not None:
            self.pose[axis] = AXIS_LENGTH
        board = self.simbus(VirtualClock()).devices[BOARD_ID]
        self.eeprom = bytes(board.mem[:24])
        self.supply_dv = round(self.model.supply_voltage * 10)

    def simbus(self, clock: VirtualClock) -> SimBus:
        return SimBus(self.model, clock=clock, pose=self.pose, options=SimOptions("ideal"))

    def run(self, s: Stream) -> tuple[Side, bool]:
        """The replies to ``s``; False when a packet framed by accident reads live axis
        registers (the stream is not compared: module docstring)."""
        clock = VirtualClock()
        bus = self.simbus(clock)
        decoder, last = Decoder(), float("-inf")
        pc: list[bytes] = []
        packets: list[Packet] = []
        for i, chunk in enumerate(s.chunks):
            if not self.axis:
                clock.advance((GAP_US + (STALL_US if i in s.stalls else 0)) * 1e-6)
            now = clock.now()
            if decoder.pending and now - last > STALL_TIMEOUT:    # as the SimBus frames
                decoder.reset()
            last = now
            done = decoder.feed(chunk)
            pc += [r.data for r in bus.transact(chunk)]
            packets += done
        if any(map(_names_an_id, packets)):
            forwarded = self._forwarded(packets)
        else:
            forwarded = [p.raw() for p in packets if p.id != BOARD_ID]
        comparable = not (self.axis and any(map(self._reads_live, packets)))
        return Side(b"".join(pc), b"".join(forwarded)), comparable

    def _forwarded(self, packets: list[Packet]) -> list[bytes]:
        """The board's ID may have changed: replay the packets one by one to know, for
        each, the ID the board had when it came (the bridge forwards what is not for it)."""
        bus = self.simbus(VirtualClock())
        board = bus.devices[BOARD_ID]
        out = []
        for p in packets:
            raw = p.raw()
            if p.id != board.id:
                out.append(raw)
            bus.transact(raw)
        return out

    @staticmethod
    def _reads_live(p: Packet) -> bool:
        if p.code != 0x02 or len(p.params) != 2 or p.id == BROADCAST_ID:
            return False
        start, count = p.params
        return count > 0 and start + count <= 48 and bool(
            LIVE_AXIS & set(range(start, start + count)))


def _names_an_id(p: Packet) -> bool:
    """A WRITE, REG_WRITE or SYNC_WRITE whose range covers the ID register (3)."""
    params = p.params
    if p.code in (0x03, 0x04) and params:
        return params[0] <= 3 < params[0] + len(params) - 1
    return p.code == 0x83 and len(params) >= 2 and params[0] <= 3 < params[0] + params[1]


def c_side(board: MockBoard, ref: Reference, s: Stream) -> Side:
    """The C core from power-up through ``s``, a step per chunk. While a status waits out
    its return delay or a bridged packet its reply timeout, the board leaves the PC's next
    bytes in the link, as the real one does; in a stall it runs a step every 5 ms, so what
    was queued is read early and the partial packet it leaves ages past 100 ms, as on the
    Python side; at the end it runs until nothing is pending."""
    board.power_up(axis=ref.axis, nv=nv_image(ref.eeprom), supply_dv=ref.supply_dv,
                   echo_us=ECHO_US, reply_timeout_us=REPLY_TIMEOUT_US)
    if ref.axis:
        board.boot(ECHO_US + 100)       # its goal register is set by the first reading
    for i, chunk in enumerate(s.chunks):
        if i in s.stalls:
            board.pause(STALL_US)
        board.pc_feed(chunk)
        board.step()
        board.advance(GAP_US)
    board.drain()
    return Side(board.pc_take(), board.bus_take())


def first_difference(a: bytes, b: bytes) -> int:
    return next((k for k, (x, y) in enumerate(zip(a, b, strict=False)) if x != y),
                min(len(a), len(b)))


def report(index: int, s: Stream, py: Side, c: Side) -> str:
    lines = [f"stream {index} (seed {SEED}):", s.describe()]
    for name, a, b in (("PC", py.pc, c.pc), ("bus", py.bus, c.bus)):
        if a != b:
            lines += [f" {name}: first difference at byte {first_difference(a, b)}",
                      f"  python: {a.hex(' ')}", f"  C:      {b.hex(' ')}"]
    return "\n".join(lines)


BOARDS = {"no-axis": "puma", "axis": "scara"}
ERROR_BITS = tuple((bit.name or "", int(bit)) for bit in ErrorBit)


@pytest.fixture(scope="module")
def lib() -> Iterator[MockBoard]:
    yield MockBoard(build("lib") / LIB_PATH.relative_to(FIRMWARE))


def count_cases(seen: Counter[str], s: Stream, py: Side) -> None:
    """What the Python board did with ``s``: the statuses it sent (data, each error bit,
    from a new ID), what went to the servos, bad checksums, the longest packet, stalls."""
    for p in Decoder().feed(py.pc):
        seen["new ID" if p.id != BOARD_ID else "data" if p.params else "no data"] += 1
        for name, bit in ERROR_BITS:
            if p.code & bit:
                seen[name] += 1
    for p in Decoder().feed(py.bus):
        seen["broadcast" if p.id == BROADCAST_ID else "to a servo"] += 1
        seen["board's portion"] += (p.code == 0x83 and len(p.params) > 2
                                    and BOARD_ID in p.params[2::p.params[1] + 1])
    framing = Decoder()
    framing.feed(s.data)
    seen["bad checksum"] += framing.bad_checksums
    seen["longest packet"] += b"\xff\xff\x64\xff" in s.data or b"\xff\xff\xfe\xff" in s.data
    seen["stall"] += len(s.stalls)
    seen["byte by byte"] += sum(len(c) == 1 for c in s.chunks) > 5


def differential(lib: MockBoard, name: str, count: int, *, cases: bool = True) -> Counter[str]:
    """Compare ``count`` streams; what the Python board did with them (count_cases,
    unless ``cases`` is False)."""
    ref = Reference(load_model(BOARDS[name]))
    failures, skipped, seen = [], 0, Counter[str]()
    start = time.perf_counter()
    for index in range(count):
        s = stream(SEED, index, axis=ref.axis, stalls=not ref.axis)
        py, comparable = ref.run(s)
        c = c_side(lib, ref, s)
        if cases:
            count_cases(seen, s, py)
        if not comparable:
            skipped += 1
        elif py != c:
            failures.append(report(index, s, py, c))
    elapsed = time.perf_counter() - start
    print(f"\n{name}: {count} streams in {elapsed:.1f} s, {len(failures)} differ, "
          f"{skipped} not compared")
    assert skipped <= count // 1000, f"{skipped} streams framed a live-axis read"
    assert not failures, (f"{len(failures)} of {count} streams differ:\n"
                          + "\n".join(failures[:SHOWN]))
    return seen


@pytest.mark.parametrize("name", BOARDS)
def test_replies_are_byte_identical(lib: MockBoard, name: str) -> None:
    """The comparison, and the streams reach every case (at least 5 times each)."""
    seen = differential(lib, name, FAST_STREAMS)
    wanted = ["data", "no data", "new ID", "RANGE", "INSTRUCTION", "to a servo", "broadcast",
              "board's portion", "bad checksum", "longest packet", "byte by byte"]
    wanted += ["ANGLE_LIMIT"] if name == "axis" else ["stall"]
    assert {case: seen[case] for case in wanted if seen[case] < 5} == {}


@pytest.mark.slow
@pytest.mark.parametrize("name", BOARDS)
def test_replies_are_byte_identical_over_100_000_streams(lib: MockBoard, name: str) -> None:
    differential(lib, name, FULL_STREAMS, cases=False)


# --------------------------------------------------------------------------------------
# What the random streams leave out, tested alone
# --------------------------------------------------------------------------------------

def _power_up(lib: MockBoard, ref: Reference, nv: bytes | None) -> None:
    lib.power_up(axis=ref.axis, nv=nv, supply_dv=ref.supply_dv, echo_us=ECHO_US,
                 reply_timeout_us=REPLY_TIMEOUT_US)


def test_a_baud_change_switches_both_links_after_the_status(lib: MockBoard) -> None:
    """The baud change the random streams leave out (module docstring): both boards
    answer the WRITE of 3 (500 000 baud) alike, at the old rate; then the firmware's two
    links run at 500 000 baud and it answers there, while the Python device no longer
    hears its 1 Mbps bus. A broadcast change is forwarded to the servos first."""
    ref = Reference(load_model("puma"))
    py = ref.simbus(VirtualClock())
    change = encode_write(BOARD_ID, 4, b"\x03")
    (reply,) = py.transact(change)
    _power_up(lib, ref, nv_image(ref.eeprom))
    assert (lib.pc_baud(), lib.bus_baud()) == (1_000_000, 1_000_000)
    lib.pc_write(change)
    assert lib.pc_take() == reply.data == encode_status(BOARD_ID)
    assert (lib.pc_baud(), lib.bus_baud()) == (500_000, 500_000)
    assert py.transact(encode_ping(BOARD_ID)) == []
    lib.pc_write(encode_ping(BOARD_ID))
    assert lib.pc_take() == encode_status(BOARD_ID)
    broadcast = encode_write(BROADCAST_ID, 4, b"\x01")
    lib.pc_write(broadcast)
    assert lib.bus_take() == broadcast and lib.pc_take() == b""
    assert (lib.pc_baud(), lib.bus_baud()) == (1_000_000, 1_000_000)


def test_the_eeprom_a_host_programmed_is_the_boards(lib: MockBoard) -> None:
    """A model whose gripper pulses are not the factory's: the Python board programs them
    at power-up, the firmware reads them from NV storage, and the EEPROM reads alike;
    blank or damaged storage gives the factory values instead (so the alignment is real)."""
    base = load_model("puma")
    assert base.gripper is not None
    gripper = dataclasses.replace(base.gripper, pulse_range=(550.0, 2450.0))
    ref = Reference(dataclasses.replace(base, gripper=gripper))
    py = ref.simbus(VirtualClock())
    (eeprom,) = py.transact(encode_read(BOARD_ID, 0, 24))
    assert eeprom.data[5 + 10:5 + 14] == le16(550) + le16(2450)
    _power_up(lib, ref, nv_image(ref.eeprom))
    lib.pc_write(encode_read(BOARD_ID, 0, 24))
    assert lib.pc_take() == eeprom.data
    damaged = bytearray(nv_image(ref.eeprom))
    damaged[-1] ^= 1
    for nv in (None, bytes(damaged)):
        _power_up(lib, ref, nv)
        lib.pc_write(encode_read(BOARD_ID, 10, 4))
        assert lib.pc_take() == encode_status(BOARD_ID, 0, le16(600) + le16(2400))

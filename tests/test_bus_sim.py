"""The simulated bus speaks Protocol 1.0 as the manual says: its byte vectors, the control
table's semantics (ranges, read-only, lock, REG_WRITE/ACTION, RESET, status return
levels, broadcast), chunking, stalls and wire-time pacing (ROBOTIS's Protocol 1.0 manual)."""

from __future__ import annotations

import itertools
import random

import pytest

from armlab.bus.control_table import ControlTable
from armlab.bus.protocol import (
    BROADCAST_ID,
    Decoder,
    ErrorBit,
    Packet,
    encode_action,
    encode_bulk_read,
    encode_instruction,
    encode_ping,
    encode_read,
    encode_reg_write,
    encode_reset,
    encode_sync_write,
    encode_write,
    le16,
)
from armlab.bus.sim import Reply, SimBus, VirtualClock
from armlab.bus.sim.options import SimOptions
from armlab.errors import InputError
from armlab.model import load_model

PUMA = load_model("puma")


def hx(text: str) -> bytes:
    return bytes.fromhex(text)


def make(model: str = "puma", **kw: object) -> tuple[SimBus, VirtualClock]:
    clock = VirtualClock()
    return SimBus(load_model(model), clock=clock, **kw), clock  # type: ignore[arg-type]


def one(bus: SimBus, data: bytes) -> Packet:
    """The one status packet ``data`` gets back."""
    replies = bus.transact(data)
    assert len(replies) == 1, replies
    (packet,) = Decoder().feed(replies[0].data)
    return packet


def read(bus: SimBus, servo_id: int, address: int, count: int = 2) -> int:
    p = one(bus, encode_read(servo_id, address, count))
    assert p.code == 0, ErrorBit(p.code).describe()
    return p.value()


def error(bus: SimBus, data: bytes) -> ErrorBit:
    return one(bus, data).error


# --------------------------------------------------------------------------------------
# The manual's vectors
# --------------------------------------------------------------------------------------

def test_ping_vector() -> None:
    bus, _ = make()
    assert [r.data for r in bus.transact(hx("FF FF 01 02 01 FB"))] == [hx("FF FF 01 02 00 FC")]


def test_read_temperature_vector() -> None:
    bus, _ = make()
    assert bus.transact(hx("FF FF 01 04 02 2B 01 CC"))[0].data == hx("FF FF 01 03 00 20 DB")


def test_broadcast_write_vector_is_silent_and_applies() -> None:
    bus, _ = make("scara", board=False)
    assert bus.transact(hx("FF FF FE 04 03 03 01 F6")) == []
    assert sorted(d.id for d in bus.devices.values()) == [1, 1, 1]


def test_write_vector_sets_min_voltage() -> None:
    bus, _ = make()
    assert bus.transact(hx("FF FF 01 05 03 0C 64 AA DC"))[0].data == hx("FF FF 01 02 00 FC")
    assert read(bus, 1, 12, 1) == 100


def test_reg_write_and_action_vectors() -> None:
    bus, clock = make()
    assert read(bus, 1, 30) == 512
    assert error(bus, encode_write(1, 24, b"\x01")) == 0            # torque on
    assert bus.transact(hx("FF FF 01 05 04 1E F4 01 E2"))[0].data == hx("FF FF 01 02 00 FC")
    assert read(bus, 1, 44, 1) == 1 and read(bus, 1, 30) == 512      # not yet
    assert bus.transact(hx("FF FF FE 02 05 FA")) == []
    assert read(bus, 1, 44, 1) == 0 and read(bus, 1, 30) == 500
    clock.advance(1.0)
    assert read(bus, 1, 36) == 500


def test_reset_vector_answers_with_the_old_id_then_becomes_1() -> None:
    bus, _ = make()
    one(bus, encode_write(1, 3, b"\x00"))
    assert bus.transact(hx("FF FF 00 02 06 F7"))[0].data == hx("FF FF 00 02 00 FD")
    servo = bus.devices[1]
    assert servo.id == 1
    assert read(bus, 1, 8) == 1023        # factory angle limit, not the lab's


def test_sync_write_vector() -> None:
    """The manual's SYNC_WRITE: ID 0 → goal 0x010, speed 0x150; ID 1 → 0x220, 0x360."""
    bus, _ = make("scara")                      # three AX-12A over the full range
    one(bus, encode_write(2, 3, b"\x00"))
    assert bus.transact(hx("FF FF FE 0E 83 1E 04 00 10 00 50 01 01 20 02 60 03 67")) == []
    assert read(bus, 0, 30, 4) == 0x010 | 0x150 << 16
    assert read(bus, 1, 30, 4) == 0x220 | 0x360 << 16
    assert read(bus, 3, 30) == 512


def test_bulk_read_vector_answers_instruction_error_on_ax_rx() -> None:
    """MX servos would answer the data (FF FF 01 04 00 00 80 7A, ...); AX/RX do not know
    BULK_READ and answer the INSTRUCTION bit, in the order the packet lists them."""
    bus, _ = make()
    replies = bus.transact(hx("FF FF FE 09 92 00 02 01 1E 02 02 24 1D"))
    packets = [Decoder().feed(r.data)[0] for r in replies]
    assert [(p.id, p.error, p.params) for p in packets] == [
        (1, ErrorBit.INSTRUCTION, b""), (2, ErrorBit.INSTRUCTION, b"")]
    assert encode_bulk_read([(1, 0x1E, 2), (2, 0x24, 2)]) == hx(
        "FF FF FE 09 92 00 02 01 1E 02 02 24 1D")


# --------------------------------------------------------------------------------------
# Control-table semantics
# --------------------------------------------------------------------------------------

def test_power_up_registers() -> None:
    """A servo as it leaves the factory: the ideal servo's table, deliberately (the
    physical arm powers up held, below)."""
    bus, _ = make(options=SimOptions("ideal"))
    assert read(bus, 2, 0) == 64 and read(bus, 3, 0) == 28 and read(bus, 1, 0) == 12
    assert read(bus, 1, 4, 1) == 1                   # 1 Mbps: 2e6/(1+1)
    assert read(bus, 1, 6) == 0 and read(bus, 1, 8) == 1023     # ±150° = the full range
    # PUMA θ2 limits ±90° → 512 ∓ 90/(300/1023) = 205.1 / 818.9, rounded outward
    assert read(bus, 2, 6) == 205 and read(bus, 2, 8) == 819
    assert read(bus, 1, 30) == read(bus, 1, 36) == 512        # home: goal = present
    assert read(bus, 1, 34) == 1023                            # torque limit = max torque
    assert read(bus, 1, 42, 1) == 120                          # 12 V supply
    assert read(bus, 1, 24, 1) == 0 and read(bus, 1, 46, 1) == 0


@pytest.mark.parametrize(("power", "torque"), [("held", 1), ("limp", 0)])
def test_power_up_registers_of_the_physical_arm(power: str, torque: int) -> None:
    """Held: torque on at the power-up pose (goal = home), every joint at rest within
    margin + slope (1 + 32 units) of it; a joint on its goal is not moving, the loaded
    shoulder sagged beyond its margin of 1 is; limp: torque off, nothing moving."""
    bus, _ = make(options=SimOptions(power=power))
    for sid in range(1, 7):
        assert read(bus, sid, 24, 1) == torque and read(bus, sid, 30) == 512
        off = abs(read(bus, sid, 36) - 512)
        assert off <= 33
        if off == 0 or not torque:
            assert read(bus, sid, 46, 1) == 0
    assert read(bus, 2, 46, 1) == torque and (abs(read(bus, 2, 36) - 512) > 1) == torque
    assert read(bus, 1, 34) == 1023 and read(bus, 1, 6) == 0 and read(bus, 2, 8) == 819


def test_baud_register_follows_the_bus() -> None:
    bus, _ = make(baud=57600)
    assert read(bus, 1, 4, 1) == 34          # round(2e6/57600 - 1)
    with pytest.raises(InputError, match="baud rate 1000 is outside"):
        make(baud=1000)


def test_read_of_the_whole_table_and_past_its_end() -> None:
    bus, _ = make()
    p = one(bus, encode_read(1, 0, 50))
    assert p.code == 0 and len(p.params) == 50
    assert p.params[10] == p.params[19] == p.params[45] == 0   # reserved read 0
    for address, count in ((49, 2), (50, 1), (200, 10)):
        p = one(bus, encode_read(1, address, count))
        assert (p.error, p.params) == (ErrorBit.RANGE, b"")


@pytest.mark.parametrize("address, data", [
    (0, le16(13)),          # model number: read-only
    (36, le16(100)),        # present position: read-only
    (43, b"\x10"),          # present temperature
    (10, b"\x00"),          # reserved
    (19, b"\x00"),          # reserved
    (45, b"\x00"),          # reserved
    (16, b"\x03"),          # status return level 0..2
    (28, b"\x00"),          # compliance slope 1..254
    (30, le16(1024)),       # goal 0..1023
    (48, le16(31)),         # punch 32..1023
    (47, b"\x00"),          # lock: 1 only
    (49, b"\x00\x00"),      # runs past the table
])
def test_write_range_errors_write_nothing(address: int, data: bytes) -> None:
    bus, _ = make()
    servo = bus.devices[1]
    before = bytes(servo.mem)
    assert error(bus, encode_write(1, address, data)) == ErrorBit.RANGE
    assert bytes(servo.mem) == before


def test_a_write_is_all_or_nothing() -> None:
    bus, _ = make()
    servo = bus.devices[1]
    before = bytes(servo.mem)
    # LED on (fine) + compliance margins (fine) + slope 0 (out of range)
    assert error(bus, encode_write(1, 25, bytes((1, 2, 2, 0)))) == ErrorBit.RANGE
    assert bytes(servo.mem) == before
    assert error(bus, encode_write(1, 25, bytes((1, 2, 2, 64)))) == 0
    assert read(bus, 1, 25, 5) == int.from_bytes(bytes((1, 2, 2, 64, 32)), "little")


def _reference_write_error(table: ControlTable, mem: bytes, address: int,
                           data: bytes) -> ErrorBit:
    """The write rules of the spec, plainly: every byte in a writable register, every
    register touched in its range afterwards, 24..35 only while locked, the goal within
    the angle limits (unless both are 0)."""
    end = address + len(data)
    if end > table.size or (mem[47] and (address < 24 or end > 36)):
        return ErrorBit.RANGE
    new = bytearray(mem)
    new[address:end] = data
    touched = {table.by_address[a] for a in range(address, end)}
    for reg in touched:
        if reg is None or not reg.writable:
            return ErrorBit.RANGE
        value = int.from_bytes(new[reg.address:reg.end], "little")
        assert reg.lo is not None and reg.hi is not None
        if not reg.lo <= value <= reg.hi:
            return ErrorBit.RANGE
    goal, cw, ccw = (int.from_bytes(new[a:a + 2], "little") for a in (30, 6, 8))
    if table.register("goal_position") in touched and (cw or ccw) and not cw <= goal <= ccw:
        return ErrorBit.ANGLE_LIMIT
    return ErrorBit(0)


def test_write_validation_against_a_plain_reference() -> None:
    """Thousands of random writes: the simulator's fast checks = the manual's rules."""
    bus, _ = make()
    servo = bus.devices[2]                          # RX-64, angle limits 205..819
    table = servo.table
    rng = random.Random(4)
    baseline = bytes(servo.mem)
    for trial in range(5000):
        servo.mem[:] = baseline
        servo.mem[47] = trial % 7 == 0              # locked now and then
        before = bytes(servo.mem)
        address = rng.randrange(0, 52)
        data = bytes(rng.choice((0, 1, 2, 3, 32, 100, 200, 254, 255))
                     for _ in range(rng.randrange(1, 5)))
        expected = _reference_write_error(table, before, address, data)
        assert ErrorBit(servo.validate(address, data)) == expected, (address, data.hex())
        if not expected:
            after = bytearray(before)
            after[address:address + len(data)] = data
            servo.write(address, data, 0.0)
            assert servo.mem == after


def test_partial_two_byte_write_is_checked_as_the_new_value() -> None:
    bus, _ = make()
    assert error(bus, encode_write(1, 31, b"\x04")) == ErrorBit.RANGE     # 0x400 + low byte
    assert error(bus, encode_write(1, 30, b"\x10")) == 0                 # 0x210
    assert read(bus, 1, 30) == 0x210


def test_goal_outside_the_angle_limits() -> None:
    bus, _ = make()
    assert error(bus, encode_write(2, 30, le16(204))) == ErrorBit.ANGLE_LIMIT
    assert error(bus, encode_write(2, 30, le16(820))) == ErrorBit.ANGLE_LIMIT
    assert read(bus, 2, 30) == 512
    assert error(bus, encode_write(2, 30, le16(205) + le16(100))) == 0
    assert read(bus, 2, 30, 4) == 205 | 100 << 16


def test_lock_leaves_only_24_to_35_writable_until_power_cycle() -> None:
    """On the ideal servo, deliberately: a power cycle brings back the factory's RAM
    (torque off); the held physical arm's own power-up is pinned below."""
    bus, _ = make(options=SimOptions("ideal"))
    assert error(bus, encode_write(1, 47, b"\x01")) == 0
    assert error(bus, encode_write(1, 5, b"\x00")) == ErrorBit.RANGE     # EEPROM
    assert error(bus, encode_write(1, 48, le16(40))) == ErrorBit.RANGE   # punch
    assert error(bus, encode_write(1, 34, le16(500))) == 0
    assert error(bus, encode_write(1, 24, b"\x01")) == 0
    assert error(bus, encode_write(1, 35, b"\x01\x00")) == ErrorBit.RANGE  # runs to 36
    bus.power_cycle()
    assert read(bus, 1, 47, 1) == 0
    assert read(bus, 1, 34) == 1023 and read(bus, 1, 24, 1) == 0      # RAM back to defaults
    assert error(bus, encode_write(1, 5, b"\x00")) == 0


def test_power_cycle_of_the_held_arm_unlocks_it_and_holds_it_again() -> None:
    bus, _ = make()
    assert error(bus, encode_write(1, 47, b"\x01")) == 0
    assert error(bus, encode_write(1, 34, le16(500))) == 0
    assert error(bus, encode_write(1, 24, b"\x00")) == 0             # torque off, locked
    assert error(bus, encode_write(1, 5, b"\x00")) == ErrorBit.RANGE
    bus.power_cycle()
    assert read(bus, 1, 47, 1) == 0 and read(bus, 1, 34) == 1023
    assert read(bus, 1, 24, 1) == 1 and read(bus, 1, 30) == 512       # held at its goal
    assert error(bus, encode_write(1, 5, b"\x00")) == 0


def test_power_cycle_keeps_eeprom() -> None:
    bus, _ = make()
    one(bus, encode_write(1, 5, b"\x10"))
    one(bus, encode_write(1, 14, le16(800)))
    one(bus, encode_write(1, 25, b"\x01"))
    bus.power_cycle()
    assert read(bus, 1, 5, 1) == 0x10 and read(bus, 1, 25, 1) == 0
    assert read(bus, 1, 34) == 800            # torque limit = the new max torque


def test_reg_write_is_validated_when_registered() -> None:
    bus, _ = make()
    assert error(bus, encode_reg_write(1, 30, le16(2000))) == ErrorBit.RANGE
    assert read(bus, 1, 44, 1) == 0
    assert error(bus, encode_action(1)) == 0          # nothing registered: nothing happens
    assert read(bus, 1, 30) == 512


def test_action_to_one_servo_answers() -> None:
    bus, _ = make()
    one(bus, encode_reg_write(3, 25, b"\x01"))
    assert error(bus, encode_action(3)) == 0
    assert read(bus, 3, 25, 1) == 1 and read(bus, 3, 44, 1) == 0


def test_reset_restores_the_factory_table_and_baud() -> None:
    """An RX servo's factory baud is 57 600: after RESET it no longer hears 1 Mbps."""
    bus, _ = make()
    one(bus, encode_write(3, 5, b"\x00"))
    assert error(bus, encode_reset(3)) == 0
    servo = bus.devices[3]
    assert (servo.id, servo.value("baud_rate"), servo.value("return_delay")) == (1, 34, 250)
    assert not servo.listening
    replies = bus.transact(encode_ping(1))
    assert len(replies) == 1                  # only the AX-12A with ID 1 answers
    ax = bus.devices[1]
    assert error(bus, encode_reset(1)) == 0
    assert (ax.id, ax.listening) == (1, True)  # AX factory baud is 1 Mbps


@pytest.mark.parametrize("level, answered", [
    (0, {"ping"}), (1, {"ping", "read"}), (2, {"ping", "read", "write", "action"})])
def test_status_return_levels(level: int, answered: set[str]) -> None:
    bus, _ = make()
    bus.devices[1].mem[16] = level
    sent = {"ping": encode_ping(1), "read": encode_read(1, 36, 2),
            "write": encode_write(1, 25, b"\x01"), "action": encode_action(1)}
    got = {name for name, data in sent.items() if bus.transact(data)}
    assert got == answered


def test_writing_the_status_return_level_applies_to_its_own_reply() -> None:
    bus, _ = make()
    assert bus.transact(encode_write(1, 16, b"\x01")) == []
    assert len(bus.transact(encode_write(1, 16, b"\x02"))) == 1


def test_broadcast_is_never_answered() -> None:
    bus, _ = make()
    for data in (encode_ping(BROADCAST_ID), encode_read(BROADCAST_ID, 36, 2),
                 encode_write(BROADCAST_ID, 25, b"\x01"), encode_action(BROADCAST_ID)):
        assert bus.transact(data) == []
    assert all(d.value("led") == 1 for d in bus.devices.values())


@pytest.mark.parametrize("data", [
    encode_instruction(1, 0x01, b"\x00"),          # PING with a parameter
    encode_instruction(1, 0x02, b"\x24"),          # READ without a count
    encode_instruction(1, 0x02, b"\x24\x02\x00"),  # READ with three
    encode_instruction(1, 0x03, b"\x19"),          # WRITE with no data
    encode_instruction(1, 0x05, b"\x00"),          # ACTION with a parameter
    encode_instruction(1, 0x06, b"\x00"),          # RESET with a parameter
    encode_instruction(1, 0x07),                   # unknown (REBOOT is Protocol 2.0)
    encode_instruction(1, 0x92, b"\x00\x02\x01\x24"),  # BULK_READ to one ID
])
def test_malformed_instructions_answer_the_instruction_bit(data: bytes) -> None:
    bus, _ = make()
    before = bytes(bus.devices[1].mem)
    assert error(bus, data) == ErrorBit.INSTRUCTION
    assert bytes(bus.devices[1].mem)[:36] == before[:36]


def test_absent_id_is_silent_and_changed_id_answers() -> None:
    bus, _ = make()
    assert bus.transact(encode_ping(7)) == []
    one(bus, encode_write(6, 3, b"\x07"))
    assert one(bus, encode_ping(7)).id == 7
    assert bus.transact(encode_ping(6)) == []
    assert bus.devices[6].id == 7             # keyed by the construction ID


def test_board_answers_at_100() -> None:
    bus, _ = make()
    assert read(bus, 100, 0) == 2816
    assert one(bus, encode_ping(100)).id == 100
    bus, _ = make(board=False)
    assert bus.transact(encode_ping(100)) == []


def test_sync_write_moves_every_listed_servo_and_ignores_the_rest() -> None:
    bus, _ = make()
    data = {sid: le16(512 + 10 * sid) + le16(200) for sid in (1, 4, 5, 9)}
    assert bus.transact(encode_sync_write(30, 4, data)) == []
    for sid in (1, 4, 5):
        assert read(bus, sid, 30, 4) == (512 + 10 * sid) | 200 << 16
    assert read(bus, 6, 30) == 512
    # a malformed SYNC_WRITE (length does not divide) changes nothing
    bad = encode_instruction(BROADCAST_ID, 0x83, bytes((30, 2, 1, 0, 2, 2)))
    assert bus.transact(bad) == []
    assert read(bus, 1, 30) == 522


# --------------------------------------------------------------------------------------
# The byte stream
# --------------------------------------------------------------------------------------

STREAM = [encode_ping(1), encode_read(2, 36, 2), encode_write(3, 25, b"\x01"),
          encode_sync_write(30, 2, {1: le16(520), 2: le16(500)}), encode_read(1, 30, 4),
          b"\x00\x13", encode_ping(100), encode_read(3, 25, 1)]


def _replies(chunks: list[bytes]) -> list[bytes]:
    bus, _ = make()
    return [r.data for c in chunks for r in bus.transact(c)]


@pytest.mark.slow
def test_every_split_in_two_and_three_gives_the_same_replies() -> None:
    stream = b"".join(STREAM)
    whole = _replies([stream])
    assert len(whole) == 6
    for i in range(len(stream) + 1):
        assert _replies([stream[:i], stream[i:]]) == whole, i
    for i, j in itertools.combinations(range(0, len(stream) + 1, 3), 2):
        assert _replies([stream[:i], stream[i:j], stream[j:]]) == whole, (i, j)


def test_byte_by_byte_gives_the_same_replies() -> None:
    stream = b"".join(STREAM)
    assert _replies([bytes((b,)) for b in stream]) == _replies([stream])


def test_a_stalled_partial_packet_is_dropped_after_100_ms() -> None:
    bus, clock = make()
    ping = encode_ping(1)
    assert bus.transact(ping[:3]) == []
    clock.advance(0.099)
    assert len(bus.transact(ping[3:])) == 1     # within 100 ms: completes
    assert bus.transact(ping[:3]) == []
    clock.advance(0.101)
    assert bus.transact(ping[3:]) == []         # the stalled head was dropped
    assert len(bus.transact(ping)) == 1


def test_bad_checksum_is_silent() -> None:
    bus, _ = make()
    bad = bytearray(encode_ping(1))
    bad[-1] ^= 0xFF
    assert bus.transact(bytes(bad)) == []
    assert len(bus.transact(encode_ping(1))) == 1


# --------------------------------------------------------------------------------------
# Pacing at the wire time
# --------------------------------------------------------------------------------------

def test_unpaced_replies_are_due_now() -> None:
    bus, clock = make()
    clock.advance(3.0)
    assert bus.transact(encode_ping(1)) == [Reply(3.0, hx("FF FF 01 02 00 FC"))]


def test_paced_ping_at_1_mbps() -> None:
    """6 bytes out at 10 µs each, the return delay (250 × 2 µs), 6 bytes back."""
    bus, clock = make(pace=True)
    (reply,) = bus.transact(encode_ping(1))
    assert reply.at == pytest.approx(60e-6 + 500e-6 + 60e-6)
    clock.sleep_until(reply.at)
    (reply,) = bus.transact(encode_write(1, 5, b"\x00"))    # return delay 0 from now on
    clock.sleep_until(reply.at)
    t0 = clock.now()
    (reply,) = bus.transact(encode_read(1, 36, 2))
    assert reply.at - t0 == pytest.approx(80e-6 + 80e-6)


def test_pacing_serialises_the_wire() -> None:
    """Two READs sent at once: the second starts after the first reply (half duplex)."""
    bus, clock = make(pace=True, baud=57600)
    for sid in (1, 2):
        clock.sleep_until(bus.transact(encode_write(sid, 5, b"\x00"))[0].at)
    t0 = clock.now()
    bt = 10 / 57600
    replies = bus.transact(encode_read(1, 36, 2) + encode_read(2, 36, 2))
    assert [r.at - t0 for r in replies] == pytest.approx([16 * bt, 32 * bt])
    # bytes sent while the wire is still busy wait for it
    (late,) = bus.transact(encode_ping(1))
    assert late.at - t0 == pytest.approx(32 * bt + 12 * bt)


def test_paced_sync_write_costs_wire_time_only() -> None:
    bus, _ = make(pace=True)
    sync = encode_sync_write(30, 4, {sid: le16(512) + le16(100) for sid in range(1, 7)})
    assert bus.transact(sync) == []
    (ping,) = bus.transact(encode_ping(1))
    assert ping.at == pytest.approx((len(sync) + 6 + 6) * 10e-6 + 500e-6)

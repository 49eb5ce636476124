"""The firmware's legacy mode against armlab's emulator of the founding document's board
(:class:`~armlab.bus.legacy.emulator.LegacyBoardEmulator`), byte for byte.

The same seeded streams of legacy commands ('P'..'U' reads, 0x01..0x06 goal writes, 0x07
the gripper, 0x08 the six-servo SYNC_WRITE, stray bytes; tests/firmware_streams.py) go
into the emulator, in front of a simulated arm's servos, and into the C core in legacy
mode on the mock machine (tests/firmware_lib.py), whose servo bus is answered by a second,
identical set of simulated servos: every packet the firmware puts on the bus is handed
to them and their status bytes are fed back. Both boards must send the servos the same
packets and the PC the same bytes (the servos' statuses, 8 bytes at a time, shifted as
the document's board shifts them when a servo also answers writes), and pulse the
gripper alike. The servos' clocks stand still (the mock's runs the board's reply
timeouts): their present positions are their power-up ones on both sides (a goal is taken,
not yet travelled), so the replies are deterministic.
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from armlab.bus.legacy.commands import LEGACY_BAUD
from armlab.bus.legacy.emulator import LegacyBoardEmulator, emulated_board
from armlab.bus.sim.bus import SimBus
from armlab.bus.sim.clock import VirtualClock
from armlab.bus.sim.options import SimOptions
from armlab.model import RobotModel, load_model
from firmware_lib import BOARD_LEGACY, FIRMWARE, LIB_PATH, MockBoard
from firmware_streams import Stream, legacy_stream
from firmware_testutils import build

SEED = 13
FAST_STREAMS = 100        # per set-up: the unmarked run
FULL_STREAMS = 3000       # per set-up: the slow run
QUIET_SLICES = 5          # ms of a silent bus that end an exchange (the board's 3 ms timeout)
SHOWN = 3

# (arm, the servos' status return level): the lab's set-up (level 1), servos that also
# answer writes (level 2: the PC's replies shift), an arm with three servos (the reads of
# servos 4..6 go unanswered)
SETUPS = [("puma", 1), ("puma", 2), ("scara", 1)]


def lab(model: RobotModel, level: int) -> LegacyBoardEmulator:
    return emulated_board(model, clock=VirtualClock(), options=SimOptions("ideal"),
                          status_return_level=level)


def python_side(model: RobotModel, level: int, s: Stream) -> tuple[bytes, bytes, int]:
    """PC bytes, servo-bus bytes and the gripper's pulse (µs, half up) of the emulator."""
    board = lab(model, level)
    pc = b"".join(r.data for chunk in s.chunks for r in board.transact(chunk))
    return pc, b"".join(board.packets), int(board.gripper_pulse_us + 0.5)


def exchange(lib: MockBoard, servos: SimBus) -> None:
    """Run the board until its bus has been quiet a while, the servos answering it."""
    quiet = 0
    while quiet < QUIET_SLICES:
        lib.step()
        sent = lib.bus_take()
        if sent:
            quiet = 0
            for reply in servos.transact(sent):
                lib.bus_write(reply.data)
        else:
            quiet += 1
        lib.advance(1000)


def c_side(lib: MockBoard, model: RobotModel, level: int, s: Stream) -> tuple[bytes, bytes, int]:
    lib.power_up(axis=False, nv=None, supply_dv=120, mode=BOARD_LEGACY)
    assert (lib.pc_baud(), lib.bus_baud()) == (LEGACY_BAUD, 1_000_000)
    servos = lab(model, level).bus
    sent = bytearray()
    for chunk in s.chunks:
        lib.pc_feed(chunk)
        exchange(lib, _Tap(servos, sent))        # type: ignore[arg-type]
    return lib.pc_take(), bytes(sent), lib.gripper_us()


class _Tap:
    """The servos, keeping a copy of what the board sent them."""

    def __init__(self, servos: SimBus, sent: bytearray):
        self.servos, self.sent = servos, sent

    def transact(self, data: bytes) -> list[object]:
        self.sent += data
        return self.servos.transact(data)       # type: ignore[return-value]


@pytest.fixture(scope="module")
def lib() -> Iterator[MockBoard]:
    yield MockBoard(build("lib") / LIB_PATH.relative_to(FIRMWARE))


def differential(lib: MockBoard, arm: str, level: int, count: int) -> None:
    model = load_model(arm)
    failures = []
    for index in range(count):
        s = legacy_stream(SEED, index)
        py, c = python_side(model, level, s), c_side(lib, model, level, s)
        if py != c:
            failures.append(f"stream {index} (seed {SEED}):\n{s.describe()}\n"
                            + "\n".join(f"  {what}: python {a!r}\n  {' ' * len(what)}  C      {b!r}"
                                        for what, a, b in zip(("PC", "bus", "gripper"), py, c,
                                                              strict=True) if a != b))
    assert not failures, (f"{len(failures)} of {count} streams differ:\n"
                          + "\n".join(failures[:SHOWN]))


@pytest.mark.parametrize(("arm", "level"), SETUPS)
def test_legacy_mode_is_the_emulated_board(lib: MockBoard, arm: str, level: int) -> None:
    differential(lib, arm, level, FAST_STREAMS)


@pytest.mark.slow
@pytest.mark.parametrize(("arm", "level"), SETUPS)
def test_legacy_mode_is_the_emulated_board_over_9_000_streams(lib: MockBoard, arm: str,
                                                               level: int) -> None:
    differential(lib, arm, level, FULL_STREAMS)

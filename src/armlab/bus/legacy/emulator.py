"""An emulator of the original PIC board, in front of a simulated Dynamixel bus.

:class:`LegacyBoardEmulator` has the simulated bus's contract, ``transact(data) ->
list[Reply]``, but the bytes it takes are the PC → board commands of
:mod:`armlab.bus.legacy.commands`. It does what the document's firmware does:

1. reads commands from the PC link (115200 baud 8N1), split anywhere;
2. sends each servo command as one Dynamixel instruction packet to the inner bus;
3. keeps every byte the servos send in one receive buffer, and its main loop forwards
   that buffer to the PC **8 bytes at a time** (the length of a position read's status).

Step 3 is why the legacy board needs every servo at status return level 1: a servo at
level 2 answers each WRITE with a 6-byte status, which the board cannot tell apart from
a read's reply. Those 6 bytes wait in the buffer and the next read's 8 bytes go out as
6 old + 2 new, so every later reply is shifted. The emulator keeps that behaviour
(:attr:`LegacyBoardEmulator.buffered` shows the bytes held); :func:`set_status_return_level`
configures the servos as a lab using the board must.

Timing, when pacing: a command's bytes take 10 bits each at 115200 baud to reach the
board, and :meth:`~LegacyBoardEmulator.transact` waits on the bus clock until the last one
has arrived (instant on a :class:`~armlab.bus.sim.clock.VirtualClock`) before it hands
the packet to the inner bus, so the inner bus's own pacing (at its baud, a setting) times
the servo side exactly. A forwarded chunk leaves once its 8th byte has arrived from the
servos and the PC line is free, and its ``Reply.at`` is when its last byte reaches the PC.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any, Protocol

from armlab.bus.control_table import BOARD_ID
from armlab.bus.errors import PacketError
from armlab.bus.legacy.commands import (
    LEGACY_BAUD,
    REPLY_CHUNK,
    Command,
    CommandKind,
    CommandParser,
    gripper_pulse,
    gripper_timer_reload,
    to_packet,
)
from armlab.bus.protocol import Decoder, encode_write
from armlab.bus.sim.bus import Reply, SimBus
from armlab.bus.sim.options import SimOptions
from armlab.errors import InputError
from armlab.model import RobotModel

__all__ = ["STATUS_RETURN_LEVEL_ADDRESS", "LegacyBoardEmulator", "emulated_board",
           "innermost", "legacy_servos", "set_status_return_level"]

STATUS_RETURN_LEVEL_ADDRESS = 16
TORQUE_ENABLE_ADDRESS = 24
DEFAULT_SERVO_BAUD = 1_000_000  # the text's 1 Mbps (the firmware listing says 250 000)
BITS_PER_BYTE = 10               # 8N1: start + 8 data + stop
GRIPPER_START_DEGREES = 90       # the firmware's initial gripper position
HS82MG_PULSE = (600.0, 2400.0)   # µs at 0° and 180° (the founding document)


class InnerBus(Protocol):
    """What the emulator talks to: a SimBus or a FaultyBus around one."""

    @property
    def clock(self) -> Any: ...

    def transact(self, data: bytes) -> list[Reply]: ...


class LegacyBoardEmulator:
    """The original PIC board, emulated in front of ``bus`` (a SimBus or FaultyBus).

    ``servo_baud``: the board's servo-side baud rate, which times the servos' bytes in
    the receive buffer (default: the inner bus's ``baud``; a different one is refused, as
    the servos would not hear the board); ``pace``: time replies at the
    wire (default: the inner bus's ``pace``); ``gripper_pulse_range``: the gripper
    servo's pulse width in µs at 0° and 180° (default: the model's, else the HS-82MG's
    600..2400).

    State a test can look at: :attr:`gripper_angle` (degrees, 90 at power-up),
    :attr:`gripper_timer` (the firmware's ``T_ON``), :attr:`gripper_pulse_us`,
    :attr:`buffered` (servo bytes not yet forwarded), :attr:`packets` (every instruction
    packet sent to the servos), ``parser.ignored`` (bytes that started no command).
    """

    def __init__(self, bus: InnerBus, *, servo_baud: int | None = None,
                 pace: bool | None = None, link_baud: int = LEGACY_BAUD,
                 gripper_pulse_range: tuple[float, float] | None = None):
        self.bus = bus
        sim = innermost(bus)             # the SimBus, under a FaultyBus or the like
        inner_baud: int | None = getattr(sim, "baud", None)
        if servo_baud and inner_baud and servo_baud != inner_baud:
            raise InputError(f"the board would talk to the servos at {servo_baud} baud, but "
                             f"their bus runs at {inner_baud} baud: they would not hear it")
        self.servo_baud = servo_baud or inner_baud or DEFAULT_SERVO_BAUD
        self.pace = bool(getattr(sim, "pace", False) if pace is None else pace)
        self.link_baud = link_baud
        self.gripper_pulse_range = gripper_pulse_range or _model_pulse_range(sim)
        self.parser = CommandParser()
        self.gripper_angle = GRIPPER_START_DEGREES
        self.packets: list[bytes] = []
        self._fifo = bytearray()          # bytes from the servos, not yet forwarded
        self._fifo_at: list[float] = []   # when each of them arrived
        self._rx_free = float("-inf")     # PC → board line busy until
        self._tx_free = float("-inf")     # board → PC line busy until

    @property
    def clock(self) -> Any:
        return self.bus.clock

    @property
    def buffered(self) -> bytes:
        """Servo bytes in the board's receive buffer, waiting for an 8-byte chunk."""
        return bytes(self._fifo)

    @property
    def gripper_timer(self) -> float:
        """The firmware's timer value for the gripper, ``T_ON = 0.627·deg − 136.85``."""
        return gripper_timer_reload(self.gripper_angle)

    @property
    def gripper_pulse_us(self) -> float:
        """The gripper servo's pulse width (µs) for :attr:`gripper_angle`."""
        return gripper_pulse(self.gripper_angle, self.gripper_pulse_range)

    def keep_up(self) -> None:
        """The inner bus's :meth:`~armlab.bus.sim.bus.SimBus.keep_up`, if it has one (a
        server's idle call: the physics stays at the clock between commands)."""
        keep_up = getattr(self.bus, "keep_up", None)
        if keep_up is not None:
            keep_up()

    def transact(self, data: bytes) -> list[Reply]:
        """Bytes from the PC, in any chunks; the 8-byte chunks forwarded to the PC."""
        now = self.clock.now()
        byte_time = BITS_PER_BYTE / self.link_baud
        start = max(now, self._rx_free) if self.pace else now
        out: list[Reply] = []
        for end, command in self.parser.feed(bytes(data)):
            arrived = start + end * byte_time if self.pace else now
            self._run(command, arrived, out)
        if self.pace:
            self._rx_free = start + len(data) * byte_time
        return out

    def _run(self, command: Command, arrived: float, out: list[Reply]) -> None:
        if command.kind is CommandKind.GRIPPER:
            self.gripper_angle = command.payload[0]
            return
        packet = to_packet(command)
        assert packet is not None
        if self.pace and arrived > self.clock.now():
            self.clock.sleep_until(arrived)      # the board has the whole command now
        self.packets.append(packet)
        for reply in self.bus.transact(packet):
            self._receive(reply)
        self._forward(out)

    def _receive(self, reply: Reply) -> None:
        n = len(reply.data)
        byte_time = BITS_PER_BYTE / self.servo_baud if self.pace else 0.0
        self._fifo += reply.data
        self._fifo_at += [reply.at - (n - 1 - k) * byte_time for k in range(n)]

    def _forward(self, out: list[Reply]) -> None:
        byte_time = BITS_PER_BYTE / self.link_baud
        while len(self._fifo) >= REPLY_CHUNK:
            chunk = bytes(self._fifo[:REPLY_CHUNK])
            ready = self._fifo_at[REPLY_CHUNK - 1]
            del self._fifo[:REPLY_CHUNK], self._fifo_at[:REPLY_CHUNK]
            if self.pace:
                ready = max(ready, self._tx_free) + REPLY_CHUNK * byte_time
                self._tx_free = ready
            out.append(Reply(at=ready, data=chunk))


def innermost(bus: Any) -> Any:
    """The bus at the bottom of a chain of wrappers that each keep theirs in ``.bus``."""
    while getattr(bus, "bus", None) is not None:
        bus = bus.bus
    return bus


def _model_pulse_range(bus: object) -> tuple[float, float]:
    model = getattr(bus, "model", None)
    gripper = getattr(model, "gripper", None)
    if gripper is None:
        return HS82MG_PULSE
    lo, hi = gripper.pulse_range
    return float(lo), float(hi)


def set_status_return_level(bus: Any, level: int = 1,
                            ids: Iterable[int] | None = None) -> list[int]:
    """Write ``status_return_level = level`` (address 16) to every servo of ``bus`` (a
    SimBus: its ``devices``, the new board's ID 100 left out) or to ``ids``, as a lab
    using the legacy board sets its servos up once (it is an EEPROM setting). Returns the
    IDs written. A status with error bits raises :class:`~armlab.bus.errors.ServoError`.
    """
    if not 0 <= level <= 2:
        raise PacketError(f"status return level {level!r} is outside 0..2")
    return _write_each(bus, STATUS_RETURN_LEVEL_ADDRESS, level, ids)


def _write_each(bus: Any, address: int, value: int, ids: Iterable[int] | None) -> list[int]:
    targets = sorted(ids if ids is not None else (i for i in bus.devices if i != BOARD_ID))
    decoder = Decoder()
    for servo_id in targets:
        for reply in bus.transact(encode_write(servo_id, address, bytes((value,)))):
            for status in decoder.feed(reply.data):
                status.raise_for_error("WRITE", address)
    return targets


def legacy_servos(model: RobotModel, *, clock: Any = None, servo_baud: int = DEFAULT_SERVO_BAUD,
                  status_return_level: int | None = 1, torque: bool = True,
                  options: SimOptions | None = None) -> SimBus:
    """The lab's servos behind the legacy board: ``model``'s servos on a SimBus at
    ``servo_baud`` (without the new board, which the old one replaces), set to
    ``status_return_level`` (None: leave the servos' default, 2), unpaced.

    ``torque``: switch every servo's torque on first. The firmware has no torque command,
    so the lab's servos drive on a goal write alone; the simulated servo drives only with
    torque enabled (address 24), so the emulated lab powers up with it on.
    ``options``: the servo model and its physics (default: the physical servos).
    """
    bus = SimBus(model, clock=clock, baud=servo_baud, pace=False, board=False,
                 options=options)
    if status_return_level is not None:
        set_status_return_level(bus, status_return_level)
    if torque:
        _write_each(bus, TORQUE_ENABLE_ADDRESS, 1, None)
    return bus


def emulated_board(model: RobotModel, *, clock: Any = None, pace: bool = False,
                   servo_baud: int = DEFAULT_SERVO_BAUD, status_return_level: int | None = 1,
                   torque: bool = True, wrap: Any = None,
                   options: SimOptions | None = None) -> LegacyBoardEmulator:
    """The lab's set-up in simulation: :func:`legacy_servos` (the other arguments are
    its) behind an emulated legacy board.

    ``wrap(bus)`` may put something between the board and the servos, e.g.
    ``lambda bus: FaultyBus(bus, faults)``.
    """
    bus = legacy_servos(model, clock=clock, servo_baud=servo_baud,
                        status_return_level=status_return_level, torque=torque,
                        options=options)
    bus.pace = pace                  # the set-up was done long ago: it costs no wire time
    inner = bus if wrap is None else wrap(bus)
    return LegacyBoardEmulator(inner, servo_baud=servo_baud, pace=pace)

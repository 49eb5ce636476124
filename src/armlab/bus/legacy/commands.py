"""The original PIC board's PC → board byte protocol, as bytes. No I/O here.

Commands are raw bytes with no framing and no checksum (the founding document, "PC → board byte
protocol"):

======================  ==========================  ========================================
first byte              then                        the board sends the servos
======================  ==========================  ========================================
``'P'`` .. ``'U'``      —                           READ_DATA at 0x24, 2 bytes, servo 1..6;
                                                    its 8-byte status goes back to the PC
``0x01`` .. ``0x06``    goal L, H, speed L, H       WRITE_DATA at 0x1E, 4 bytes, servo 1..6
``0x07``                gripper degrees 0..180      nothing: it sets the gripper's PWM
``0x08``                6 × (goal L, H, speed L, H) one SYNC_WRITE at 0x1E, 4 bytes each,
                                                    servos 1..6, to broadcast ID 0xFE
======================  ==========================  ========================================

Host side: the ``encode_*`` functions. Board side: :class:`CommandParser` turns a byte
stream, split anywhere, into :class:`Command` values, and :func:`to_packet` translates one
into the Dynamixel instruction packet the firmware sends.

Any other first byte is **ignored** (skipped, one byte at a time, and counted). The document
lists these four commands only and says nothing of other bytes; a command dispatch with
no default branch, which is what such a listing describes, drops them. So a stray byte
costs nothing, but a stray *command* byte (0x01..0x08, 'P'..'U') swallows the bytes after
it as its parameters: the protocol has no way to re-synchronise, which is one more reason
the host sends whole commands only.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from armlab.bus.errors import PacketError
from armlab.bus.protocol import encode_read, encode_sync_write, encode_write

__all__ = [
    "GOAL_ADDRESS",
    "GOAL_LENGTH",
    "GRIPPER_COMMAND",
    "GRIPPER_MAX_DEGREES",
    "LEGACY_BAUD",
    "POSITION_ADDRESS",
    "POSITION_LENGTH",
    "READ_COMMANDS",
    "REPLY_CHUNK",
    "SERVO_IDS",
    "SYNC_COMMAND",
    "Command",
    "CommandFramer",
    "CommandKind",
    "CommandParser",
    "encode_goal",
    "encode_gripper",
    "encode_read_position",
    "encode_sync_goals",
    "gripper_pulse",
    "gripper_timer_reload",
    "to_packet",
]

LEGACY_BAUD = 115_200            # PC ↔ PIC UART, 8N1
SERVO_IDS = (1, 2, 3, 4, 5, 6)   # the only servos the firmware addresses
READ_COMMANDS = b"PQRSTU"        # read present position of servo 1..6
GRIPPER_COMMAND = 0x07
SYNC_COMMAND = 0x08
POSITION_ADDRESS = 0x24          # present position, 2 bytes
POSITION_LENGTH = 2
GOAL_ADDRESS = 0x1E              # goal position + moving speed, 4 bytes
GOAL_LENGTH = 4
REPLY_CHUNK = 8                  # the main loop forwards servo bytes 8 at a time
GRIPPER_MAX_DEGREES = 180


class CommandKind(enum.Enum):
    READ = "read present position"
    WRITE = "write goal and speed"
    GRIPPER = "set the gripper angle"
    SYNC = "sync-write goals and speeds"


@dataclass(frozen=True)
class Command:
    """One parsed command. ``servo_id`` is 0 for GRIPPER and SYNC; ``payload`` holds the
    bytes after the command byte (4 goal/speed bytes, the gripper's degrees, or 24 bytes
    for servos 1..6 in order)."""

    kind: CommandKind
    servo_id: int
    payload: bytes = b""


_PAYLOAD = {CommandKind.READ: 0, CommandKind.WRITE: GOAL_LENGTH, CommandKind.GRIPPER: 1,
            CommandKind.SYNC: GOAL_LENGTH * len(SERVO_IDS)}


def _classify(byte: int) -> tuple[CommandKind, int] | None:
    if byte in READ_COMMANDS:
        return CommandKind.READ, byte - READ_COMMANDS[0] + 1
    if 1 <= byte <= len(SERVO_IDS):
        return CommandKind.WRITE, byte
    if byte == GRIPPER_COMMAND:
        return CommandKind.GRIPPER, 0
    if byte == SYNC_COMMAND:
        return CommandKind.SYNC, 0
    return None


# --- host side ---------------------------------------------------------------------------

def _check_servo(servo_id: int) -> None:
    if servo_id not in SERVO_IDS:
        raise PacketError(f"the legacy board addresses servos 1..6 only, not {servo_id!r}")


def _check_record(servo_id: int, record: bytes) -> None:
    if len(record) != GOAL_LENGTH:
        raise PacketError(f"servo {servo_id}: goal and speed take {GOAL_LENGTH} bytes "
                          f"(position L, H, speed L, H), got {len(record)}")


def encode_read_position(servo_id: int) -> bytes:
    """``'P'`` .. ``'U'``: read servo ``servo_id``'s present position."""
    _check_servo(servo_id)
    return bytes((READ_COMMANDS[servo_id - 1],))


def encode_goal(servo_id: int, record: bytes) -> bytes:
    """``0x01`` .. ``0x06`` + goal L, H, speed L, H (``record``, the bytes at 0x1E)."""
    _check_servo(servo_id)
    _check_record(servo_id, record)
    return bytes((servo_id,)) + bytes(record)


def encode_gripper(degrees: int) -> bytes:
    """``0x07`` + the gripper angle in whole degrees, 0..180."""
    if not (isinstance(degrees, int) and 0 <= degrees <= GRIPPER_MAX_DEGREES):
        raise PacketError(f"gripper angle {degrees!r}° is outside 0..{GRIPPER_MAX_DEGREES}°")
    return bytes((GRIPPER_COMMAND, degrees))


def encode_sync_goals(records: Mapping[int, bytes] | Sequence[bytes]) -> bytes:
    """``0x08`` + 24 bytes: goal and speed of servos 1..6 in order (all six, always)."""
    items = (list(records) if not isinstance(records, Mapping)
             else [records[i] for i in SERVO_IDS if i in records])
    if len(items) != len(SERVO_IDS):
        raise PacketError(f"the legacy sync write carries all six servos, got {len(items)}")
    out = bytearray((SYNC_COMMAND,))
    for servo_id, record in zip(SERVO_IDS, items, strict=True):
        _check_record(servo_id, record)
        out += record
    return bytes(out)


# --- board side --------------------------------------------------------------------------

class CommandParser:
    """The firmware's command reader: ``feed`` bytes split anywhere, get commands back.

    ``ignored`` counts bytes that start no command (dropped, see the module docstring);
    ``pending`` is True while a command waits for its parameter bytes.
    """

    def __init__(self) -> None:
        self._head: tuple[CommandKind, int] | None = None
        self._payload = bytearray()
        self.ignored = 0

    @property
    def pending(self) -> bool:
        return self._head is not None

    def reset(self) -> None:
        self._head = None
        self._payload.clear()

    def feed(self, data: bytes) -> list[tuple[int, Command]]:
        """Commands completed by ``data``, each with the number of bytes of ``data`` read
        up to and including its last byte (for timing)."""
        out: list[tuple[int, Command]] = []
        i, n = 0, len(data)
        while i < n:
            if self._head is None:
                head = _classify(data[i])
                i += 1
                if head is None:
                    self.ignored += 1
                    continue
                self._head = head
            kind, servo_id = self._head
            take = min(_PAYLOAD[kind] - len(self._payload), n - i)
            self._payload += data[i:i + take]
            i += take
            if len(self._payload) == _PAYLOAD[kind]:
                out.append((i, Command(kind, servo_id, bytes(self._payload))))
                self.reset()
        return out


class CommandFramer:
    """Whole commands out of one PC's byte stream, each as its bytes (with any ignored
    bytes in front): the framing a server with several PCs on one emulated board uses, so
    that one PC's half command is never completed by another's bytes."""

    def __init__(self) -> None:
        self._parser = CommandParser()
        self._held = bytearray()

    @property
    def pending(self) -> int:
        """Bytes of the command that waits for its parameters (0: none)."""
        return len(self._held) if self._parser.pending else 0

    def feed(self, data: bytes) -> list[bytes]:
        units: list[bytes] = []
        start = 0
        for end, _ in self._parser.feed(data):
            units.append(bytes(self._held) + data[start:end])
            self._held.clear()
            start = end
        self._held += data[start:]
        if not self._parser.pending:
            self._held.clear()         # bytes the board ignores; nothing to complete
        return units

    def reset(self) -> None:
        self._parser.reset()
        self._held.clear()


def to_packet(command: Command) -> bytes | None:
    """The Dynamixel instruction packet the firmware sends for ``command`` (None for the
    gripper, which never reaches the bus)."""
    if command.kind is CommandKind.READ:
        return encode_read(command.servo_id, POSITION_ADDRESS, POSITION_LENGTH)
    if command.kind is CommandKind.WRITE:
        return encode_write(command.servo_id, GOAL_ADDRESS, command.payload)
    if command.kind is CommandKind.SYNC:
        p = command.payload
        return encode_sync_write(GOAL_ADDRESS, GOAL_LENGTH,
                                 {sid: p[GOAL_LENGTH * k:GOAL_LENGTH * (k + 1)]
                                  for k, sid in enumerate(SERVO_IDS)})
    return None


def gripper_timer_reload(degrees: int) -> float:
    """The firmware's gripper timing, ``T_ON = 0.627·position − 136.85`` (the founding document): a
    timer reload value, kept as the document gives it (the listing's timer set-up that
    would turn it into microseconds is not in the spec)."""
    return 0.627 * degrees - 136.85


def gripper_pulse(degrees: int, pulse_range: tuple[float, float] = (600.0, 2400.0)) -> float:
    """The HS-82MG's pulse width in µs for ``degrees``: linear from ``pulse_range[0]`` at 0°
    to ``pulse_range[1]`` at 180° (the founding document). Not clamped: the firmware does not
    check the byte, so 181..255 give pulses past the servo's range."""
    lo, hi = pulse_range
    return lo + (hi - lo) * degrees / GRIPPER_MAX_DEGREES

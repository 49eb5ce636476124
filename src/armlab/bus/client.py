"""The bus client: Protocol 1.0 transactions over a :class:`~armlab.bus.transport.Transport`.

:class:`Bus` sends an instruction, waits for the status packet the servo's status return
level promises, checks it, and retries a timed-out or corrupted exchange a bounded number
of times. Timeouts come from the wire: bytes out and back at 10 bits a byte at the baud
rate, the longest return delay (254 × 2 µs), twice the adapter's latency and a margin for
the operating system.

:func:`open_bus` opens a URL (``sim://puma`` builds the simulated arm in this process) and
returns a :class:`Bus`, or a :class:`~armlab.bus.legacy.LegacyLink` for ``legacy+`` URLs.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from armlab.bus.clock import Clock, RealClock
from armlab.bus.errors import BusError, BusTimeoutError, PacketError, ServoError
from armlab.bus.link import BusStats, Capabilities
from armlab.bus.protocol import (
    BROADCAST_ID,
    CONDITION_BITS,
    MAX_LENGTH,
    Decoder,
    ErrorBit,
    Instruction,
    Packet,
    encode_action,
    encode_bulk_read,
    encode_ping,
    encode_read,
    encode_reg_write,
    encode_reset,
    encode_sync_write,
    encode_write,
    status_length,
)
from armlab.bus.transport import (
    DEFAULT_BAUD,
    LEGACY_BAUD,
    SplitURL,
    Transport,
    open_transport,
)

if TYPE_CHECKING:
    from armlab.bus.legacy import LegacyLink

__all__ = ["Bus", "Found", "IdChange", "open_bus"]

MAX_RETURN_DELAY = 254 * 2e-6     # s, the longest a servo may wait before replying
# s allowed beyond the wire time for the operating system to pass the reply on: a real
# port (serial, pty, TCP) crosses a driver and the scheduler, an in-process sim:// does not
OS_MARGIN = 0.010
SIM_MARGIN = 0.002
# read before the client knows a device's model, so not from its control table: every
# Protocol 1.0 device keeps these two at the same addresses (ROBOTIS's Protocol 1.0 manual)
STATUS_RETURN_LEVEL = 16
MODEL_NUMBER = 0
ID = 3
_CHECKSUM_BIT = int(ErrorBit.CHECKSUM)


class _CorruptedError(Exception):
    """A reply arrived but failed its checksum (or the servo saw ours corrupted)."""


@dataclass(frozen=True)
class Found:
    """A device that answered a scan."""

    servo_id: int
    model_number: int | None     # None when it answers PING only (status return level 0)


@dataclass(frozen=True)
class IdChange:
    """What a write of a device's ID did, as pings tell: ``new_answers`` (the device is
    at its new ID), ``old_answers`` (something still answers at the old one)."""

    old: int
    new: int
    new_answers: bool
    old_answers: bool

    @property
    def done(self) -> bool:
        return self.new_answers and not self.old_answers


class Bus:
    """Protocol 1.0 client. ``retries`` = extra attempts after a timeout or a bad checksum.

    ``status_return_level`` per ID (default 2 = every instruction answered) decides whether
    a WRITE waits for its status; :meth:`learn_status_return_level` reads it from the servo.
    A :class:`~armlab.bus.link.Link` that can do everything the driver asks.
    """

    capabilities = Capabilities("the Dynamixel bus")

    def __init__(self, transport: Transport, *, retries: int = 2, margin: float | None = None):
        self.transport = transport
        self.retries = retries
        if margin is None:
            margin = SIM_MARGIN if _is_sim(transport) else OS_MARGIN
        self.margin = margin
        self.status_return_level: dict[int, int] = {}
        self.stats = BusStats()
        self._decoder = Decoder()
        self._byte_time = 10.0 / transport.baud
        self._reads: dict[tuple[int, int, int], bytes] = {}
        self._busy_until = 0.0      # perf_counter time an unanswered packet leaves the wire

    # --- plumbing ---------------------------------------------------------------------
    @property
    def url(self) -> str:
        return self.transport.url

    @property
    def simulator(self) -> Any:
        """The in-process simulated bus behind a ``sim://`` URL, else None."""
        endpoint = getattr(self.transport, "endpoint", None)
        return getattr(endpoint, "bus", endpoint)

    @property
    def clock(self) -> Clock:
        """The simulated bus's clock behind a ``sim://`` URL, else real time."""
        clock: Clock | None = getattr(self.simulator, "clock", None)
        return RealClock() if clock is None else clock

    def close(self) -> None:
        self.transport.close()

    def __enter__(self) -> Bus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def timeout(self, tx: int, rx: int) -> float:
        """Seconds to wait for ``rx`` reply bytes after sending ``tx``."""
        wire = (tx + rx + (tx if self.transport.echo else 0)) * self._byte_time
        return 1.5 * wire + MAX_RETURN_DELAY + 2 * self.transport.latency + self.margin

    def _send(self, tx: bytes, *, reply: bool = True) -> None:
        if self.transport.echo:
            self._decoder.expect_echo(tx)
        self.transport.write(tx)
        if not reply:        # the line stays busy with it while we go on
            self._busy_until = time.perf_counter() + len(tx) * self._byte_time

    def _receive(self, tx: bytes, servo_id: int, rx: int) -> Packet:
        need = rx + self._decoder.echo_pending     # echoes of earlier writes included
        timeout = self.timeout(len(tx), rx)
        bad = self._decoder.bad_checksums
        received = 0
        expect = (len(tx) + rx) * self._byte_time + max(
            0.0, self._busy_until - time.perf_counter())
        for _ in range(3):            # a stray packet or garbage may sit ahead of ours
            chunk = self.transport.read(need, timeout, expect)
            expect = 0.0
            received += len(chunk)
            for packet in self._decoder.feed(chunk):
                if packet.id == servo_id:
                    return packet
                self.stats.stray += 1
            if self._decoder.bad_checksums > bad:
                raise _CorruptedError
            if len(chunk) < need:
                break
            need = max(rx - self._decoder.pending, 1)
        raise BusTimeoutError(servo_id=servo_id, instruction="", address=None,
                              timeout=timeout, received=received)

    def _recover(self) -> None:
        self._decoder.reset()
        self.transport.reset_input()

    def exchange(self, tx: bytes, servo_id: int, instruction: Instruction,
                 address: int | None, count: int = 0, *, retries: int | None = None,
                 ignore: int = 0) -> Packet:
        """Send ``tx`` and return the status packet of ``servo_id`` (``count`` data bytes),
        retrying a timeout or a corrupted exchange (``retries`` times, default the bus's);
        servo error bits raise ServoError, except those in ``ignore`` (the caller reads
        them in the packet's ``error``)."""
        rx = status_length(count)
        last: BusError | None = None
        timed_out = False
        for attempt in range(1, (self.retries if retries is None else retries) + 2):
            self.stats.transactions += 1
            if attempt > 1:
                self.stats.retries += 1
            self._send(tx)
            try:
                packet = self._receive(tx, servo_id, rx)
            except BusTimeoutError as exc:
                self.stats.timeouts += 1
                if attempt > 1:
                    self._flush_line()
                timed_out = True
                last = BusTimeoutError(servo_id=servo_id, instruction=instruction.name,
                                       address=address, timeout=exc.timeout,
                                       attempts=attempt, received=exc.received)
                self._recover()
                continue
            except _CorruptedError:
                self.stats.corrupted += 1
                if attempt > 1:
                    self._flush_line()
                last = PacketError(f"servo {servo_id}: corrupted reply to {instruction.name}"
                                   + ("" if address is None else f" at address {address}")
                                   + f" ({attempt} attempts)")
                self._recover()
                continue
            if packet.code & _CHECKSUM_BIT:          # the servo got ours corrupted
                self.stats.corrupted += 1
                last = ServoError(servo_id=servo_id, bits=packet.code,
                                  instruction=instruction.name, address=address)
                continue
            if len(packet.params) != count:
                packet.raise_for_error(instruction.name, address, ignore)
                raise PacketError(f"servo {servo_id}: reply to {instruction.name} carries "
                                  f"{len(packet.params)} bytes, expected {count}")
            packet.raise_for_error(instruction.name, address, ignore)
            if timed_out:      # a corrupted reply was flushed; a timed-out one may come
                self._drain(tx, rx)
            return packet
        assert last is not None
        raise last

    def _flush_line(self) -> None:
        """Two failed attempts in a row: a corrupted LEN byte may have left the servos inside a
        bogus long packet, swallowing every request since (they drop it only after 100 ms
        of silence). Zero bytes enough to complete any packet end it at once, and contain
        no header themselves."""
        self.stats.flushes += 1
        self._send(bytes(MAX_LENGTH + 4), reply=False)
        self._recover()

    def _drain(self, tx: bytes, rx: int) -> None:
        """After a retry the first attempt's reply may still be on its way: wait for it and
        drop it, so it is never taken for the answer to the next request (Protocol 1.0
        replies carry no sequence number)."""
        timeout = self.timeout(len(tx), rx)
        self.stats.stray += len(self._decoder.feed(self.transport.read(rx, timeout)))

    def _replies(self, servo_id: int, instruction: Instruction) -> bool:
        if servo_id == BROADCAST_ID:
            return False
        level = self.status_return_level.get(servo_id, 2)
        if instruction is Instruction.PING:
            return True
        if instruction is Instruction.READ:
            return level >= 1
        return level >= 2

    # --- instructions -----------------------------------------------------------------
    def ping(self, servo_id: int, *, retries: int | None = None) -> ErrorBit:
        """PING; returns the servo's error bits (raises BusTimeoutError when absent)."""
        try:
            return self.exchange(encode_ping(servo_id), servo_id, Instruction.PING, None,
                                 retries=retries).error
        except ServoError as exc:
            return exc.bits

    def read(self, servo_id: int, address: int, count: int) -> bytes:
        """READ ``count`` bytes at ``address``."""
        key = (servo_id, address, count)
        tx = self._reads.get(key)
        if tx is None:        # streaming reads the same few registers over and over
            tx = self._reads[key] = encode_read(servo_id, address, count)
        return self.exchange(tx, servo_id, Instruction.READ, address, count).params

    def read_status(self, servo_id: int, address: int, count: int) -> tuple[bytes, ErrorBit]:
        """READ ``count`` bytes at ``address`` with the status's error bits: the servo's
        conditions (:data:`~armlab.bus.protocol.CONDITION_BITS`: overload, overheating,
        input voltage, angle limit) come back as bits beside the data a servo still sends
        with them; a refused read (instruction, range) raises ServoError as ever."""
        packet = self.exchange(encode_read(servo_id, address, count), servo_id,
                               Instruction.READ, address, count, ignore=int(CONDITION_BITS))
        return packet.params, packet.error

    def read_value(self, servo_id: int, address: int, size: int) -> int:
        """A 1- or 2-byte item as an unsigned integer."""
        return int.from_bytes(self.read(servo_id, address, size), "little")

    def write(self, servo_id: int, address: int, data: bytes) -> None:
        """WRITE; waits for the status when the servo answers writes."""
        tx = encode_write(servo_id, address, data)
        if self._replies(servo_id, Instruction.WRITE):
            self.exchange(tx, servo_id, Instruction.WRITE, address)
        else:
            self._send(tx)
            self.stats.transactions += 1

    def write_value(self, servo_id: int, address: int, value: int, size: int) -> None:
        self.write(servo_id, address, value.to_bytes(size, "little"))

    def reg_write(self, servo_id: int, address: int, data: bytes) -> None:
        tx = encode_reg_write(servo_id, address, data)
        if self._replies(servo_id, Instruction.REG_WRITE):
            self.exchange(tx, servo_id, Instruction.REG_WRITE, address)
        else:
            self._send(tx)

    def action(self, servo_id: int = BROADCAST_ID) -> None:
        tx = encode_action(servo_id)
        if self._replies(servo_id, Instruction.ACTION):
            self.exchange(tx, servo_id, Instruction.ACTION, None)
        else:
            self._send(tx)

    def reset(self, servo_id: int) -> None:
        """Factory reset: the servo's ID becomes 1 and its EEPROM returns to defaults."""
        tx = encode_reset(servo_id)
        if self._replies(servo_id, Instruction.RESET):
            self.exchange(tx, servo_id, Instruction.RESET, None)
        else:
            self._send(tx)
        self.status_return_level.pop(servo_id, None)

    def sync_write(self, address: int, length: int, data: Mapping[int, bytes]) -> None:
        """SYNC_WRITE: no servo replies."""
        self._send(encode_sync_write(address, length, data), reply=False)
        self.stats.transactions += 1

    def bulk_read(self, items: Iterable[tuple[int, int, int]]) -> dict[int, bytes]:
        """BULK_READ (MX servos): ``{id: data}``, replies awaited in the request's order."""
        items = list(items)
        tx = encode_bulk_read(items)
        self._send(tx)
        out: dict[int, bytes] = {}
        for k, (servo_id, address, count) in enumerate(items):
            try:
                packet = self._receive(tx if k == 0 else b"", servo_id, status_length(count))
            except BusTimeoutError as exc:
                self._recover()
                raise BusTimeoutError(servo_id=servo_id, instruction="BULK_READ",
                                      address=address, timeout=exc.timeout,
                                      received=exc.received) from None
            except _CorruptedError:
                self._recover()
                raise PacketError(f"servo {servo_id}: corrupted reply to BULK_READ") from None
            packet.raise_for_error("BULK_READ", address)
            out[servo_id] = packet.params
        return out

    # --- conveniences -----------------------------------------------------------------
    def model_number(self, servo_id: int) -> int:
        """The device's model number, which a servo in an error condition (an overload
        shutdown, overheating) still reports: its condition bits do not raise here."""
        data, _ = self.read_status(servo_id, MODEL_NUMBER, 2)
        return int.from_bytes(data, "little")

    def change_id(self, servo_id: int, new_id: int) -> IdChange:
        """WRITE ``new_id`` into the ID register (address 3) of ``servo_id``, then ping
        both IDs. The status of that write comes from the new ID, so it is awaited from
        there, once: a retry would go to the old ID, which is gone."""
        tx = encode_write(servo_id, ID, bytes([new_id]))
        level = self.status_return_level.pop(servo_id, None)
        if level is not None:
            self.status_return_level[new_id] = level
        if self._replies(new_id, Instruction.WRITE):
            with contextlib.suppress(BusTimeoutError):    # the pings below tell
                self.exchange(tx, new_id, Instruction.WRITE, ID, retries=0)
        else:
            self._send(tx)
            self.stats.transactions += 1
        return IdChange(servo_id, new_id, self._answers(new_id), self._answers(servo_id))

    def _answers(self, servo_id: int) -> bool:
        try:
            self.ping(servo_id)
        except (BusTimeoutError, PacketError):
            return False
        return True

    def learn_status_return_level(self, servo_id: int) -> int:
        """Read the servo's status return level (address 16) and remember it."""
        level = self.read_value(servo_id, STATUS_RETURN_LEVEL, 1)
        self.status_return_level[servo_id] = level
        return level

    def scan(self, ids: Iterable[int] = range(0, 254)) -> list[Found]:
        """Every ID that answers a PING, with its model number where it answers READ
        (a servo shut down by an overload too)."""
        found = []
        for servo_id in ids:
            try:
                self.ping(servo_id, retries=0)
            except (BusTimeoutError, PacketError):
                continue
            try:
                number: int | None = self.model_number(servo_id)
            except (BusTimeoutError, PacketError):
                number = None      # PING only: status return level 0
            found.append(Found(servo_id, number))
        return found


def _is_sim(transport: Transport) -> bool:
    return hasattr(transport, "endpoint")


def _sim_endpoint(split: SplitURL, baud: int, *, clock: Any, pace: bool, faults: Any,
                  seed: int | None) -> Any:
    from armlab.bus.sim import Faults, FaultyBus, SimBus
    from armlab.bus.sim.options import SimOptions, split_options
    from armlab.model import load_model

    robot, query = split_options(split.target)
    options = SimOptions.parse(query, url=split.url)      # before loading: bad options
    model = load_model(robot)
    spec = Faults.parse(faults, seed=seed) if isinstance(faults, str) else faults
    if split.legacy:
        # the lab behind the old board: servos at status return level 1, no new board
        from armlab.bus.legacy import emulated_board
        return emulated_board(model, clock=clock, pace=pace, options=options,
                              wrap=(lambda b: FaultyBus(b, spec)) if spec else None)
    bus: Any = SimBus(model, clock=clock, baud=baud, pace=pace, options=options)
    return FaultyBus(bus, spec) if spec else bus


def open_bus(url: str, baud: int | None = None, *, clock: Any = None, pace: bool = False,
             faults: Any = None, seed: int | None = None, echo: bool | None = None,
             retries: int = 2) -> Bus | LegacyLink:
    """Open the bus at ``url`` (see :mod:`armlab.bus.transport`).

    For ``sim://`` URLs (options after a ``?``: ``servo=physics|ideal``,
    ``engine=own|mujoco``, ``payload=KG``; :mod:`armlab.bus.sim.options`): ``clock``
    (default real time), ``pace`` (replies at the wire time
    of ``baud``), ``faults`` (a :class:`~armlab.bus.sim.Faults` or its text, e.g.
    ``"drop=0.05,corrupt=0.01"``) with ``seed``.
    """
    from armlab.bus.transport import split_url

    split = split_url(url)
    if baud is None:
        baud = LEGACY_BAUD if split.legacy else DEFAULT_BAUD

    def factory(s: SplitURL, b: int) -> Any:
        return _sim_endpoint(s, b, clock=clock, pace=pace, faults=faults, seed=seed)

    transport = open_transport(url, baud, endpoint_factory=factory, echo=echo)
    if split.legacy:
        from armlab.bus.legacy import LegacyLink
        return LegacyLink(transport)
    return Bus(transport, retries=retries)

"""A device's condition, read in one transaction, and what clears a servo's shutdown.

:func:`read_status` reads one device in a single READ: the shortest address range of its
control table that holds every register below, with the status packet's error bits
(:meth:`armlab.bus.Link.read_status`: a servo sends its data even with its condition
bits set). What an AX/RX servo reports (ROBOTIS's e-Manual, "Control table"):

- ``present_temperature`` (whole °C) against ``temperature_limit``;
- ``present_voltage`` (0.1 V) against ``min_voltage`` .. ``max_voltage``;
- ``present_load`` (1/1023 of the stall torque, bit 10 set = clockwise);
- ``torque_enable``; ``torque_limit``, which a shutdown drops to 0 (the servo goes limp)
  until it is written again, and ``max_torque``, its power-up value;
- the status's error byte (:class:`~armlab.bus.protocol.ErrorBit`, by name).

The board (ID 100) has no temperature, load or torque limit: its row holds the voltage,
torque enable and error bits only. :func:`arm_status` reads every device of a connected
arm (one READ each: the model says their tables), :func:`bus_status` every ID of a bare
bus (its model number first, to find its table).

:func:`clear_error` recovers a servo from a shutdown (an overload, overheating or input
voltage in its ``shutdown`` mask): goal ← the present position (inside the angle limits:
it holds where it fell), torque limit ← max torque (which re-arms it), torque enable ← 1;
then reads it again. A condition that persists (a servo still too hot, a supply out of
range) trips it again at once, and the result says so. REBOOT is a Protocol 2.0
instruction: :func:`reboot` refuses it for a Protocol 1.0 servo, which restarts only
when its power is cycled.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from functools import cache
from typing import TYPE_CHECKING

from armlab.bus.control_table import BOARD_MODEL_NUMBER, ControlTable, board_table, control_table
from armlab.bus.conversions import signed_from_raw
from armlab.bus.dialect import ErrorByte, conditions, describe, refused
from armlab.bus.errors import BusTimeoutError, PacketError, ServoError, UnsupportedError
from armlab.bus.link import Feature, Link
from armlab.bus.protocol import ErrorBit
from armlab.errors import InputError

if TYPE_CHECKING:
    from armlab.bus.arm import Arm
    from armlab.recording.messages import DiagnosticEntry

__all__ = ["STATUS_REGISTERS", "Cleared", "ServoStatus", "arm_status", "bus_status",
           "clear_error", "device_table", "devices_status", "diagnostic_entry", "read_status",
           "reboot", "status_span"]

#: what a status row reads, where the device's table has it
STATUS_REGISTERS = (
    "cw_angle_limit", "ccw_angle_limit", "temperature_limit", "min_voltage",
    "max_voltage", "max_torque", "torque_enable", "goal_position", "torque_limit",
    "present_position", "present_load", "present_voltage", "present_temperature",
    "present_input_voltage")
VOLTAGE_UNIT = 0.1            # V per voltage-register unit (AX/RX and the board)
MODEL_NUMBER = (0, 2)         # every Protocol 1.0 device: address, size


@dataclass(frozen=True)
class ServoStatus:
    """One device's condition (module docstring). ``values``: the raw registers read,
    by name; ``missing``: why nothing could be read (no reply, no table), else None.
    Properties give them in SI (V, fraction of the stall torque) and °C."""

    servo_id: int
    model: str
    error: ErrorByte
    values: dict[str, int]
    load_unit: float = 0.0
    missing: str | None = None

    def _get(self, name: str) -> int | None:
        return self.values.get(name)

    @property
    def errors(self) -> tuple[str, ...]:
        """The error bits set, by name (``("overload",)``, ``("hardware alert",)``)."""
        return describe(self.error)

    @property
    def torque_enabled(self) -> bool | None:
        value = self._get("torque_enable")
        return None if value is None else bool(value)

    @property
    def temperature(self) -> int | None:
        """°C, as the servo counts it (whole degrees)."""
        return self._get("present_temperature")

    @property
    def voltage(self) -> float | None:
        """V."""
        value = self._get("present_voltage")
        if value is None:                 # a Protocol 2.0 servo's name for it
            value = self._get("present_input_voltage")
        return None if value is None else value * VOLTAGE_UNIT

    @property
    def load(self) -> float | None:
        """Fraction of the stall torque the servo exerts: positive counter-clockwise,
        negative clockwise (bit 10); None on a device without a load register."""
        value = self._get("present_load")
        return None if value is None else signed_from_raw(value, self.load_unit)

    @property
    def torque_limit(self) -> int | None:
        """Raw (1/1023 of the stall torque); 0 after a shutdown."""
        return self._get("torque_limit")

    @property
    def shut_down(self) -> bool:
        """The torque limit is 0 while the max torque is not: a shutdown made it limp."""
        return self.torque_limit == 0 and bool(self._get("max_torque"))

    def persisting(self) -> list[str]:
        """Why each condition bit set now holds, in words (the reading and its limit)."""
        out: list[str] = []
        if not isinstance(self.error, ErrorBit):    # 2.0: the hardware error register says
            return out
        temp, limit = self.temperature, self._get("temperature_limit")
        if ErrorBit.OVERHEATING in self.error and temp is not None:
            out.append(f"overheating: {temp} °C, above its limit of {limit} °C; let it "
                       "cool (the torque limit drops to 0 again while it lasts)")
        lo, hi, volts = self._get("min_voltage"), self._get("max_voltage"), self.voltage
        if ErrorBit.INPUT_VOLTAGE in self.error and volts is not None and lo and hi:
            out.append(f"input voltage: {volts:.1f} V, outside {lo * VOLTAGE_UNIT:.1f}.."
                       f"{hi * VOLTAGE_UNIT:.1f} V; check the supply")
        if ErrorBit.OVERLOAD in self.error:
            out.append("overload: the joint is held against more torque than the limit; "
                       "relieve it (a payload, an obstacle, a too-fast move)")
        return out


@cache
def status_span(table: ControlTable) -> tuple[int, int]:
    """(first address, byte count) of the one READ that covers every register of
    :data:`STATUS_REGISTERS` the table has."""
    regs = [table.register(name) for name in STATUS_REGISTERS if table.has(name)]
    first = min(r.address for r in regs)
    return first, max(r.end for r in regs) - first


def read_status(link: Link, servo_id: int, table: ControlTable) -> ServoStatus:
    """Device ``servo_id`` of model ``table``, read in one READ (module docstring)."""
    link.capabilities.require(Feature.DIAGNOSTICS)
    first, count = status_span(table)
    data, bits = link.read_status(servo_id, first, count)
    values = {}
    for name in STATUS_REGISTERS:
        if table.has(name):
            reg = table.register(name)
            values[name] = int.from_bytes(data[reg.address - first:reg.end - first], "little")
    return ServoStatus(servo_id, table.model, bits, values, table.load_unit)


def _status_or_missing(link: Link, servo_id: int, table: ControlTable) -> ServoStatus:
    try:
        return read_status(link, servo_id, table)
    except (BusTimeoutError, PacketError, ServoError) as exc:
        return ServoStatus(servo_id, table.model, ErrorBit(0), {}, missing=str(exc))


def devices_status(link: Link, tables: Mapping[int, ControlTable]) -> list[ServoStatus]:
    """Each device of ``{id: its table}``, in ID order, one READ each; a device that does
    not answer is a row saying so."""
    link.capabilities.require(Feature.DIAGNOSTICS)
    return [_status_or_missing(link, sid, tables[sid]) for sid in sorted(tables)]


def arm_status(arm: Arm) -> list[ServoStatus]:
    """Every device of a connected arm (its servos, and the board where it has one)."""
    return devices_status(arm.link, {
        sid: regs.table for sid, regs in arm.regs.items()
        if sid in arm.map.servo_ids or arm.board_present})


def diagnostic_entry(status: ServoStatus, name: str) -> DiagnosticEntry:
    """``status`` as a ROS diagnostic (``/diagnostics`` of a recording): ``name`` (the
    joint it drives, or "board"), hardware id ``dynamixel:<ID>``, level ERROR with any
    error bit or no reply, else OK; voltage (V), temperature (°C), load (fraction of the
    stall torque) and the error bits as values."""
    from armlab.recording.messages import DiagnosticEntry, Level  # only while recording
    values = {"model": status.model, "errors": ", ".join(status.errors) or "none"}
    for key, value in (("voltage", status.voltage), ("temperature", status.temperature),
                       ("load", status.load), ("torque_enable", status.torque_enabled)):
        if value is not None:
            values[key] = f"{value:.3g}" if isinstance(value, float) else str(value)
    if status.missing is not None:
        level, message = Level.ERROR, f"no reply: {status.missing}"
    elif status.errors:
        level, message = Level.ERROR, ", ".join(status.errors)
    else:
        level, message = Level.OK, "OK"
    return DiagnosticEntry(f"{name} (ID {status.servo_id})", f"dynamixel:{status.servo_id}",
                           level, message, values)


def bus_status(link: Link, ids: Iterable[int]) -> list[ServoStatus]:
    """Each of ``ids`` on a bare bus: its model number first (:func:`device_table`),
    then its condition; an ID without a reply, or with a model no table knows, is a row
    saying so."""
    link.capabilities.require(Feature.DIAGNOSTICS)
    out = []
    for sid in ids:
        try:
            table = device_table(link, sid)
        except (BusTimeoutError, PacketError, ServoError, InputError) as exc:
            out.append(ServoStatus(sid, "?", ErrorBit(0), {}, missing=str(exc)))
            continue
        out.append(_status_or_missing(link, sid, table))
    return out


def device_table(link: Link, servo_id: int) -> ControlTable:
    """The control table of the model device ``servo_id`` reports (one READ, which a
    servo in an error condition answers too); InputError for a model no table knows."""
    link.capabilities.require(Feature.DIAGNOSTICS)
    data, _ = link.read_status(servo_id, *MODEL_NUMBER)
    number = int.from_bytes(data, "little")
    return board_table() if number == BOARD_MODEL_NUMBER else control_table(number)


@dataclass(frozen=True)
class Cleared:
    """What :func:`clear_error` did: the device ``before`` and ``after``, and each write
    (``"torque_limit ← 1023"``)."""

    before: ServoStatus
    after: ServoStatus
    wrote: tuple[str, ...]

    @property
    def cleared(self) -> bool:
        """No condition left and the servo no longer shut down."""
        return not conditions(self.after.error) and not self.after.shut_down

    def summary(self) -> str:
        sid = self.before.servo_id
        if not self.wrote:
            return f"ID {sid}: no error and not shut down: nothing to clear"
        if self.cleared:
            was = ", ".join(self.before.errors) or "a shutdown"
            return (f"ID {sid}: cleared ({was}); torque limit {self.after.torque_limit}, "
                    "torque on, holding where it is (within its angle limits)")
        return f"ID {sid}: not cleared: " + "; ".join(self.after.persisting()
                                                      or [self.after.error.describe()])


def clear_error(link: Link, servo_id: int, table: ControlTable) -> Cleared:
    """Recover servo ``servo_id`` from a shutdown (module docstring); a device without a
    torque limit (the board) has nothing to clear."""
    if not table.has("torque_limit"):
        raise InputError(f"ID {servo_id} ({table.model}) has no torque limit: there is no "
                         "shutdown to clear")
    before = read_status(link, servo_id, table)
    if not conditions(before.error) and not before.shut_down:
        return Cleared(before, before, ())
    v = before.values
    lo, hi = v["cw_angle_limit"], v["ccw_angle_limit"]
    hold = v["present_position"] if lo == hi == 0 else min(max(v["present_position"], lo), hi)
    wrote = []
    # the goal first, while the torque limit is still 0: re-armed, it holds where it is
    for name, value in (("goal_position", hold), ("torque_limit", v["max_torque"]),
                        ("torque_enable", 1)):
        _write(link, servo_id, table, name, value)
        wrote.append(f"{name} ← {value}")
    return Cleared(before, read_status(link, servo_id, table), tuple(wrote))


def _write(link: Link, servo_id: int, table: ControlTable, name: str, value: int) -> None:
    """A write whose status may still carry the servo's condition bits (the write is
    done: a servo answers it with them); any other error bit raises."""
    reg = table.register(name)
    try:
        link.write(servo_id, reg.address, reg.encode(value))
    except ServoError as exc:
        if refused(exc.error):
            raise


def reboot(servo_id: int, table: ControlTable) -> None:
    """REBOOT is a Protocol 2.0 instruction: always UnsupportedError for the Protocol
    1.0 devices armlab drives (power-cycle the servo; :func:`clear_error` recovers a
    shutdown without one)."""
    raise UnsupportedError(
        f"ID {servo_id} ({table.model}) speaks Protocol 1.0, which has no REBOOT "
        "instruction (Protocol 2.0 has): switch its power off and on to restart it; "
        "Clear error recovers a shutdown without that")

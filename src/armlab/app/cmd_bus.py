"""``armlab bus ...`` (talk to devices on a bus) and ``armlab move`` (drive an arm).

``bus scan URL``, ``bus ping URL ID``, ``bus read URL ID REGISTER [SIZE]``,
``bus write URL ID REGISTER VALUE``, ``bus status URL [--ids ...] [--robot R]`` (each
servo's temperature, voltage, load, torque, error bits), ``bus clear URL ID`` (recover a
servo's shutdown), ``bus latency DEVICE [--set MS]``. REGISTER is a
control-table name (``present_position``) or an address; names are looked up in the
table of the model the device reports. ``move ROBOT --to Q.. [--period S] [--bus URL]``
moves an arm (default: the simulated arm, ``sim://ROBOT``); joint values in degrees, mm
for a prismatic joint. URLs: see :mod:`armlab.bus.transport`.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from armlab.app.cli import Count, Number, Subcommands, add_command, on_ctrl_c
from armlab.app.results import OMIT_NONE
from armlab.app.servo_status import BusStatus, ClearReport, clear_report, status_row, status_text
from armlab.bus import Arm, Bus, control_table, diagnostics, open_bus
from armlab.bus.client import IdChange
from armlab.bus.control_table import BOARD_MODEL_NUMBER, ControlTable, Register, board_table
from armlab.bus.conversions import JointMap, gripper_degrees
from armlab.bus.current import move_in_current_mode
from armlab.bus.errors import (
    BusError,
    BusTimeoutError,
    MoveStopped,
    PacketError,
    TransportError,
    UnsupportedError,
)
from armlab.bus.legacy import LEGACY_NOTICE
from armlab.bus.registers import device_registers
from armlab.bus.transport import latency_timer, latency_warning, set_latency_timer
from armlab.checks import quote
from armlab.errors import InputError
from armlab.recording.writer import check_destination
from armlab.robot import Robot, load_robot
from armlab.units import format_joint, joints_from_user, joints_to_user, length_from_user

__all__ = ["Found", "Latency", "MoveReport", "Ping", "RegisterRead", "RegisterWrite", "Scan",
           "bus_clear", "bus_read", "bus_scan", "bus_status", "bus_write", "move", "register"]


@dataclass(frozen=True)
class Found:
    """A device that answered a scan; ``model`` its name when the catalog knows it;
    ``protocol`` the one it answered in (another than the scan spoke: ``mismatch``, its
    model unread)."""
    id: int
    model_number: int | None
    model: str | None
    protocol: int = 1
    mismatch: bool = False


@dataclass(frozen=True)
class Scan:
    """``tried``: the protocols the scan spoke, in turn."""
    url: str
    found: list[Found]
    tried: list[int]


@dataclass(frozen=True)
class Ping:
    """``error``: the status packet's error bits, described."""
    url: str
    id: int
    model_number: int | None
    model: str | None
    error: str


@dataclass(frozen=True)
class RegisterRead:
    """``register`` is None when read at a bare address."""
    url: str
    id: int
    register: str | None
    address: int
    size: int
    value: int


@dataclass(frozen=True)
class RegisterWrite:
    """``before``: the value read before an EEPROM or limit register was written;
    ``warnings``: what the change means; ``id_change``: what the pings after an ID
    write found."""
    url: str
    id: int
    register: str
    address: int
    value: int
    before: int | None = field(default=None, metadata={"json": "omit_none"})
    warnings: tuple[str, ...] | None = field(default=None, metadata={"json": "omit_none"})
    id_change: IdChange | None = field(default=None, metadata={"json": "omit_none"})


@dataclass(frozen=True)
class Latency:
    device: str
    latency_ms: int


@dataclass(frozen=True)
class MoveReport:
    """``armlab move``: joint values in degrees (mm), the stream's statistics."""
    robot: str
    bus: str
    start: list[float]
    goal: list[float]
    final: list[float]
    arrived: bool
    duration_s: float
    samples: int
    sent: int
    skipped: int
    late_ticks: int
    summary: str
    gripper_mm: float | None = field(default=None, metadata=OMIT_NONE)  # set after the move
    recording: str | None = field(default=None, metadata=OMIT_NONE)   # its summary


def register(sub: Subcommands) -> None:
    p = add_command(sub, "bus", _no_action)
    bus_sub = p.add_subparsers(dest="bus_command", required=True, metavar="ACTION")
    q = add_command(bus_sub, "scan", _scan,
                    "list the IDs that answer, with their model numbers")
    _url(q)
    q.add_argument("--ids", default="0-253", metavar="A-B",
                   help="range of IDs to try (default 0-253)")
    q.add_argument("--protocol", choices=["1", "2", "both"], default=None,
                   help="the Dynamixel protocol to speak (default: the URL's ?protocol=, "
                        "else 1); both: 1.0, then 2.0, saying which answered")
    q = add_command(bus_sub, "ping", _ping, "ping one device")
    _url(q)
    q.add_argument("id", type=Count(0), metavar="ID")
    q = add_command(bus_sub, "read", _read, "read a register (name or address)")
    _url(q)
    q.add_argument("id", type=Count(0), metavar="ID")
    q.add_argument("register", metavar="REGISTER")
    q.add_argument("size", type=Count(1), nargs="?", default=None, metavar="SIZE",
                   help="bytes to read at a numeric address (default: the register's size)")
    q = add_command(bus_sub, "write", _write, "write a register (name or address)")
    _url(q)
    q.add_argument("id", type=Count(0), metavar="ID")
    q.add_argument("register", metavar="REGISTER")
    q.add_argument("value", type=Count(0), metavar="VALUE")
    q.add_argument("--force", action="store_true",
                   help="write an ID even when another device answers there")
    q = add_command(bus_sub, "status", _status,
                    "each servo's temperature, voltage, load, torque and error bits")
    _url(q)
    q.add_argument("--ids", default=None, metavar="IDS",
                   help="IDs to read, e.g. 1-6,100 (default: the --robot's devices, else "
                   "every ID that answers a ping, 0-253)")
    q.add_argument("--robot", default=None, metavar="ROBOT",
                   help="the arm on the bus: its devices and their models, from its model")
    q = add_command(bus_sub, "clear", _clear,
                    "clear a servo's shutdown: torque limit back to max torque, torque on")
    _url(q)
    q.add_argument("id", type=Count(0), metavar="ID")
    q = add_command(bus_sub, "latency", _latency,
                    "show or set a USB adapter's latency timer (Linux)")
    q.add_argument("device", metavar="DEVICE")
    q.add_argument("--set", type=Count(1), default=None, metavar="MS", dest="set_ms",
                   help="write the latency timer (1 ms is the useful value)")

    p = add_command(sub, "move", _move)
    p.add_argument("robot", metavar="ROBOT")
    p.add_argument("--to", nargs="+", type=Number("deg or mm"), required=True, metavar="Q",
                   help="goal joint values, degrees (mm for a prismatic joint)")
    p.add_argument("--period", type=Number("s", "positive"), default=None, metavar="S",
                   help="duration of the move, s (default: the shortest within the "
                   "servos' limits)")
    p.add_argument("--bus", default=None, metavar="URL",
                   help="the arm's bus (default: sim://ROBOT, the simulated arm)")
    p.add_argument("--baud", type=Count(1), default=None, help="baud rate (default 1000000)")
    p.add_argument("--gripper", type=Number("mm", "non-negative"), default=None, metavar="MM",
                   help="then open the gripper to MM (0 = closed)")
    p.add_argument("--control", choices=("position", "current"), default="position",
                   help="current: computed torque with the servos in current mode "
                   "(X-series servos that measure current), then position mode holds")
    p.add_argument("--record", type=Path, default=None, metavar="DIR",
                   help="record the session to DIR, a new rosbag2 directory (MCAP): joints "
                   "commanded and measured, /tf, the URDF, diagnostics, the plan")


def _url(p: argparse.ArgumentParser) -> None:
    p.add_argument("url", metavar="URL", help="bus URL: a serial device, socket://HOST:PORT, "
                   "sim://ROBOT, loop://, legacy+URL")
    p.add_argument("--baud", type=Count(1), default=None, help="baud rate (default 1000000)")


def _no_action(args: argparse.Namespace) -> tuple[Scan, str]:  # pragma: no cover
    raise InputError("bus: give an action (scan, ping, read, write, status, clear, latency)")


def _open(url: str, baud: int | None) -> Bus:
    link = open_bus(url, baud)
    if not isinstance(link, Bus):
        link.close()
        raise UnsupportedError(f"{url}: the bus commands need a Dynamixel bus; "
                               f"{LEGACY_NOTICE}")
    warning = latency_warning(url)
    if warning:
        print(f"armlab: note: {warning}", file=sys.stderr)
    return link


def _id_range(text: str) -> range:
    try:
        a, _, b = text.partition("-")
        lo, hi = int(a), int(b or a)
    except ValueError:
        raise InputError(f"--ids {quote(text)}: expected A-B, e.g. 1-6") from None
    if not 0 <= lo <= hi <= 253:
        raise InputError(f"--ids {quote(text)}: IDs run 0..253")
    return range(lo, hi + 1)


def _id_list(text: str) -> list[int]:
    """``1-6,100``: IDs and ranges, comma-separated, each in 0..253."""
    ids: dict[int, None] = {}
    for part in text.split(","):
        ids.update(dict.fromkeys(_id_range(part.strip())))
    return list(ids)


def bus_status(bus: Bus, ids: list[int] | None = None, robot: str | None = None
               ) -> BusStatus:
    """Each device's condition: ``robot``'s devices (their models from its model file,
    one READ each), ``ids`` of them or of a bare bus, or every ID that answers a ping."""
    if robot is not None:
        regs = device_registers(JointMap.of(load_robot(robot).model))
        tables = {sid: r.table for sid, r in regs.items() if ids is None or sid in ids}
        rows = diagnostics.devices_status(bus, tables)
        rows += diagnostics.bus_status(bus, [i for i in ids or () if i not in tables])
    else:
        if ids is None:
            ids = [sid for sid in range(254) if _answers(bus, sid)]
        rows = diagnostics.bus_status(bus, ids)
    return BusStatus(bus.url, [status_row(r) for r in rows])


def _answers(bus: Bus, servo_id: int) -> bool:
    try:
        bus.ping(servo_id, retries=0)
    except (BusTimeoutError, PacketError):
        return False
    return True


def bus_clear(bus: Bus, servo_id: int) -> ClearReport:
    """Clear error on ``servo_id`` (:func:`armlab.bus.diagnostics.clear_error`)."""
    table = diagnostics.device_table(bus, servo_id)
    return clear_report(bus.url, diagnostics.clear_error(bus, servo_id, table))


def bus_scan(bus: Bus, ids: range, protocols: Sequence[int] | None = None) -> Scan:
    """The devices that answer ``ids`` in each of ``protocols`` (default: the bus's)."""
    tried = [bus.protocol] if protocols is None else list(protocols)
    return Scan(bus.url, [Found(f.servo_id, f.model_number, _model_name(f.model_number),
                                f.protocol, f.mismatch)
                          for f in bus.scan(ids, tried)], tried)


def _model_name(number: int | None) -> str | None:
    if number is None:
        return None
    if number == BOARD_MODEL_NUMBER:
        return "armlab board"
    try:
        return control_table(number).model
    except InputError:
        return None


def _table_of(bus: Bus, servo_id: int) -> ControlTable:
    number = bus.model_number(servo_id)
    return board_table() if number == BOARD_MODEL_NUMBER else control_table(number)


def _register(bus: Bus, servo_id: int, key: str) -> Register:
    return _table_of(bus, servo_id).register(int(key) if key.isdigit() else key)


def bus_read(bus: Bus, servo_id: int, key: str, size: int | None = None) -> RegisterRead:
    if key.isdigit() and size is not None:
        address, name = int(key), None
    else:
        reg = _register(bus, servo_id, key)
        address, size, name = reg.address, reg.size, reg.name
    value = bus.read_value(servo_id, address, size)
    return RegisterRead(bus.url, servo_id, name, address, size, value)


def bus_write(bus: Bus, servo_id: int, key: str, value: int, *,
              force: bool = False) -> RegisterWrite:
    """Write ``value`` into register ``key`` of ``servo_id``, checked against its table.

    An EEPROM register (kept over a power cycle) or a limit register is read first and
    the change described (``warnings``). The ID is written only when no device answers
    at the new one (``force``: anyway), then both IDs are pinged (``id_change``)."""
    table = _table_of(bus, servo_id)
    reg = table.register(int(key) if key.isdigit() else key)
    if "W" not in reg.access:
        raise InputError(f"register {reg.name} (address {reg.address}) is read-only")
    lo = 0 if reg.lo is None else reg.lo
    hi = (1 << (8 * reg.size)) - 1 if reg.hi is None else reg.hi
    if not lo <= value <= hi:
        raise InputError(f"{reg.name} = {value} is outside its range {lo}..{hi}; nothing "
                         "was sent")
    if reg.name == "id":
        return _write_id(bus, servo_id, reg, value, force)
    guarded = reg.eeprom or "limit" in reg.name
    before = bus.read_value(servo_id, reg.address, reg.size) if guarded else None
    bus.write_value(servo_id, reg.address, value, reg.size)
    notes = None if before is None else _change_notes(bus, servo_id, table, reg, before, value)
    return RegisterWrite(bus.url, servo_id, reg.name, reg.address, value, before, notes)


def _change_notes(bus: Bus, servo_id: int, table: ControlTable, reg: Register,
                  before: int, value: int) -> tuple[str, ...]:
    kept = "EEPROM, kept over a power cycle" if reg.eeprom else "until a power cycle"
    notes = [f"ID {servo_id} {reg.name} (address {reg.address}, {kept}): {before} → {value}"
             + (" (unchanged)" if before == value else "")]
    if reg.name in ("cw_angle_limit", "ccw_angle_limit"):
        cw = bus.read_value(servo_id, table.address("cw_angle_limit"), 2)
        ccw = bus.read_value(servo_id, table.address("ccw_angle_limit"), 2)
        if cw == ccw == 0:
            notes.append(f"ID {servo_id}: both angle limits 0 is wheel mode: the servo turns "
                         "endlessly and ignores goal positions; armlab move refuses it")
        else:
            notes.append(f"ID {servo_id} now accepts goal positions {cw}..{ccw}; armlab "
                         "move refuses a servo whose range is narrower than its joint's "
                         "limits (a wider one is fine: the driver keeps the model's)")
    if reg.name == "status_return_level" and value == 0:
        notes.append(f"ID {servo_id} will answer PING only: nothing can read it; armlab "
                     "move refuses it")
    return tuple(notes)


def _write_id(bus: Bus, servo_id: int, reg: Register, value: int,
              force: bool) -> RegisterWrite:
    if value == servo_id:
        raise InputError(f"ID {servo_id} is already {value}; nothing was sent")
    if not force:
        try:
            bus.ping(value)
        except BusTimeoutError:
            pass
        else:
            raise InputError(f"ID {value} is taken: a device answers there, and two "
                             f"devices at one ID answer together and garble each other's "
                             f"replies; nothing was sent (--force writes it anyway)")
    change = bus.change_id(servo_id, value)
    if not change.new_answers:
        still = f"ID {servo_id} still answers" if change.old_answers \
            else f"ID {servo_id} does not answer either"
        raise BusError(f"ID {servo_id} id ← {value}: nothing answers at ID {value} and "
                       f"{still}; the ID did not change (is the servo locked?)")
    notes = [f"ID {servo_id} id (address {reg.address}, EEPROM, kept over a power cycle): "
             f"{servo_id} → {value}"]
    if change.old_answers:
        notes.append(f"ID {servo_id} still answers too: another device was there")
    return RegisterWrite(bus.url, servo_id, reg.name, reg.address, value, servo_id,
                         tuple(notes), change)


def _scan(args: argparse.Namespace) -> tuple[Scan, str]:
    protocols = None if args.protocol is None else (
        [1, 2] if args.protocol == "both" else [int(args.protocol)])
    with _open(args.url, args.baud) as bus:
        data = bus_scan(bus, _id_range(args.ids), protocols)
    spoke = " and ".join(f"{p}.0" for p in data.tried)
    lines = [f"{data.url}: {len(data.found)} device(s), Protocol {spoke} tried"]
    lines += [_found_line(f, len(data.tried) > 1) for f in data.found]
    return data, "\n".join(lines)


def _found_line(f: Found, say_protocol: bool) -> str:
    if f.mismatch:
        return (f"  ID {f.id:3d}  answered in Protocol {f.protocol}.0, not the one "
                f"spoken (scan with --protocol {f.protocol} to read its model)")
    return (f"  ID {f.id:3d}  model {f.model_number}" + (f" ({f.model})" if f.model else "")
            + (f", Protocol {f.protocol}.0" if say_protocol else ""))


def _ping(args: argparse.Namespace) -> tuple[Ping, str]:
    with _open(args.url, args.baud) as bus:
        bits = bus.ping(args.id)
        try:
            number: int | None = bus.model_number(args.id)
        except BusTimeoutError:
            number = None              # it answers PING only (status return level 0)
    data = Ping(args.url, args.id, number, _model_name(number), bits.describe())
    name = f" ({data.model})" if data.model else ""
    model = "model not readable (status return level 0?)" if number is None \
        else f"model {number}{name}"
    return data, f"ID {args.id}: {model}, {bits.describe()}"


def _read(args: argparse.Namespace) -> tuple[RegisterRead, str]:
    with _open(args.url, args.baud) as bus:
        data = bus_read(bus, args.id, args.register, args.size)
    name = data.register or f"address {data.address}"
    return data, f"ID {args.id} {name} = {data.value}"


def _write(args: argparse.Namespace) -> tuple[RegisterWrite, str]:
    with _open(args.url, args.baud) as bus:
        data = bus_write(bus, args.id, args.register, args.value, force=args.force)
    for note in data.warnings or ():
        print(f"armlab: warning: {note}", file=sys.stderr)
    text = f"ID {args.id} {data.register} ← {args.value}"
    change = data.id_change
    if change is not None:
        gone = "still answers" if change.old_answers else "no longer does"
        text += f": ID {change.new} answers, ID {change.old} {gone}"
    return data, text


def _status(args: argparse.Namespace) -> tuple[BusStatus, str]:
    ids = None if args.ids is None else _id_list(args.ids)
    if args.robot is not None:
        load_robot(args.robot)                   # a bad name before the port opens
    with _open(args.url, args.baud) as bus:
        data = bus_status(bus, ids, args.robot)
    return data, status_text(data)


def _clear(args: argparse.Namespace) -> tuple[ClearReport, str]:
    with _open(args.url, args.baud) as bus:
        data = bus_clear(bus, args.id)
    return data, data.summary


def _latency(args: argparse.Namespace) -> tuple[Latency, str]:
    if args.set_ms is not None:
        set_latency_timer(args.device, args.set_ms)
    ms = latency_timer(args.device)
    if ms is None:
        raise TransportError("not a USB-serial (FTDI) device with a latency timer",
                             url=args.device)
    return Latency(args.device, ms), f"{args.device}: latency timer {ms} ms"


def move(robot: Robot, q_user: list[float], period: float | None = None,
         url: str | None = None, baud: int | None = None,
         gripper_mm: float | None = None, control: str = "position",
         record: Path | None = None) -> MoveReport:
    """Move ``robot`` to ``q_user`` (degrees, mm) on ``url`` (default: the simulated arm),
    then, with ``gripper_mm``, open the gripper to that aperture (mm; 0 = closed);
    ``control`` "current": computed torque in current mode (X-series servos);
    ``record``: a new directory to record the session to (checked before connecting)."""
    if len(q_user) != robot.n:
        raise InputError(f"{robot.name} has {robot.n} joints, --to gave {len(q_user)} values")
    goal = joints_from_user(q_user, robot.model.prismatic)
    aperture = None if gripper_mm is None else float(length_from_user(gripper_mm))
    if aperture is not None:
        gripper_degrees(robot.model, aperture)      # refused here, before anything is sent
    if record is not None:
        check_destination(record)
    if url is not None and url.startswith("legacy+"):
        print(f"armlab: note: {LEGACY_NOTICE}", file=sys.stderr)
    warning = None if url is None else latency_warning(url)
    if warning:
        print(f"armlab: note: {warning}", file=sys.stderr)
    with Arm.connect(robot, url, baud=baud) as arm, on_ctrl_c(arm.request_stop):
        recording = None if record is None else arm.record(record)
        start = arm.joints()
        try:
            report = (move_in_current_mode(arm, goal, period) if control == "current"
                      else arm.move_to(goal, period))
        except MoveStopped as exc:
            raise _stopped_by_the_user(robot, exc) from None
        finally:
            if recording is not None:
                recording.close()
                print(f"armlab: {recording.summary()}", file=sys.stderr)
        if aperture is not None:
            arm.gripper(aperture)
    prismatic = robot.model.prismatic
    def user(q: np.ndarray) -> list[float]:
        return [float(v) for v in joints_to_user(q, prismatic)]
    return MoveReport(robot.name, arm.link.url, user(start), user(report.goal),
                      user(report.final), report.arrived, report.duration, report.samples,
                      report.sent, report.ticks.skipped, report.ticks.late, report.summary(),
                      gripper_mm, None if recording is None else recording.summary())


def _stopped_by_the_user(robot: Robot, exc: MoveStopped) -> MoveStopped:
    """The stop, worded for the command line: where the arm holds, in degrees and mm."""
    holds = "where it is"
    if exc.held is not None:
        holds = "at " + ", ".join(
            f"{name} = {format_joint(float(v), p, 1)}"
            for name, v, p in zip(robot.model.limits.names, exc.held, robot.model.prismatic,
                                  strict=True))
    return MoveStopped(robot=robot.name, sample=exc.sample, time=exc.time, held=exc.held,
                       reason="by the user (Ctrl-C)", holds=holds)


def _move(args: argparse.Namespace) -> tuple[MoveReport, str]:
    robot = load_robot(args.robot)
    data = move(robot, args.to, args.period, args.bus, args.baud, args.gripper, args.control,
                args.record)
    fmt = ", ".join(f"{v:.1f}" for v in data.final)
    text = f"{robot.name} on {data.bus}: {data.summary}\nfinal joints: {fmt}"
    if data.gripper_mm is not None:
        text += f"\ngripper: {data.gripper_mm:.1f} mm"
    return data, text

"""The driver against the link interface alone: a third, minimal link that records every
access and checks it against the devices' control tables. The driver decides from the
link's declared capabilities (never from its type) and takes every register address from
the tables, so the same moves run on tables whose addresses are all shifted."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Mapping
from dataclasses import replace

import numpy as np
import pytest

from armlab import load_robot
from armlab.bus import (
    Arm,
    BusStats,
    Capabilities,
    ControlTable,
    ErrorBit,
    Feature,
    UnsupportedError,
)
from armlab.bus.control_table import BOARD_ID, control_tables
from armlab.bus.conversions import JointMap
from armlab.bus.sim import VirtualClock
from armlab.errors import InputError

BOARD = "armlab-board"      # the board's table, by model name
ALL = Capabilities("the test link")
NOTHING_EXTRA = Capabilities("the test link", lacks={
    Feature.PRISMATIC_AXIS: "it has no wire to the board's motor",
    Feature.MODEL_NUMBER: "it reads positions only",
    Feature.TORQUE: "it has no torque command",
    Feature.MOVING_FLAG: "it reads positions only"}, status_return_level=1)
# the registers of each feature: what the link refuses when it lacks the feature
FEATURE_REGISTERS = {
    Feature.PRISMATIC_AXIS: {"prismatic_goal", "prismatic_speed", "prismatic_present"},
    Feature.MODEL_NUMBER: {"model_number"},
    Feature.TORQUE: {"torque_enable", "torque_limit"},
    Feature.MOVING_FLAG: {"moving"},
}


class RecordingLink:
    """Register memories built from ``tables`` for the devices of ``robot``; every access
    must hit whole registers of the device's table (else AssertionError), is recorded by
    register name, and is refused when the declared capabilities lack it. A goal takes
    effect at once (present = goal), so nothing ever moves."""

    def __init__(self, robot: str, capabilities: Capabilities,
                 tables: Mapping[str, ControlTable] | None = None):
        self.url = "test://" + robot
        self.capabilities = capabilities
        self.clock = VirtualClock()
        self.stats = BusStats()
        model = load_robot(robot).model
        tables = control_tables() if tables is None else tables
        self.tables = {j.servo.bus_id: tables[j.servo.model.model]
                       for j in model.joints if j.servo is not None}
        self.tables[BOARD_ID] = tables[BOARD]
        self.memory = {sid: t.defaults() for sid, t in self.tables.items()}
        for sid in self.memory:         # each device configured at its own ID, as on an arm
            self._set(sid, "id", sid)
        for sid, raw in JointMap.of(model).raw_positions(model.home).items():   # at home
            self._set(sid, "present_position", raw)
        self.log: list[tuple[str, int, str]] = []     # (read/write/sync, id, register)
        self.sync_writes: list[tuple[int, int, tuple[int, ...]]] = []
        self.closed = False

    def _register(self, sid: int, address: int, size: int, op: str) -> str:
        reg = self.tables[sid].register(address)     # InputError unless a register start
        assert size == reg.size, f"{op} {size} bytes at {reg.name} ({reg.size} bytes)"
        for feature, names in FEATURE_REGISTERS.items():
            if reg.name in names and not self.capabilities.supports(feature):
                raise AssertionError(f"the driver asked for {reg.name} of device {sid}")
        self.log.append((op, sid, reg.name))
        return reg.name

    def _value(self, sid: int, name: str) -> int:
        reg = self.tables[sid].register(name)
        return int.from_bytes(self.memory[sid][reg.address:reg.end], "little")

    def _set(self, sid: int, name: str, value: int) -> None:
        reg = self.tables[sid].register(name)
        self.memory[sid][reg.address:reg.end] = value.to_bytes(reg.size, "little")

    def ping(self, servo_id: int) -> ErrorBit:
        self.log.append(("ping", servo_id, ""))
        return ErrorBit(0)

    def read(self, servo_id: int, address: int, count: int) -> bytes:
        self._register(servo_id, address, count, "read")
        return bytes(self.memory[servo_id][address:address + count])

    def write(self, servo_id: int, address: int, data: bytes) -> None:
        name = self._register(servo_id, address, len(data), "write")
        assert self.tables[servo_id].register(name).writable
        self.memory[servo_id][address:address + len(data)] = data

    def sync_write(self, address: int, length: int, data: Mapping[int, bytes]) -> None:
        self.sync_writes.append((address, length, tuple(data)))
        for sid, item in data.items():
            table = self.tables[sid]
            goal = table.register(address)
            speed = table.register(goal.end)
            assert length == len(item) == goal.size + speed.size
            self._register(sid, address, goal.size, "sync")
            self._register(sid, goal.end, speed.size, "sync")
            self.memory[sid][address:address + length] = item
            present = "prismatic_present" if sid == BOARD_ID else "present_position"
            self._set(sid, present, int.from_bytes(item[:goal.size], "little"))

    def model_number(self, servo_id: int) -> int:
        reg = self.tables[servo_id].register("model_number")
        return int.from_bytes(self.read(servo_id, reg.address, reg.size), "little")

    def learn_status_return_level(self, servo_id: int) -> int:
        assert self.capabilities.status_return_level is None
        self.log.append(("learn", servo_id, "status_return_level"))
        return self._value(servo_id, "status_return_level")

    def close(self) -> None:
        self.closed = True


def names(link: RecordingLink, op: str, sid: int | None = None) -> set[str]:
    return {name for o, s, name in link.log if o == op and (sid is None or s == sid)}


def shifted(by_servo: int, by_board: int) -> dict[str, ControlTable]:
    """The shipped tables with every register moved: servos by one offset, the board by
    another (so their goals no longer share an address)."""
    out = {}
    for name, table in control_tables().items():
        shift = by_board if name == BOARD else by_servo
        regs = tuple(replace(r, address=r.address + shift) for r in table.registers)
        out[name] = replace(table, registers=regs)
    return out


# --------------------------------------------------------------------------------------
# Capabilities decide, not the link's type
# --------------------------------------------------------------------------------------

def test_a_link_that_can_do_everything_gets_the_whole_driver() -> None:
    link = RecordingLink("puma", ALL)
    arm = Arm(load_robot("puma"), link)
    assert arm.clock is link.clock                 # the link's clock, not a real one
    arm.check()
    servos = set(link.tables) - {BOARD_ID}
    assert {s for o, s, n in link.log if n == "model_number"} == servos | {BOARD_ID}
    assert {s for o, s, _ in link.log if o == "learn"} == servos | {BOARD_ID}
    goal = np.array([0.2, -0.1, 0.3, 0.0, 0.4, -0.2])
    report = arm.move_to(goal, 0.5, fit=True)
    assert report.arrived and report.error < 0.01
    # torque on before the move: each servo's limit restored, then enabled, and the board
    for sid in servos:
        assert names(link, "write", sid) == {"torque_limit", "torque_enable"}
        assert link._value(sid, "torque_enable") == 1
        assert link._value(sid, "torque_limit") == 1023         # the register's maximum
    assert names(link, "write", BOARD_ID) == {"torque_enable"}
    assert not arm.moving() and names(link, "read") >= {"moving", "present_position"}
    arm.gripper(0.04)
    assert names(link, "write", BOARD_ID) == {"torque_enable", "gripper_goal"}


def test_a_link_that_lacks_features_is_never_asked_for_them() -> None:
    link = RecordingLink("scara", NOTHING_EXTRA)     # asking it trips an AssertionError
    arm = Arm(load_robot("scara"), link)
    arm.check()
    assert {o for o, _, _ in link.log} == {"ping"}    # presence only: no model numbers
    home = arm.model.home
    goal = home + np.array([0.3, -0.2, 0.0, 0.1])
    report = arm.move_to(goal, 0.5, fit=True)
    assert report.arrived, report.summary()
    assert np.isnan(arm.joints()[2])                  # the axis is not read
    assert not arm.moving()                           # present against goal, no flag
    assert {s for _, _, s in link.sync_writes} == {(1, 2, 3)}   # servos only
    with pytest.raises(UnsupportedError) as info:
        arm.torque(True)
    assert str(info.value) == ("the test link cannot switch the servos' torque: it has no "
                               "torque command")


def test_a_link_without_the_axis_refuses_to_move_it_naming_itself() -> None:
    link = RecordingLink("scara", NOTHING_EXTRA)
    arm = Arm(load_robot("scara"), link)
    goal = arm.model.home + np.array([0.0, 0.0, 0.02, 0.0])
    with pytest.raises(UnsupportedError) as info:
        arm.move_to(goal, 0.5, fit=True)
    assert str(info.value) == ("the test link cannot drive the prismatic axis (l5): it has "
                               "no wire to the board's motor; give it as 20.000 mm (unchanged)")
    assert link.sync_writes == []


# --------------------------------------------------------------------------------------
# Register addresses come from the control tables
# --------------------------------------------------------------------------------------

@pytest.mark.parametrize("robot", ["puma", "scara"])
def test_every_address_the_driver_uses_comes_from_the_tables(robot: str) -> None:
    tables = shifted(by_servo=3, by_board=7)
    link = RecordingLink(robot, ALL, tables)      # a register start of these, or it fails
    arm = Arm(load_robot(robot), link, tables=tables)
    arm.check()
    goal = arm.model.lower + 0.6 * (arm.model.upper - arm.model.lower)
    report = arm.move_to(goal, 0.5, fit=True)
    assert report.arrived, report.summary()
    np.testing.assert_allclose(arm.joints(), goal, atol=0.01)
    arm.moving()
    arm.gripper(0.02)
    arm.torque(False)
    servo = tables["AX-12A"].register
    board = tables[BOARD].register
    expected = {(servo("goal_position").address, 4)}
    if arm.map.board_joint is not None:
        expected.add((board("prismatic_goal").address, 4))
    assert {(a, n) for a, n, _ in link.sync_writes} == expected   # one per goal address
    used = {name for _, _, name in link.log}
    assert used >= {"goal_position", "moving_speed", "present_position", "moving",
                    "torque_enable", "torque_limit", "model_number", "gripper_goal"}


def test_a_table_whose_speed_does_not_follow_its_goal_is_refused() -> None:
    tables = dict(control_tables())
    ax = tables["AX-12A"]
    regs = tuple(replace(r, address=50) if r.name == "moving_speed" else r
                 for r in ax.registers)
    tables["AX-12A"] = replace(ax, registers=regs)
    with pytest.raises(InputError, match=r"AX-12A: moving_speed \(address 50, 2 bytes\) "
                                         r"does not directly follow goal_position"):
        Arm(load_robot("puma"), RecordingLink("puma", ALL), tables=tables)


# --------------------------------------------------------------------------------------
# The driver stands on the bus layer alone
# --------------------------------------------------------------------------------------

@pytest.mark.slow
def test_the_driver_never_imports_the_simulator_or_the_legacy_board() -> None:
    code = ("import sys, armlab.bus.arm\n"
            "print(sorted(m for m in sys.modules if m.startswith(('armlab.bus.sim', "
            "'armlab.bus.legacy'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]"

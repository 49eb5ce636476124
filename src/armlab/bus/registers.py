"""The registers the arm driver uses on each device, by name from the device's control
table: a servo's and the board's have different names for the same roles.

====================  ====================  =========================================
role                  servo                 board (ID 100)
====================  ====================  =========================================
goal                  ``goal_position``     ``prismatic_goal`` (length, 0.1 mm)
speed (after goal)    ``moving_speed``      ``prismatic_speed``
present               ``present_position``  ``prismatic_present``
moving                ``moving``            ``moving``
torque enable         ``torque_enable``     ``torque_enable`` (motor and gripper PWM)
torque limit          ``torque_limit``      —
gripper               —                     ``gripper_goal`` (degrees)
ID                    ``id``                ``id``
lowest goal           ``cw_angle_limit``    ``prismatic_lower_limit``
highest goal          ``ccw_angle_limit``   ``prismatic_upper_limit``
status return level   ``status_return_level``  ``status_return_level``
====================  ====================  =========================================

The driver streams goal and speed together, one 4-byte record (goal L, H, speed L, H) per
device, so a table whose speed does not directly follow its goal is refused.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from armlab.bus.control_table import BOARD_ID, ControlTable, Register, board_table, control_table
from armlab.bus.conversions import JointMap
from armlab.errors import InputError

__all__ = ["RECORD", "DeviceRegisters", "device_registers", "goal_records"]

RECORD = 4        # bytes: goal position and moving speed, 2 each


@dataclass(frozen=True)
class DeviceRegisters:
    """One device's registers for the driver (see the module docstring)."""

    table: ControlTable
    goal: Register
    present: Register
    moving: Register
    torque_enable: Register
    id: Register
    lowest: Register                        # the goal range the device itself accepts
    highest: Register
    status_return_level: Register
    torque_limit: Register | None = None    # servos: an overload drops it to 0
    gripper: Register | None = None         # the board: the gripper's angle

    @classmethod
    def servo(cls, table: ControlTable) -> DeviceRegisters:
        reg = table.register
        _check_record(table, reg("goal_position"), reg("moving_speed"))
        return cls(table, reg("goal_position"), reg("present_position"), reg("moving"),
                   reg("torque_enable"), reg("id"), reg("cw_angle_limit"),
                   reg("ccw_angle_limit"), reg("status_return_level"),
                   torque_limit=reg("torque_limit"))

    @classmethod
    def board(cls, table: ControlTable) -> DeviceRegisters:
        reg = table.register
        _check_record(table, reg("prismatic_goal"), reg("prismatic_speed"))
        return cls(table, reg("prismatic_goal"), reg("prismatic_present"), reg("moving"),
                   reg("torque_enable"), reg("id"), reg("prismatic_lower_limit"),
                   reg("prismatic_upper_limit"), reg("status_return_level"),
                   gripper=reg("gripper_goal"))


def _check_record(table: ControlTable, goal: Register, speed: Register) -> None:
    if goal.size + speed.size != RECORD or speed.address != goal.end:
        raise InputError(
            f"{table.model}: {speed.name} (address {speed.address}, {speed.size} bytes) "
            f"does not directly follow {goal.name} (address {goal.address}, {goal.size} "
            f"bytes); the driver sends them as one {RECORD}-byte record")


def device_registers(joints: JointMap, tables: Mapping[str, ControlTable] | None = None,
                     ) -> dict[int, DeviceRegisters]:
    """``{device id: its registers}`` for every servo of ``joints`` and the board when
    the model needs it (a board-driven axis or a gripper); ``tables`` default to the
    shipped control tables."""
    regs = {sid: DeviceRegisters.servo(control_table(b.model.model, tables))
            for sid, b in zip(joints.servo_ids, joints.bindings, strict=True)}
    if joints.board_joint is not None or joints.model.gripper is not None:
        regs[BOARD_ID] = DeviceRegisters.board(board_table(tables))
    return regs


def goal_records(regs: Mapping[int, DeviceRegisters], ids: Iterable[int],
                 ) -> list[tuple[int, tuple[int, ...]]]:
    """``[(address, device ids)]``: the devices of ``ids`` whose goal records share an
    address, one SYNC_WRITE each (one in all when the tables agree, as the shipped ones
    do)."""
    groups: dict[int, list[int]] = {}
    for sid in ids:
        groups.setdefault(regs[sid].goal.address, []).append(sid)
    return [(address, tuple(group)) for address, group in groups.items()]

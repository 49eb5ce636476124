"""Diagnostics on the simulated bus: each device's condition in one READ, an overload's bit
and its shutdown (the torque limit at 0) as the physical servo trips them, what clears it,
an overheating that persists, and the REBOOT a Protocol 1.0 servo does not have.

The overload is a real one of the physical simulator: the shoulder's torque limit set far
below what holding the arm needs (ROBOTIS's e-Manual: the torque limit caps the drive),
so the joint gives way, the servo model trips after its overload time and the shutdown
mask (36 at the factory: overheating and overload) drops the torque limit to 0. The
overheating: the temperature limit (EEPROM, address 11) set below the servo's present
temperature."""

from __future__ import annotations

import math

import pytest

from armlab.bus import Arm, ErrorBit, open_bus
from armlab.bus.client import Bus
from armlab.bus.control_table import BOARD_ID, control_table
from armlab.bus.diagnostics import (
    arm_status,
    bus_status,
    clear_error,
    read_status,
    reboot,
    status_span,
)
from armlab.bus.errors import ServoError, UnsupportedError
from armlab.bus.legacy import LegacyLink
from armlab.bus.sim import VirtualClock
from armlab.dynamics import gravity_torques
from armlab.errors import InputError
from armlab.model import load_model

PUMA = load_model("puma")
SHOULDER_ID = 2          # puma.toml: theta2 on the RX-64 at ID 2
SHOULDER_JOINT = 1
PUMA_IDS = {j.servo.bus_id for j in PUMA.joints if j.servo is not None}
TORQUE_LIMIT, TEMPERATURE_LIMIT = 34, 11     # ROBOTIS's AX/RX control table


def _puma() -> tuple[Bus, VirtualClock]:
    clock = VirtualClock()
    bus = open_bus("sim://puma", clock=clock)
    assert isinstance(bus, Bus)
    return bus, clock


def _overload_the_shoulder(bus: Bus, clock: VirtualClock) -> None:
    """A torque limit of 5/1023 of the stall torque, far below the shoulder's gravity
    torque: the servo cannot hold the arm and trips."""
    q = bus.simulator.joint_positions()
    j = SHOULDER_JOINT
    binding = PUMA.joints[j].servo
    assert binding is not None
    stall = binding.model.rating_at(PUMA.supply_voltage).stall_torque
    assert abs(gravity_torques(PUMA, q)[j]) > 5 / 1023 * stall * 10
    bus.write(SHOULDER_ID, TORQUE_LIMIT, (5).to_bytes(2, "little"))
    clock.advance(1.0)


def test_every_device_of_the_arm_in_one_read_each() -> None:
    with Arm.connect("puma", clock=VirtualClock()) as arm:
        sim = arm.link.simulator
        before = arm.link.stats.transactions
        rows = arm_status(arm)
        assert arm.link.stats.transactions - before == len(rows)
    assert [r.servo_id for r in rows] == [*sorted(PUMA_IDS), BOARD_ID]
    for row in rows:
        device = sim.devices[row.servo_id]
        assert row.model == device.table.model
        assert row.missing is None and row.errors == ()
        assert row.voltage == pytest.approx(PUMA.supply_voltage)
        assert row.torque_enabled is True           # power=held: the servos hold at power-up
        if row.servo_id == BOARD_ID:               # the board has none of these registers
            assert (row.temperature, row.load, row.torque_limit) == (None, None, None)
            continue
        assert row.temperature == device.value("present_temperature")
        assert row.torque_limit == device.value("max_torque") == 1023
        raw = device.value("present_load")
        assert row.load == pytest.approx((-1 if raw & 1024 else 1) * (raw & 1023) / 1023)


def test_the_one_read_spans_the_registers_in_the_table() -> None:
    ax = control_table("AX-12A")
    first, count = status_span(ax)
    # cw_angle_limit (6) .. present_temperature (43)
    assert (first, first + count) == (ax.address("cw_angle_limit"),
                                      ax.register("present_temperature").end)


def test_an_overload_shows_its_bit_and_the_torque_limit_at_zero_and_clear_restores_it(
        ) -> None:
    bus, clock = _puma()
    _overload_the_shoulder(bus, clock)
    rows = {r.servo_id: r for r in bus_status(bus, sorted(PUMA_IDS))}
    shoulder = rows[SHOULDER_ID]
    assert shoulder.errors == ("overload",) and shoulder.error == ErrorBit.OVERLOAD
    assert shoulder.torque_limit == 0 and shoulder.shut_down
    assert all(r.errors == () for sid, r in rows.items() if sid != SHOULDER_ID)
    fell = bus.simulator.joint_positions()
    table = control_table("RX-64")
    done = clear_error(bus, SHOULDER_ID, table)
    assert done.cleared and done.after.errors == ()
    assert done.after.torque_limit == 1023 and done.after.torque_enabled
    assert "cleared (overload)" in done.summary()
    # it holds where it fell (its goal: the present position within the angle limits)
    clock.advance(2.0)
    again = read_status(bus, SHOULDER_ID, table)
    assert again.errors == () and again.torque_limit == 1023
    v = done.before.values
    goal = min(max(v["present_position"], v["cw_angle_limit"]), v["ccw_angle_limit"])
    assert again.values["goal_position"] == goal
    # no further than from where it fell to inside its angle limits (and its sag)
    j = SHOULDER_JOINT
    moved = abs(bus.simulator.joint_positions()[j] - fell[j])
    assert moved <= abs(goal - v["present_position"]) * table.position_unit + math.radians(2)


def test_clear_with_nothing_to_clear_writes_nothing() -> None:
    bus, _ = _puma()
    before = bus.stats.transactions
    done = clear_error(bus, 1, control_table("AX-12A"))
    assert done.wrote == () and bus.stats.transactions - before == 1
    assert done.summary() == "ID 1: no error and not shut down: nothing to clear"


def test_an_overheating_that_persists_is_said() -> None:
    bus, _ = _puma()
    table = control_table("RX-28")
    with pytest.raises(ServoError, match="overheating"):   # the write's own status says it
        bus.write(3, TEMPERATURE_LIMIT, bytes([20]))
    row = read_status(bus, 3, table)
    assert row.errors == ("overheating",) and row.torque_limit == 0
    done = clear_error(bus, 3, table)
    assert not done.cleared
    assert done.after.torque_limit == 0            # tripped again at once: still too hot
    text = done.summary()
    assert "not cleared" in text and f"{row.temperature} °C" in text and "20 °C" in text


def test_the_board_has_no_shutdown_to_clear_and_reboot_needs_a_power_cycle() -> None:
    bus, _ = _puma()
    with pytest.raises(InputError, match="no torque limit"):
        clear_error(bus, BOARD_ID, control_table(2816))
    with pytest.raises(UnsupportedError, match=r"Protocol 1\.0.*power off and on"):
        reboot(2, control_table("RX-64"))


def test_an_absent_id_is_a_row_saying_so() -> None:
    bus, _ = _puma()
    (row,) = bus_status(bus, [42])
    assert row.missing is not None and "servo 42: no reply" in row.missing


def test_the_legacy_board_refuses_diagnostics_by_name() -> None:
    link = open_bus("legacy+sim://puma")
    assert isinstance(link, LegacyLink)
    with link, pytest.raises(UnsupportedError, match="cannot read the servos' condition"):
        bus_status(link, [1])


def test_a_read_status_returns_the_bits_a_plain_read_raises() -> None:
    bus, clock = _puma()
    _overload_the_shoulder(bus, clock)
    with pytest.raises(ServoError, match="overload"):
        bus.read(SHOULDER_ID, 36, 2)
    data, bits = bus.read_status(SHOULDER_ID, 36, 2)
    assert bits == ErrorBit.OVERLOAD
    assert int.from_bytes(data, "little") == bus.simulator.devices[SHOULDER_ID].value(
        "present_position")


def test_error_bits_by_name_bit_0_first() -> None:
    assert (ErrorBit.OVERLOAD | ErrorBit.OVERHEATING).names == ("overheating", "overload")
    assert ErrorBit(0x7F).names == ("input voltage", "angle limit", "overheating", "range",
                                    "checksum", "overload", "instruction")
    assert ErrorBit(0).names == () and ErrorBit(0).describe() == "no error"


def test_a_scan_finds_a_servo_that_an_overload_shut_down() -> None:
    bus, clock = _puma()
    _overload_the_shoulder(bus, clock)
    found = {f.servo_id: f.model_number for f in bus.scan(range(1, 7))}
    assert found[SHOULDER_ID] == control_table("RX-64").number

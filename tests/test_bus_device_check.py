"""The driver checks the servos it drives: at connect it reads each device's ID, goal
range (angle limits, wheel mode) and status return level, and refuses what contradicts
the model; a range wider than the model's is fine, and no goal outside a joint's
limits is ever sent, whatever the servo was told since."""

from __future__ import annotations

import numpy as np
import pytest

from armlab import point_to_point
from armlab.bus import Arm, GoalLimitError, Instruction
from armlab.bus import errors as bus_errors
from armlab.bus.control_table import BOARD_ID
from armlab.bus.protocol import Decoder
from armlab.bus.sim import VirtualClock


def unchecked(name: str) -> Arm:
    return Arm.connect(name, clock=VirtualClock(), check=False)


def poke(arm: Arm, sid: int, address: int, value: int, size: int = 2) -> None:
    """Set a register of the simulated device directly (as a `bus write` would have)."""
    sim = arm.link.simulator
    err = sim.devices[sid].write(address, value.to_bytes(size, "little"), sim.clock.now())
    assert err == 0


def refusal(arm: Arm) -> str:
    with pytest.raises(bus_errors.ServoSetupError) as info:
        arm.check()
    return str(info.value)


def test_the_shipped_arms_pass_the_check() -> None:
    for name in ("puma", "anthropomorphic", "scara"):
        with unchecked(name) as arm:
            arm.check()


def test_wheel_mode_is_refused_naming_the_servo_and_the_registers() -> None:
    with unchecked("puma") as arm:
        poke(arm, 2, 6, 0)
        poke(arm, 2, 8, 0)
        text = refusal(arm)
        lo, hi = arm.goals.raw_range(2)
        assert (f"servo 2: cw_angle_limit = 0, ccw_angle_limit = 0 (addresses 6, 8) is "
                f"wheel mode: it turns endlessly and ignores goal positions; the joint needs "
                f"cw_angle_limit ≤ {lo} and ccw_angle_limit ≥ {hi}") in text
        assert "servo 1" not in text


def test_limits_narrower_than_the_joints_are_refused() -> None:
    with unchecked("puma") as arm:
        lo, hi = arm.goals.raw_range(3)
        poke(arm, 3, 8, hi - 1)
        text = refusal(arm)
        assert (f"servo 3: ccw_angle_limit (address 8) = {hi - 1} is narrower than the "
                f"joint's limits, which need ≥ {hi} (raw goals {lo}..{hi})") in text
        assert "could not arrive" in text
        poke(arm, 3, 8, hi)                 # exactly the joint's range: fine
        arm.check()
        poke(arm, 3, 6, lo + 1)
        assert f"servo 3: cw_angle_limit (address 6) = {lo + 1} is narrower" in refusal(arm)


def test_the_boards_axis_limits_narrower_than_the_joint_are_refused() -> None:
    with unchecked("scara") as arm:
        lo, _hi = arm.goals.raw_range(BOARD_ID)
        poke(arm, BOARD_ID, 6, lo + 5)
        text = refusal(arm)
        assert (f"the board (ID 100): prismatic_lower_limit (address 6) = {lo + 5} is "
                f"narrower than the joint's limits, which need ≤ {lo}") in text


def test_status_return_level_zero_is_refused() -> None:
    with unchecked("puma") as arm:
        poke(arm, 4, 16, 0, size=1)
        text = refusal(arm)
        assert ("servo 4: status_return_level (address 16) = 0: it answers PING only, and "
                "the driver reads every position; set it to 1 or 2") in text


def test_status_return_level_one_works() -> None:
    with unchecked("puma") as arm:
        poke(arm, 4, 16, 1, size=1)
        arm.check()
        assert arm.move_to(arm.model.pose("rest"), 1.0).arrived


def test_an_id_register_that_disagrees_is_refused() -> None:
    """A real servo replies with its ID register's value, which the client checks, so
    this guards a link that relays replies (a board, a bridge) and got them wrong."""
    with unchecked("puma") as arm:
        read = arm.link.read

        def relayed(sid: int, address: int, count: int) -> bytes:
            return bytes([9]) if (sid, address) == (5, 3) else read(sid, address, count)

        arm.link.read = relayed  # type: ignore[method-assign]
        assert "servo 5: register id (address 3) reads 9, not 5" in refusal(arm)


def _goal_packets(arm: Arm) -> list[tuple[int, int]]:
    out: list[tuple[int, int]] = []
    transport = arm.link.transport
    original = transport.write
    decoder = Decoder()

    def write(data: bytes) -> None:
        for p in decoder.feed(data):
            if p.code == Instruction.SYNC_WRITE and p.params[0] == 30:
                size = p.params[1]
                for k in range(2, len(p.params), size + 1):
                    out.append((p.params[k], p.params[k + 1] | p.params[k + 2] << 8))
        original(data)

    transport.write = write  # type: ignore[method-assign]
    return out


def test_wider_servo_limits_are_fine_and_the_model_s_limits_still_hold() -> None:
    """A servo told to accept its whole range (as `bus write` could, even after connect)
    still never receives a goal outside the joint's limits from the driver."""
    with unchecked("puma") as arm:
        for sid in arm.map.servo_ids:
            poke(arm, sid, 6, 0)
            poke(arm, sid, 8, 1023)
        arm.check()                                   # wider than the model: accepted
        goals = _goal_packets(arm)
        upper = arm.model.upper.copy()
        with pytest.raises(GoalLimitError):
            arm.move_to(upper + 0.01, 1.0)
        assert goals == []
        plan = point_to_point(arm.robot, arm.joints(), upper, 1.0, profile="quintic")
        assert arm.follow(plan).arrived
        assert goals
        for sid, raw in goals:
            lo, hi = arm.goals.raw_range(sid)
            assert lo <= raw <= hi, (sid, raw)
        hits = {sid for sid, raw in goals if raw in arm.goals.raw_range(sid)}
        assert hits == set(arm.map.servo_ids)         # the edge itself was reached
        # at rest within the servos' compliance (the PUMA's shoulder holds its load short
        # of the goal, by margin + slope at most)
        assert np.all(np.abs(arm.joints() - upper) <= arm.sag_tolerance)


def test_a_servo_an_overload_shut_down_is_refused_saying_how_to_clear_it() -> None:
    """The shoulder's torque limit far below what holding the arm needs: its physical
    servo trips, and the shutdown (torque limit 0) lasts until it is written again."""
    with unchecked("puma") as arm:
        arm.link.write(2, 34, (5).to_bytes(2, "little"))
        arm.clock.sleep_until(arm.clock.now() + 1.0)
        text = refusal(arm)
        assert (f"servo 2 is in an error condition (overload error): clear it first "
                f"(armlab bus clear {arm.link.url} 2") in text
        assert "servo 1" not in text

"""Teaching by hand on the simulated arm (virtual clock): limp joints moved by writing
their positions into the simulator, read back, and held where they are — the goal
registers equal the present ones and nothing moves; no move streamed to a limp joint."""

from __future__ import annotations

import numpy as np
import pytest

from armlab.bus import Arm, DriverError
from armlab.bus.control_table import BOARD_ID
from armlab.bus.sim import VirtualClock
from armlab.errors import InputError

GOAL, PRESENT, TORQUE_ENABLE = 30, 36, 24     # AX/RX and the board alike
GRIPPER_PULSE = 44


def connect(name: str, servo: str) -> Arm:
    return Arm.connect(name, f"sim://{name}?servo={servo}", clock=VirtualClock())


def wait(arm: Arm, seconds: float) -> None:
    arm.clock.sleep_until(arm.clock.now() + seconds)


def registers(arm: Arm, address: int) -> dict[int, int]:
    ids = [*arm.map.servo_ids, *([BOARD_ID] if arm.drives_axis else [])]
    return {sid: arm.link.read_value(sid, address, 2 if address != TORQUE_ENABLE else 1)
            for sid in ids}


def unit(arm: Arm) -> np.ndarray:
    """One raw unit per joint (rad; 1 mm on the board's axis, its sensor's rounding)."""
    res = np.full(arm.model.n, 1e-3)
    for b, j in zip(arm.map.bindings, arm.map.servo_joints, strict=True):
        res[j] = b.model.resolution
    return res


def test_limp_joints_move_by_hand_and_hold_where_they_are() -> None:
    """The ideal servos (no gravity falls): limp joints go where the hand puts them and
    stay; hold sets each goal to the present position before the torque, so nothing
    moves."""
    with connect("puma", "ideal") as arm:
        arm.torque(True)
        sim = arm.link.simulator
        assert arm.limp([0, "theta2", 3]) == (0, 1, 3)
        assert registers(arm, TORQUE_ENABLE) == {1: 0, 2: 0, 3: 1, 4: 0, 5: 1, 6: 1}
        taught = arm.joints() + np.array([0.4, -0.3, 0.0, 0.5, 0.0, 0.0])
        for j in (0, 1, 3):
            sim.move_by_hand(j, float(taught[j]))
        wait(arm, 0.5)
        np.testing.assert_allclose(arm.joints(), taught, atol=0.5 * unit(arm).max())
        held = arm.hold()
        assert arm.limp_joints == frozenset()
        assert registers(arm, GOAL) == registers(arm, PRESENT)
        assert set(registers(arm, TORQUE_ENABLE).values()) == {1}
        np.testing.assert_allclose(arm.last_goal, held)
        before = arm.joints()
        wait(arm, 1.0)
        assert np.array_equal(arm.joints(), before)
        assert not arm.moving()


def test_a_limp_joint_without_a_gravity_torque_stays_where_the_hand_leaves_it() -> None:
    """The physical servos: the PUMA's waist turns about the vertical, so limp it stays
    where it is put; held it stays there."""
    with connect("puma", "physics") as arm:
        sim = arm.link.simulator
        arm.limp([0])
        taught = float(arm.joints()[0] + 0.5)
        sim.move_by_hand(0, taught)
        wait(arm, 0.5)
        assert arm.joints()[0] == pytest.approx(taught, abs=unit(arm)[0])
        arm.hold([0])
        assert registers(arm, GOAL)[1] == registers(arm, PRESENT)[1]
        wait(arm, 1.0)
        assert arm.joints()[0] == pytest.approx(taught, abs=unit(arm)[0])


def test_a_limp_shoulder_falls_on_the_physical_arm_and_holds_where_it_is_put_back() -> None:
    """Gravity, honestly: a limp RX-64 shoulder falls (a hand must hold it where it is
    taught); put back and held at once, it rests within its servo's sag."""
    with connect("puma", "physics") as arm:
        sim = arm.link.simulator
        start = arm.joints()
        arm.limp(["theta2"])
        wait(arm, 0.3)
        assert abs(arm.joints()[1] - start[1]) > 0.1           # it fell (over 5°)
        sim.move_by_hand(1, float(start[1]))
        held = arm.hold()
        assert registers(arm, GOAL)[2] == registers(arm, PRESENT)[2]
        wait(arm, 1.5)
        assert abs(arm.joints()[1] - held[1]) <= arm.sag_tolerance[1]


def test_the_pose_to_save_is_a_limp_joint_where_it_is_and_a_held_one_at_its_goal() -> None:
    """The shoulder holds gravity short of its goal (its sag); saved at the goal, a replay
    rests where it rests now."""
    with connect("puma", "physics") as arm:
        arm.limp([0])
        arm.link.simulator.move_by_hand(0, 0.5)
        pose, here = arm.teach_pose(), arm.joints()
        assert pose[0] == here[0] == pytest.approx(0.5, abs=unit(arm)[0])
        goal = arm.link.read_value(2, GOAL, 2)
        assert pose[1] == pytest.approx(arm.map.joints_from_raw({2: goal})[1], abs=1e-12)
        assert abs(here[1] - pose[1]) > unit(arm)[1]                # it sags


def test_no_move_is_streamed_while_a_joint_is_limp() -> None:
    with connect("puma", "ideal") as arm:
        arm.torque(True)
        arm.limp([2])
        goals_before = registers(arm, GOAL)
        with pytest.raises(DriverError, match=r"joint 3 \(theta3\) is limp .*nothing sent"):
            arm.move_to(arm.model.home, 1.0)
        with pytest.raises(DriverError, match="limp"):
            arm.home()
        assert registers(arm, GOAL) == goals_before
        arm.hold()
        report = arm.move_to(arm.model.home, 1.0)
        assert report.arrived


def test_torque_on_after_limp_holds_where_the_hand_left_the_joint() -> None:
    """torque(True) holds a limped joint where it is now, not at its old goal."""
    with connect("puma", "ideal") as arm:
        arm.torque(True)
        arm.limp([4])
        sim = arm.link.simulator
        sim.move_by_hand(4, float(arm.joints()[4] + 0.3))
        here = arm.joints()
        arm.torque(True)
        wait(arm, 1.0)
        np.testing.assert_allclose(arm.joints(), here, atol=0.5 * unit(arm).max())
        arm.torque(False)
        assert arm.limp_joints == frozenset(range(6))
        with pytest.raises(DriverError, match="are limp"):
            arm.move_to(arm.model.home, 1.0)


def test_the_scaras_axis_goes_limp_with_the_gripper_and_holds_where_it_is() -> None:
    """The board's one torque enable drives the axis' motor and the gripper's PWM."""
    with connect("scara", "ideal") as arm:
        arm.torque(True)
        sim = arm.link.simulator
        arm.limp(["l5"])
        assert arm.link.read_value(BOARD_ID, TORQUE_ENABLE, 1) == 0
        assert arm.link.read_value(BOARD_ID, GRIPPER_PULSE, 2) == 0
        taught = float(arm.joints()[2] + 0.030)
        sim.move_by_hand(2, taught)
        wait(arm, 0.1)                              # the sensor's next 20 ms reading
        assert arm.joints()[2] == pytest.approx(taught, abs=1e-3)
        with pytest.raises(DriverError, match=r"joint 3 \(l5\) is limp"):
            arm.move_to(arm.model.home, 5.0)
        arm.hold()
        assert arm.link.read_value(BOARD_ID, TORQUE_ENABLE, 1) == 1
        assert registers(arm, GOAL)[BOARD_ID] == registers(arm, PRESENT)[BOARD_ID]
        wait(arm, 1.0)
        assert arm.joints()[2] == pytest.approx(taught, abs=1e-3)


@pytest.mark.parametrize(("joints", "message"), [
    (["elbow"], r"'elbow' is not a joint: give an index 0\.\.5 or one of theta1"),
    ([6], "6 is not a joint"),
    ([True], "True is not a joint"),
    ("theta1", "joints must be a list"),
])
def test_limp_refuses_what_is_not_a_joint_and_changes_nothing(joints: object,
                                                             message: str) -> None:
    with connect("puma", "ideal") as arm:
        arm.torque(True)
        with pytest.raises(InputError, match=message):
            arm.limp(joints)  # type: ignore[arg-type]
        assert set(registers(arm, TORQUE_ENABLE).values()) == {1}
        assert arm.limp_joints == frozenset()


def test_the_simulator_refuses_a_hand_move_outside_the_joint() -> None:
    with connect("puma", "ideal") as arm:
        sim = arm.link.simulator
        with pytest.raises(InputError, match="joint 6 does not exist"):
            sim.move_by_hand(6, 0.0)
        with pytest.raises(InputError, match="joint theta2 = 3 rad is above its maximum"):
            sim.move_by_hand(1, 3.0)

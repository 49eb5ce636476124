"""Jog steps (armlab.trajectory.jog, and its user-unit face armlab.app.jogging): a joint
step ends exactly one step away, a Cartesian step moves the tool by the step in the
chosen frame, a step past a limit or into the floor is refused with its message, and
the driver's start of a step is where the arm holds."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from armlab.app.jogging import Jog, plan_step, pose_text
from armlab.bus import Arm
from armlab.errors import InputError, KinematicsError
from armlab.kinematics.targets import solve_automatic
from armlab.trajectory import motion_limits
from armlab.trajectory.errors import EnvelopeError, JointRangeError, SpeedLimitError
from armlab.trajectory.jog import AXES, cartesian_step, joint_step, step_pose
from armlab_testutils import get_robot, rot_x, rot_y, rot_z

#: a pose each arm reaches away from its singularities (the tool position, m)
WORKING = {"puma": (0.30, 0.10, 0.20), "scara": (0.30, 0.20, 0.15),
           "anthropomorphic": (0.20, 0.10, 0.05)}
ROTATIONS = {"roll": rot_x, "pitch": rot_y, "yaw": rot_z}


def working_pose(name: str) -> np.ndarray:
    robot = get_robot(name)
    return solve_automatic(robot.model, np.array(WORKING[name]), robot.home)


@pytest.mark.parametrize("name", ["puma", "scara", "anthropomorphic"])
def test_a_joint_step_ends_exactly_one_step_away_the_others_still(name):
    robot = get_robot(name)
    q = working_pose(name)
    for j, joint in enumerate(robot.joints):
        step = 0.004 if joint.prismatic else np.radians(3.0)
        for sign in (1, -1):
            motion = joint_step(robot, q, j, sign * step, 10 * step)
            assert np.array_equal(motion.q[0], q)
            expected = q.copy()
            expected[j] += sign * step
            np.testing.assert_allclose(motion.q[-1], expected, rtol=0, atol=1e-12)
            still = np.delete(motion.q, j, axis=1)
            assert np.all(still == np.delete(q, j))


def test_a_joint_step_cruises_at_the_chosen_speed_and_never_above_the_servo():
    robot = get_robot("puma")
    q = working_pose("puma")
    slow = joint_step(robot, q, 0, np.radians(10.0), np.radians(20.0))
    assert np.abs(slow.qd[:, 0]).max() == pytest.approx(np.radians(20.0), rel=1e-6)
    limit = motion_limits(robot.model).velocity[0]
    fast = joint_step(robot, q, 0, np.radians(60.0), 100.0)           # 100 rad/s asked
    assert np.abs(fast.qd[:, 0]).max() == pytest.approx(limit, rel=1e-6)


@pytest.mark.parametrize("axis", AXES)
@pytest.mark.parametrize("sign", [1, -1])
def test_a_base_frame_step_moves_the_tool_along_or_about_the_base_axis(axis, sign):
    robot = get_robot("puma")
    q = working_pose("puma")
    T0 = robot.fk(q)
    k = AXES.index(axis)
    step = sign * (0.01 if k < 3 else np.radians(4.0))
    line = cartesian_step(robot, q, axis, step, 0.05 if k < 3 else np.radians(20.0))
    T1 = robot.fk(line.q[-1])
    np.testing.assert_allclose(line.q[0], q, atol=1e-9)
    moved = np.zeros(3)
    if k < 3:
        moved[k] = step
        np.testing.assert_allclose(T1[:3, :3], T0[:3, :3], atol=1e-9)
    else:
        np.testing.assert_allclose(T1[:3, :3], ROTATIONS[axis](step) @ T0[:3, :3], atol=1e-9)
    np.testing.assert_allclose(T1[:3, 3] - T0[:3, 3], moved, atol=1e-9)


@pytest.mark.parametrize("axis", AXES)
def test_a_tool_frame_step_is_the_tools_own(axis):
    robot = get_robot("puma")
    q = working_pose("puma")
    T0 = robot.fk(q)
    k = AXES.index(axis)
    step = 0.01 if k < 3 else np.radians(-4.0)
    line = cartesian_step(robot, q, axis, step, 0.05 if k < 3 else np.radians(20.0),
                          frame="tool")
    T_tool0_tool1 = np.linalg.inv(T0) @ robot.fk(line.q[-1])
    expected = np.eye(4)
    if k < 3:
        expected[k, 3] = step
    else:
        expected[:3, :3] = ROTATIONS[axis](step)
    np.testing.assert_allclose(T_tool0_tool1, expected, atol=1e-9)


def test_the_tool_moves_at_the_chosen_speed():
    robot = get_robot("puma")
    q = working_pose("puma")
    line = cartesian_step(robot, q, "y", 0.02, 0.04)
    p = robot.fk(line.q)[:, :3, 3]
    speed = np.linalg.norm(np.diff(p, axis=0), axis=1) / np.diff(line.t)
    assert 0.95 * 0.04 < speed.max() <= 0.04 * 1.001


def test_a_step_too_fast_for_a_joint_is_slowed_down_to_its_limits():
    robot = get_robot("puma")
    q = working_pose("puma")
    line = cartesian_step(robot, q, "yaw", np.radians(20.0), 100.0)      # 100 rad/s asked
    limits = motion_limits(robot.model)
    vmax, amax = line.peaks
    assert np.all(vmax <= limits.velocity * (1 + 1e-9))
    assert np.all(amax <= limits.acceleration * (1 + 1e-9))


def test_step_pose_of_the_scara_turns_about_the_vertical():
    T0 = np.eye(4)
    T0[:3, 3] = (0.3, 0.2, 0.1)
    T1 = step_pose(T0, "yaw", np.pi / 2, "base")
    np.testing.assert_allclose(T1[:3, :3], Rotation.from_euler("z", 90, degrees=True)
                               .as_matrix(), atol=1e-15)
    np.testing.assert_array_equal(T1[:3, 3], T0[:3, 3])
    with pytest.raises(InputError, match="the jog axis is one of x, y, z, roll"):
        step_pose(T0, "w", 0.1)
    with pytest.raises(InputError, match="the jog frame is one of base, tool"):
        step_pose(T0, "x", 0.1, "world")


def test_a_joint_step_past_its_limit_is_refused_naming_joint_value_and_limit():
    robot = get_robot("puma")
    with pytest.raises(JointRangeError) as caught:
        joint_step(robot, robot.home, 2, np.radians(95.0), 1.0)
    assert str(caught.value).startswith(
        "puma: theta3 = 95.000° at the goal is 5.000° outside its limits "
        "[-90.000, 90.000]°")


def test_a_cartesian_step_into_the_floor_is_refused_naming_the_point_and_depth():
    robot = get_robot("puma")
    q = solve_automatic(robot.model, np.array([0.30, 0.10, 0.01]), robot.home)
    with pytest.raises(EnvelopeError) as caught:
        cartesian_step(robot, q, "z", -0.02, 0.05)
    text = str(caught.value)
    assert "tool at sample" in text and "below the floor z = 0.0 mm" in text
    assert "deepest: tool, 10.0 mm" in text


def test_a_turn_the_arm_cannot_take_is_refused():
    robot = get_robot("scara")
    with pytest.raises(KinematicsError, match="cannot turn about the base frame's roll"):
        cartesian_step(robot, working_pose("scara"), "roll", np.radians(5.0), 1.0)


def test_bad_steps_are_input_errors():
    robot = get_robot("puma")
    with pytest.raises(InputError, match="the jog step must not be 0"):
        joint_step(robot, robot.home, 0, 0.0, 1.0)
    with pytest.raises(InputError, match=r"puma has joints 1\.\.6; got joint 7"):
        joint_step(robot, robot.home, 6, 0.1, 1.0)
    with pytest.raises(InputError, match="the jog speed"):
        cartesian_step(robot, robot.home, "x", 0.01, -1.0)
    with pytest.raises(InputError, match="6 finite joint values"):
        joint_step(robot, [0.0, np.nan, 0, 0, 0, 0], 0, 0.1, 1.0)


def test_plan_step_takes_user_units():
    robot = get_robot("scara")
    q = working_pose("scara")
    prismatic = robot.model.prismatic.index(True)
    motion = plan_step(robot, q, Jog(joint=prismatic, step=5.0, speed=10.0), -1)
    assert motion.q[-1, prismatic] - q[prismatic] == pytest.approx(-0.005, abs=1e-12)
    turn = plan_step(robot, q, Jog(joint=0, step=2.0, speed=10.0), 1)
    assert turn.q[-1, 0] - q[0] == pytest.approx(np.radians(2.0), abs=1e-12)
    line = plan_step(robot, q, Jog(axis="z", step=3.0, speed=10.0, frame="tool"), 1)
    lifted = robot.fk(line.q[-1])[:3, 3] - robot.fk(q)[:3, 3]
    np.testing.assert_allclose(lifted, robot.fk(q)[:3, :3] @ [0, 0, 0.003], atol=1e-9)
    with pytest.raises(InputError, match=r"the jog step takes 0\.01\.\.90"):
        plan_step(robot, q, Jog(step=500.0), 1)
    assert pose_text(robot, q).startswith("theta1 ")


def test_speed_errors_stay_speed_errors():
    # a jog never returns a motion its own check refuses
    robot = get_robot("puma")
    q = working_pose("puma")
    for axis in AXES:
        try:
            cartesian_step(robot, q, axis, 0.01 if axis in "xyz" else 0.05, 50.0)
        except SpeedLimitError as exc:       # pragma: no cover - what must not happen
            pytest.fail(str(exc))


def test_the_arm_holds_its_last_goal_while_it_sags_under_load():
    robot = get_robot("puma")
    with Arm.connect(robot, "sim://puma") as arm:
        goal = working_pose("puma")
        arm.move_to(goal, 1.0)
        here = arm.joints()
        assert np.abs(here - goal).max() > 0          # the physical arm sags ...
        np.testing.assert_array_equal(arm.holding(), arm.last_goal)   # ... it holds this
        step = joint_step(robot, arm.holding(), 1, np.radians(3.0), 1.0)
        report = arm.follow(step)                     # the driver takes it from there
        assert report.arrived

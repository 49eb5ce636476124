"""A JointTrajectory message as armlab's motion (what the ROS 2 bridge follows): names in
any order, checked times and shapes, and the samples between the points (linear without
velocities, cubic Hermite with them), each checked by hand. No rclpy needed: the messages
come from rosbags' typestore, through CDR bytes as the bridge receives them."""

from __future__ import annotations

import numpy as np
import pytest

from armlab.errors import InputError
from armlab.recording import messages
from armlab.recording.ros_trajectory import trajectory_motion
from armlab_testutils import get_robot

MODEL = get_robot("scara").model          # theta1, theta2, l5 (m), theta3
NAMES = list(MODEL.joint_names)
TYPE = "trajectory_msgs/msg/JointTrajectory"


def _wire(names: list[str], t: list[float], q: np.ndarray, qd: np.ndarray | None = None):
    """The message as it arrives: built, serialised to CDR, read back."""
    built = messages.joint_trajectory(0, names, t, q, qd)
    return messages.deserialize(messages.serialize(built), TYPE)


Q = np.array([[0.0, 0.1, 0.05, 0.2],
              [0.3, -0.1, 0.07, 0.2],
              [0.5, -0.2, 0.10, -0.4]])


def test_names_in_another_order_put_the_columns_in_the_models() -> None:
    order = [3, 1, 0, 2]
    motion = trajectory_motion(_wire([NAMES[j] for j in order], [0.0, 0.5, 1.0],
                                     Q[:, order]), MODEL)
    assert motion.joint_names == tuple(NAMES)
    for k, tk in enumerate([0.0, 0.5, 1.0]):
        (at,) = np.flatnonzero(np.isclose(motion.t, tk))
        np.testing.assert_array_equal(motion.q[at], Q[k])


def test_without_velocities_the_samples_run_straight_between_the_points() -> None:
    motion = trajectory_motion(_wire(NAMES, [0.0, 0.5, 1.0], Q), MODEL)
    assert len(motion.t) == 101
    np.testing.assert_allclose(np.diff(motion.t), 0.01, atol=1e-12)
    k = int(np.argmin(np.abs(motion.t - 0.25)))           # halfway through segment 0
    np.testing.assert_allclose(motion.q[k], (Q[0] + Q[1]) / 2, atol=1e-12)
    np.testing.assert_allclose(motion.qd[k], (Q[1] - Q[0]) / 0.5, atol=1e-12)
    np.testing.assert_array_equal(motion.q[-1], Q[-1])


def test_with_velocities_the_samples_follow_the_cubic_hermite() -> None:
    V = np.array([[0.0, 0.0, 0.0, 0.0], [0.4, -0.3, 0.05, -0.6], [0.0, 0.0, 0.0, 0.0]])
    motion = trajectory_motion(_wire(NAMES, [0.0, 0.5, 1.0], Q, V), MODEL)
    k = int(np.argmin(np.abs(motion.t - 0.75)))            # halfway through segment 1
    h = 0.5
    # the cubic Hermite at its midpoint: (q0 + q1)/2 + h (v0 − v1)/8
    np.testing.assert_allclose(motion.q[k], (Q[1] + Q[2]) / 2 + h * (V[1] - V[2]) / 8,
                               atol=1e-12)
    (at,) = np.flatnonzero(np.isclose(motion.t, 0.5))
    np.testing.assert_allclose(motion.qd[at], V[1], atol=1e-12)


def test_one_point_is_one_sample_at_rest() -> None:
    msg = _wire(NAMES, [0.0], Q[:1])
    msg.points[0].time_from_start.sec = 2
    motion = trajectory_motion(msg, MODEL)
    np.testing.assert_array_equal(motion.t, [2.0])
    np.testing.assert_array_equal(motion.q, Q[:1])
    assert not motion.qd.any()


@pytest.mark.parametrize(("names", "t", "q", "words"), [
    (NAMES[:3], [0.0, 1.0], Q[:2, :3], ["missing: theta3", "theta1, theta2, l5, theta3"]),
    ([*NAMES[:3], "theta1"], [0.0, 1.0], Q[:2], ["named twice: theta1", "missing: theta3"]),
    ([*NAMES, "wrist"], [0.0, 1.0], np.hstack([Q[:2], [[0.0], [0.0]]]),
     ["not scara's: wrist"]),
    (NAMES, [0.0, 1.0, 1.0], Q, ["must increase", "point 2 is at 1 s"]),
    (NAMES, [0.0, 0.5, 0.2], Q, ["point 2 is at 0.2 s, point 1 at 0.5 s"]),
])
def test_a_message_that_does_not_fit_is_refused_naming_why(names: list[str], t: list[float],
                                                           q: np.ndarray,
                                                           words: list[str]) -> None:
    with pytest.raises(InputError) as caught:
        trajectory_motion(_wire(names, t, q), MODEL, source="/scara/joint_trajectory")
    text = str(caught.value)
    assert text.startswith("/scara/joint_trajectory: ")
    for word in words:
        assert word in text, (word, text)


def test_points_without_every_joint_or_with_nan_are_refused() -> None:
    msg = _wire(NAMES, [0.0, 1.0], Q[:2])
    msg.points[1].positions = np.array([0.0, 0.1, 0.05])
    with pytest.raises(InputError, match="point 1 has 3 positions; each point needs 4"):
        trajectory_motion(msg, MODEL)
    msg = _wire(NAMES, [0.0, 1.0], Q[:2], np.zeros((2, 4)))
    msg.points[0].velocities = np.zeros(0)
    with pytest.raises(InputError, match=r"point 0 has 0 velocities; .*or none in every"):
        trajectory_motion(msg, MODEL)
    msg = _wire(NAMES, [0.0, 1.0], Q[:2])
    msg.points[1].positions = np.array([0.0, np.nan, 0.05, 0.0])
    with pytest.raises(InputError, match="point 1 has a positions value that is NaN"):
        trajectory_motion(msg, MODEL)
    msg = _wire(NAMES, [0.0], Q[:1])
    msg.points = []
    with pytest.raises(InputError, match="the trajectory has no points"):
        trajectory_motion(msg, MODEL)

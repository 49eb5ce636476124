"""Jogging: one small step of one joint, or of the tool along or about one axis.

:func:`joint_step` moves joint ``j`` by ``±step`` (rad, m) from ``q``, the others still, on
a trapezoid cruising at the chosen ``speed`` (at most the joint's servo limit).
:func:`cartesian_step` moves the tool by ``±step`` along x, y, z (m) or about roll,
pitch, yaw (the x, y, z axes, rad) of the ``"base"`` frame (the axes of the arm's base,
through the tool point) or of the ``"tool"`` frame: a short straight line
(:func:`~armlab.trajectory.cartesian_line`, the IK per sample, its first sample on the
in-limits branch nearest ``q``, each later one on the branch of the one before), timed so
that the tool's peak speed is ``speed`` (m/s or rad/s), slower when a joint could not
follow.

Both return a motion the driver streams (:meth:`armlab.bus.Arm.follow`), starting at ``q``,
every sample checked before it is returned: the joints' limits
(:class:`~armlab.trajectory.errors.JointRangeError`, naming the joint, its value and its
limits), their speeds (:class:`~armlab.trajectory.errors.SpeedLimitError`), the safety
envelope (:class:`~armlab.trajectory.errors.EnvelopeError`, naming the link, the sample
and the depth), the line's reach (:class:`~armlab.trajectory.errors.LineError`). A refused
step raises one of them, and nothing is planned to send.
"""

from __future__ import annotations

import warnings

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from armlab import checks
from armlab.errors import InputError, KinematicsError
from armlab.kinematics.ik import OrientationWarning
from armlab.robot import Robot
from armlab.spatial import rotation_angle
from armlab.trajectory.limits import check_samples, motion_limits
from armlab.trajectory.line import CartesianLine, cartesian_line
from armlab.trajectory.planner import point_to_point
from armlab.trajectory.trajectory import Trajectory
from armlab.units import format_angle, format_joint

__all__ = ["AXES", "FRAMES", "JOG_DT", "cartesian_step", "joint_step", "step_pose"]

FloatArray = NDArray[np.float64]

#: the tool's axes a Cartesian step moves along (x, y, z) or about (roll, pitch, yaw)
AXES = ("x", "y", "z", "roll", "pitch", "yaw")
FRAMES = ("base", "tool")
#: s between a jog's samples
JOG_DT = 0.01
#: the quintic's peak rate over its mean: a line of length L in T peaks at 15/8 · L/T
_QUINTIC_PEAK = 15.0 / 8.0
#: a start this far from the line's first IK solution (rad, m) is another configuration
_SAME_START = 1e-6


def _start(robot: Robot, q: ArrayLike) -> FloatArray:
    arr = np.asarray(checks.real_array("q", q), dtype=float)
    if arr.shape != (robot.n,) or not np.all(np.isfinite(arr)):
        raise InputError(f"{robot.name}: the jog's start q must be {robot.n} finite joint "
                         f"values (SI); got {checks.quote(q)}")
    return arr


def _step_and_speed(step: float, speed: float) -> tuple[float, float]:
    step = checks.real("the jog step", step)
    if step == 0.0:
        raise InputError("the jog step must not be 0")
    return step, checks.real("the jog speed", speed, positive=True)


def joint_step(robot: Robot, q: ArrayLike, joint: int, step: float, speed: float,
               dt: float = JOG_DT) -> Trajectory:
    """Joint ``joint`` (0-based) from ``q (n,)`` to ``q[joint] + step`` (rad, m), every
    other joint still, cruising at ``speed`` (rad/s, m/s; the joint's own limit when that
    is lower). Raises :class:`~armlab.trajectory.errors.JointRangeError` for a goal
    past the joint's limits, EnvelopeError for a sample outside the safety envelope."""
    start = _start(robot, q)
    j = checks.count("the jog's joint", joint)
    if j >= robot.n:
        raise InputError(f"{robot.name} has joints 1..{robot.n}; got joint {j + 1}")
    step, speed = _step_and_speed(step, speed)
    goal = start.copy()
    goal[j] += step
    velocity = motion_limits(robot.model).velocity.copy()
    velocity[j] = min(speed, velocity[j])
    return point_to_point(robot, start, goal, profile="trapezoid", dt=dt, velocity=velocity)


def step_pose(T_base_tool: ArrayLike, axis: str, step: float, frame: str = "base"
              ) -> FloatArray:
    """The tool pose ``(4, 4)`` after a step of ``step`` (m, rad) along or about ``axis``
    of ``frame``: in the base frame the tool point moves along the base's axis, or the
    tool turns about the base's axis through the tool point; in the tool frame the
    step is the tool's own."""
    if axis not in AXES:
        raise InputError(f"the jog axis is one of {', '.join(AXES)}; got {checks.quote(axis)}")
    if frame not in FRAMES:
        raise InputError(f"the jog frame is one of {', '.join(FRAMES)}; got "
                         f"{checks.quote(frame)}")
    k = AXES.index(axis)
    delta = np.eye(4)
    if k < 3:
        delta[k, 3] = step
    else:
        delta[:3, :3] = Rotation.from_rotvec(step * np.eye(3)[k - 3]).as_matrix()
    T0 = np.asarray(T_base_tool, dtype=float)
    if frame == "tool":
        return np.asarray(T0 @ delta)
    T1 = T0.copy()
    T1[:3, 3] += delta[:3, 3]
    T1[:3, :3] = delta[:3, :3] @ T0[:3, :3]
    return T1


def cartesian_step(robot: Robot, q: ArrayLike, axis: str, step: float, speed: float,
                   frame: str = "base", dt: float = JOG_DT) -> CartesianLine:
    """The tool from its pose at ``q (n,)`` by ``step`` along or about ``axis``
    (:data:`AXES`) of ``frame`` (:data:`FRAMES`; :func:`step_pose`), on a straight line
    whose peak tool speed is ``speed`` (m/s along an axis, rad/s about one), longer when
    a joint's speed or acceleration limit needs it. Raises LineError (out of reach, a
    branch leaving its limits, a singularity), JointRangeError, EnvelopeError, and
    KinematicsError for an arm that cannot turn its tool that way."""
    start = _start(robot, q)
    step, speed = _step_and_speed(step, speed)
    T0 = np.asarray(robot.fk(start))
    T1 = step_pose(T0, axis, step, frame)
    duration = _QUINTIC_PEAK * abs(step) / speed
    line = _line(robot, start, T0, T1, duration, dt)
    stretch = _stretch(line)
    if stretch > 1.0:
        line = _line(robot, start, T0, T1, duration * stretch * 1.01, dt)
    check_samples(line, line.limits)
    _check_line(robot, start, line, T0, T1, axis, frame)
    return line


def _line(robot: Robot, start: FloatArray, T0: FloatArray, T1: FloatArray,
          duration: float, dt: float) -> CartesianLine:
    with warnings.catch_warnings():
        # an arm with fewer than six joints keeps the tool on its position; the
        # orientation it cannot take is judged by _check_line
        warnings.simplefilter("ignore", OrientationWarning)
        return cartesian_line(robot, T0, T1, duration, dt, q_start=start)


def _stretch(line: CartesianLine) -> float:
    """The time-stretch factor that brings every joint's peak speed and acceleration
    within its limits (speeds scale by 1/k, accelerations by 1/k²)."""
    vmax, amax = line.peaks
    ratio = np.maximum(vmax / line.limits.velocity, np.sqrt(amax / line.limits.acceleration))
    return float(ratio.max())


def _check_line(robot: Robot, start: FloatArray, line: CartesianLine, T0: FloatArray,
                T1: FloatArray, axis: str, frame: str) -> None:
    """The line starts at ``start`` (the driver streams it from there) and, for a turn,
    turns the tool (an arm with fewer than six joints cannot take every orientation)."""
    off = np.abs(line.q[0] - start)
    j = int(np.argmax(off))
    if off[j] > _SAME_START:
        joint = robot.joints[j]
        raise KinematicsError(
            f"{robot.name}: the tool's pose at the start is solved with {joint.name} = "
            f"{format_joint(float(line.q[0, j]), joint.prismatic)}, not "
            f"{format_joint(float(start[j]), joint.prismatic)} where the arm is (a "
            f"singular configuration): jog a joint first")
    if AXES.index(axis) < 3:
        return
    wanted = float(rotation_angle(T0[:3, :3], T1[:3, :3]))
    missed = float(line.orientation_error[-1])
    if missed > 0.5 * wanted:
        raise KinematicsError(
            f"{robot.name}: the tool cannot turn about the {frame} frame's {axis} axis "
            f"here: {format_angle(missed)} of the {format_angle(wanted)} step not honoured "
            f"(the arm has {robot.n} joints)")

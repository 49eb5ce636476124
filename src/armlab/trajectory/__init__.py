"""Layer 5, trajectories: joint motions planned under the servos' limits.

``point_to_point(robot, q_start, q_goal, period, profile="document", dt=0.01)`` plans a
move (profiles ``document``, ``quintic``, ``trapezoid``, ``min-time``; via points with
``q_goal (P, n)`` and one period per segment) and returns a frozen :class:`Trajectory`:
evaluate it at any time, sample it at ``k·dt`` and the end, export it as the document's
table, CSV or JSON. ``Trajectory.from_samples`` wraps samples computed elsewhere.
Errors: :mod:`armlab.trajectory.errors`.
"""

from armlab.trajectory.errors import (
    JointRangeError,
    PeriodTooShortError,
    SpeedLimitError,
    TrajectoryError,
)
from armlab.trajectory.limits import (
    DEFAULT_ACCELERATION_TIME,
    DEFAULT_PRISMATIC_SPEED,
    DEFAULT_REVOLUTE_SPEED,
    JointLimits,
    check_samples,
    joint_limits,
)
from armlab.trajectory.piecewise import PiecewisePolynomial
from armlab.trajectory.planner import point_to_point
from armlab.trajectory.profiles import PROFILES
from armlab.trajectory.trajectory import JointState, Trajectory, sample_times

__all__ = [
    "DEFAULT_ACCELERATION_TIME",
    "DEFAULT_PRISMATIC_SPEED",
    "DEFAULT_REVOLUTE_SPEED",
    "PROFILES",
    "JointLimits",
    "JointRangeError",
    "JointState",
    "PeriodTooShortError",
    "PiecewisePolynomial",
    "SpeedLimitError",
    "Trajectory",
    "TrajectoryError",
    "check_samples",
    "joint_limits",
    "point_to_point",
    "sample_times",
]

"""Layer 5, trajectories: joint motions planned under the servos' limits.

``point_to_point(robot, q_start, q_goal, period, profile="quartic-blend", dt=0.01)`` plans
a move (profiles ``quartic-blend``, the founding document's, also named ``document``;
``quintic``, ``trapezoid``, ``min-time``; via points with ``q_goal (P, n)`` and one period
per segment) and returns a frozen :class:`Trajectory`: a motion
(:class:`armlab.model.Motion`: ``t (N,)`` s, ``q, qd, qdd (N, n)`` SI, the robot's
joints) that also evaluates at any time, samples at ``k·dt`` and the end, and exports the
document's table. ``Trajectory.from_samples`` wraps samples computed elsewhere.
``cartesian_line`` moves the tool on a straight line (IK per sample, branch kept; the
line is a motion too); ``plan_program`` plans and checks a whole program (joint moves,
lines, gripper steps, waits) before the arm moves; ``joint_step`` and ``cartesian_step``
plan one checked jog step (a joint, or the tool along or about an axis of the base or
tool frame); ``reach`` tests a pose exactly; ``sample_workspace`` maps the workspace
(sections, volume, the document's radii); ``armlab.trajectory.plots`` draws motions and
workspaces (matplotlib). Errors: :mod:`armlab.trajectory.errors`.
"""

from armlab.trajectory.errors import (
    JointRangeError,
    LineError,
    PeriodTooShortError,
    ProgramError,
    SpeedLimitError,
    TrajectoryError,
)
from armlab.trajectory.jog import cartesian_step, joint_step
from armlab.trajectory.limits import (
    DEFAULT_ACCELERATION_TIME,
    DEFAULT_PRISMATIC_SPEED,
    DEFAULT_REVOLUTE_SPEED,
    MotionLimits,
    check_samples,
    motion_limits,
)
from armlab.trajectory.line import (
    CartesianLine,
    PathReach,
    ReachResult,
    cartesian_line,
    reach,
    reach_poses,
    reach_trajectory,
)
from armlab.trajectory.planner import point_to_point
from armlab.trajectory.profiles import PROFILE_ALIASES, PROFILES
from armlab.trajectory.program import PlannedStep, ProgramPlan, plan_program
from armlab.trajectory.trajectory import Trajectory, sample_times
from armlab.trajectory.workspace import AnalyticRadii, Workspace, analytic_radii, sample_workspace

__all__ = [
    "DEFAULT_ACCELERATION_TIME",
    "DEFAULT_PRISMATIC_SPEED",
    "DEFAULT_REVOLUTE_SPEED",
    "PROFILES",
    "PROFILE_ALIASES",
    "AnalyticRadii",
    "CartesianLine",
    "JointRangeError",
    "LineError",
    "MotionLimits",
    "PathReach",
    "PeriodTooShortError",
    "PlannedStep",
    "ProgramError",
    "ProgramPlan",
    "ReachResult",
    "SpeedLimitError",
    "Trajectory",
    "TrajectoryError",
    "Workspace",
    "analytic_radii",
    "cartesian_line",
    "cartesian_step",
    "check_samples",
    "joint_step",
    "motion_limits",
    "plan_program",
    "point_to_point",
    "reach",
    "reach_poses",
    "reach_trajectory",
    "sample_times",
    "sample_workspace",
]

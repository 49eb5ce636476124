"""The exceptions armlab raises, one small tree.

::

    ArmlabError
    ├── InputError (also ValueError)       bad argument: shape, unknown name, non-finite value
    ├── ModelError (also ValueError)       a robot or servo file is malformed: file, field, value
    └── KinematicsError
        ├── IKError                        a closed-form IK target has no usable solution
        │   ├── OutOfReachError            beyond the outer reach, by how many mm
        │   ├── InsideInnerLimitError      closer than the inner reach, by how many mm
        │   └── JointLimitError            every branch violates a named joint's limit
        └── NumericIKError                 the numeric solver did not converge (errors reached)

    Other layers add their branches next to their code, e.g. armlab.trajectory.errors:
    TrajectoryError (also ArmlabError) → JointRangeError, SpeedLimitError →
    PeriodTooShortError.

A target on a singularity is not an error for the closed-form solvers: they take the
free joint from ``q_near`` and flag the solution (``IKSolutions.singular``).

Every error carries the data that explains it as attributes, and its text names the
quantity, its value and the limit. Low-level errors are translated once, with
``raise ... from exc``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from armlab.units import format_angle, format_interval, format_joint, format_length

__all__ = [
    "ArmlabError",
    "IKError",
    "InputError",
    "InsideInnerLimitError",
    "JointLimitError",
    "KinematicsError",
    "LimitViolation",
    "ModelError",
    "NumericIKError",
    "OutOfReachError",
]


class ArmlabError(Exception):
    """Base of every error armlab raises on purpose."""


class InputError(ArmlabError, ValueError):
    """An argument has the wrong shape, type or value."""


class ModelError(ArmlabError, ValueError):
    """A robot description or catalog file is malformed.

    Attributes: ``path`` (the file, or None for in-memory data), ``field`` (dotted path
    of the offending entry, e.g. ``joints[2].limits``), ``value`` (what was found).
    """

    def __init__(self, path: Path | str | None, field: str, value: object, problem: str):
        self.path = None if path is None else Path(path)
        self.field = field
        self.value = value
        self.problem = problem
        where = f"{self.path}: " if self.path is not None else ""
        super().__init__(f"{where}{field} = {value!r}: {problem}")


class KinematicsError(ArmlabError):
    """A kinematics request cannot be answered."""


class IKError(KinematicsError):
    """No usable closed-form solution for a target; subclasses say why."""

    def __init__(self, message: str, *, robot: str, target_index: int | None = None):
        self.robot = robot
        self.target_index = target_index
        prefix = f"{robot}: " if target_index is None else f"{robot}: target {target_index}: "
        super().__init__(prefix + message)


class OutOfReachError(IKError):
    """The target (its wrist point) is farther than the arm reaches."""

    def __init__(self, *, robot: str, distance: float, reach: float, point: str,
                 target_index: int | None = None):
        self.distance = distance
        self.reach = reach
        self.excess = distance - reach
        super().__init__(
            f"target out of reach: the {point} is {format_length(distance)} from the shoulder, "
            f"{format_length(self.excess)} beyond the maximum reach {format_length(reach)}",
            robot=robot, target_index=target_index)


class InsideInnerLimitError(IKError):
    """The target is closer to the shoulder than the folded arm allows."""

    def __init__(self, *, robot: str, distance: float, reach: float, point: str,
                 target_index: int | None = None):
        self.distance = distance
        self.reach = reach
        self.shortfall = reach - distance
        super().__init__(
            f"target inside the inner limit: the {point} is {format_length(distance)} from the "
            f"shoulder, {format_length(self.shortfall)} inside the minimum reach "
            f"{format_length(reach)}",
            robot=robot, target_index=target_index)


@dataclass(frozen=True)
class LimitViolation:
    """One branch's worst joint-limit violation, in SI (rad or m)."""

    branch: str
    joint: str
    value: float
    lower: float
    upper: float
    prismatic: bool

    @property
    def excess(self) -> float:
        """How far outside [lower, upper] the value is (positive)."""
        return max(self.lower - self.value, self.value - self.upper)

    def describe(self) -> str:
        def f(v: float) -> str:
            return format_joint(v, self.prismatic)
        return (f"{self.branch}: {self.joint} = {f(self.value)} is {f(self.excess)} outside "
                f"{format_interval(self.lower, self.upper, self.prismatic)}")


class JointLimitError(IKError):
    """Solutions exist but every branch violates at least one joint limit."""

    def __init__(self, *, robot: str, violations: Sequence[LimitViolation],
                 target_index: int | None = None):
        self.violations = tuple(violations)
        detail = "; ".join(v.describe() for v in self.violations)
        super().__init__(f"every branch violates a joint limit: {detail}",
                         robot=robot, target_index=target_index)


class NumericIKError(KinematicsError):
    """The numeric IK did not reach the tolerance; carries the errors it reached."""

    def __init__(self, *, robot: str, position_error: float, orientation_error: float,
                 tol_position: float, tol_orientation: float, iterations: int, restarts: int):
        self.robot = robot
        self.position_error = position_error
        self.orientation_error = orientation_error
        self.tol_position = tol_position
        self.tol_orientation = tol_orientation
        self.iterations = iterations
        self.restarts = restarts
        super().__init__(
            f"{robot}: numeric IK did not converge after {iterations} iterations and "
            f"{restarts} restarts: best position error {format_length(position_error, 6)} "
            f"(tolerance {format_length(tol_position, 7)}), orientation error "
            f"{format_angle(orientation_error, 6)} (tolerance {format_angle(tol_orientation, 7)})")

"""The exceptions armlab raises, one small tree.

::

    ArmlabError
    ├── InputError (also ValueError)       bad argument: shape, unknown name, NaN or infinity
    │   └── SimulationError                a plant cannot integrate: unstable step, NaN
    │                                      state, singular chain, outside a stop, no engine
    ├── ModelError (also ValueError)       a robot or servo file is malformed: file, field, value
    └── KinematicsError
        ├── IKError                        a closed-form IK target has no usable solution
        │   ├── OutOfReachError            beyond the outer reach, by how many mm
        │   ├── InsideInnerLimitError      closer than the inner reach, by how many mm
        │   └── JointLimitError            every branch violates a joint's limit (.violations)
        └── NumericIKError                 the numeric solver did not converge (errors reached)

    ModelWarning (a UserWarning)           a model file loads but says something unusual
                                           (a supply voltage outside a servo's rating)

    Other layers add their branches next to their code:
    armlab.trajectory.errors: TrajectoryError → JointRangeError (.violation),
    SpeedLimitError → PeriodTooShortError, LineError;
    armlab.bus.errors: BusError → … DriverError → GoalLimitError (.violation), and
    MoveStopped (a user's stop, no failure).

Inside a forbidden region of the safety envelope is one record too,
:class:`EnvelopeViolation` (the link or tool, the sample, how deep), decided by
:func:`armlab.kinematics.envelope.envelope_violation` and raised as
``armlab.trajectory.errors.EnvelopeError`` by the planner and
``armlab.bus.errors.GoalEnvelopeError`` by the driver.

Outside a joint's position limits is one record everywhere, :class:`LimitViolation`
(robot, joint and index, value, limits and their source, where: branch, sample, time or
waypoint), and its one text, :meth:`LimitViolation.describe`; the rule that decides it is
:class:`armlab.model.JointLimits`. A wrong shape or a NaN is always an
:class:`InputError`, never a limit error. Each class has one parent; the CLI's exit status
for each comes from its own table.

A target on a singularity is not an error for the closed-form solvers: they take the
free joint from ``q_near`` and flag the solution (``IKSolutions.singular``).

Every error carries the data that explains it as attributes, and its text names the
quantity, its value and the limit. Low-level errors are translated once, with
``raise ... from exc``.
"""

from __future__ import annotations

import math
import reprlib
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

from armlab.units import (
    format_angle,
    format_interval,
    format_joint,
    format_length,
    joints_to_user,
)

__all__ = [
    "ArmlabError",
    "EnvelopeViolation",
    "IKError",
    "InputError",
    "InsideInnerLimitError",
    "JointLimitError",
    "KinematicsError",
    "LimitViolation",
    "ModelError",
    "ModelWarning",
    "NumericIKError",
    "OutOfReachError",
    "SimulationError",
    "short_repr",
]


class ArmlabError(Exception):
    """Base of every error armlab raises on purpose."""


class InputError(ArmlabError, ValueError):
    """An argument has the wrong shape, type or value."""


class SimulationError(InputError):
    """A simulated plant cannot run as asked: a step size its dynamics make unstable, a
    NaN or infinite state or torque, a chain whose mass matrix is singular, a state
    outside the mechanical stops, or a missing engine. The text names the joint and the
    figure."""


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
        super().__init__(f"{where}{field} = {short_repr(value)}: {problem}")


class ModelWarning(UserWarning):
    """A model file loads, but a value is outside what its hardware is rated for."""


class _ShortRepr(reprlib.Repr):
    """repr() cut short: a few items, a few levels, a bounded string, and no decimal
    conversion of a huge integer (Python refuses those past 4300 digits)."""

    def __init__(self, width: int = 60) -> None:
        super().__init__()
        self.maxlevel, self.maxlist, self.maxtuple, self.maxdict = 3, 8, 8, 6
        self.maxstring = self.maxother = width

    def repr_int(self, x: int, level: int) -> str:
        if x.bit_length() > 128:
            return f"<an integer of about {int(x.bit_length() * math.log10(2)) + 1} digits>"
        return super().repr_int(x, level)


def short_repr(value: object, limit: int | None = None) -> str:
    """``repr(value)`` bounded to about 60 characters per item (and to ``limit`` in all,
    cut with "…", when given), for error messages that quote a user's input without
    echoing it at length."""
    if limit is None:
        return _ShortRepr().repr(value)
    text = _ShortRepr(min(60, limit)).repr(value)    # a long string keeps both ends
    return text if len(text) <= limit else text[:limit - 1] + "…"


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
    """The target is closer to the shoulder than the folded arm allows (or, ``origin`` =
    "base axis", closer to the first joint's axis than the shoulder's offset along the
    second joint's axis)."""

    def __init__(self, *, robot: str, distance: float, reach: float, point: str,
                 target_index: int | None = None, origin: str = "shoulder"):
        self.distance = distance
        self.reach = reach
        self.shortfall = reach - distance
        self.origin = origin
        super().__init__(
            f"target inside the inner limit: the {point} is {format_length(distance)} from the "
            f"{origin}, {format_length(self.shortfall)} inside the minimum reach "
            f"{format_length(reach)}",
            robot=robot, target_index=target_index)


@dataclass(frozen=True, kw_only=True)
class LimitViolation:
    """A joint value outside its position limits, and where it happened (SI: rad or m).

    ``robot``, ``joint`` (name), ``index`` (0-based), ``value``, ``lower``, ``upper``,
    ``source`` (where the limits come from: the model's ``limit_source``), ``prismatic``.
    Where, each None when it does not apply: ``branch`` (an IK branch), ``sample`` (an
    index into a trajectory or a batch), ``time`` (s), ``waypoint`` (``"the start"``,
    ``"via point 1"``, ``"the goal"``). Every limit error's text comes from
    :meth:`describe`.
    """

    robot: str
    joint: str
    index: int
    value: float
    lower: float
    upper: float
    source: str
    prismatic: bool
    branch: str | None = None
    sample: int | None = None
    time: float | None = None
    waypoint: str | None = None

    @property
    def excess(self) -> float:
        """How far outside [lower, upper] the value is (positive)."""
        return max(self.lower - self.value, self.value - self.upper)

    def at(self, **where: object) -> LimitViolation:
        """A copy with ``branch``, ``sample``, ``time`` or ``waypoint`` set."""
        return replace(self, **where)  # type: ignore[arg-type]

    @property
    def where(self) -> str:
        """Where it happened, as words: ``on branch right``, ``at sample 37 (t = 0.370
        s)``, ``at the goal``; "" when nothing says."""
        parts = []
        if self.branch is not None:
            parts.append(f"on branch {self.branch}")
        if self.waypoint is not None:
            parts.append(f"at {self.waypoint}")
        when = None if self.time is None else f"t = {self.time:.3f} s"
        if self.sample is not None:
            parts.append(f"at sample {self.sample}" + (f" ({when})" if when else ""))
        elif when is not None:
            parts.append(f"at {when}")
        return " ".join(parts)

    def describe(self) -> str:
        """``theta2 = 100.000° at the goal is 10.000° outside its limits [-90.000,
        90.000]° (RX-64 with FR05-H1 bracket)``: the one text of a limit violation."""
        where = f" {self.where}" if self.where else ""
        source = f" ({self.source})" if self.source else ""
        return (f"{self.joint} = {format_joint(self.value, self.prismatic)}{where} is "
                f"{_amount(self.excess, self.prismatic)} outside its limits "
                f"{format_interval(self.lower, self.upper, self.prismatic)}{source}")


@dataclass(frozen=True, kw_only=True)
class EnvelopeViolation:
    """A link frame's origin or the tool point inside a forbidden region of the safety
    envelope (below the floor, inside a keep-out), and where (SI: m, s).

    ``robot``; ``point`` (``"link 3 (theta3)"`` or ``"tool"``), ``sample`` (the first
    sample of the motion that leaves the envelope), ``depth`` (how far inside, m),
    ``region`` (``"the floor z = 0.0 mm"``, ``"keep-out box 'camera'"``); ``time`` (s, or
    None); the deepest point of the whole motion: ``worst_point``, ``worst_sample``,
    ``worst_depth``. Every envelope error's text comes from :meth:`describe`.
    """

    robot: str
    point: str
    sample: int
    depth: float
    region: str
    worst_point: str
    worst_sample: int
    worst_depth: float
    time: float | None = None

    def at(self, **where: object) -> EnvelopeViolation:
        """A copy with ``sample``, ``worst_sample`` (shifted) or ``time`` set."""
        return replace(self, **where)  # type: ignore[arg-type]

    def describe(self) -> str:
        """``tool at sample 12 (t = 0.120 s) is 0.4 mm below the floor z = 0.0 mm;
        deepest: tool, 139.0 mm at sample 200`` (the deepest left out when it is the same
        point and sample): the one text of an envelope violation."""
        when = "" if self.time is None else f" (t = {self.time:.3f} s)"
        how = "below" if self.region.startswith("the floor") else "inside"
        text = (f"{self.point} at sample {self.sample}{when} is "
                f"{format_length(self.depth, 1)} {how} {self.region}")
        if (self.worst_point, self.worst_sample) == (self.point, self.sample):
            return text
        return (f"{text}; deepest: {self.worst_point}, "
                f"{format_length(self.worst_depth, 1)} at sample {self.worst_sample}")


def _amount(value: float, prismatic: bool) -> str:
    """A small positive joint quantity with enough digits to show it is not zero."""
    user = float(joints_to_user([value], [prismatic])[0])
    digits = 3 if user >= 5e-4 else min(12, 1 - math.floor(math.log10(max(user, 1e-300))))
    return format_joint(value, prismatic, digits)


class JointLimitError(IKError):
    """Solutions exist but every branch violates at least one joint limit: ``violations``,
    each branch's worst joint (:class:`LimitViolation`, ``branch`` set)."""

    def __init__(self, *, robot: str, violations: Sequence[LimitViolation],
                 target_index: int | None = None):
        self.violations = tuple(violations)
        detail = "; ".join(v.describe() for v in self.violations)
        super().__init__(f"every branch violates a joint limit: {detail}",
                         robot=robot, target_index=target_index)


class NumericIKError(KinematicsError):
    """The numeric IK did not reach the tolerance; carries the errors it reached (for a
    batch, at ``target_index``, the first of ``failed`` targets that did not converge)."""

    def __init__(self, *, robot: str, position_error: float, orientation_error: float,
                 tol_position: float, tol_orientation: float, iterations: int, restarts: int,
                 target_index: int | None = None, failed: int = 1):
        self.robot = robot
        self.position_error = position_error
        self.orientation_error = orientation_error
        self.tol_position = tol_position
        self.tol_orientation = tol_orientation
        self.iterations = iterations
        self.restarts = restarts
        self.target_index = target_index
        self.failed = failed
        where = ("" if target_index is None else f"target {target_index}: " if failed == 1
                 else f"target {target_index} (first of {failed} failed): ")
        super().__init__(
            f"{robot}: {where}numeric IK did not converge after {iterations} iterations and "
            f"{restarts} restarts: best position error {format_length(position_error, 6)} "
            f"(tolerance {format_length(tol_position, 7)}), orientation error "
            f"{format_angle(orientation_error, 6)} (tolerance {format_angle(tol_orientation, 7)})")

"""The errors the trajectory layer raises, under :class:`armlab.errors.ArmlabError`.

::

    ArmlabError
    └── TrajectoryError                    a planned or sampled trajectory cannot be used
        ├── JointRangeError                a waypoint or a sample leaves a joint's limits:
        │                                  ``.violation``, the shared LimitViolation
        ├── EnvelopeError                  a sample takes a link frame or the tool out of
        │                                  the safety envelope (below the floor, into a
        │                                  keep-out): ``.violation``, an EnvelopeViolation
        ├── EnvelopeError                  a sample takes a link frame or the tool out of
        │                                  the safety envelope: ``.violation``, the shared
        │                                  EnvelopeViolation
        ├── SpeedLimitError                a sample's speed or acceleration exceeds a joint's
        │   │                              limit (joint, time, needed, limit, time stretch)
        │   └── PeriodTooShortError        a requested period is too short for a joint:
        │                                  needed speed, the limit, the shortest period
        ├── LineError                      a Cartesian line leaves the workspace, hits a
        │                                  limit or a singularity at a named sample (the
        │                                  IK error as ``cause``)
        └── ProgramError                   a program's step cannot be planned: the program,
                                           the step's number and kind, the error as ``cause``

Bad arguments (shapes, NaN, unknown profile names, a missing period) are
:class:`armlab.errors.InputError`, as everywhere else in armlab. Every error carries its
data as attributes (SI) and its text names the joint, the quantity, its value and the limit
(degrees and millimetres, through :mod:`armlab.units`). Each class has one parent; the
CLI's exit status for each comes from its one table (:mod:`armlab.app.cli`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from armlab.errors import ArmlabError, EnvelopeViolation, IKError, LimitViolation
from armlab.units import format_joint, format_length

__all__ = ["EnvelopeError", "JointRangeError", "LineError", "PeriodTooShortError",
           "ProgramError", "SpeedLimitError", "TrajectoryError", "format_rate"]

Quantity = Literal["speed", "acceleration"]


def _a(quantity: str) -> str:
    return "an" if quantity[0] in "aeiou" else "a"


def format_rate(value: float, prismatic: bool, quantity: Quantity, digits: int = 1) -> str:
    """A joint speed (rad/s, m/s) or acceleration (rad/s², m/s²) as people read it:
    ``°/s`` and ``°/s²`` (``mm/s``, ``mm/s²`` for a prismatic joint)."""
    return format_joint(value, prismatic, digits) + ("/s" if quantity == "speed" else "/s²")


class TrajectoryError(ArmlabError):
    """A trajectory cannot be planned or used as asked; subclasses say why."""


class JointRangeError(TrajectoryError):
    """A waypoint, or a sample between them (an overshoot), puts a joint outside its limits.

    ``violation``: the :class:`~armlab.errors.LimitViolation` (joint, value, limits and
    their source; ``waypoint`` ``"the start"``, ``"via point 1"``, ``"the goal"``, or the
    ``sample`` and its ``time``).
    """

    def __init__(self, violation: LimitViolation):
        self.violation = violation
        super().__init__(f"{violation.robot}: {violation.describe()}")


class EnvelopeError(TrajectoryError):
    """A sample puts a link frame's origin or the tool point below the floor or inside a
    keep-out of the model's safety envelope. ``violation``: the
    :class:`~armlab.errors.EnvelopeViolation` (point, sample, time, depth, region)."""

    def __init__(self, violation: EnvelopeViolation):
        self.violation = violation
        super().__init__(f"{violation.robot}: {violation.describe()}")


class SpeedLimitError(TrajectoryError):
    """A joint needs more speed (or acceleration) than its limit allows.

    Attributes: ``joint``, ``index``, ``quantity`` (``"speed"`` or ``"acceleration"``),
    ``needed`` and ``limit`` (rad/s or rad/s²; m/s, m/s² for a prismatic joint),
    ``limit_source`` (where the limit comes from), ``time`` (s, where it is needed, or
    None), ``stretch`` (the factor by which slowing the whole trajectory down in time
    would bring it within every limit: speeds scale by 1/stretch, accelerations by
    1/stretch²).
    """

    def __init__(self, message: str | None = None, *, robot: str, joint: str, index: int,
                 quantity: Quantity, needed: float, limit: float, limit_source: str,
                 prismatic: bool, stretch: float, time: float | None = None):
        self.robot, self.joint, self.index = robot, joint, index
        self.quantity, self.needed, self.limit = quantity, needed, limit
        self.limit_source, self.prismatic = limit_source, prismatic
        self.stretch, self.time = stretch, time
        if message is None:
            when = "" if time is None else f" at t = {time:.3f} s"
            message = (f"joint {joint} needs {self._needed_text()}{when}; "
                       f"{self._limit_text()}; slowing the trajectory by a factor "
                       f"{stretch:.4f} would fit")
        super().__init__(f"{robot}: {message}")

    def _needed_text(self) -> str:
        rate = format_rate(self.needed, self.prismatic, self.quantity)
        return f"{_a(self.quantity)} {self.quantity} of {rate}"

    def _limit_text(self) -> str:
        return (f"its limit is {format_rate(self.limit, self.prismatic, self.quantity)} "
                f"({self.limit_source})")


def _periods_text(periods: Sequence[float]) -> str:
    if len(periods) == 1:
        return f"{periods[0]:.3f} s"
    return "[" + ", ".join(f"{p:.3f}" for p in periods) + "] s"


class PeriodTooShortError(SpeedLimitError):
    """The requested period (or periods, with via points) is too short for a joint.

    Adds ``period`` (the requested periods, s) and ``shortest_period`` (the shortest that
    works, s: the requested ones stretched by ``stretch``; ``fit=True`` plans with it).
    """

    def __init__(self, *, robot: str, joint: str, index: int, quantity: Quantity,
                 needed: float, limit: float, limit_source: str, prismatic: bool,
                 period: Sequence[float], profile: str):
        self.period = tuple(float(p) for p in period)
        stretch = needed / limit if quantity == "speed" else (needed / limit) ** 0.5
        self.shortest_period = tuple(p * stretch for p in self.period)
        self.profile = profile
        label = "period" if len(self.period) == 1 else "periods"
        rate = format_rate(needed, prismatic, quantity)
        lim = format_rate(limit, prismatic, quantity)
        message = (f"{label} {_periods_text(self.period)} too short for joint {joint} "
                   f"({profile} profile): it needs {_a(quantity)} {quantity} of {rate}, "
                   f"its limit is "
                   f"{lim} ({limit_source}); the shortest {label} that "
                   f"{'works' if len(self.period) == 1 else 'work'}: "
                   f"{_periods_text(self.shortest_period)} (fit=True, or --fit, uses it)")
        super().__init__(message, robot=robot, joint=joint, index=index, quantity=quantity,
                         needed=needed, limit=limit, limit_source=limit_source,
                         prismatic=prismatic, stretch=stretch)


class LineError(TrajectoryError):
    """A Cartesian line cannot be followed from sample ``index`` on.

    Attributes: ``robot``, ``index``, ``samples`` (how many the line has), ``time`` (s),
    ``position (3,)`` (m, the target tool position there), ``kind`` ("workspace",
    "joint limit" or "singularity") and ``cause`` (the IK error, or None).
    """

    def __init__(self, *, robot: str, index: int, samples: int, time: float,
                 position: NDArray[np.float64], kind: str, detail: str,
                 cause: IKError | None = None):
        self.robot, self.index, self.samples, self.time = robot, index, samples, time
        self.position = position
        self.kind, self.cause = kind, cause
        where = ", ".join(format_length(float(v), 1) for v in position)
        super().__init__(f"{robot}: line sample {index} of {samples} (t = {time:.3f} s, "
                         f"tool at ({where})): {kind}: {detail}")


class ProgramError(TrajectoryError):
    """Step ``step`` (1-based, of ``steps``) of program ``program`` cannot be planned.

    ``kind``: the step's kind ("move", "joints", "line", "gripper", "wait"); ``what``: the
    step as people read it ("line to (300, 100, 150) mm"); ``cause``: the error of the
    planner or the check that refused it (an :class:`~armlab.errors.ArmlabError`);
    ``note``: what the caller adds ("nothing was sent").
    """

    def __init__(self, *, program: str, step: int, steps: int, kind: str, what: str,
                 cause: ArmlabError, note: str = ""):
        self.program, self.step, self.steps, self.kind = program, step, steps, kind
        self.what, self.cause, self.note = what, cause, note
        super().__init__(f"program {program!r}, step {step} of {steps} ({what}): {cause}"
                         + (f"; {note}" if note else ""))

    def noted(self, note: str) -> ProgramError:
        """This error with ``note`` appended to its text."""
        return ProgramError(program=self.program, step=self.step, steps=self.steps,
                            kind=self.kind, what=self.what, cause=self.cause, note=note)

"""The motion: a robot's joint values over time, the one form every layer passes on.

A *motion* (:class:`Motion`, a protocol) is anything that has

- ``robot``: the robot's name; ``joint_names``: its ``n`` joints' names; ``prismatic``:
  ``n`` flags, True for a joint whose value is a length (m), False for an angle (rad);
- ``t (N,)``: the sample times, s, increasing;
- ``q, qd, qdd (N, n)``: positions, velocities and accelerations at those times, SI
  (rad, rad/s, rad/s²; m, m/s, m/s² for a prismatic joint).

Sizing (:func:`armlab.dynamics.sizing.size_actuators`), the plots, the bus driver
(``Arm.follow``), the CSV and JSON files (:mod:`armlab.model.motion_files`) and the GUI
all take one. What conforms: the record :class:`SampledMotion`, a planned
``armlab.trajectory.Trajectory`` (its default samples) and a Cartesian line
(``armlab.trajectory.line.CartesianLine``).

A :class:`SampledMotion` is the validated, frozen record: build one from arrays with
:func:`sampled_motion` (names and joint kinds from a :class:`~armlab.model.RobotModel`)
or :meth:`SampledMotion.build` (names and kinds given), read one from a file, or validate
any motion into one with :meth:`SampledMotion.of` — what every consumer does once with
what it is given, so a wrong shape, a NaN, a time that does not increase or a motion of
another arm (other joint count or kinds) is an :class:`~armlab.errors.InputError` that
names it.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armlab.errors import InputError
from armlab.model.robot import RobotModel, frozen_array

__all__ = ["MOTION_FIELDS", "Motion", "SampledMotion", "sampled_motion"]

FloatArray = NDArray[np.float64]

#: what a motion has (the members of :class:`Motion`)
MOTION_FIELDS = ("robot", "joint_names", "prismatic", "t", "q", "qd", "qdd")


class Motion(Protocol):
    """A robot's joint values over time (module docstring): ``robot`` name,
    ``joint_names (n,)``, ``prismatic (n,)``, ``t (N,)`` s increasing and
    ``q, qd, qdd (N, n)`` SI."""

    @property
    def robot(self) -> str: ...

    @property
    def joint_names(self) -> tuple[str, ...]: ...

    @property
    def prismatic(self) -> tuple[bool, ...]: ...

    @property
    def t(self) -> FloatArray: ...

    @property
    def q(self) -> FloatArray: ...

    @property
    def qd(self) -> FloatArray: ...

    @property
    def qdd(self) -> FloatArray: ...


@dataclass(frozen=True, eq=False)
class SampledMotion:
    """A motion as validated, read-only samples: ``t (N,)`` s, increasing, N ≥ 1;
    ``q, qd, qdd (N, n)`` SI; the ``robot``'s name, its ``joint_names`` and
    ``prismatic`` flags; ``source``, where the samples come from (a file, "arrays").
    Build it with :func:`sampled_motion`, :meth:`of` or a reader, which validate."""

    robot: str
    joint_names: tuple[str, ...]
    prismatic: tuple[bool, ...]
    t: FloatArray
    q: FloatArray
    qd: FloatArray
    qdd: FloatArray
    source: str = "arrays"

    @property
    def n(self) -> int:
        return len(self.joint_names)

    @property
    def duration(self) -> float:
        """Last sample time minus the first, s."""
        return float(self.t[-1] - self.t[0])

    @classmethod
    def of(cls, motion: Motion, model: RobotModel | None = None, *,
           source: str | None = None) -> SampledMotion:
        """Any motion validated into a record (a record that fits is returned as is).

        With ``model``, the motion must be one of that arm's: as many joints, each of the
        same kind (a length where the model has a length). ``source`` names it in errors
        (default: the record's own, else the type and the robot).
        """
        missing = [name for name in MOTION_FIELDS if not hasattr(motion, name)]
        if missing:
            raise InputError(f"a motion has {', '.join(MOTION_FIELDS)}; this "
                             f"{type(motion).__name__} has no {', '.join(missing)}")
        if source is None:
            source = (motion.source if isinstance(motion, SampledMotion)
                      else f"{type(motion).__name__} of {motion.robot}")
        if model is not None:
            _check_fits(motion, model, source)
        if isinstance(motion, SampledMotion):     # validated when it was built
            return motion if motion.source == source else replace(motion, source=source)
        return cls.build(str(motion.robot), motion.joint_names, motion.prismatic, motion.t,
                         motion.q, motion.qd, motion.qdd, source=source)

    @classmethod
    def build(cls, robot: str, joint_names: Iterable[str], prismatic: Iterable[bool],
              t: ArrayLike, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike, *,
              source: str = "arrays") -> SampledMotion:
        """A record from plain values, validated: ``t (N,)`` s increasing, N ≥ 1, and
        ``q, qd, qdd (N, n)`` SI, finite, for the ``n`` named joints."""
        names = tuple(str(name) for name in joint_names)
        kinds = tuple(bool(p) for p in prismatic)
        if len(kinds) != len(names):
            raise InputError(f"{source}: {len(names)} joint names but {len(kinds)} "
                             f"prismatic flags")
        tt, arrays = _checked_arrays(robot, len(names), t, (q, qd, qdd), source)
        q_, qd_, qdd_ = (frozen_array(a) for a in arrays)
        return cls(robot, names, kinds, frozen_array(tt), q_, qd_, qdd_, source)


def sampled_motion(model: RobotModel, t: ArrayLike, q: ArrayLike, qd: ArrayLike,
                   qdd: ArrayLike, source: str = "arrays") -> SampledMotion:
    """A motion of ``model`` from arrays: ``t (N,)`` s, ``q, qd, qdd (N, n)`` SI,
    validated (:meth:`SampledMotion.build`; names and joint kinds are the model's)."""
    return SampledMotion.build(model.name, model.joint_names, model.prismatic, t, q, qd, qdd,
                               source=source)


def _check_fits(motion: Motion, model: RobotModel, source: str) -> None:
    prismatic = tuple(bool(p) for p in motion.prismatic)
    if len(prismatic) != model.n:
        raise InputError(f"{source}: a motion of {len(prismatic)} joints ({motion.robot}) "
                         f"does not fit {model.name}, which has {model.n}")
    for j, (mine, theirs) in enumerate(zip(prismatic, model.prismatic, strict=True)):
        if mine != theirs:
            kinds = ("prismatic", "revolute") if mine else ("revolute", "prismatic")
            raise InputError(f"{source}: joint {j + 1} is {kinds[0]} in the motion and "
                             f"{kinds[1]} in {model.name} ({model.joints[j].name})")


def _floats(source: str, name: str, given: ArrayLike) -> FloatArray:
    """``given`` as floats; strings, objects and ragged nesting are an InputError."""
    try:
        return np.asarray(given, dtype=float)
    except (TypeError, ValueError, OverflowError) as exc:
        raise InputError(f"{source}: {name} must be an array of numbers ({exc})") from None


def _checked_arrays(robot: str, n: int, t: ArrayLike, values: tuple[ArrayLike, ...],
                    source: str) -> tuple[FloatArray, list[FloatArray]]:
    """``t (N,)`` and each of ``values`` as ``(N, n)`` float arrays, finite, t increasing."""
    tt = _floats(source, "t", t)
    if tt.ndim != 1 or tt.size == 0:
        raise InputError(f"{source}: t must have shape (N,) with N ≥ 1; got {tt.shape}")
    arrays = []
    for name, given in zip(("q", "qd", "qdd"), values, strict=True):
        arr = _floats(source, name, given)
        if arr.shape != (tt.size, n):
            raise InputError(f"{source}: {name} must have shape (N, n) = ({tt.size}, {n}) "
                             f"to match t and {robot}; got {arr.shape}")
        arrays.append(arr)
    for name, arr in zip(("t", "q", "qd", "qdd"), (tt, *arrays), strict=True):
        if not np.all(np.isfinite(arr)):
            raise InputError(f"{source}: {name} contains NaN or infinite values")
    steps = np.diff(tt)
    if np.any(steps <= 0):
        k = int(np.argmax(steps <= 0)) + 1
        raise InputError(f"{source}: t must increase; sample {k} has t = {tt[k]:g} s after "
                         f"{tt[k - 1]:g} s")
    return tt, arrays

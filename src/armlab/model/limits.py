"""Joint position limits: one value, one tolerance, one rule for every layer.

A :class:`JointLimits` holds each joint's ``[lower, upper]`` (rad or m) and one
``tolerance`` (:data:`TOLERANCE`, 1e-9 rad or m). The rule, used by the IK, the planner,
the bus driver, the CLI and the GUI alike: a joint value is inside when it lies in
``[lower − tolerance, upper + tolerance]``, so a configuration exactly on a limit is
inside. The tolerance absorbs the rounding of a computation that aims at a limit (an IK
solution, a profile that ends on one; the closed-form solvers are accurate to ~1e-10
there); :meth:`JointLimits.snap` then puts such a value exactly onto the limit, so that
no layer reports or sends a value past it.

Every method is batch-first: ``q`` is ``(n,)`` or ``(..., n)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armlab.errors import InputError, LimitViolation

if TYPE_CHECKING:
    from armlab.model.robot import Joint

__all__ = ["TOLERANCE", "JointLimits"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: rad or m: a joint value this far outside a limit still counts as on it
TOLERANCE = 1e-9


@dataclass(frozen=True, eq=False)
class JointLimits:
    """Position limits of a robot's joints, SI, each ``(n,)``: ``lower``, ``upper``;
    ``names``, ``prismatic`` and ``sources`` (where each joint's limits come from, the
    model file's ``limit_source``) per joint; one ``tolerance`` (rad or m)."""

    robot: str
    names: tuple[str, ...]
    lower: FloatArray
    upper: FloatArray
    prismatic: tuple[bool, ...]
    sources: tuple[str, ...]
    tolerance: float = TOLERANCE

    @classmethod
    def of(cls, robot: str, joints: Sequence[Joint]) -> JointLimits:
        """The limits of ``joints`` (read-only arrays), with the default tolerance."""
        lower, upper = (np.array([getattr(j, side) for j in joints], dtype=float)
                        for side in ("lower", "upper"))
        lower.setflags(write=False)
        upper.setflags(write=False)
        return cls(robot, tuple(j.name for j in joints), lower, upper,
                   tuple(j.prismatic for j in joints), tuple(j.limit_source for j in joints))

    @property
    def n(self) -> int:
        return len(self.names)

    @property
    def range(self) -> FloatArray:
        """``upper − lower`` per joint ``(n,)``."""
        span: FloatArray = self.upper - self.lower
        return span

    def _array(self, q: ArrayLike) -> FloatArray:
        arr = np.asarray(q, dtype=float)
        if arr.ndim == 0 or arr.shape[-1] != self.n:
            raise InputError(f"{self.robot}: joint values must have shape (n,) or (N, n) "
                             f"with n = {self.n} ({', '.join(self.names)}); got shape "
                             f"{arr.shape}")
        return arr

    def outside(self, q: ArrayLike) -> BoolArray:
        """``(..., n)`` mask: the joint values of ``q (..., n)`` beyond a limit by more
        than the tolerance (NaN counts as outside)."""
        arr = self._array(q)
        inside = (arr >= self.lower - self.tolerance) & (arr <= self.upper + self.tolerance)
        out: BoolArray = ~inside
        return out

    def contains(self, q: ArrayLike) -> BoolArray:
        """``(...,)`` mask: every joint of ``q (..., n)`` inside its limits (the rule)."""
        inside: BoolArray = ~np.any(self.outside(q), axis=-1)
        return inside

    def snap(self, q: ArrayLike) -> FloatArray:
        """``q (..., n)`` with every value within the tolerance of a limit put exactly on
        that limit (a copy; values farther away are left as they are)."""
        arr = np.array(self._array(q), dtype=float)
        arr = np.where(np.abs(arr - self.lower) <= self.tolerance, self.lower, arr)
        snapped: FloatArray = np.where(np.abs(arr - self.upper) <= self.tolerance,
                                       self.upper, arr)
        return snapped

    def worst_violation(self, q: ArrayLike) -> LimitViolation | None:
        """The violation of ``q (n,)``: its joint farthest outside the limits (relative to
        the joint's range), or None when ``q`` is inside. For ``q (N, n)``: the first
        configuration that leaves the limits, its index as ``sample``. A NaN or infinite
        value is an :class:`~armlab.errors.InputError`, never a violation."""
        arr = self._array(q)
        rows = arr.reshape(-1, self.n)
        finite = np.isfinite(rows)
        if not finite.all():
            k, j = (int(x) for x in np.argwhere(~finite)[0])
            at = f"sample {k}: " if arr.ndim > 1 else ""
            value = float(rows[k, j])
            raise InputError(f"{self.robot}: {at}{self.names[j]} = {value!r} is not a finite "
                             f"number")
        out = self.outside(rows).any(axis=1)
        if not out.any():
            return None
        k = int(np.argmax(out))
        row = rows[k]
        j = int(np.argmax(np.maximum(self.lower - row, row - self.upper) / self.range))
        return LimitViolation(
            robot=self.robot, joint=self.names[j], index=j, value=float(row[j]),
            lower=float(self.lower[j]), upper=float(self.upper[j]), source=self.sources[j],
            prismatic=self.prismatic[j], sample=k if arr.ndim > 1 else None)

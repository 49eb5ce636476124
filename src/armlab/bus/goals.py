"""Joint goals → SYNC_WRITE payloads, never outside a joint's limits.

:meth:`Goals.check` refuses a goal (or any sample of a trajectory) that is not finite or
lies outside a joint's limits by more than :data:`LIMIT_TOL`, naming the joint, the sample
and the limit; nothing is sent then. :meth:`Goals.payloads` turns checked goals into the
4-byte record of each device (goal position, moving speed; the board's prismatic goal
length and speed have the same layout) and rounds raw positions toward the inside of
the limits, so not even the half unit of rounding crosses one. A speed that rounds to 0,
which a servo reads as "maximum", is sent as 1.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armlab.bus import conversions as cv
from armlab.bus.control_table import BOARD_ID, control_table
from armlab.bus.errors import GoalLimitError
from armlab.model import RobotModel
from armlab.units import format_interval, format_joint

__all__ = ["LIMIT_TOL", "Goals"]

LIMIT_TOL = 1e-9           # rad or m: a goal this close to a limit counts as on it

FloatArray = NDArray[np.float64]


class Goals:
    """The goal encoder of ``model``; ``board``: the board's prismatic axis is driven."""

    def __init__(self, model: RobotModel, *, board: bool = True):
        self.model = model
        self.map = cv.JointMap.of(model)
        self.board = board and self.map.board_joint is not None
        self._speed_units = tuple(control_table(b.model.model).speed_unit
                                  for b in self.map.bindings)
        self._lo, self._hi = self._raw_limits()

    def _raw_limits(self) -> tuple[dict[int, int], dict[int, int]]:
        """Per device, the raw range whose every value maps inside the joint's limits."""
        lo, hi = {}, {}
        for sid, b, j in zip(self.map.servo_ids, self.map.bindings, self.map.servo_joints,
                             strict=True):
            joint = self.model.joints[j]
            a, c = cv.joint_to_raw(b, joint.lower), cv.joint_to_raw(b, joint.upper)
            a, c = min(a, c), max(a, c)
            lo[sid] = max(math.ceil(a - 1e-9), 0)
            hi[sid] = min(math.floor(c + 1e-9), b.model.position_max)
        bj = self.map.board_joint
        if self.board and bj is not None:
            joint = self.model.joints[bj]
            lo[BOARD_ID] = math.ceil(joint.lower / cv.BOARD_LENGTH_UNIT - 1e-9)
            hi[BOARD_ID] = math.floor(joint.upper / cv.BOARD_LENGTH_UNIT + 1e-9)
        return lo, hi

    def check(self, q: ArrayLike, *, first_sample: int | None = None) -> FloatArray:
        """``q (n,)`` or ``(N, n)`` as ``(N, n)``: finite and inside every joint's limits,
        or :class:`~armlab.bus.errors.GoalLimitError` for the first that is not."""
        model = self.model
        qa = np.atleast_2d(np.asarray(q, dtype=float))
        if qa.shape[-1] != model.n:
            raise GoalLimitError(f"{model.name}: a goal needs {model.n} joint values, got "
                                 f"{qa.shape[-1]}", joint="", value=math.nan,
                                 lower=math.nan, upper=math.nan)
        bad = ~np.isfinite(qa) | (qa < model.lower - LIMIT_TOL) | (qa > model.upper + LIMIT_TOL)
        if not bad.any():
            return qa
        k, j = (int(x) for x in np.argwhere(bad)[0])
        joint = model.joints[j]
        value = float(qa[k, j])
        sample = None if first_sample is None else first_sample + k
        at = "" if sample is None else f"sample {sample}: "
        raise GoalLimitError(
            f"{model.name}: {at}goal {joint.name} = {format_joint(value, joint.prismatic)} "
            f"is outside its limits {format_interval(joint.lower, joint.upper, joint.prismatic)}"
            f" ({joint.limit_source}); nothing was sent",
            joint=joint.name, value=value, lower=joint.lower, upper=joint.upper, sample=sample)

    def payloads(self, q: FloatArray, speed: FloatArray) -> dict[int, bytes]:
        """``{device id: goal L, H, speed L, H}`` for checked ``q (n,)`` and speeds (SI)."""
        data: dict[int, bytes] = {}
        for k, (sid, b, j) in enumerate(zip(self.map.servo_ids, self.map.bindings,
                                            self.map.servo_joints, strict=True)):
            raw = min(max(round(cv.joint_to_raw(b, float(q[j]))), self._lo[sid]),
                      self._hi[sid])
            data[sid] = _pair(raw, cv.speed_to_raw(float(speed[j]), self._speed_units[k]))
        bj = self.map.board_joint
        if self.board and bj is not None:
            raw = min(max(round(float(q[bj]) / cv.BOARD_LENGTH_UNIT), self._lo[BOARD_ID]),
                      self._hi[BOARD_ID])
            data[BOARD_ID] = _pair(raw, cv.speed_to_raw(float(speed[bj]),
                                                        cv.BOARD_SPEED_UNIT))
        return data


def _pair(a: int, b: int) -> bytes:
    return bytes((a & 0xFF, a >> 8, b & 0xFF, b >> 8))

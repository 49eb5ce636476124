"""Joint goals → SYNC_WRITE payloads, never outside a joint's limits.

:meth:`Goals.check` refuses a goal (or any sample of a trajectory) outside a joint's limits
(the model's rule, :class:`armlab.model.JointLimits`) with a
:class:`~armlab.bus.errors.GoalLimitError` naming the joint, the sample and the limit, one
that takes a link frame or the tool out of the model's safety envelope with a
:class:`~armlab.bus.errors.GoalEnvelopeError`, and a wrong shape or a value that is not
finite with an :class:`~armlab.errors.InputError`; nothing is sent then. A goal within the
tolerance of a limit is sent as the limit itself.
:meth:`Goals.payloads` turns checked goals into the record of each device (Protocol 1.0:
goal position, moving speed, 2 bytes each; the board's prismatic goal length and speed
have the same layout; 2.0: profile velocity, then goal position, 4 bytes each, the goal
signed) and rounds raw positions toward the inside of the limits, so not even the half
unit of rounding crosses one. A speed that rounds to 0, which a servo reads as "maximum"
(1.0) or "no limit" (2.0's profile velocity), is sent as 1; the top speed is the
register's top (1023) in 1.0, the servo's velocity limit in 2.0.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armlab.bus import conversions as cv
from armlab.bus.control_table import BOARD_ID, ControlTable
from armlab.bus.errors import GoalEnvelopeError, GoalLimitError
from armlab.bus.registers import servo_table
from armlab.checks import real_array
from armlab.errors import InputError
from armlab.kinematics.envelope import envelope_violation
from armlab.model import RobotModel

__all__ = ["Goals", "step_speeds"]

FloatArray = NDArray[np.float64]


class Goals:
    """The goal encoder of ``model``; ``board``: the board's prismatic axis is driven."""

    def __init__(self, model: RobotModel, *, board: bool = True):
        self.model = model
        self.map = cv.JointMap.of(model)
        self.board = board and self.map.board_joint is not None
        tables = [servo_table(b) for b in self.map.bindings]
        self._speed_units = tuple(t.speed_unit for t in tables)
        self._speed_max = tuple(_speed_max(t) for t in tables)
        self._wide = tuple(t.protocol == 2 for t in tables)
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

    def top_speeds(self) -> FloatArray:
        """Per joint ``(n,)`` the highest moving speed a goal can carry (SI per second):
        the register's top value on each device, so the servo slews at once, as fast as
        its motor turns (a hold that must not creep at the slowest speed)."""
        top = np.zeros(self.model.n)
        for unit, most, j in zip(self._speed_units, self._speed_max, self.map.servo_joints,
                                 strict=True):
            top[j] = most * unit
        bj = self.map.board_joint
        if bj is not None:
            top[bj] = cv.SPEED_MAX_RAW * cv.BOARD_SPEED_UNIT
        return top

    def raw_range(self, device: int) -> tuple[int, int]:
        """The raw goals ``(lowest, highest)`` the encoder may send ``device``: the values
        that map inside its joint's limits."""
        return self._lo[device], self._hi[device]

    def check(self, q: ArrayLike, *, first_sample: int | None = None,
              name: str = "the goal") -> FloatArray:
        """``q (n,)`` or ``(N, n)`` as ``(N, n)``, inside every joint's limits and snapped
        onto a limit it is within the tolerance of; :class:`~armlab.bus.errors.GoalLimitError`
        for the first sample that is not inside (``first_sample``: the index of ``q``'s
        first row in its trajectory); :class:`~armlab.errors.InputError` naming the
        argument (``name``) for anything but an array of real numbers of that shape; then
        :class:`~armlab.bus.errors.GoalEnvelopeError` for the first sample whose link
        frames or tool leave the model's safety envelope."""
        limits = self.model.limits
        qa = np.atleast_2d(real_array(name, q))
        if qa.ndim != 2 or qa.shape[-1] != limits.n or qa.shape[0] == 0:
            raise InputError(f"{self.model.name}: {name} needs {limits.n} joint values "
                             f"({', '.join(limits.names)}); got shape {np.shape(q)}")
        violation = limits.worst_violation(qa)
        if violation is not None:
            k = violation.sample
            assert k is not None
            raise GoalLimitError(violation.at(
                sample=None if first_sample is None else first_sample + k))
        snapped = limits.snap(qa)
        outside = envelope_violation(self.model, snapped)
        if outside is not None:
            shift = 0 if first_sample is None else first_sample
            raise GoalEnvelopeError(outside.at(sample=outside.sample + shift,
                                               worst_sample=outside.worst_sample + shift))
        return snapped

    def payloads(self, q: FloatArray, speed: FloatArray) -> dict[int, bytes]:
        """``{device id: goal L, H, speed L, H}`` for checked ``q (n,)`` and speeds (SI).

        Checked again here, where the bytes are made, whatever happened to the values
        since :meth:`check`: a value outside a joint's limits raises
        :class:`~armlab.bus.errors.GoalLimitError`, a NaN or a wrong shape
        :class:`~armlab.errors.InputError`; nothing is encoded then."""
        self._recheck(q, speed)
        data: dict[int, bytes] = {}
        for k, (sid, b, j) in enumerate(zip(self.map.servo_ids, self.map.bindings,
                                            self.map.servo_joints, strict=True)):
            raw = min(max(round(cv.joint_to_raw(b, float(q[j]))), self._lo[sid]),
                      self._hi[sid])
            fast = min(cv.speed_to_raw(float(speed[j]), self._speed_units[k]),
                       self._speed_max[k])
            data[sid] = _wide(raw, fast) if self._wide[k] else _pair(raw, fast)
        bj = self.map.board_joint
        if self.board and bj is not None:
            raw = min(max(round(float(q[bj]) / cv.BOARD_LENGTH_UNIT), self._lo[BOARD_ID]),
                      self._hi[BOARD_ID])
            data[BOARD_ID] = _pair(raw, cv.speed_to_raw(float(speed[bj]),
                                                        cv.BOARD_SPEED_UNIT))
        return data


    def _recheck(self, q: FloatArray, speed: FloatArray) -> None:
        n = self.model.n
        if np.shape(q) != (n,) or np.shape(speed) != (n,):
            raise InputError(f"{self.model.name}: the encoder takes {n} goals and {n} "
                             f"speeds; got shapes {np.shape(q)} and {np.shape(speed)}")
        violation = self.model.limits.worst_violation(q)    # a NaN: InputError
        if violation is not None:
            raise GoalLimitError(violation)
        bad = ~np.isfinite(speed)
        if bad.any():
            j = int(np.argmax(bad))
            raise InputError(f"{self.model.name}: the speed of {self.model.limits.names[j]} "
                             f"is {speed[j]}; nothing was sent")


def step_speeds(t: FloatArray, q: FloatArray) -> FloatArray:
    """The speed ``(N, n)`` each goal of samples ``q (N, n)`` at times ``t (N,)`` is sent
    at: the distance from the goal before over the time since it (the first: 0, it is
    where the arm starts)."""
    dt = np.diff(t, prepend=t[0] - 1.0)
    return np.abs(np.diff(q, axis=0, prepend=q[:1])) / dt[:, None]


def _pair(a: int, b: int) -> bytes:
    return bytes((a & 0xFF, a >> 8, b & 0xFF, b >> 8))


def _wide(goal: int, speed: int) -> bytes:
    """Protocol 2.0's record: profile velocity, then goal position (signed), 4 bytes each."""
    return speed.to_bytes(4, "little") + goal.to_bytes(4, "little", signed=True)


def _speed_max(table: ControlTable) -> int:
    """The highest speed sent to a servo of ``table``, raw: 1.0's moving speed register's
    top; a 2.0 servo's velocity limit (a profile velocity above it is refused)."""
    if table.protocol == 2:
        limit = table.register("velocity_limit").default
        return cv.SPEED_MAX_RAW if limit is None else int(limit)
    return cv.SPEED_MAX_RAW

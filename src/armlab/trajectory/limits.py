"""Per-joint limits a trajectory must respect, and the checks on its samples.

:func:`motion_limits` gathers, for every joint of a robot (SI):

- position: the model's limits (:class:`armlab.model.JointLimits`: ``[lower, upper]``
  and the one tolerance every layer uses);
- speed: the servo's no-load speed at the model's supply voltage
  (``joint.servo.model.rating_at(model.servo_supply).no_load_speed``). A joint without a
  Dynamixel servo (``actuator = "board"``, e.g. the SCARA's prismatic axis, a micromotor
  whose loop the controller board closes through an SRF05 sensor read at most every
  20 ms) gets :data:`DEFAULT_PRISMATIC_SPEED` = 50 mm/s (1 mm of travel between two
  sensor readings) or, if revolute, :data:`DEFAULT_REVOLUTE_SPEED` = π/2 rad/s (90°/s).
  These are estimates, not data: the document gives none. A generic actuator's
  ``velocity`` is its joint's limit (the same defaults when its file gives none);
- acceleration: the documents and data sheets give none, so the default is the joint's
  speed limit reached in :data:`DEFAULT_ACCELERATION_TIME` = 0.1 s (AX-12A at 12 V:
  6.18 rad/s → 61.8 rad/s²).

``velocity=`` and ``acceleration=`` override them (a number for every joint or one per
joint, SI; a joint's acceleration default follows its overridden speed).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armlab.errors import InputError
from armlab.kinematics.envelope import envelope_violation
from armlab.model import JointLimits, RobotModel
from armlab.model.motion import Motion
from armlab.model.robot import Joint, frozen_array
from armlab.trajectory.errors import EnvelopeError, JointRangeError, Quantity, SpeedLimitError

__all__ = ["DEFAULT_ACCELERATION_TIME", "DEFAULT_PRISMATIC_SPEED", "DEFAULT_REVOLUTE_SPEED",
           "LIMIT_NAMES", "RATE_TOLERANCE", "MotionLimits", "check_envelope", "check_samples",
           "check_waypoints", "motion_limits"]

FloatArray = NDArray[np.float64]

DEFAULT_PRISMATIC_SPEED = 0.05        # m/s, board-driven prismatic axis (estimate)
DEFAULT_REVOLUTE_SPEED = math.pi / 2  # rad/s, board-driven revolute joint (estimate)
DEFAULT_ACCELERATION_TIME = 0.1       # s to reach the speed limit at the default acceleration
LIMIT_NAMES = ("velocity", "acceleration")
#: relative slack on the speed and acceleration checks, for rounding (a profile planned
#: to touch a limit); positions follow the model's rule (:class:`armlab.model.JointLimits`)
RATE_TOLERANCE = 1e-9


@dataclass(frozen=True, eq=False)
class MotionLimits:
    """Limits of every joint, SI, shapes ``(n,)``: ``position`` (the model's
    :class:`~armlab.model.JointLimits`; ``lower``/``upper``, rad or m), ``velocity``
    (rad/s or m/s), ``acceleration`` (rad/s² or m/s²); where each speed and acceleration
    limit comes from (``velocity_source``, ``acceleration_source``)."""

    position: JointLimits
    velocity: FloatArray
    acceleration: FloatArray
    velocity_source: tuple[str, ...]
    acceleration_source: tuple[str, ...]

    @property
    def robot(self) -> str:
        return self.position.robot

    @property
    def names(self) -> tuple[str, ...]:
        return self.position.names

    @property
    def prismatic(self) -> tuple[bool, ...]:
        return self.position.prismatic

    @property
    def lower(self) -> FloatArray:
        return self.position.lower

    @property
    def upper(self) -> FloatArray:
        return self.position.upper

    @property
    def n(self) -> int:
        return self.position.n

    def source(self, quantity: str, j: int) -> str:
        """Where joint ``j``'s ``"speed"`` or ``"acceleration"`` limit comes from."""
        return self.velocity_source[j] if quantity == "speed" else self.acceleration_source[j]


def _servo_speed(model: RobotModel, joint: Joint) -> tuple[float, str]:
    if joint.drive is not None and joint.drive.velocity is not None:
        return joint.drive.velocity, "the generic actuator's velocity"
    if joint.drive is not None:
        fallback = DEFAULT_PRISMATIC_SPEED if joint.prismatic else DEFAULT_REVOLUTE_SPEED
        return fallback, "default: the generic actuator gives no velocity"
    if joint.servo is None:
        if joint.prismatic:
            return DEFAULT_PRISMATIC_SPEED, "default for a board-driven prismatic axis"
        return DEFAULT_REVOLUTE_SPEED, "default for a board-driven joint"
    rating = joint.servo.model.rating_at(model.servo_supply)
    note = ", extrapolated" if rating.extrapolated else ""
    return (rating.no_load_speed, f"{joint.servo.model.model} no-load speed at "
            f"{model.supply_voltage:g} V{note}")


def _override(name: str, value: ArrayLike | None, n: int) -> FloatArray | None:
    if value is None:
        return None
    arr = np.asarray(value, dtype=float)
    if arr.ndim > 1 or (arr.ndim == 1 and arr.shape != (n,)):
        raise InputError(f"{name} limits must be one number or {n} (one per joint); got "
                         f"shape {arr.shape}")
    arr = np.broadcast_to(arr, (n,))
    bad = ~(np.isfinite(arr) & (arr > 0))
    if np.any(bad):
        j = int(np.argmax(bad))
        raise InputError(f"{name} limit of joint {j + 1} must be a positive finite number "
                         f"(SI); got {arr[j]!r}")
    return arr.copy()


@lru_cache(maxsize=64)
def _default_speeds(model: RobotModel) -> tuple[FloatArray, tuple[str, ...]]:
    """Speed limits and their sources; a model is immutable, so this is computed once."""
    defaults = [_servo_speed(model, j) for j in model.joints]
    return frozen_array([d[0] for d in defaults]), tuple(d[1] for d in defaults)


def motion_limits(model: RobotModel, velocity: ArrayLike | None = None,
                  acceleration: ArrayLike | None = None) -> MotionLimits:
    """Every joint's limits (see the module docstring for the defaults), SI."""
    n = model.n
    vel = _override("velocity", velocity, n)
    acc = _override("acceleration", acceleration, n)
    v, v_src = _default_speeds(model) if vel is None else (vel, ("given",) * n)
    a = v / DEFAULT_ACCELERATION_TIME if acc is None else acc
    a_src = (tuple(f"default: the speed limit reached in {DEFAULT_ACCELERATION_TIME:g} s"
                   for _ in range(n)) if acc is None else ("given",) * n)
    return MotionLimits(model.limits, frozen_array(v), frozen_array(a), v_src, a_src)


def check_waypoints(waypoints: FloatArray, limits: MotionLimits) -> FloatArray:
    """Raise :class:`JointRangeError` for the first waypoint ``(P + 1, n)`` (start, via
    points, goal) with a joint outside its limits; return the waypoints with values
    within the tolerance of a limit put on it (:meth:`armlab.model.JointLimits.snap`)."""
    violation = limits.position.worst_violation(waypoints)
    if violation is not None:
        k = violation.sample
        assert k is not None
        where = ("the start" if k == 0 else "the goal" if k == len(waypoints) - 1
                 else f"via point {k}")
        raise JointRangeError(violation.at(sample=None, waypoint=where))
    return limits.position.snap(waypoints)


def check_samples(samples: Motion, limits: MotionLimits) -> None:
    """Raise :class:`JointRangeError` at the first sample (in time) that leaves a joint's
    limits, else :class:`SpeedLimitError` for the joint and sample with the largest excess
    of speed or acceleration. ``samples.q, qd, qdd`` are ``(N, n)`` SI."""
    violation = limits.position.worst_violation(samples.q)
    if violation is not None:
        assert violation.sample is not None
        raise JointRangeError(violation.at(time=float(samples.t[violation.sample])))
    ratio_v = np.abs(samples.qd) / limits.velocity
    ratio_a = np.sqrt(np.abs(samples.qdd) / limits.acceleration)
    stretch = np.maximum(ratio_v, ratio_a)
    k, j = np.unravel_index(int(np.argmax(stretch)), stretch.shape)
    if stretch[k, j] <= 1.0 + RATE_TOLERANCE:
        return
    quantity: Quantity = "speed" if ratio_v[k, j] >= ratio_a[k, j] else "acceleration"
    needed, limit = ((samples.qd[k, j], limits.velocity[j]) if quantity == "speed"
                     else (samples.qdd[k, j], limits.acceleration[j]))
    raise SpeedLimitError(robot=limits.robot, joint=limits.names[j], index=int(j),
                          quantity=quantity, needed=abs(float(needed)), limit=float(limit),
                          limit_source=limits.source(quantity, int(j)),
                          prismatic=limits.prismatic[j], stretch=float(stretch[k, j]),
                          time=float(samples.t[k]))


def check_envelope(model: RobotModel, samples: Motion) -> None:
    """Raise :class:`EnvelopeError` at the first sample (in time) of ``samples.q (N, n)``
    whose link frames or tool leave ``model``'s safety envelope
    (:func:`armlab.kinematics.envelope.envelope_violation`)."""
    violation = envelope_violation(model, samples.q)
    if violation is not None:
        raise EnvelopeError(violation.at(time=float(samples.t[violation.sample])))

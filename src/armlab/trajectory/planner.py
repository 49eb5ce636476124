"""Planning: :func:`point_to_point`, from joint values to a checked :class:`Trajectory`.

Via points: pass several goals, ``q_goal (P, n)``, and one period per segment,
``period=[T1, …, TP]``. ``quintic`` and ``trapezoid`` pass through them with continuous
velocity (see :func:`armlab.trajectory.profiles.via_velocities`); ``document`` and
``min-time`` stop at each one.

Periods. Every profile but ``min-time`` keeps its shape when all periods are multiplied
by one factor k: speeds scale by 1/k, accelerations by 1/k². So the exact peaks of the
planned curve give the factor that brings every joint within its limits, and with it the
shortest periods (the requested ones times that factor). A period too short raises
:class:`~armlab.trajectory.errors.PeriodTooShortError` naming the binding joint, the speed
(or acceleration) it needs, its limit and the shortest period; ``fit=True`` plans with
the shortest period instead. ``period=None``: ``trapezoid`` and ``min-time`` take the
shortest; ``document`` and ``quintic`` need a period, or ``fit=True`` for the shortest.
Waypoints and every sample (``t = k·dt`` and the end) are checked against the joint limits
(the model's rule: :class:`armlab.model.JointLimits`; a waypoint within its tolerance of a
limit is planned exactly to the limit) and samples against the speed and acceleration
limits.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armlab.errors import InputError
from armlab.model.robot import frozen_array
from armlab.robot import Robot
from armlab.trajectory._piecewise import PiecewisePolynomial
from armlab.trajectory.errors import PeriodTooShortError
from armlab.trajectory.limits import (
    LIMIT_NAMES,
    RATE_TOLERANCE,
    MotionLimits,
    check_waypoints,
    motion_limits,
)
from armlab.trajectory.profiles import (
    BUILDERS,
    PROFILE_ALIASES,
    PROFILES,
    min_time_periods,
    proportional_periods,
)
from armlab.trajectory.trajectory import Trajectory, sample_count

__all__ = ["point_to_point"]

FloatArray = NDArray[np.float64]
Profile = Literal["quartic-blend", "quintic", "trapezoid", "min-time"]


def point_to_point(robot: Robot, q_start: ArrayLike, q_goal: ArrayLike,
                   period: float | Sequence[float] | None = None, profile: str = "quartic-blend",
                   dt: float = 0.01, *, fit: bool = False, **limits: ArrayLike | None
                   ) -> Trajectory:
    """All joints from ``q_start (n,)`` to ``q_goal (n,)``, or through via points to the
    last of ``q_goal (P, n)``, starting and stopping together (SI: rad, m, s).

    ``profile``: ``"quartic-blend"`` (the founding document's line with quartic blends,
    needs ``period``; ``"document"`` is the same profile by its old name), ``"quintic"``
    (needs ``period``), ``"trapezoid"`` (shortest under the limits, or stretched to
    ``period``), ``"min-time"`` (shortest synchronised move, ignores ``period``); see
    :mod:`armlab.trajectory.profiles`. ``period``: s, one per segment. ``dt``: sampling
    step, s. ``fit``: stretch a period that is too short to the shortest one that works
    instead of raising. ``limits``: ``velocity=`` and ``acceleration=`` per joint (or one
    number), SI, overriding the defaults of :func:`armlab.trajectory.limits.motion_limits`.

    Raises :class:`~armlab.errors.InputError` (bad arguments),
    :class:`~armlab.trajectory.errors.PeriodTooShortError`,
    :class:`~armlab.trajectory.errors.JointRangeError` (a waypoint, or a sample between
    them, outside a joint's range).
    """
    model = robot.model
    unknown = sorted(set(limits) - set(LIMIT_NAMES))
    if unknown:
        raise InputError(f"unknown limit {', '.join(map(repr, unknown))}; limits are "
                         f"{', '.join(LIMIT_NAMES)}")
    lim = motion_limits(model, **limits)
    waypoints = check_waypoints(_waypoints(robot, q_start, q_goal), lim)
    requested = _periods(period, waypoints.shape[0] - 1)
    kind = _profile(profile)
    # dt, and the samples of the requested periods, checked before any work
    span = 0.0 if requested is None or kind == "min-time" else float(requested.sum())
    sample_count(0.0, span, dt)
    curve, planned = _plan(kind, waypoints, requested, lim, fit)
    traj = Trajectory(model, curve, kind, float(dt), frozen_array(waypoints),
                      tuple(float(p) for p in planned),
                      None if requested is None or kind == "min-time"
                      else tuple(float(p) for p in requested), lim)
    return traj.check()


def _profile(profile: str) -> Profile:
    profile = PROFILE_ALIASES.get(profile, profile)
    if profile not in PROFILES:
        raise InputError(f"unknown profile {profile!r}; expected one of {', '.join(PROFILES)}")
    return cast(Profile, profile)


def _joint_vector(robot: Robot, name: str, value: ArrayLike) -> FloatArray:
    arr = np.asarray(value, dtype=float)
    if arr.shape[-1:] != (robot.n,) or arr.ndim not in (1, 2) or arr.size == 0:
        raise InputError(f"{name} must have shape ({robot.n},) (one value per joint of "
                         f"{robot.name}: {', '.join(robot.model.joint_names)}), or (P, "
                         f"{robot.n}) for via points; got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} contains NaN or infinite values")
    return arr


def _waypoints(robot: Robot, q_start: ArrayLike, q_goal: ArrayLike) -> FloatArray:
    start = _joint_vector(robot, "q_start", q_start)
    if start.ndim != 1:
        raise InputError(f"q_start must have shape ({robot.n},); got {start.shape}")
    goals = np.atleast_2d(_joint_vector(robot, "q_goal", q_goal))
    return np.vstack([start, goals])


def _periods(period: float | Sequence[float] | None, segments: int) -> FloatArray | None:
    if period is None:
        return None
    arr = np.atleast_1d(np.asarray(period, dtype=float))
    if arr.shape != (segments,):
        raise InputError(f"{segments} segment(s) need {segments} period(s) (s); got "
                         f"{arr.size}")
    bad = ~(np.isfinite(arr) & (arr > 0))
    if np.any(bad):
        raise InputError(f"period {int(np.argmax(bad)) + 1} must be a positive number of "
                         f"seconds; got {float(arr[int(np.argmax(bad))]):g} s")
    return arr


def _natural_periods(kind: Profile, waypoints: FloatArray, lim: MotionLimits) -> FloatArray:
    """The shortest trapezoid period of every segment: where a planner without a requested
    period starts (``document``/``quintic`` with ``fit``, ``trapezoid``)."""
    periods = proportional_periods(waypoints, lim)
    if kind == "min-time":
        periods = min_time_periods(waypoints, lim)[2]
    still = periods <= 0
    if np.any(still):
        raise InputError(f"segment {int(np.argmax(still)) + 1} does not move (its start and "
                         f"goal are equal), so it has no shortest period; give a period")
    return periods


def _plan(kind: Profile, waypoints: FloatArray, requested: FloatArray | None,
          lim: MotionLimits, fit: bool) -> tuple[PiecewisePolynomial, FloatArray]:
    """The curve and its periods, stretched (or shrunk, when no period was asked for) to
    the shortest that fits when needed."""
    if kind == "min-time":
        periods = _natural_periods(kind, waypoints, lim)
        return BUILDERS[kind](waypoints, periods, lim), periods
    if requested is None and kind in ("quartic-blend", "quintic") and not fit:
        raise InputError(f"the {kind} profile needs a period (s); pass period=..., or "
                         f"fit=True for the shortest one")
    periods = _natural_periods(kind, waypoints, lim) if requested is None else requested
    curve = BUILDERS[kind](waypoints, periods, lim)
    stretch, binding = _stretch(curve, lim)
    if requested is None or (stretch > 1.0 + RATE_TOLERANCE and fit):
        periods = periods * stretch
        return BUILDERS[kind](waypoints, periods, lim), periods
    if stretch > 1.0 + RATE_TOLERANCE:
        j, quantity, needed, limit = binding
        raise PeriodTooShortError(
            robot=lim.robot, joint=lim.names[j], index=j, quantity=quantity, needed=needed,
            limit=limit, limit_source=lim.source(quantity, j), prismatic=lim.prismatic[j],
            period=[float(p) for p in periods], profile=kind)
    return curve, periods


def _stretch(curve: PiecewisePolynomial, lim: MotionLimits
             ) -> tuple[float, tuple[int, Literal["speed", "acceleration"], float, float]]:
    """The time-stretch factor that brings the curve's exact peaks within every limit
    (max over joints of max(v/v_lim, √(a/a_lim))), and the joint that sets it."""
    vmax, amax = curve.peaks()
    ratio_v = vmax / lim.velocity
    ratio_a = np.sqrt(amax / lim.acceleration)
    per_joint = np.maximum(ratio_v, ratio_a)
    j = int(np.argmax(per_joint))
    if ratio_v[j] >= ratio_a[j]:
        return float(per_joint[j]), (j, "speed", float(vmax[j]), float(lim.velocity[j]))
    return float(per_joint[j]), (j, "acceleration", float(amax[j]),
                                 float(lim.acceleration[j]))

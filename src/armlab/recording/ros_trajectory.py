"""A ``trajectory_msgs/msg/JointTrajectory`` as armlab's motion: what a ROS 2 node sends
an arm, turned into the samples :meth:`armlab.bus.Arm.follow` streams.

:func:`trajectory_motion` reads any object with the message's fields (a rosbags message
from :func:`armlab.recording.messages.deserialize`, or rclpy's own class) and checks it
on the way in, naming what is wrong, with an :class:`~armlab.errors.InputError`:

- ``joint_names``: exactly the model's joints, each once, in any order (the columns are
  put in the model's order);
- ``points``: at least one; each with one position per joint, and velocities either
  empty everywhere or one per joint everywhere; accelerations and efforts are not used;
- ``time_from_start``: strictly increasing, and not negative.

The points are then sampled every ``dt`` (default 10 ms, the driver's tick) from the
first point's time to the last, as ROS 2's ``joint_trajectory_controller`` interpolates
them: linearly between positions when the message has no velocities, by the cubic
Hermite through positions and velocities when it has them. A trajectory's points are
often 0.1 s or more apart; streamed as they are, each goal would reach the servos at the
time it should already be reached. The samples' times count from the first point
(``t[0]`` = its ``time_from_start``); whether they stay inside the joints' limits and start
where the arm is, is the driver's check.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicHermiteSpline

from armlab.errors import InputError
from armlab.model import RobotModel, SampledMotion, sampled_motion
from armlab.recording.messages import stamp_ns

__all__ = ["DEFAULT_DT", "MAX_POINTS", "point_positions", "trajectory_motion"]

FloatArray = NDArray[np.float64]

#: s between the samples streamed (the driver's tick)
DEFAULT_DT = 0.01
#: the most points a message may carry (an hour at 100 Hz)
MAX_POINTS = 360_000


def _order(message: Any, wanted: Sequence[str], owner: str, source: str) -> list[int]:
    """Column of each of ``wanted``'s joints (``owner``'s, in its order) in the
    message's points."""
    names = [str(name) for name in message.joint_names]
    wanted = list(wanted)
    twice = sorted({name for name in names if names.count(name) > 1})
    missing = [name for name in wanted if name not in names]
    extra = [name for name in names if name not in wanted]
    if twice or missing or extra:
        found = ", ".join(names) if names else "none"
        problems = ([f"named twice: {', '.join(twice)}"] if twice else []) + \
            ([f"missing: {', '.join(missing)}"] if missing else []) + \
            ([f"not {owner}'s: {', '.join(extra)}"] if extra else [])
        raise InputError(f"{source}: joint_names must be {owner}'s joints "
                         f"({', '.join(wanted)}) in any order; got {found} "
                         f"({'; '.join(problems)})")
    return [names.index(name) for name in wanted]


def _times(points: Sequence[Any], source: str) -> FloatArray:
    t = np.array([stamp_ns(p.time_from_start) for p in points], dtype=float) / 1e9
    if t[0] < 0:
        raise InputError(f"{source}: point 0 has time_from_start {t[0]:g} s; times are "
                         f"not negative")
    steps = np.diff(t)
    if np.any(steps <= 0):
        k = int(np.argmax(steps <= 0)) + 1
        raise InputError(f"{source}: time_from_start must increase; point {k} is at "
                         f"{t[k]:g} s, point {k - 1} at {t[k - 1]:g} s")
    return t


def _columns(points: Sequence[Any], field: str, n: int, order: list[int], source: str,
             optional: bool) -> FloatArray | None:
    """``(N, n)`` of ``field`` in the model's joint order; None where every point leaves
    an optional field empty."""
    lengths = {len(getattr(p, field)) for p in points}
    if optional and lengths == {0}:
        return None
    for k, p in enumerate(points):
        if len(getattr(p, field)) != n:
            some = "" if not optional else " (or none in every point)"
            raise InputError(f"{source}: point {k} has {len(getattr(p, field))} {field}; "
                             f"each point needs {n}, one per joint{some}")
    values = np.array([np.asarray(getattr(p, field), dtype=float) for p in points])
    if not np.all(np.isfinite(values)):
        k = int(np.argmax(~np.all(np.isfinite(values), axis=1)))
        raise InputError(f"{source}: point {k} has a {field} value that is NaN or "
                         f"infinite")
    return values[:, order]


def point_positions(message: Any, joints: Sequence[str], *, owner: str,
                    source: str = "the trajectory"
                    ) -> tuple[FloatArray, FloatArray, FloatArray | None]:
    """The message's points checked (module docstring) against ``joints``, ``owner``'s
    joint names (a model's, a recording's): ``t (N,)`` s, ``q (N, n)`` and
    ``qd (N, n)`` or None, SI, columns in ``joints``' order."""
    order = _order(message, joints, owner, source)
    points = list(message.points)
    if not points:
        raise InputError(f"{source}: the trajectory has no points")
    t = _times(points, source)
    q = _columns(points, "positions", len(order), order, source, optional=False)
    assert q is not None
    qd = _columns(points, "velocities", len(order), order, source, optional=True)
    return t, q, qd


def trajectory_motion(message: Any, model: RobotModel, *, dt: float = DEFAULT_DT,
                      source: str = "the trajectory") -> SampledMotion:
    """The motion of ``model`` that ``message`` (a JointTrajectory) describes, sampled
    every ``dt`` s (module docstring); ``source`` names the message in errors."""
    if len(message.points) > MAX_POINTS:
        raise InputError(f"{source}: {len(message.points)} points; at most {MAX_POINTS}")
    t, q, qd = point_positions(message, model.joint_names, owner=model.name, source=source)
    if len(t) == 1:
        zero = np.zeros_like(q)
        return sampled_motion(model, t, q, zero, zero, source=source)
    ts = np.arange(t[0], t[-1], dt)
    ts = np.append(ts[ts < t[-1] - 0.5 * dt], t[-1])   # no sliver of a last step
    if qd is None:
        q_s = np.column_stack([np.interp(ts, t, q[:, j]) for j in range(model.n)])
        segment = np.clip(np.searchsorted(t, ts, side="right") - 1, 0, len(t) - 2)
        slope = np.diff(q, axis=0) / np.diff(t)[:, None]
        return sampled_motion(model, ts, q_s, slope[segment], np.zeros_like(q_s),
                              source=source)
    curve = CubicHermiteSpline(t, q, qd, axis=0)
    return sampled_motion(model, ts, curve(ts), curve(ts, 1), curve(ts, 2), source=source)

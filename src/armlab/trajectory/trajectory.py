"""The :class:`Trajectory` value: a planned motion you evaluate at any time and sample.

A trajectory is frozen: its curve (an internal piecewise polynomial per joint, SI), how it
was planned (profile, waypoints, periods, limits) and its default sampling step. It is a
:class:`~armlab.model.motion.Motion`: ``robot``, ``joint_names``, ``prismatic`` are its
model's, and ``t (N,)`` s, ``q, qd, qdd (N, n)`` SI its default samples, so sizing, plots,
the driver and the motion files take it as they take any motion.

``traj(t)`` / ``traj.evaluate(t)`` give the arrays ``q, qd, qdd`` at a scalar or any array
of times; :meth:`Trajectory.samples` gives the motion at ``t_k = start + k·dt`` and at the
end time, each time once, as a :class:`~armlab.model.motion.SampledMotion`. Exports:
:meth:`~Trajectory.table` (the document's layout: a row of times, a row of positions per
joint, then a row of velocities per joint) and :meth:`~Trajectory.to_dict` (the plan and
its motion record); files through :mod:`armlab.model.motion_files`.

:meth:`Trajectory.from_samples` wraps samples computed elsewhere (a Cartesian line through
inverse kinematics): between samples it interpolates with the quintic that matches q, q̇
and q̈ at both ends, and its own samples are the given ones, unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armlab import units
from armlab.errors import InputError
from armlab.model import RobotModel
from armlab.model.motion import SampledMotion, sampled_motion
from armlab.model.motion_files import motion_record
from armlab.model.robot import frozen_array
from armlab.robot import Robot
from armlab.trajectory._piecewise import PiecewisePolynomial, quintic_coefficients
from armlab.trajectory.limits import (
    LIMIT_NAMES,
    MotionLimits,
    check_envelope,
    check_samples,
    motion_limits,
)

__all__ = ["MAX_SAMPLES", "Trajectory", "sample_count", "sample_times"]

FloatArray = NDArray[np.float64]

#: relative slack on the time span (rounding of t = k·dt near the end)
_TIME_SLACK = 1e-9
#: the most samples a motion is sampled at: each keeps t and q, q̇, q̈ per joint (152 MB
#: per million for six joints, several times that in a JSON export or a plot); a million
#: steps of the document's 0.01 s are 2¾ hours of motion
MAX_SAMPLES = 1_000_000


def sample_times(start: float, end: float, dt: float) -> FloatArray:
    """``start + k·dt`` for every k ≥ 0 that falls before ``end``, then ``end``; ``(N,)`` s.

    Each time appears once: a k·dt within 10⁻⁹·dt of ``end`` is ``end`` itself (T = 1.005 s,
    dt = 0.01 s: 0, 0.01, …, 1.00, 1.005, N = 102; T = 1 s: N = 101). At most
    :data:`MAX_SAMPLES` times, else an InputError saying so (:func:`sample_count`).
    """
    count = sample_count(start, end, dt)
    if count == 1:
        return np.array([start])
    return np.append(start + np.arange(count - 1) * dt, end)


def sample_count(start: float, end: float, dt: float) -> int:
    """How many times :func:`sample_times` gives, checked (finite times, a positive
    ``dt``, at most :data:`MAX_SAMPLES`) without making them: a planner calls it before
    the work."""
    if not (np.isfinite(dt) and dt > 0):
        raise InputError(f"dt must be a positive number of seconds; got {dt!r}")
    if not (math.isfinite(start) and math.isfinite(end)):
        raise InputError(f"a motion's times must be finite; got {start!r} .. {end!r} s")
    if end <= start:
        return 1
    steps = (end - start) / dt - _TIME_SLACK    # inf when the span overflows it
    if steps > MAX_SAMPLES - 1:                   # ceil(steps) + 1 samples
        raise InputError(f"{end - start:g} s sampled every {dt:g} s would be {steps + 1:.3g} "
                         f"samples, more than the {MAX_SAMPLES:,} a motion may hold (each "
                         f"keeps t, q, q̇ and q̈ per joint): choose a larger dt or a shorter "
                         f"motion")
    return max(math.ceil(steps), 1) + 1


def _model(robot: Robot | RobotModel) -> RobotModel:
    return robot.model if isinstance(robot, Robot) else robot


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A joint trajectory of ``model`` (SI: s, rad, m), a motion
    (:class:`~armlab.model.motion.Motion`) through its default samples. Build one with
    :func:`armlab.trajectory.point_to_point` or :meth:`from_samples`.

    ``waypoints (P + 1, n)``: start, via points and goal; ``periods``: each segment's
    duration (s) as planned, ``requested_periods`` as asked (None: the shortest was
    asked for); ``limits``: what the plan was checked against; ``dt``: default step of
    :meth:`samples` (None: the given samples of :meth:`from_samples`).
    """

    model: RobotModel
    curve: PiecewisePolynomial
    profile: str
    dt: float | None = 0.01
    waypoints: FloatArray | None = None
    periods: tuple[float, ...] = ()
    requested_periods: tuple[float, ...] | None = None
    limits: MotionLimits | None = None
    given: SampledMotion | None = None

    # -- description -------------------------------------------------------------------
    @property
    def n(self) -> int:
        return self.model.n

    @property
    def robot(self) -> str:
        """The robot's name (the motion's)."""
        return self.model.name

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.model.joint_names

    @property
    def prismatic(self) -> tuple[bool, ...]:
        return self.model.prismatic

    @property
    def start_time(self) -> float:
        return self.curve.start_time

    @property
    def end_time(self) -> float:
        return self.curve.end_time

    @property
    def duration(self) -> float:
        """End time minus start time, s."""
        return self.end_time - self.start_time

    @property
    def fitted(self) -> bool:
        """True when requested periods were stretched to fit the limits (``fit=True``)."""
        return self.requested_periods is not None and self.requested_periods != self.periods

    def peaks(self) -> tuple[FloatArray, FloatArray]:
        """Peak ``|q̇|`` and ``|q̈|`` of every joint over the whole curve, ``(n,)`` each."""
        return self.curve.peaks()

    # -- evaluation --------------------------------------------------------------------
    def evaluate(self, t: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``q, qd, qdd`` at ``t`` (s, scalar or any shape ``(...)``) → ``(..., n)`` each,
        SI, in any order of times (:meth:`samples` gives the motion at increasing ones).

        ``t`` must lie in ``[start_time, end_time]``; the end state is returned exactly.
        """
        tt = np.asarray(t, dtype=float)
        flat = tt.reshape(-1)
        slack = _TIME_SLACK * max(1.0, self.duration)
        bad = ~((flat >= self.start_time - slack) & (flat <= self.end_time + slack))
        if np.any(bad):
            first = float(flat[int(np.argmax(bad))])
            raise InputError(f"t = {first!r} s is outside the trajectory's "
                             f"time span [{self.start_time:g}, {self.end_time:g}] s")
        q, qd, qdd = self.curve.evaluate(np.clip(flat, self.start_time, self.end_time))
        shape = (*tt.shape, self.n)
        return q.reshape(shape), qd.reshape(shape), qdd.reshape(shape)

    __call__ = evaluate

    def sample_times(self, dt: float | None = None) -> FloatArray:
        """The times :meth:`samples` uses, ``(N,)`` s."""
        if dt is None and self.given is not None:
            return self.given.t
        step = self.dt if dt is None else dt
        if step is None:
            raise InputError("this trajectory has no default step; pass dt")
        return sample_times(self.start_time, self.end_time, step)

    def samples(self, dt: float | None = None) -> SampledMotion:
        """The motion at ``start + k·dt`` and the end, once each: ``t (N,)`` and
        ``q, qd, qdd (N, n)`` (default ``dt``: the trajectory's; for :meth:`from_samples`,
        the given samples)."""
        if dt is None:
            return self._default_samples
        return self._sample(dt)

    @cached_property
    def _default_samples(self) -> SampledMotion:
        return self.given if self.given is not None else self._sample(None)

    def _sample(self, dt: float | None) -> SampledMotion:
        t = self.sample_times(dt)
        q, qd, qdd = self.curve.evaluate(t)
        return sampled_motion(self.model, t, q, qd, qdd,
                              source=f"{self.profile} trajectory of {self.model.name}")

    @property
    def t(self) -> FloatArray:
        """Default sample times ``(N,)`` s."""
        return self.samples().t

    @property
    def q(self) -> FloatArray:
        """Positions at the default samples ``(N, n)``."""
        return self.samples().q

    @property
    def qd(self) -> FloatArray:
        return self.samples().qd

    @property
    def qdd(self) -> FloatArray:
        return self.samples().qdd

    def check(self, limits: MotionLimits | None = None, **overrides: ArrayLike | None
              ) -> Trajectory:
        """Check every default sample against ``limits`` (default: the plan's, or the
        model's with ``velocity=``/``acceleration=`` overrides); returns ``self``.

        Then every sample's link frames and tool against the model's safety envelope.
        Raises :class:`~armlab.trajectory.errors.JointRangeError`,
        :class:`~armlab.trajectory.errors.SpeedLimitError` or
        :class:`~armlab.trajectory.errors.EnvelopeError`.
        """
        unknown = sorted(set(overrides) - set(LIMIT_NAMES))
        if unknown:
            raise InputError(f"unknown limit {', '.join(map(repr, unknown))}; limits are "
                             f"{', '.join(LIMIT_NAMES)}")
        if limits is None:
            limits = (self.limits if self.limits is not None and not overrides
                      else motion_limits(self.model, **overrides))
        check_samples(self.samples(), limits)
        check_envelope(self.model, self.samples())
        return self

    # -- export ------------------------------------------------------------------------
    def table(self, dt: float | None = None, *, degrees: bool = False) -> FloatArray:
        """The document's layout ``(1 + 2n, N)``: times (s), then each joint's positions,
        then each joint's velocities (SI; degrees and mm with ``degrees=True``)."""
        s = self.samples(dt)
        q, qd = (self._user(a) for a in (s.q, s.qd)) if degrees else (s.q, s.qd)
        table: FloatArray = np.vstack([s.t[None], q.T, qd.T])
        return table

    def _user(self, values: FloatArray) -> FloatArray:
        return units.joints_to_user(values, self.model.prismatic)

    def to_dict(self, dt: float | None = None, *, degrees: bool = False) -> dict[str, Any]:
        """JSON-able: the plan (profile, periods, waypoints, peaks, limits) and the
        :func:`~armlab.model.motion_files.motion_record` of its samples; SI, or degrees
        and mm (and their rates). It reads back as its motion
        (:func:`~armlab.model.motion_files.motion_from_record`)."""
        conv = self._user if degrees else (lambda a: a)
        vmax, amax = self.peaks()
        record = motion_record(self.samples(dt), degrees=degrees)
        data: dict[str, Any] = {
            "robot": record.pop("robot"), "profile": self.profile,
            "duration_s": self.duration, "periods_s": list(self.periods),
            "requested_periods_s": (None if self.requested_periods is None
                                    else list(self.requested_periods)),
            "dt_s": self.dt,
            "waypoints": None if self.waypoints is None else conv(self.waypoints).tolist(),
            "peak_speed": conv(vmax).tolist(), "peak_acceleration": conv(amax).tolist(),
            **record}
        if self.limits is not None:
            data["limits"] = {"speed": conv(self.limits.velocity).tolist(),
                              "acceleration": conv(self.limits.acceleration).tolist(),
                              "speed_source": list(self.limits.velocity_source),
                              "acceleration_source": list(self.limits.acceleration_source)}
        return data

    # -- from samples ------------------------------------------------------------------
    @classmethod
    def from_samples(cls, robot: Robot | RobotModel, t: ArrayLike, q: ArrayLike,
                     qd: ArrayLike, qdd: ArrayLike, *, profile: str = "samples",
                     limits: MotionLimits | None = None) -> Trajectory:
        """A trajectory through given samples: ``t (N,)`` s increasing, N ≥ 2, and
        ``q, qd, qdd (N, n)`` SI. Between samples: the quintic matching q, q̇, q̈ at both
        ends (so the curve is C² and passes through every sample). ``samples()`` returns
        the given samples unchanged, ``samples(dt)`` resamples the curve. No limit is
        checked here: call :meth:`check`."""
        model = _model(robot)
        s = sampled_motion(model, t, q, qd, qdd, source=profile)
        if s.t.size < 2:
            raise InputError(f"{profile}: a trajectory needs at least 2 samples; got 1")
        pieces = quintic_coefficients(s.q[:-1].T, s.qd[:-1].T, s.qdd[:-1].T, s.q[1:].T,
                                      s.qd[1:].T, s.qdd[1:].T, np.diff(s.t))   # (n, N-1, 6)
        end = np.stack([s.q[-1], s.qd[-1], s.qdd[-1]])
        curve = PiecewisePolynomial.build(s.t[None], pieces, end)
        return cls(model, curve, profile, None, waypoints=frozen_array(s.q[[0, -1]]),
                   periods=(float(s.t[-1] - s.t[0]),), limits=limits, given=s)


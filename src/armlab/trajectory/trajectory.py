"""The :class:`Trajectory` value: joint motion you evaluate at any time, sample, export.

A trajectory is frozen: its curve (a :class:`~armlab.trajectory.piecewise.PiecewisePolynomial`,
SI), how it was planned (profile, waypoints, periods, limits) and its default sampling
step. ``traj(t)`` / ``traj.evaluate(t)`` give ``q, qd, qdd`` for a scalar or an array of
times; :meth:`Trajectory.samples` gives them at ``t_k = start + k·dt`` and at the end
time, each time once. Exports: :meth:`~Trajectory.table` (the document's layout: a row of
times, a row of positions per joint, then a row of velocities per joint),
:meth:`~Trajectory.write_csv` (the layout of :mod:`armlab.dynamics.samples`, which
``armlab size --trajectory`` reads) and :meth:`~Trajectory.to_json`.

:meth:`Trajectory.from_samples` wraps samples computed elsewhere (a Cartesian line through
inverse kinematics): between samples it interpolates with the quintic that matches q, q̇
and q̈ at both ends, and its own samples are the given ones, unchanged.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armlab import units
from armlab.dynamics.samples import SampledTrajectory, sampled_trajectory, write_trajectory_csv
from armlab.errors import InputError
from armlab.model import RobotModel
from armlab.model.robot import frozen_array
from armlab.robot import Robot
from armlab.trajectory.limits import LIMIT_NAMES, MotionLimits, check_samples, motion_limits
from armlab.trajectory.piecewise import PiecewisePolynomial, quintic_coefficients

__all__ = ["JointState", "Trajectory", "sample_times"]

FloatArray = NDArray[np.float64]

#: relative slack on the time span (rounding of t = k·dt near the end)
_TIME_SLACK = 1e-9


class JointState(NamedTuple):
    """Positions, velocities, accelerations, each ``(..., n)`` SI for times ``(...)``."""

    q: FloatArray
    qd: FloatArray
    qdd: FloatArray


def sample_times(start: float, end: float, dt: float) -> FloatArray:
    """``start + k·dt`` for every k ≥ 0 that falls before ``end``, then ``end``; ``(N,)`` s.

    Each time appears once: a k·dt within 10⁻⁹·dt of ``end`` is ``end`` itself (T = 1.005 s,
    dt = 0.01 s: 0, 0.01, …, 1.00, 1.005, N = 102; T = 1 s: N = 101).
    """
    if not (np.isfinite(dt) and dt > 0):
        raise InputError(f"dt must be a positive number of seconds; got {dt!r}")
    if end <= start:
        return np.array([start])
    steps = max(int(np.ceil((end - start) / dt - _TIME_SLACK)), 1)
    return np.append(start + np.arange(steps) * dt, end)


def _model(robot: Robot | RobotModel) -> RobotModel:
    return robot.model if isinstance(robot, Robot) else robot


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A joint trajectory of ``model`` (SI: s, rad, m). Build one with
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
    given: SampledTrajectory | None = None

    # -- description -------------------------------------------------------------------
    @property
    def n(self) -> int:
        return self.model.n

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
    def evaluate(self, t: ArrayLike) -> JointState:
        """``q, qd, qdd`` at ``t`` (s, scalar or any shape ``(...)``) → ``(..., n)`` each.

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
        return JointState(q.reshape(shape), qd.reshape(shape), qdd.reshape(shape))

    __call__ = evaluate

    def sample_times(self, dt: float | None = None) -> FloatArray:
        """The times :meth:`samples` uses, ``(N,)`` s."""
        if dt is None and self.given is not None:
            return self.given.t
        step = self.dt if dt is None else dt
        if step is None:
            raise InputError("this trajectory has no default step; pass dt")
        return sample_times(self.start_time, self.end_time, step)

    def samples(self, dt: float | None = None) -> SampledTrajectory:
        """``t (N,)`` and ``q, qd, qdd (N, n)`` at ``start + k·dt`` and the end, once each
        (default ``dt``: the trajectory's; for :meth:`from_samples`, the given samples)."""
        if dt is None:
            return self._default_samples
        return self._sample(dt)

    @cached_property
    def _default_samples(self) -> SampledTrajectory:
        return self.given if self.given is not None else self._sample(None)

    def _sample(self, dt: float | None) -> SampledTrajectory:
        t = self.sample_times(dt)
        q, qd, qdd = self.curve.evaluate(t)
        return sampled_trajectory(self.model, t, q, qd, qdd,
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

        Raises :class:`~armlab.trajectory.errors.JointRangeError` or
        :class:`~armlab.trajectory.errors.SpeedLimitError`.
        """
        unknown = sorted(set(overrides) - set(LIMIT_NAMES))
        if unknown:
            raise InputError(f"unknown limit {', '.join(map(repr, unknown))}; limits are "
                             f"{', '.join(LIMIT_NAMES)}")
        if limits is None:
            limits = (self.limits if self.limits is not None and not overrides
                      else motion_limits(self.model, **overrides))
        check_samples(self.samples(), limits)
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

    def write_csv(self, path: str | Path, dt: float | None = None, *,
                  degrees: bool = False) -> None:
        """The samples as CSV (``t,q1..qn,qd1..qdn,qdd1..qddn``, SI or ``_deg``/``_mm``),
        through :func:`armlab.dynamics.samples.write_trajectory_csv`."""
        write_trajectory_csv(path, self.samples(dt), self.model, degrees=degrees)

    def to_dict(self, dt: float | None = None, *, degrees: bool = False) -> dict[str, Any]:
        """JSON-able description and samples: SI, or degrees and mm (and their rates)."""
        s = self.samples(dt)
        conv = self._user if degrees else (lambda a: a)
        vmax, amax = self.peaks()
        data: dict[str, Any] = {
            "robot": self.model.name, "profile": self.profile,
            "joints": list(self.model.joint_names),
            "units": _unit_names(self.model.prismatic, degrees),
            "duration_s": self.duration, "periods_s": list(self.periods),
            "requested_periods_s": (None if self.requested_periods is None
                                    else list(self.requested_periods)),
            "dt_s": self.dt, "samples": int(s.t.size),
            "waypoints": None if self.waypoints is None else conv(self.waypoints).tolist(),
            "peak_speed": conv(vmax).tolist(), "peak_acceleration": conv(amax).tolist(),
            "t": s.t.tolist(), "q": conv(s.q).tolist(), "qd": conv(s.qd).tolist(),
            "qdd": conv(s.qdd).tolist()}
        if self.limits is not None:
            data["limits"] = {"speed": conv(self.limits.velocity).tolist(),
                              "acceleration": conv(self.limits.acceleration).tolist(),
                              "speed_source": list(self.limits.velocity_source),
                              "acceleration_source": list(self.limits.acceleration_source)}
        return data

    def to_json(self, path: str | Path | None = None, dt: float | None = None, *,
                degrees: bool = False) -> str:
        """:meth:`to_dict` as JSON text; written to ``path`` too when given."""
        text = json.dumps(self.to_dict(dt, degrees=degrees), indent=2)
        if path is not None:
            Path(path).write_text(text + "\n", encoding="utf-8")
        return text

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
        s = sampled_trajectory(model, t, q, qd, qdd, source=profile)
        if s.t.size < 2:
            raise InputError(f"{profile}: a trajectory needs at least 2 samples; got 1")
        pieces = quintic_coefficients(s.q[:-1].T, s.qd[:-1].T, s.qdd[:-1].T, s.q[1:].T,
                                      s.qd[1:].T, s.qdd[1:].T, np.diff(s.t))   # (n, N-1, 6)
        end = np.stack([s.q[-1], s.qd[-1], s.qdd[-1]])
        curve = PiecewisePolynomial.build(s.t[None], pieces, end)
        return cls(model, curve, profile, None, waypoints=frozen_array(s.q[[0, -1]]),
                   periods=(float(s.t[-1] - s.t[0]),), limits=limits, given=s)


def _unit_names(prismatic: tuple[bool, ...], degrees: bool) -> dict[str, Any]:
    def unit(p: bool) -> str:
        if degrees:
            return units.USER_LENGTH if p else units.USER_ANGLE
        return "m" if p else "rad"
    base = [unit(p) for p in prismatic]
    return {"t": "s", "q": base, "qd": [f"{u}/s" for u in base],
            "qdd": [f"{u}/s^2" for u in base]}

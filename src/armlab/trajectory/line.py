"""Cartesian paths through the closed-form IK: straight lines, and exact reach.

:func:`cartesian_line` returns a :class:`CartesianLine`, a
:class:`~armlab.model.motion.SampledMotion` (``t, q, qd, qdd`` and the robot's joints)
with the line's own data (path parameter, requested poses); :meth:`CartesianLine.trajectory`
wraps it in a :class:`~armlab.trajectory.Trajectory` to evaluate between samples. Or it
raises :class:`~armlab.trajectory.errors.LineError` (a TrajectoryError: sample index,
time, tool position, kind, the IK error as ``cause``), or
:class:`~armlab.trajectory.errors.EnvelopeError` when a sample takes a link frame or the
tool out of the model's safety envelope.

Path, for s in [0, 1]: position ``p(s) = p0 + s·(p1 − p0)``; orientation
``R(s) = slerp(R0, R1; s)`` (scipy's Slerp: ``R(s) = exp(s·[φ]×)·R0`` with φ the
rotation vector of ``R1·R0ᵀ``). Timing: the quintic ``s(τ) = 10τ³ − 15τ⁴ + 6τ⁵``,
τ = t/T (rest to rest, zero acceleration at both ends), sampled at t = k·dt and at T.

IK per sample: every closed-form branch (``q_near`` = the previous sample's solution,
which fixes the free joint on a singular target). The first sample takes the
in-limits branch nearest ``q_start`` (default ``home``); every later one the branch
nearest the previous solution (distance normalised by each joint's range), limits
ignored, so the branch stays continuous: when that branch leaves its limits the line
fails there, even if another branch is within them (switching would jump).

Rates from the Jacobian: ``qd = J⁺·V`` with the tool twist ``V = ṡ·(p1 − p0, φ)``;
``qdd = J⁺·(s̈·(p1 − p0, φ) − J̇·qd)``, J̇·qd by a central difference of J along qd.

Failures, each naming the sample: ``kind`` "workspace" (OutOfReachError,
InsideInnerLimitError), "joint limit" (JointLimitError), "singularity" (the chosen
branch is flagged singular, σ_min/σ_max of J over the arm's full rank is below
``singular_tol``, or a joint moves more than ``max_step`` of its range in one sample).
Speeds and accelerations are reported against :func:`~armlab.trajectory.motion_limits`.

Reach: :func:`reach` (a point with the automatic orientation, or a pose),
:func:`reach_poses` and :func:`reach_trajectory` (every sample of any motion), exact
through the IK.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation, Slerp

from armlab.errors import (
    IKError,
    InputError,
    JointLimitError,
    KinematicsError,
)
from armlab.kinematics.ik import ORIENTATION_TOL, IKSolutions, OrientationWarning
from armlab.kinematics.targets import solve_automatic
from armlab.model.motion import Motion, SampledMotion, sampled_motion
from armlab.model.robot import frozen_array
from armlab.robot import Robot
from armlab.spatial import rotation_angle, rpy_from_matrix
from armlab.trajectory.errors import LineError
from armlab.trajectory.limits import MotionLimits, check_envelope, motion_limits
from armlab.trajectory.trajectory import Trajectory, sample_times
from armlab.units import format_angle, format_joint

__all__ = ["CartesianLine", "LineError", "PathReach", "ReachResult", "cartesian_line",
           "quintic_scaling", "reach", "reach_poses", "reach_trajectory"]

FloatArray = NDArray[np.float64]

#: finite-difference step (s) for J̇·qd
_DT_JDOT = 1e-6


@dataclass(frozen=True, eq=False, kw_only=True)
class CartesianLine(SampledMotion):
    """Samples of a Cartesian line: a :class:`~armlab.model.motion.SampledMotion`
    (``robot``, ``joint_names``, ``prismatic``; ``t (N,)`` s; ``q, qd, qdd (N, n)`` SI)
    with the line's own data: ``s (N,)`` the path parameter; ``T_world_tool (N, 4, 4)``
    the requested poses (m); ``orientation_error (N,)`` rad the arm did not honour (a
    5-DOF arm); ``limits`` the joints' (:func:`~armlab.trajectory.motion_limits`) for the
    peaks to be read against."""

    s: FloatArray
    T_world_tool: FloatArray
    orientation_error: FloatArray
    limits: MotionLimits

    @property
    def position(self) -> FloatArray:
        """Requested tool positions ``(N, 3)``, m."""
        return self.T_world_tool[:, :3, 3]

    @property
    def peaks(self) -> tuple[FloatArray, FloatArray]:
        """Peak |qd| and |qdd| per joint, ``(n,)`` each, SI."""
        return np.abs(self.qd).max(axis=0), np.abs(self.qdd).max(axis=0)

    @property
    def speed_ratio(self) -> FloatArray:
        """Peak speed over the speed limit per joint ``(n,)``: above 1 the servo can't."""
        ratio: FloatArray = self.peaks[0] / self.limits.velocity
        return ratio

    def trajectory(self, robot: Robot) -> Trajectory:
        """The samples as a :class:`~armlab.trajectory.Trajectory` (profile "line")."""
        return Trajectory.from_samples(robot, self.t, self.q, self.qd, self.qdd,
                                       profile="line", limits=self.limits)


def quintic_scaling(t: ArrayLike, duration: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``(s, ṡ, s̈)`` of ``s(τ) = 10τ³ − 15τ⁴ + 6τ⁵``, τ = t/T, for ``t (N,)`` s."""
    tau = np.asarray(t, dtype=float) / duration
    s = tau ** 3 * (10 - 15 * tau + 6 * tau ** 2)
    sd = 30 * tau ** 2 * (1 - tau) ** 2 / duration
    sdd = 60 * tau * (1 - tau) * (1 - 2 * tau) / duration ** 2
    return s, sd, sdd


def cartesian_line(robot: Robot, start: ArrayLike, goal: ArrayLike, duration: float,
                   dt: float = 0.01, *, rpy: ArrayLike | None = None,
                   q_start: ArrayLike | None = None, singular_tol: float = 1e-4,
                   max_step: float = 0.1) -> CartesianLine:
    """The line from ``start`` to ``goal``, each a ``T_world_tool (4, 4)`` or a position
    ``(3,)`` (m; its orientation ``rpy (3,)`` rad, or the arm's automatic orientation),
    in ``duration`` s sampled every ``dt`` s (module doc). Raises :class:`LineError`."""
    if not (math.isfinite(duration) and duration > 0):
        raise InputError(f"duration must be a positive number of seconds; got {duration!r}")
    t = sample_times(0.0, duration, dt)
    s, sd, sdd = quintic_scaling(t, duration)
    T, direction = _poses(*_endpoints(robot, start, goal, rpy, q_start, t), s)
    q = _solve_chain(robot, T, t, q_start, max_step)
    _check_conditioning(robot, q, T, t, singular_tol)
    qd, qdd = _rates(robot, q, direction, sd, sdd)
    ori = rotation_angle(T[:, :3, :3], robot.fk(q)[:, :3, :3])
    if ori.max() > 1e-9:
        warnings.warn(f"{robot.name}: the arm cannot take the line's orientations; up to "
                      f"{format_angle(float(ori.max()))} not honoured (positions exact)",
                      OrientationWarning, stacklevel=2)
    m = sampled_motion(robot.model, t, q, qd, qdd, source=f"Cartesian line of {robot.name}")
    check_envelope(robot.model, m)
    return CartesianLine(m.robot, m.joint_names, m.prismatic, m.t, m.q, m.qd, m.qdd,
                         m.source, s=frozen_array(s), T_world_tool=frozen_array(T),
                         orientation_error=frozen_array(ori), limits=motion_limits(robot.model))


def _poses(T0: FloatArray, T1: FloatArray, s: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The poses ``(N, 4, 4)`` at path parameters ``s (N,)`` and the twist per unit s,
    ``(p1 − p0, φ)`` (6,)."""
    rotations = Rotation.from_matrix(np.stack([T0[:3, :3], T1[:3, :3]]))
    T = np.zeros((len(s), 4, 4))
    T[:, :3, :3] = Slerp([0.0, 1.0], rotations)(s).as_matrix()
    T[:, :3, 3] = T0[:3, 3] + s[:, None] * (T1[:3, 3] - T0[:3, 3])
    T[:, 3, 3] = 1.0
    phi = (rotations[1] * rotations[0].inv()).as_rotvec()
    return T, np.concatenate([T1[:3, 3] - T0[:3, 3], phi])


def _endpoints(robot: Robot, start: ArrayLike, goal: ArrayLike, rpy: ArrayLike | None,
               q_start: ArrayLike | None, t: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``T_world_tool`` of both ends. A position without ``rpy`` takes the automatic
    orientation as the IK settles it (the roll joint kept at its ``q_near``, as
    :func:`~armlab.kinematics.targets.solve_automatic`): the start's near ``q_start``,
    the goal's near the start's solution; an unreachable goal keeps the start's
    orientation, so that the line fails where it leaves the workspace."""
    ends, automatic = [], []
    if rpy is not None and not np.all(np.isfinite(np.asarray(rpy, dtype=float))):
        raise InputError(f"{robot.name}: the line's rpy contains NaN or infinite values")
    for value in (start, goal):
        arr = np.asarray(value, dtype=float)
        if arr.shape not in ((3,), (4, 4)):
            raise InputError(f"a line end is a position (3,) or a pose (4, 4); got "
                             f"{arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise InputError(f"{robot.name}: a line end contains NaN or infinite values")
        ends.append(arr if arr.shape == (4, 4) else robot.target(arr, rpy))
        automatic.append(arr.shape == (3,) and rpy is None)
    for k in (0, 1):
        if not automatic[k]:
            continue
        try:
            q_start = solve_automatic(robot.model, ends[k][:3, 3], q_start)
        except IKError as exc:
            if k == 0:
                raise _error(robot, t, 0, ends[0][:3, 3], _kind(exc), exc) from exc
            ends[1][:3, :3] = ends[0][:3, :3]
            break
        ends[k] = robot.fk(q_start)
    return ends[0], ends[1]


def _solve_chain(robot: Robot, T: FloatArray, t: FloatArray, q_start: ArrayLike | None,
                 max_step: float) -> FloatArray:
    """IK sample by sample keeping the branch continuous, ``(N, n)``."""
    m = robot.model
    span = m.upper - m.lower
    q = np.empty((len(T), m.n))
    prev = m.home if q_start is None else np.asarray(q_start, dtype=float)
    for k in range(len(T)):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", OrientationWarning)
                if k == 0:
                    q[0] = robot.ik(T[0], q_near=prev)
                    prev = q[0]
                    continue
                solutions = robot.ik(T[k], all=True, q_near=prev)
        except IKError as exc:
            raise _error(robot, t, k, T[k, :3, 3], _kind(exc), exc) from exc
        b = int(np.argmin(np.sum(((solutions.q - prev) / span) ** 2, axis=1)))
        if not solutions.within_limits[b]:
            cause = _branch_limit(robot, solutions, b)
            detail = (f"the branch followed so far leaves its limits: "
                      f"{cause.violations[0].describe()} (another branch would jump)")
            raise _error(robot, t, k, T[k, :3, 3], "joint limit", cause, detail) from cause
        step = np.abs(solutions.q[b] - prev) / span
        if solutions.singular[b] or step.max() > max_step:
            detail = _jump_detail(robot, step, prev, solutions.q[b], max_step)
            raise _error(robot, t, k, T[k, :3, 3], "singularity", None, detail)
        q[k] = prev = solutions.q[b]
    return q


def _kind(exc: IKError) -> str:
    return "joint limit" if isinstance(exc, JointLimitError) else "workspace"


def _branch_limit(robot: Robot, solutions: IKSolutions, b: int) -> JointLimitError:
    """The continuous branch's joint farthest outside its limits, as a JointLimitError."""
    violation = robot.model.limits.worst_violation(solutions.q[b])
    assert violation is not None        # the IK flagged the branch outside its limits
    return JointLimitError(robot=robot.name,
                           violations=[violation.at(branch=solutions.branches[b])])


def _jump_detail(robot: Robot, step: FloatArray, before: FloatArray, after: FloatArray,
                 max_step: float) -> str:
    j = int(np.argmax(step))
    joint = robot.joints[j]
    if step[j] <= max_step:
        named = [f"{c.name} ({c.meaning})" for c in robot.singularities(after).conditions
                 if c.singular]
        return "singular configuration: " + ("; ".join(named) or "flagged by the IK")
    return (f"{joint.name} jumps by {format_joint(after[j] - before[j], joint.prismatic)} in "
            f"one sample ({step[j]:.2f} of its range, more than {max_step:g}): the line passes "
            f"through or near a singularity")


def _check_conditioning(robot: Robot, q: FloatArray, T: FloatArray, t: FloatArray,
                        singular_tol: float) -> None:
    """LineError at the first sample where σ_min/σ_max of J is below ``singular_tol``."""
    rank = robot.singularities(robot.home).full_rank
    sv = np.linalg.svd(robot.jacobian(q), compute_uv=False)
    measure = sv[:, rank - 1] / sv[:, 0]
    bad = np.flatnonzero(measure < singular_tol)
    if bad.size:
        k = int(bad[0])
        raise _error(robot, t, k, T[k, :3, 3], "singularity", None,
                     f"the Jacobian's σ_min/σ_max is {measure[k]:.2e}, below {singular_tol:g}")


def _error(robot: Robot, t: FloatArray, k: int, position: FloatArray, kind: str,
           cause: IKError | None, detail: str | None = None) -> LineError:
    """The LineError at sample ``k`` of times ``t``; its text is ``detail`` or the
    cause's (without the robot prefix)."""
    text = detail if detail is not None else str(cause).removeprefix(f"{robot.name}: ")
    return LineError(robot=robot.name, index=k, samples=len(t), time=float(t[k]),
                     position=np.array(position, dtype=float), kind=kind, detail=text,
                     cause=cause)


def _rates(robot: Robot, q: FloatArray, direction: FloatArray, sd: FloatArray,
           sdd: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``qd, qdd (N, n)`` from the twist ``ṡ·direction`` and its rate (module doc)."""
    J_pinv = np.linalg.pinv(robot.jacobian(q))                       # (N, n, 6)
    qd = np.einsum("nij,j->ni", J_pinv, direction) * sd[:, None]
    J_plus = robot.jacobian(q + _DT_JDOT * qd)
    J_minus = robot.jacobian(q - _DT_JDOT * qd)
    jdot_qd = np.einsum("nij,nj->ni", (J_plus - J_minus) / (2 * _DT_JDOT), qd)
    accel = direction[None, :] * sdd[:, None] - jdot_qd
    qdd = np.einsum("nij,nj->ni", J_pinv, accel)
    return qd, qdd


# ----------------------------------------------------------------------------- reach
@dataclass(frozen=True, eq=False)
class ReachResult:
    """One target: ``ok``; ``reason`` (the IK error's text, "" when ok); ``q (n,)`` the
    solution (the nearest-orientation one when only the orientation fails, else None);
    ``orientation_error`` rad not honoured; ``error`` the exception that explains it."""

    ok: bool
    reason: str
    q: FloatArray | None
    orientation_error: float
    error: KinematicsError | None


@dataclass(frozen=True, eq=False)
class PathReach:
    """A path: ``reachable (N,)`` per sample; ``index`` / ``time`` / ``reason`` of the
    first failure (None, None, "" when ``ok``)."""

    ok: bool
    reachable: NDArray[np.bool_]
    index: int | None
    time: float | None
    reason: str


def reach(robot: Robot, xyz: ArrayLike, rpy: ArrayLike | None = None,
          q_near: ArrayLike | None = None) -> ReachResult:
    """Exact reachability of a point ``xyz (3,)`` (m) with the orientation ``rpy (3,)``
    (rad) or, when None, the arm's automatic orientation, within the joint limits,
    through the closed-form IK. A pose whose orientation the arm cannot take (a 5-DOF
    arm) is not reachable; ``q`` then holds the position-exact nearest pose."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", OrientationWarning)
            if rpy is None:
                return ReachResult(True, "", solve_automatic(robot.model, xyz, q_near),
                                   0.0, None)
            T = robot.target(xyz, rpy)
            q = np.asarray(robot.ik(T, q_near=q_near))
    except KinematicsError as exc:
        return ReachResult(False, str(exc), None, math.nan, exc)
    err = float(rotation_angle(T[:3, :3], robot.fk(q)[:3, :3]))
    if err <= ORIENTATION_TOL:
        return ReachResult(True, "", q, err, None)
    error = KinematicsError(f"{robot.name}: the arm cannot take the requested orientation: "
                            f"{format_angle(err)} of rotation not honoured")
    return ReachResult(False, str(error), q, err, error)


def reach_poses(robot: Robot, T_world_tool: ArrayLike, t: ArrayLike | None = None
                ) -> PathReach:
    """Every pose of ``T_world_tool (N, 4, 4)`` (m) reachable within limits, with its
    orientation honoured; ``t (N,)`` s (default the sample index) names the failure."""
    T = np.asarray(T_world_tool, dtype=float)
    if T.ndim != 3 or T.shape[1:] != (4, 4):
        raise InputError(f"poses must have shape (N, 4, 4); got {T.shape}")
    solutions = robot.ik(T, all=True)
    with np.errstate(invalid="ignore"):
        good = solutions.within_limits & (solutions.orientation_error <= ORIENTATION_TOL)
    reachable = np.asarray(good.any(axis=1))
    if reachable.all():
        return PathReach(True, reachable, None, None, "")
    k = int(np.argmin(reachable))
    result = reach(robot, T[k, :3, 3], rpy_from_matrix(T[k, :3, :3]))
    return _failure(reachable, k, t, result.reason or "not reachable")


def reach_trajectory(robot: Robot, trajectory: Motion) -> PathReach:
    """Every sample of ``trajectory`` (any motion of ``robot``,
    :class:`~armlab.model.motion.Motion`) within the joint limits and its tool pose
    reachable (:func:`reach_poses`)."""
    motion = SampledMotion.of(trajectory, robot.model)
    q, t = motion.q, motion.t
    violation = robot.model.limits.worst_violation(q)
    if violation is not None:
        assert violation.sample is not None
        reason = f"{robot.name}: {violation.at(sample=None).describe()}"
        return _failure(robot.within_limits(q), violation.sample, t, reason)
    return reach_poses(robot, robot.fk(q), t)


def _failure(reachable: NDArray[np.bool_], k: int, t: ArrayLike | None, reason: str
             ) -> PathReach:
    when = None if t is None else float(np.asarray(t, dtype=float)[k])
    where = f"sample {k}" + ("" if when is None else f" (t = {when:.3f} s)")
    return PathReach(False, reachable, k, when, f"{where}: {reason}")

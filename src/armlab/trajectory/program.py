"""A program's plan: every step planned and checked before the arm moves.

:func:`plan_program` plans the steps of a :class:`~armlab.model.project.Program` in turn,
each from where the one before ends, the first from the arm's start pose ``q_start``:

- a joint move (:class:`~armlab.model.project.JointMove`): :func:`point_to_point` with
  the quartic-blend profile, its period stretched to the shortest the servos can make
  when it is too short (``fit``), as the GUI plans a move;
- a line (:class:`~armlab.model.project.LineMove`): :func:`cartesian_line` from the tool's
  pose to ``xyz``, its orientation kept, stretched likewise (speeds scale with 1/k and
  accelerations with 1/k² when the duration is multiplied by k, the path unchanged);
- a gripper step: the arm holds still for :data:`GRIPPER_TIME` while the gripper moves;
- a wait: the arm holds still for its seconds.

Every segment is a :class:`~armlab.model.motion.SampledMotion` (holds sampled every
:data:`HOLD_DT`), and every sample of it is checked against the joint limits, the speed
and acceleration limits (:func:`~armlab.trajectory.limits.check_samples`) and the safety
envelope (:func:`~armlab.trajectory.limits.check_envelope`). A step that fails is a
:class:`~armlab.trajectory.errors.ProgramError` naming the program, the step's number
and kind and the cause, and no plan is returned. The segments join end to end: each
starts at the joints the previous one ends at.

``first`` and ``remaining`` plan the rest of a program that was paused: from step
``first`` on, that step's period (a wait's seconds) scaled by ``remaining`` in (0, 1].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armlab.errors import ArmlabError, InputError
from armlab.model.motion import SampledMotion, sampled_motion
from armlab.model.project import GripperStep, JointMove, LineMove, Program, Step, Wait
from armlab.robot import Robot
from armlab.trajectory.errors import LineError, ProgramError
from armlab.trajectory.limits import check_envelope, check_samples, motion_limits
from armlab.trajectory.line import cartesian_line
from armlab.trajectory.planner import point_to_point
from armlab.trajectory.trajectory import sample_times
from armlab.units import format_joint, format_length

__all__ = ["GRIPPER_TIME", "HOLD_DT", "JOIN_TOLERANCE", "PlannedStep", "ProgramPlan",
           "describe_step", "plan_program", "step_kind"]

FloatArray = NDArray[np.float64]

#: s the arm holds still after a gripper command: the gripper's hobby servo turns its
#: whole range in about 0.3 s, and the jaws settle on an object after that
GRIPPER_TIME = 0.5
#: s between the samples of a hold (a wait, a gripper step): the goal does not change
HOLD_DT = 0.1
#: the most a line's first IK solution may differ from where the step before ends (rad,
#: m): more is another branch, a jump nobody planned
JOIN_TOLERANCE = 1e-6
#: the stretch put on a line whose samples just touch a limit after scaling (rounding)
_STRETCH_MARGIN = 1.0 + 1e-6


@dataclass(frozen=True, eq=False)
class PlannedStep:
    """Step ``index`` (1-based) of a program as planned: the ``step``, its ``kind`` and
    ``what`` (as people read it), and ``motion``, the arm's samples over it (``t (N,)``
    from 0 s, ``q, qd, qdd (N, n)`` SI; a hold for a gripper step or a wait)."""

    index: int
    step: Step
    kind: str
    what: str
    motion: SampledMotion

    @property
    def start(self) -> FloatArray:
        """Joints ``(n,)`` at the step's start."""
        q: FloatArray = self.motion.q[0]
        return q

    @property
    def end(self) -> FloatArray:
        """Joints ``(n,)`` at the step's end."""
        q: FloatArray = self.motion.q[-1]
        return q

    @property
    def duration(self) -> float:
        """s, as planned (a stretched move: its stretched period)."""
        return float(self.motion.t[-1] - self.motion.t[0])


@dataclass(frozen=True, eq=False)
class ProgramPlan:
    """The planned steps of ``program`` (from step ``steps[0].index`` on), in order."""

    program: Program
    steps: tuple[PlannedStep, ...]

    @property
    def duration(self) -> float:
        """s, every step's planned duration added."""
        return sum(s.duration for s in self.steps)


def step_kind(step: Step) -> str:
    """``"move"`` (to a named pose), ``"joints"``, ``"line"``, ``"gripper"`` or ``"wait"``:
    the field a project file gives the step by."""
    match step:
        case JointMove(pose=str()):
            return "move"
        case JointMove():
            return "joints"
        case LineMove():
            return "line"
        case GripperStep():
            return "gripper"
        case Wait():
            return "wait"
    raise InputError(f"not a program step: {step!r}")


def describe_step(robot: Robot, step: Step) -> str:
    """The step as people read it, in mm and degrees: ``move to pick``, ``joints 0.0°,
    …``, ``line to (300.0, 100.0, 150.0) mm``, ``gripper 20.0 mm``, ``wait 0.5 s``."""
    match step:
        case JointMove(pose=str() as pose):
            return f"move to {pose}"
        case JointMove(q=q):
            return "joints " + ", ".join(format_joint(float(v), p, 1) for v, p
                                         in zip(q, robot.model.prismatic, strict=True))
        case LineMove(xyz=xyz):
            mm = ", ".join(f"{float(v) * 1e3:.1f}" for v in xyz)
            return f"line to ({mm}) mm"
        case GripperStep(aperture=aperture):
            return f"gripper {format_length(aperture, 1)}"
        case Wait(seconds=seconds):
            return f"wait {seconds:g} s"
    raise InputError(f"not a program step: {step!r}")


def plan_program(robot: Robot, program: Program, q_start: ArrayLike, dt: float = 0.01, *,
                 first: int = 1, remaining: float = 1.0) -> ProgramPlan:
    """Plan ``program`` from the joints ``q_start (n,)`` (SI), its moves sampled every
    ``dt`` s (module doc); from step ``first`` on, that step scaled by ``remaining``.
    Raises :class:`~armlab.trajectory.errors.ProgramError` for a step that cannot be
    planned, :class:`~armlab.errors.InputError` for bad arguments."""
    q = _start(robot, q_start)
    total = len(program.steps)
    if not program.steps:
        raise InputError(f"program {program.name!r} has no steps")
    if not (isinstance(first, int) and 1 <= first <= total):
        raise InputError(f"first must be a step of program {program.name!r}, 1..{total}; "
                         f"got {first!r}")
    if not (math.isfinite(remaining) and 0.0 < remaining <= 1.0):
        raise InputError(f"remaining must be in (0, 1]; got {remaining!r}")
    planned = []
    for index in range(first, total + 1):
        step = program.steps[index - 1]
        scale = remaining if index == first else 1.0
        try:
            motion = _segment(robot, step, q, dt, scale)
            _check(robot, motion)
        except ArmlabError as exc:
            raise ProgramError(program=program.name, step=index, steps=total,
                               kind=step_kind(step), what=describe_step(robot, step),
                               cause=exc) from exc
        planned.append(PlannedStep(index, step, step_kind(step), describe_step(robot, step),
                                   motion))
        q = motion.q[-1]
    return ProgramPlan(program, tuple(planned))


def _start(robot: Robot, q_start: ArrayLike) -> FloatArray:
    q = np.asarray(q_start, dtype=float)
    if q.shape != (robot.n,):
        raise InputError(f"q_start must have shape ({robot.n},) (one value per joint of "
                         f"{robot.name}); got {q.shape}")
    if not np.all(np.isfinite(q)):
        raise InputError("q_start contains NaN or infinite values")
    return q


def _segment(robot: Robot, step: Step, q: FloatArray, dt: float, scale: float
             ) -> SampledMotion:
    match step:
        case JointMove(q=goal, period=period):
            return point_to_point(robot, q, goal, period * scale, profile="quartic-blend",
                                  dt=dt, fit=True).samples()
        case LineMove(xyz=xyz, period=period):
            return _line(robot, q, xyz, period * scale, dt)
        case GripperStep(aperture=aperture):
            gripper = robot.model.gripper
            if gripper is None:
                raise InputError(f"{robot.name} has no gripper")
            gripper.angle_for_aperture(aperture)       # inside 0..max_aperture
            return _hold(robot, q, GRIPPER_TIME)
        case Wait(seconds=seconds):
            return _hold(robot, q, seconds * scale)
    raise InputError(f"not a program step: {step!r}")


def _line(robot: Robot, q: FloatArray, xyz: FloatArray, duration: float, dt: float
          ) -> SampledMotion:
    """The tool from where ``q`` puts it to ``xyz`` (m), its orientation kept, stretched
    to the shortest duration the servos can follow when ``duration`` is too short."""
    T_start = robot.fk(q)
    T_goal = T_start.copy()
    T_goal[:3, 3] = xyz
    line = cartesian_line(robot, T_start, T_goal, duration, dt, q_start=q)
    limits = motion_limits(robot.model)
    stretch = float(np.max(np.maximum(np.abs(line.qd) / limits.velocity,
                                      np.sqrt(np.abs(line.qdd) / limits.acceleration))))
    if stretch > 1.0:
        line = cartesian_line(robot, T_start, T_goal, duration * stretch * _STRETCH_MARGIN,
                              dt, q_start=q)
    jump = np.abs(line.q[0] - q)
    if jump.max() > JOIN_TOLERANCE:
        j = int(np.argmax(jump))
        joint = robot.joints[j]
        raise LineError(robot=robot.name, index=0, samples=len(line.t), time=0.0,
                        position=T_start[:3, 3], kind="singularity",
                        detail=f"the line starts on another IK branch: {joint.name} "
                        f"{format_joint(float(q[j]), joint.prismatic, 1)} → "
                        f"{format_joint(float(line.q[0, j]), joint.prismatic, 1)}")
    return sampled_motion(robot.model, line.t, line.q, line.qd, line.qdd,
                          source=f"Cartesian line of {robot.name}")


def _hold(robot: Robot, q: FloatArray, seconds: float) -> SampledMotion:
    """The arm still at ``q`` for ``seconds``, sampled every :data:`HOLD_DT`."""
    t = sample_times(0.0, seconds, HOLD_DT)
    still = np.zeros((len(t), robot.n))
    return sampled_motion(robot.model, t, np.tile(q, (len(t), 1)), still, still,
                          source=f"hold of {robot.name} for {seconds:g} s")


def _check(robot: Robot, motion: SampledMotion) -> None:
    """Every sample within the joint, speed and acceleration limits and the envelope."""
    check_samples(motion, motion_limits(robot.model))
    check_envelope(robot.model, motion)


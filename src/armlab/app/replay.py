"""Replaying a recording: an arm driven with the goals a recorded arm was sent.

What is replayed: the recording's commanded joint samples (``/joint_states/commanded``,
``armlab.recording.load(DIR).commanded``): every goal the driver sent, the streamed
samples of each move, the settling re-sends and the holds, at their recorded times. The
driver sends some goals at one stamp (a move's last sample and the settling's first
re-send); the replay keeps the last of each stamp, the goal the servos were left with,
so its times increase strictly. The pauses between moves are kept: the arm holds its
last goal through them as the recorded arm did. The pace is the recording's, or
``speed`` times it (0.5: half as fast, every interval twice as long; at most
:data:`MAX_SPEED`). Faster than recorded, every joint's speed between two goals must stay
within its servo's no-load speed (:func:`armlab.trajectory.limits.check_samples`, a
:class:`~armlab.trajectory.errors.SpeedLimitError` naming the joint and the recorded time); at the
recorded pace or slower, no joint is asked to go faster than the recorded arm was driven.

:func:`replay_plan` checks the recording against the robot before anything else: its
joints must be the robot's, names and count (else
:class:`~armlab.recording.ReplayMismatchError`: a recording of another robot), and it
must hold commanded samples (a recording made by watching an arm has none).
:func:`replay` then checks every commanded sample against the arm's limits and safety
envelope (the driver's own check, :meth:`armlab.bus.Arm.check_goals`: the error names
the joint, the sample (its row in ``load(DIR).commanded``), its time and the limit) and
only then moves: to the first sample with a planned move (:meth:`~armlab.bus.Arm.move_to`),
then along the samples (:meth:`~armlab.bus.Arm.follow`). A refused replay sends nothing.
The CLI (``armlab replay``) and a GUI call these alike.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from armlab import checks, units
from armlab.app.results import OMIT_NONE
from armlab.app.text import format_joints
from armlab.bus import Arm, FollowReport, GoalEnvelopeError, GoalLimitError, MoveStopped
from armlab.bus.goals import step_speeds
from armlab.model import SampledMotion, sampled_motion
from armlab.recording import Recorded, RecordingError, ReplayMismatchError, Samples
from armlab.recording.messages import COMMANDED
from armlab.recording.reader import is_closed
from armlab.robot import Robot
from armlab.trajectory.limits import check_samples, motion_limits

__all__ = ["MAX_SPEED", "ReplayPlan", "ReplayReport", "check_plan", "recordings", "replay",
           "replay_plan", "replay_report"]

#: the fastest replay, times the recorded pace
MAX_SPEED = 10.0

IntArray = NDArray[np.int64]
FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class ReplayPlan:
    """What a replay streams. ``motion``: the robot's motion of the replayed samples
    (``t`` s since the recording's start, strictly increasing; ``q`` SI; ``qd``, ``qdd``
    their finite differences); ``rows (M,)``: each sample's row in ``commanded``, the
    recording's commanded samples, all of which are checked against the limits;
    ``speed``: the replay's pace, times the recording's."""

    path: Path
    recorded_robot: str
    commanded: Samples
    motion: SampledMotion
    rows: IntArray
    speed: float = 1.0

    def recording_time(self, follow_time: float) -> float:
        """The recording's time (s since its start) of a time from the replay's start."""
        return float(self.commanded.t[self.rows[0]]) + follow_time * self.speed

    def row(self, sample: int) -> int:
        """The row in :attr:`commanded` of replayed sample ``sample`` (past the end: the
        number of rows)."""
        return int(self.rows[sample]) if sample < len(self.rows) else len(self.commanded)


@dataclass(frozen=True)
class ReplayReport:
    """A replay as run: joint values in degrees (mm), the approach to the first sample
    and the replayed stream's statistics; ``recording``: the replay's own recording's
    summary (``--record``)."""
    path: str
    robot: str
    bus: str
    commanded: int
    replayed: int
    duration_s: float
    first: list[float]
    speed: float
    approach: str
    arrived: bool
    sent: int
    skipped: int
    late_ticks: int
    summary: str
    recording: str | None = field(default=None, metadata=OMIT_NONE)


def replay_plan(recorded: Recorded, robot: Robot, speed: float = 1.0) -> ReplayPlan:
    """The replay of ``recorded`` on ``robot`` at ``speed`` times the recorded pace
    (module docstring); raises :class:`~armlab.recording.ReplayMismatchError` for
    another robot's recording, :class:`~armlab.recording.RecordingError` for one without
    commanded samples and :class:`~armlab.trajectory.errors.SpeedLimitError` for a replay faster
    than a joint's servo."""
    speed = checks.real("the replay speed (times the recorded pace)", speed, positive=True,
                        hi=MAX_SPEED)
    model = robot.model
    if recorded.joints != model.joint_names:
        made_on = recorded.robot or "an unnamed robot"
        raise ReplayMismatchError(
            f"{recorded.path}: recorded on {made_on} with {len(recorded.joints)} joints "
            f"{list(recorded.joints)}, but {model.name} has {model.n} joints "
            f"{list(model.joint_names)}: a recording of another robot; nothing was sent")
    commanded = recorded.commanded
    if len(commanded) == 0:
        raise RecordingError(
            f"{recorded.path}: no commanded joint samples ({COMMANDED}) to replay, "
            f"{len(recorded.measured)} measured ones only (a recording of an arm watched, "
            "not driven); nothing was sent")
    last_of_stamp = np.append(np.diff(commanded.stamp_ns) > 0, True)
    rows = np.flatnonzero(last_of_stamp).astype(np.int64)
    t0 = commanded.t[rows[0]]
    t, q = t0 + (commanded.t[rows] - t0) / speed, commanded.q[rows]
    qd = np.gradient(q, t, axis=0) if len(t) > 1 else np.zeros_like(q)
    qdd = np.gradient(qd, t, axis=0) if len(t) > 1 else np.zeros_like(q)
    source = f"{recorded.path} {COMMANDED}"
    motion = sampled_motion(model, t, q, qd, qdd, source=source)
    if speed > 1.0:
        # the speeds between consecutive goals, as the driver streams them
        check_samples(sampled_motion(model, commanded.t[rows], q, step_speeds(t, q),
                                     np.zeros_like(q), source=source), motion_limits(model))
    return ReplayPlan(recorded.path, recorded.robot, commanded, motion, rows, speed)


def check_plan(arm: Arm, plan: ReplayPlan) -> None:
    """Every commanded sample inside ``arm``'s limits and envelope (its own check; the
    error names the sample's row and recorded time), and a link that drives the
    prismatic axis where the samples move it."""
    t = plan.commanded.t
    try:
        arm.check_axis(arm.check_goals(plan.commanded.q, first_sample=0))
    except GoalLimitError as exc:
        k = exc.violation.sample
        if k is None:                                  # pragma: no cover - always set
            raise
        raise GoalLimitError(exc.violation.at(time=float(t[k]))) from None
    except GoalEnvelopeError as exc:
        raise GoalEnvelopeError(exc.violation.at(time=float(t[exc.violation.sample]))
                                ) from None


def replay(arm: Arm, plan: ReplayPlan, *, say: Callable[[str], None] | None = None,
           on_measure: Callable[[FloatArray], None] | None = None
           ) -> tuple[FollowReport, FollowReport]:
    """Replay ``plan`` on ``arm``: every sample checked first (:func:`check_plan`;
    nothing is sent when one fails), then a planned move to the first sample and the
    samples at their times. ``say`` hears each step as a line; ``on_measure(q)`` the
    joints read as the arm moves (the driver's, :meth:`~armlab.bus.Arm.follow`). Returns
    the approach's and the replay's reports. A stop request
    (:meth:`~armlab.bus.Arm.request_stop`) stops either, the arm holds, and
    :class:`~armlab.bus.MoveStopped` gives the recording's row and time where it stopped
    (row 0 during the approach)."""
    check_plan(arm, plan)
    tell = say or (lambda line: None)
    m = plan.motion
    tell(f"moving to the first sample: {format_joints(arm.model.joints, m.q[0])}")
    try:
        approach = arm.move_to(m.q[0], on_measure=on_measure)
    except MoveStopped as exc:
        raise MoveStopped(robot=exc.robot, sample=0, time=float(m.t[0]), held=exc.held,
                          reason="on request before the first sample") from None
    pace = "" if plan.speed == 1.0 else f" ({plan.speed:g}× the recorded pace)"
    tell(f"replaying {len(m.t)} samples over {m.duration:.3f} s{pace} from {plan.path}")
    try:
        stream = arm.follow(m, on_measure=on_measure)
    except MoveStopped as exc:
        raise MoveStopped(robot=exc.robot, sample=plan.row(exc.sample),
                          time=plan.recording_time(exc.time), held=exc.held) from None
    return approach, stream


def recordings(folder: Path) -> list[str]:
    """The names of the closed recordings in ``folder``
    (:func:`armlab.recording.reader.is_closed`; no symbolic links), newest first; none
    when the folder does not exist."""
    try:
        found = [p for p in folder.iterdir() if not p.is_symlink() and is_closed(p)]
    except OSError:
        return []
    return [p.name for p in sorted(found, key=lambda p: (p.stat().st_mtime, p.name),
                                   reverse=True)]


def replay_report(plan: ReplayPlan, arm: Arm, approach: FollowReport, stream: FollowReport,
           recording: str | None = None) -> ReplayReport:
    """The :class:`ReplayReport` of a replay that ran."""
    first = units.joints_to_user(plan.motion.q[0], arm.model.prismatic)
    return ReplayReport(
        str(plan.path), arm.model.name, arm.link.url, len(plan.commanded), len(plan.rows),
        plan.motion.duration, [float(v) for v in first], plan.speed, approach.summary(),
        stream.arrived, stream.sent, stream.ticks.skipped, stream.ticks.late,
        stream.summary(), recording)

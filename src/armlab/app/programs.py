"""Running a program on an arm: run, pause, resume, one step at a time, stop.

A :class:`ProgramRunner` holds one program of an arm and where it stands. :meth:`run`
(on the thread that owns the bus: the CLI's, or the GUI's bus worker) reads the arm's
joints, plans the whole rest of the program from them
(:func:`armlab.trajectory.plan_program`: every sample checked against the joint limits
and the safety envelope) and only then streams it, step by step; a plan refused is a
:class:`~armlab.trajectory.errors.ProgramError` naming the program, the step and the
cause, and nothing is sent. Each step is reported to ``on_progress`` as it starts and
ends (:class:`StepProgress`).

What the controls mean:

- **pause** (any thread): the running step stops at its next tick and the arm holds where
  it is; :meth:`run` returns ``"paused"``. The bus is free meanwhile (the GUI reads the
  arm, a user may even jog it).
- **resume** is :meth:`run` again: the rest of the paused step (a move or a line to the
  same goal in the time it had left, a wait for its remaining seconds; a gripper step
  counts as done once commanded) and every step after it are planned again from where
  the arm holds then, and checked again, before anything is sent.
- **step** is ``run(arm, single=True)``: the next step (or the rest of the paused one),
  then paused again. From the start it starts the program.
- **stop** (any thread): the running step stops, the arm holds, :meth:`run` returns
  ``"stopped"``; the next :meth:`run` starts the program again from step 1.

A stop the runner did not ask for (the GUI's Stop button, Ctrl-C) ends the program as
stop does and is raised (:class:`~armlab.bus.errors.MoveStopped`).
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from armlab.bus import Arm, MoveStopped
from armlab.bus.arm import FollowReport
from armlab.errors import InputError
from armlab.model.project import GripperStep, Program
from armlab.robot import Robot
from armlab.trajectory import PlannedStep, ProgramError, ProgramPlan, plan_program

__all__ = ["MIN_REMAINING", "ProgramRunner", "RunState", "StepProgress", "start_pose"]

FloatArray = NDArray[np.float64]
RunState = Literal["ready", "running", "paused", "stopped", "done"]
#: the least part of a paused move planned again on resume (its period × this): a move
#: paused as it settles still ends at its goal, at a pace the servos can follow
MIN_REMAINING = 0.05


@dataclass(frozen=True)
class StepProgress:
    """Step ``index`` of ``total`` (``kind``, ``what``: the step as people read it):
    ``state`` "running" as it starts, then "done", "paused" or "stopped"; ``duration``
    its planned s; ``report`` the driver's, once it has streamed."""

    program: str
    index: int
    total: int
    kind: str
    what: str
    state: str
    duration: float
    report: FollowReport | None = None

    def line(self) -> str:
        """One line for a terminal or the GUI's message."""
        head = f"step {self.index}/{self.total} {self.what}"
        if self.state == "running":
            return f"{head}: running ({self.duration:.2f} s)"
        if self.report is not None and self.state == "done":
            arrived = "" if self.report.arrived else ", did not arrive"
            return f"{head}: done in {self.report.duration:.2f} s{arrived}"
        return f"{head}: {self.state}"


class ProgramRunner:
    """``program`` of ``robot``, run on an :class:`~armlab.bus.Arm` (module doc); ``dt``
    the moves' sampling step (s); ``on_progress(StepProgress)`` and
    ``on_measure(q)`` (the joints, read as the arm moves) are called on the bus thread."""

    def __init__(self, robot: Robot, program: Program, dt: float = 0.01, *,
                 on_progress: Callable[[StepProgress], None] | None = None,
                 on_measure: Callable[[FloatArray], None] | None = None):
        if not program.steps:
            raise InputError(f"program {program.name!r} has no steps")
        self.robot, self.program, self.dt = robot, program, dt
        self.on_progress, self.on_measure = on_progress, on_measure
        self._lock = threading.Lock()
        self._state: RunState = "ready"
        self._next = 1               # the step to run (or to finish), 1-based
        self._remaining = 1.0        # of that step, after a pause
        self._request: Literal["pause", "stop"] | None = None
        self._streaming: Arm | None = None

    @property
    def state(self) -> RunState:
        return self._state

    @property
    def current(self) -> int:
        """The step running, paused, or next (1-based)."""
        return self._next

    def check(self, q_start: FloatArray) -> ProgramPlan:
        """The whole program planned from ``q_start (n,)`` (SI), checked; nothing sent
        (a refusal says so)."""
        try:
            return plan_program(self.robot, self.program, q_start, self.dt)
        except ProgramError as exc:
            raise exc.noted("nothing was sent") from exc.cause

    # --- any thread -------------------------------------------------------------------
    def pause(self) -> None:
        """Hold the arm in the running step (module doc); :meth:`run` returns "paused"."""
        self._ask("pause")

    def stop(self) -> None:
        """End the program; the arm holds; :meth:`run` returns "stopped"."""
        self._ask("stop")

    def _ask(self, request: Literal["pause", "stop"]) -> None:
        with self._lock:
            if self._state != "running":
                if request == "stop" and self._state == "paused":
                    self._state, self._next, self._remaining = "stopped", 1, 1.0
                return
            self._request = request
            arm = self._streaming
        if arm is not None:
            arm.request_stop()

    # --- the bus thread ---------------------------------------------------------------
    def run(self, arm: Arm, *, single: bool = False) -> RunState:
        """Run (or resume) the program on ``arm`` until it ends, pauses or stops; with
        ``single``, one step and pause. Returns the state it left it in. Raises
        :class:`ProgramError` (noted "nothing was sent") when the rest cannot be
        planned, and the driver's errors, which end the program."""
        with self._lock:
            if self._state == "running":
                raise InputError(f"program {self.program.name!r} is already running")
            if self._state in ("done", "stopped"):
                self._next, self._remaining = 1, 1.0
            self._state, self._request = "running", None
        try:
            plan = plan_program(self.robot, self.program, start_pose(arm), self.dt,
                                first=self._next, remaining=self._remaining)
        except ProgramError as exc:
            self._end("paused" if self._next > 1 else "ready")
            raise exc.noted("nothing was sent") from exc.cause
        for planned in plan.steps:
            if self._request is not None:
                return self._end("paused" if self._request == "pause" else "stopped")
            state = self._run_step(arm, planned)
            if state != "running":
                return state
            if single and planned.index < len(self.program.steps):
                return self._end("paused")
        self._next = 1
        return self._end("done")

    def _run_step(self, arm: Arm, planned: PlannedStep) -> RunState:
        """Stream one step; "running" when it ended as planned."""
        self._say(planned, "running")
        try:
            if isinstance(planned.step, GripperStep):
                arm.gripper(planned.step.aperture)
            report = self._follow(arm, planned)
        except MoveStopped as exc:
            return self._stopped(planned, exc)
        except BaseException:
            self._end("stopped")
            raise
        self._say(planned, "done", report)
        self._next, self._remaining = planned.index + 1, 1.0
        if self._request is not None and planned.index < len(self.program.steps):
            arm.stop()          # asked as the step ended: hold, and clear the request
        return "running"

    def _follow(self, arm: Arm, planned: PlannedStep) -> FollowReport:
        with self._lock:
            if self._request is not None:    # asked just before: do not start this step
                raise MoveStopped(robot=self.robot.name, sample=0, time=0.0, held=None)
            self._streaming = arm
        try:
            return arm.follow(planned.motion, on_measure=self.on_measure)
        finally:
            with self._lock:
                self._streaming = None

    def _stopped(self, planned: PlannedStep, exc: MoveStopped) -> RunState:
        """A step the stop ended: paused where it holds, or stopped."""
        request = self._request
        if request != "pause":
            self._say(planned, "stopped")
            self._end("stopped")
            if request is None:
                raise exc           # a stop the runner did not ask for: the caller's
            return "stopped"
        done = planned.duration <= 0 or isinstance(planned.step, GripperStep)
        left = 0.0 if done else 1.0 - exc.time / planned.duration
        if planned.kind == "wait" and left <= 0:
            done = True
        if done:
            self._next, self._remaining = planned.index + 1, 1.0
            if self._next > len(self.program.steps):
                self._next = 1
                self._say(planned, "done")
                return self._end("done")
        else:
            self._next = planned.index
            self._remaining = min(1.0, max(left, MIN_REMAINING))
        self._say(planned, "paused")
        return self._end("paused")

    def _end(self, state: RunState) -> RunState:
        with self._lock:
            self._state, self._request = state, None
            if state == "stopped":
                self._next, self._remaining = 1, 1.0
        return state

    def _say(self, planned: PlannedStep, state: str, report: FollowReport | None = None
             ) -> None:
        if self.on_progress is not None:
            self.on_progress(StepProgress(self.program.name, planned.index,
                                          len(self.program.steps), planned.kind,
                                          planned.what, state, planned.duration, report))


def start_pose(arm: Arm) -> FloatArray:
    """Where the arm is (an axis the link cannot read: where it was last sent, else its
    home), inside the limits: the plan's start."""
    q = arm.joints()
    fallback = arm.last_goal if arm.last_goal is not None else arm.model.home
    q = np.where(np.isnan(q), fallback, q)
    return np.asarray(np.clip(q, arm.model.lower, arm.model.upper))

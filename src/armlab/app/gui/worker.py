"""The one thread that owns the bus.

GUI callbacks never touch the serial port: they post jobs (connect, follow a motion,
gripper, torque, disconnect) to an :class:`ArmWorker`, which runs them in order on its
own thread and, between jobs, reads the arm's joints at :data:`READ_PERIOD` (25 Hz) so the
measured arm stays live. :meth:`ArmWorker.stop` is the exception: it reaches into a
running move at once (:meth:`armlab.bus.Arm.request_stop`), from any thread.

Recording: :meth:`ArmWorker.record` attaches a recording to the arm
(:meth:`armlab.bus.Arm.record`, on the bus thread like every call to the arm): from then
on the driver writes each goal sent, each joint reading, each plan. The worker looks at it
after every job and every idle read: one that stopped early (a nearly full disk, a write
that failed; a move it stopped raised :class:`~armlab.bus.errors.RecordingStopped`) is
closed and reported, as is one that :meth:`ArmWorker.stop_recording` or the port's
closing ends (:class:`RecordStarted`, :class:`RecordEnded`).

Everything the worker learns goes to ``listener(event)`` (called on the worker's thread,
or on the caller's for :class:`Cancelled`), one of the :data:`Event` values. Joint
readings (:class:`Measured`) and the start of a move (:class:`Moving`) carry the arm's
clock time (the simulated arm's own clock, or real time), so a listener can set what was
measured against what was commanded then.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypedDict

import numpy as np
from numpy.typing import NDArray

from armlab.bus import Arm, BusError, MoveStopped
from armlab.bus.arm import FollowReport
from armlab.errors import ArmlabError
from armlab.model import Motion, SampledMotion
from armlab.recording import Recording
from armlab.robot import Robot

__all__ = ["READ_PERIOD", "ArmWorker", "Cancelled", "ConnectOptions", "Connected",
           "Disconnected", "Done", "Event", "JobFailed", "Measured", "Moving", "RecordEnded",
           "RecordStarted", "Stopped"]

READ_PERIOD = 0.04        # s between joint reads while idle (25 Hz)
_RECORD_JOBS = ("record", "unrecord")


@dataclass(frozen=True)
class Connected:
    url: str


@dataclass(frozen=True)
class Disconnected:
    reason: str | None          # None: asked for


@dataclass(frozen=True)
class Measured:
    q: NDArray[np.float64]      # (n,) SI joints
    t: float = 0.0              # s, the arm's clock when they were read


@dataclass(frozen=True)
class Moving:
    motion: SampledMotion
    start: float = 0.0          # s, the arm's clock as the motion is handed to the driver


@dataclass(frozen=True)
class Done:
    report: FollowReport


@dataclass(frozen=True)
class Cancelled:
    moves: int                  # queued moves STOP dropped before they started


@dataclass(frozen=True)
class Stopped:
    text: str                   # the MoveStopped that ended a running move: no failure


@dataclass(frozen=True)
class JobFailed:
    job: str                    # the job's kind: "connect", "follow", "read", ...
    text: str


@dataclass(frozen=True)
class RecordStarted:
    path: str                   # the recording's directory


@dataclass(frozen=True)
class RecordEnded:
    """A recording closed: asked for, with the port, or early (``error``: why it stopped
    by itself; ``move_stopped``: it stopped a move, or refused to start one)."""
    path: str
    summary: str                # :meth:`armlab.recording.Recording.summary`
    error: str | None = None
    with_port: bool = False     # closed because the port closed
    move_stopped: bool = False


class ConnectOptions(TypedDict, total=False):
    """What :meth:`armlab.bus.Arm.connect` takes besides the robot and the URL (a test's
    virtual clock, the simulated bus's pacing and faults)."""
    baud: int | None
    check: bool
    clock: object
    pace: bool
    faults: str
    seed: int


Event = (Connected | Disconnected | Measured | Moving | Done | Cancelled | Stopped | JobFailed
         | RecordStarted | RecordEnded)
Listener = Callable[[Event], None]


@dataclass(frozen=True)
class _Job:
    kind: str
    args: tuple[object, ...] = ()


class ArmWorker:
    """Owns an :class:`~armlab.bus.Arm` (or none) on a daemon thread."""

    def __init__(self, robot: Robot, listener: Listener, *,
                 connect_options: ConnectOptions | None = None,
                 read_period: float = READ_PERIOD):
        self.robot = robot
        self.listener = listener
        self.read_period = read_period
        self.connect_options: ConnectOptions = {**(connect_options or {})}
        self._jobs: queue.Queue[_Job] = queue.Queue()
        self._arm: Arm | None = None
        self._recording: Recording | None = None
        self._closed = threading.Event()
        self._thread = threading.Thread(target=self._run, name="armlab-bus", daemon=True)
        self._thread.start()

    # --- any thread ---------------------------------------------------------------------
    @property
    def thread(self) -> threading.Thread:
        """The thread that owns the bus (it ends after :meth:`close`)."""
        return self._thread

    @property
    def connected(self) -> bool:
        return self._arm is not None

    @property
    def busy(self) -> bool:
        """A job (a move, a connection) is running or waiting."""
        return self._jobs.unfinished_tasks > 0

    @property
    def tolerance(self) -> NDArray[np.float64] | None:
        """The connected arm's arrival tolerance per joint (rad, m; :attr:`Arm.tolerance`),
        within which a motion starts where the arm is; None when no port is open."""
        arm = self._arm
        return None if arm is None else arm.tolerance

    @property
    def sag_tolerance(self) -> NDArray[np.float64] | None:
        """How far from its goal the connected arm may rest while it holds a load, per joint
        (rad, m; :attr:`Arm.sag_tolerance`: a loaded compliance servo rests short of its
        goal); None when no port is open."""
        arm = self._arm
        return None if arm is None else arm.sag_tolerance

    @property
    def url(self) -> str | None:
        return None if self._arm is None else self._arm.link.url

    def connect(self, url: str | None) -> None:
        self._jobs.put(_Job("connect", (url,)))

    def disconnect(self) -> None:
        self._jobs.put(_Job("disconnect"))

    def follow(self, motion: Motion) -> None:
        """Stream ``motion`` (any motion of the arm), validated here into its samples."""
        self._jobs.put(_Job("follow", (SampledMotion.of(motion),)))

    def gripper(self, aperture: float) -> None:
        self._jobs.put(_Job("gripper", (aperture,)))

    def torque(self, on: bool) -> None:
        self._jobs.put(_Job("torque", (on,)))

    def call(self, kind: str, fn: Callable[[Arm], Any],
             done: Callable[[Any], None] | None = None) -> None:
        """Run ``fn(arm)`` on the bus thread in turn with the other jobs (a bench tool's
        reads and writes: a servo's diagnostics, torque on some joints); ``done(result)``
        then runs there too. A failure is a :class:`JobFailed` of ``kind``, as any job's;
        with the port closed ``fn`` does not run."""
        self._jobs.put(_Job("call", (kind, fn, done)))

    def record(self, path: Path, options: dict[str, Any] | None = None) -> None:
        """Record the arm to the new directory ``path`` (:meth:`armlab.bus.Arm.record`
        with ``options``), in turn with the other jobs: :class:`RecordStarted`, or a
        :class:`JobFailed` of kind "record" saying why not."""
        self._jobs.put(_Job("record", (path, dict(options or {}))))

    def stop_recording(self) -> None:
        """Close the recording (:class:`RecordEnded`, with its summary); none: nothing."""
        self._jobs.put(_Job("unrecord"))

    def stop(self) -> None:
        """Stop a running move now and drop the queued jobs; the arm holds."""
        dropped: list[str] = []
        kept: list[_Job] = []
        while True:
            try:
                job = self._jobs.get_nowait()
            except queue.Empty:
                break
            if job.kind in _RECORD_JOBS:    # a recording's start or end is no move: kept
                kept.append(job)
            else:
                dropped.append(job.kind)
            self._jobs.task_done()
        for job in kept:
            self._jobs.put(job)
        if "follow" in dropped:
            self.listener(Cancelled(dropped.count("follow")))
        arm = self._arm
        if arm is not None:
            arm.request_stop()
            self._jobs.put(_Job("hold"))

    def close(self, timeout: float = 5.0) -> None:
        self.stop()
        self._jobs.put(_Job("close"))
        self._thread.join(timeout)

    def wait_idle(self, timeout: float) -> bool:
        """Block until no job runs or waits (for tests and scripts); False on timeout."""
        import time
        deadline = time.monotonic() + timeout
        while self.busy:
            if time.monotonic() > deadline:
                return False
            self._closed.wait(0.005)
        return True

    # --- the worker's thread -----------------------------------------------------------
    def _run(self) -> None:
        while True:
            try:
                job = self._jobs.get(timeout=self.read_period)
            except queue.Empty:
                self._read()
                self._check_recording()
                continue
            try:
                if job.kind == "close":
                    self._drop_arm(None)
                    self._closed.set()
                    return
                self._do(job)
            except MoveStopped as exc:      # the user's STOP ended the move: no failure
                self.listener(Stopped(str(exc)))
            except (ArmlabError, OSError) as exc:
                self.listener(JobFailed(_kind(job), str(exc)))
                if isinstance(exc, BusError) and job.kind == "connect":
                    self._drop_arm(str(exc))
            except Exception as exc:  # a bug of ours must not kill the thread that owns the bus
                self.listener(JobFailed(_kind(job), f"internal error in {_kind(job)}: "
                                                    f"{exc!r}"))
            finally:
                self._check_recording()
                self._jobs.task_done()

    def _do(self, job: _Job) -> None:
        match job.kind, job.args:
            case "connect", (str() | None as url,):
                self._drop_arm(None)
                self._arm = Arm.connect(self.robot, url, **self.connect_options)
                self.listener(Connected(self._arm.link.url))
                self._read()
            case "disconnect", _:
                self._drop_arm(None)
            case "unrecord", _:
                self._end_recording()
            case _ if self._arm is None:
                raise BusError("the port is closed: open it first")
            case "follow", (SampledMotion() as motion,):
                self.listener(Moving(motion, self._arm.clock.now()))
                report = self._arm.follow(motion, on_measure=self._measured,
                                          measure_period=self.read_period)
                self.listener(Done(report))
            case "gripper", (float() as aperture,):
                self._arm.gripper(aperture)
            case "torque", (bool() as on,):
                self._arm.torque(on)
            case "hold", _:
                self._arm.stop()
            case "record", (Path() as path, dict() as options):
                self._end_recording()
                self._recording = self._arm.record(path, **options)
                self.listener(RecordStarted(str(path)))
            case "call", (str(), fn, done) if callable(fn):
                result = fn(self._arm)
                if callable(done):
                    done(result)
            case _:
                raise TypeError(f"no such job: {job}")

    def _measured(self, q: NDArray[np.float64]) -> None:
        arm = self._arm
        self.listener(Measured(q, 0.0 if arm is None else arm.clock.now()))

    def _read(self) -> None:
        if self._arm is None:
            return
        try:
            self._measured(self._arm.joints())
        except BusError as exc:
            self.listener(JobFailed("read", f"reading the joints: {exc}"))

    def _drop_arm(self, reason: str | None) -> None:
        arm, self._arm = self._arm, None
        if arm is not None:
            try:
                arm.close()             # closes its recording too
            finally:
                self.listener(Disconnected(reason))
                self._end_recording(with_port=True)

    # --- the recording (the worker's thread) ------------------------------------------
    def _check_recording(self) -> None:
        """A recording that stopped by itself is closed and reported."""
        recording = self._recording
        if recording is not None and (recording.error is not None or recording.closed):
            self._end_recording()

    def _end_recording(self, with_port: bool = False) -> None:
        recording, self._recording = self._recording, None
        if recording is None:
            return
        arm = self._arm
        # the driver lets go of a recording that stopped a move (RecordingStopped)
        stopped = recording.error is not None and arm is not None and arm.recording is None
        if arm is not None and arm.recording is recording:
            arm.recording = None
        recording.close()
        error = recording.error
        self.listener(RecordEnded(str(recording.path), recording.summary(),
                                  None if error is None else str(error), with_port, stopped))


def _kind(job: _Job) -> str:
    """What a failure is reported as: a call's own kind, any other job's."""
    if job.kind == "call" and job.args and isinstance(job.args[0], str):
        return job.args[0]
    return job.kind

"""The GUI's logic without a GUI toolkit: what the panels show and what the buttons do.

A :class:`Session` holds the typed inputs (target in mm and degrees, the joint values of the
forward-kinematics panel, period, gripper aperture, orientation mode), the results (every
IK solution with its limit check, the selected one, the planned move — any motion of the
arm, planned here or given with :meth:`Session.set_plan` — a message that says why a
target is unreachable) and the arm: commanded (what the GUI would send) and measured
(read back by the :class:`~armlab.app.gui.worker.ArmWorker`, which owns the bus). It holds
no robotics maths: IK, FK and planning are the same functions the CLI calls
(:mod:`armlab.app.operations`, :func:`armlab.point_to_point`). User units (mm, degrees)
stop here; the rest is SI.

What a tab may choose is the session's :class:`~armlab.app.gui.offer.Offer`: the arms
:meth:`Session.set_robot` switches to and the URLs :meth:`Session.open_port` opens (a
refusal is an error message, and nothing changes).

The view (:mod:`armlab.app.gui.view`) calls the actions and listens to ``on_change(what)``
with ``what`` one of ``"robot"``, ``"target"``, ``"solutions"``, ``"commanded"``,
``"plan"``, ``"measured"``, ``"connection"``, ``"moving"``, ``"message"``, ``"payload"``,
``"project"`` (the arm's poses and programs, :attr:`Session.project`, saved), ``"ready"``
(:attr:`Session.ready` changed), ``"busy"`` (:attr:`Session.busy_with` changed),
``"sent"`` (:attr:`Session.sent`, the goal of the last motion sent to the arm),
``"recording"`` (:attr:`Session.recording`, the Record toggle), ``"recorded"`` (a
recording closed: its summary joined :attr:`Session.recorded`);
listeners run on the caller's thread, on the bus worker's or on the session's publisher.

The simulated arm is physical (servos on the arm's dynamics): :meth:`Session.set_payload`
gives it a payload (its ``sim://`` URL's ``payload`` option), and
:meth:`Session.tracking_data` sets the measured joints against the commanded ones since
the last move started (the tracking error q − q_ref, live).

Recording. :meth:`Session.set_recording` is the Record toggle: on, the worker attaches a
recording (:meth:`armlab.bus.Arm.record`) in a new directory the session names under
:attr:`Session.record_dir` (``ROBOT-YYYYMMDDTHHMMSSZ``, UTC; a tab never names a path), so
every move, jog and program the GUI streams from then on is recorded by the driver; off,
it is closed and its summary is the message. A recording that stops by itself (a nearly
full disk: the move it stopped holds the arm), or with the port, sets the toggle off and
says why; each closed recording's summary is kept in :attr:`Session.recorded`.

Threads. Every write to the session's state happens under its lock (the actions, and the
worker's events); a listener is called with the lock held, so it sees one consistent
state, and reads fields without taking it. The measured pose alone has a lock of its own:
the bus thread drops it off during a move and must never wait for an IK. The session
starts a publisher thread (the measured pose, off the bus thread) and a warm-up thread per
arm; :meth:`Session.close` stops them and the worker, and waits for them.

Ready. numba compiles the kernels an arm's IK, planning and the driver's checks use on
their first call (tens of seconds in a fresh checkout, before its on-disk cache exists),
so each arm is warmed up in the background: until that is done and the port's opening has
settled (connected or failed) the session is not :attr:`~Session.ready` and
:attr:`~Session.starting` says why. An action given to :meth:`Session.when_ready` then
waits in turn and runs once the session is ready (on a thread of its own), so no click of
a starting GUI is lost. While an action runs :attr:`~Session.busy_with` says what it does
("calculating").
"""

from __future__ import annotations

import contextlib
import re
import threading
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field, replace
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from armlab import checks, units
from armlab.app import operations
from armlab.app.gui.offer import Offer
from armlab.app.gui.worker import (
    ArmWorker,
    Cancelled,
    Connected,
    ConnectOptions,
    Disconnected,
    Done,
    Event,
    JobFailed,
    Measured,
    Moving,
    RecordEnded,
    RecordStarted,
    Stopped,
)
from armlab.bus import Arm
from armlab.bus.arm import FollowReport
from armlab.bus.transport import latency_warning
from armlab.errors import ArmlabError, InputError
from armlab.model import Motion, SampledMotion
from armlab.model.geometry import LinkShapes, link_shapes
from armlab.model.project import Project, load_project, project_path, save_project
from armlab.robot import Robot, load_robot
from armlab.trajectory import point_to_point

__all__ = ["PAYLOAD_RANGE", "RECORD_DIR", "TRACK_AFTER", "TRACK_READINGS", "Message",
           "PlotData", "Session", "TrackingData", "with_payload"]

FloatArray = NDArray[np.float64]
Listener = Callable[[str], None]


@dataclass(frozen=True)
class Message:
    text: str
    kind: str = "info"          # "info", "warning" or "error"


@dataclass(frozen=True)
class TrackingData:
    """Measured − commanded during and after the last move, per joint reading: ``t (N,)``
    s since the move started, ``error (N, n)`` in degrees or mm (NaN: an axis not read),
    one ``label`` per joint."""
    t: FloatArray
    error: FloatArray
    labels: list[str]


@dataclass
class _Track:
    """The last move the worker started and the joints read since (the arm's clock)."""
    motion: SampledMotion
    start: float
    t: deque[float] = field(default_factory=lambda: deque(maxlen=TRACK_READINGS))
    q: deque[FloatArray] = field(default_factory=lambda: deque(maxlen=TRACK_READINGS))

    def add(self, t: float, q: FloatArray) -> None:
        """A reading, kept while the move runs and for :data:`TRACK_AFTER` s after it;
        one at the same instant as the last (an idle arm on a simulated clock) adds
        nothing."""
        if (self.t and t <= self.t[-1]) or t - self.start > self.motion.duration + TRACK_AFTER:
            return
        self.t.append(t)
        self.q.append(q)


@dataclass(frozen=True)
class PlotData:
    """The planned move's samples in user units: ``t (N,)`` s and ``q, qd, qdd (N, n)``
    in degrees or mm (per s, per s²), one ``label`` per joint."""
    t: FloatArray
    q: FloatArray
    qd: FloatArray
    qdd: FloatArray
    labels: list[str]


#: a first target each shipped arm reaches with its automatic orientation (mm); another
#: arm starts with its tool position at home
START_TARGETS = {"puma": (300.0, 100.0, 200.0), "scara": (300.0, 200.0, 150.0),
                 "anthropomorphic": (200.0, 100.0, 50.0)}


#: the readings a tracking plot keeps (two minutes of the worker's 25 Hz reads), and how
#: long after a move ends it goes on (s): the arm settling, and its sag
TRACK_READINGS = 3000
TRACK_AFTER = 2.0
#: the payload the simulated arm may be given, kg (beyond any of these arms' servos)
PAYLOAD_RANGE = (0.0, 5.0)
#: where the Record toggle's recordings go unless told (relative to the working directory)
RECORD_DIR = Path("recordings")


@dataclass
class _Inputs:
    target_mm: list[float] = field(default_factory=lambda: [300.0, 100.0, 200.0])
    rpy_deg: list[float] = field(default_factory=lambda: [180.0, 0.0, 0.0])
    automatic: bool = True
    period: float = 2.0
    gripper_mm: float = 40.0
    payload_kg: float = 0.0


class Session:
    """One robot, its inputs and results, and the worker that owns its bus.

    ``bus``: a URL, or None for the simulated arm (``sim://ROBOT``, in this process).
    ``offer``: what a tab may choose (default: the shipped arms, ``robot`` and ``bus``).
    ``connect``: open the port at start. ``connect_options`` go to
    :meth:`armlab.bus.Arm.connect` (e.g. ``clock=`` for tests). ``record_dir``: the
    folder the Record toggle's recordings go in; ``record_options`` go to
    :meth:`armlab.bus.Arm.record` (a test's ``free_space``).
    """

    def __init__(self, robot: str | Robot = "puma", bus: str | None = None, *,
                 offer: Offer | None = None, connect: bool = True,
                 connect_options: ConnectOptions | None = None,
                 project: Path | str | None = None, record_dir: Path | str = RECORD_DIR,
                 record_options: dict[str, Any] | None = None):
        self._lock = threading.RLock()
        self._measured_lock = threading.Lock()
        self._listeners: list[Listener] = []
        self.bus_url = bus
        self.connect_options: ConnectOptions = {**(connect_options or {})}
        self.inputs = _Inputs()
        self.message = Message("")
        self.moving = False
        self._moving_job: str | None = None     # the on_arm_moving job that moves the arm
        self.last_report: FollowReport | None = None
        self._measured_ready = threading.Event()
        self._closed = threading.Event()
        self._threads: list[threading.Thread] = []
        self._generation = 0
        self._reopening = False         # a payload's reconnection under way
        #: why the last opening of the port failed (None: it did not); set with `settled`
        self.port_error: str | None = None
        #: set once the last opening of the port is over, connected or failed
        self.settled = threading.Event()
        self._opening = False           # an opening of the port not yet settled
        self._warmed = 0                # the generation whose warm-up is done
        self._was_ready = False
        self._ready_event = threading.Event()
        self._pending: deque[tuple[str, Callable[[], object]]] = deque()
        self._draining = False
        self._busy: list[str] = []
        #: the goal of the last motion sent to the arm (SI; None: nothing sent yet)
        self.sent: FloatArray | None = None
        first = load_robot(robot) if isinstance(robot, str) else robot
        # the first arm's project file (its default path when None); ModelError at once
        self._first_project = load_project(first.model, project)
        self.record_dir = _record_dir(record_dir)
        self.record_options = dict(record_options or {})
        #: the summary of each recording closed so far, oldest first
        self.recorded: list[str] = []
        self.offer = Offer([first], bus=bus) if offer is None else offer
        self._start_thread(self._publish_measured, "armlab-measured")
        with self._lock:
            self._setup(first)
        if connect:
            self.open_port()

    def _start_thread(self, target: Callable[[], None], name: str) -> None:
        thread = threading.Thread(target=target, name=name, daemon=True)
        self._threads = [t for t in self._threads if t.is_alive()] + [thread]
        thread.start()

    def _setup(self, robot: Robot) -> None:
        """A new arm's state and its worker (under the lock); the previous worker's events
        are ignored from here on."""
        self.robot = robot
        self.project = self._project_of(robot)
        self.solutions: list[operations.Solution] = []
        self.selected: int | None = None
        self.commanded: FloatArray = robot.home.copy()
        self.sent = None
        self._plan_note: Message | None = None
        with self._measured_lock:
            self.measured: FloatArray | None = None
            self._track: _Track | None = None
        self.plan: Motion | None = None
        self._given_plan = False        # set_plan's motion: moved along, never re-planned
        self.connected_url: str | None = None
        #: the directory being recorded (the Record toggle on), and whether it started
        self.recording: Path | None = None
        self.recording_started = False
        self._generation += 1
        generation = self._generation
        self.worker = ArmWorker(robot, lambda event: self._on_worker(generation, event),
                                connect_options=self.connect_options)
        start = START_TARGETS.get(robot.name)
        self.inputs.target_mm = (self.tool_pose(robot.home).xyz if start is None
                                 else [float(v) for v in start])
        # numba compiles each kernel on its first call (seconds, in a fresh checkout): do
        # that now in the background, not when the user first presses Calculate
        target = list(self.inputs.target_mm)
        self._start_thread(lambda: self._warm_up(robot, target, generation), "armlab-warm-up")
        self._ready_changed()

    def _project_of(self, robot: Robot) -> Project:
        """The arm's project: the one given at start for the first arm, else the file at
        its default path (a malformed one is said, and the arm starts with none)."""
        first = self._first_project
        if robot.name == first.robot:
            return first
        try:
            return load_project(robot.model)
        except ArmlabError as exc:
            self._say(f"project not loaded: {exc}", "error")
            return Project(robot.name, project_path(robot.model))

    def save_project(self, project: Project) -> bool:
        """Write ``project`` (the arm's poses and programs) to its file and make it the
        session's; False (and a message why: the file and the field) when it cannot be."""
        with self._lock:
            try:
                path = save_project(self.robot.model, project)
            except (ArmlabError, OSError) as exc:
                self._say(f"project not saved: {exc}", "error")
                return False
            self.project = replace(project, path=path)
            if self.robot.name == self._first_project.robot:
                self._first_project = self.project
            self._changed("project")
        return True

    def _warm_up(self, robot: Robot, target: list[float], generation: int) -> None:
        """Call once what Calculate and Move call (compiled on their first call), then
        mark the arm's generation warm."""
        samples = np.tile(robot.home, (3, 1))
        frozen = samples.copy()
        frozen.setflags(write=False)
        steps: list[Callable[[], object]] = [
            lambda: operations.inverse(robot, target, None, True, self._user(robot.home)),
            lambda: point_to_point(robot, robot.home, robot.home, 1.0,
                                   profile="quartic-blend", fit=True),
            # the driver checks a motion's samples, read-only and writable: numba compiles
            # the frames kernel once for each
            lambda: robot.fk(frozen, frames=True), lambda: robot.fk(samples, frames=True)]
        try:
            for step in steps:
                if self._closed.is_set():
                    return
                with contextlib.suppress(ArmlabError):   # e.g. an unreachable start target
                    step()
        finally:
            with self._lock:
                if generation == self._generation:
                    self._warmed = generation
                    self._ready_changed()

    # --- ready, queued and busy ---------------------------------------------------------
    @property
    def ready(self) -> bool:
        """The session can answer: its arm's kernels are compiled and the port's opening
        has settled."""
        return self._warmed == self._generation and not self._opening

    @property
    def starting(self) -> str | None:
        """Why the session is not ready (None: it is)."""
        if self._warmed != self._generation:
            return "starting (compiling the arm's kernels)"
        if self._opening:
            return "starting (opening the port)"
        return None

    def wait_ready(self, timeout: float | None = None) -> bool:
        """Wait until the session is ready (False: ``timeout`` s passed first)."""
        return self._ready_event.wait(timeout)

    def _ready_changed(self) -> None:
        """Tell the listeners when readiness changed (under the lock), and run what waited
        for it."""
        ready = self.ready
        if ready == self._was_ready:
            return
        self._was_ready = ready
        # the listeners first: whoever waits for ready finds the view showing it
        if not ready:
            self._ready_event.clear()
        self._changed("ready")
        if ready:
            self._ready_event.set()
        if ready and self._pending and not self._draining:
            self._draining = True
            self._start_thread(self._drain, "armlab-queued")

    def when_ready(self, what: str, action: Callable[[], object]) -> bool:
        """Run ``action`` now when the session is ready and nothing waits before it (True),
        else queue it to run once ready, saying so (False). ``what`` names it ("Calculate")."""
        with self._lock:
            if self.ready and not self._pending and not self._draining:
                run_now = True
            else:
                run_now = False
                self._pending.append((what, action))
                self._say(f"{self.starting or 'busy'}: {what} runs once the arm is ready")
        if run_now:
            action()
        return run_now

    def _drain(self) -> None:
        """Run the queued actions in turn while the session stays ready."""
        while True:
            with self._lock:
                if not (self.ready and self._pending) or self._closed.is_set():
                    self._draining = False
                    return
                _, action = self._pending.popleft()
            try:
                action()
            except ArmlabError as exc:
                self.say(str(exc), "error")

    @contextlib.contextmanager
    def busy(self, what: str) -> Iterator[None]:
        """Inside, :attr:`busy_with` says ``what`` the session does ("calculating")."""
        with self._lock:
            self._busy.append(what)
            self._changed("busy")
        try:
            yield
        finally:
            with self._lock:
                self._busy.remove(what)
                self._changed("busy")

    @property
    def busy_with(self) -> str | None:
        """What the session does now ("calculating"), None when idle."""
        busy = self._busy
        return busy[-1] if busy else None

    # --- listeners ----------------------------------------------------------------------
    def subscribe(self, listener: Listener) -> None:
        self._listeners.append(listener)

    def unsubscribe(self, listener: Listener) -> None:
        if listener in self._listeners:
            self._listeners.remove(listener)

    def _changed(self, *what: str) -> None:
        for w in what:
            for listener in list(self._listeners):
                listener(w)

    def _say(self, text: str, kind: str = "info") -> None:
        self.message = Message(text, kind)
        self._changed("message")

    def say(self, text: str, kind: str = "info") -> None:
        """Show ``text`` as the session's message (``kind``: info, warning or error): what
        a bench tool (diagnostics, programs, teach, jog, replay) tells the user."""
        with self._lock:
            self._say(text, kind)

    def on_arm(self, kind: str, fn: Callable[[Arm], object],
               done: Callable[[object], None] | None = None) -> bool:
        """Run ``fn(arm)`` on the bus thread (:meth:`ArmWorker.call`); False (and a
        message why) with the port closed. A failure becomes the message."""
        with self._lock:
            if not self.connected:
                self._say("the port is closed: open it first", "error")
                return False
            self.worker.call(kind, fn, done)
        return True

    def on_arm_moving(self, kind: str, fn: Callable[[Arm], object]) -> bool:
        """Run ``fn(arm)`` on the bus thread as a move of its own (a program: its steps
        streamed by ``fn``): the session is moving until it returns or fails, so Move and
        the other moves are refused meanwhile, and STOP reaches it. False (and a message
        why) with the port closed or a move running."""
        with self._lock:
            if not self._may_move(f"run the {kind}", kind):
                return False
            self.moving, self._moving_job = True, kind
            generation = self._generation
            self.worker.call(kind, fn, lambda _: self._moved(generation))
        self._changed("moving")
        return True

    def _may_move(self, action: str, what: str) -> bool:
        """False, saying why, with the port closed or a move running (under the lock)."""
        if not self.connected:
            self._say(f"the port is closed: open it to {action}", "error")
            return False
        if self.moving:
            self._say(f"a move is running: wait, or stop it ({what})", "error")
            return False
        return True

    def _moved(self, generation: int) -> None:
        """The end of an :meth:`on_arm_moving` job (on the bus thread)."""
        with self._lock:
            if generation == self._generation and self._moving_job is not None:
                self.moving, self._moving_job = False, None
                self._changed("moving")

    def send(self, motion: Motion, what: str = "move") -> bool:
        """Stream ``motion`` (a jog step, a program's move) on the arm, as Move does:
        False (and a message why) with the port closed or a move running. The driver
        checks it again (limits, envelope, a start where the arm is)."""
        with self._lock:
            if not self._may_move(what, what):
                return False
            goal = np.array(np.asarray(motion.q, dtype=float)[-1])
            self.moving = True
            self.sent = goal
        self._changed("moving", "sent")
        self.worker.follow(motion)
        return True

    # --- derived ------------------------------------------------------------------------
    @property
    def connected(self) -> bool:
        return self.connected_url is not None

    @property
    def can_move(self) -> bool:
        """Move is enabled: a valid plan, an open port, no move running."""
        return self.plan is not None and self.connected and not self.moving

    @property
    def joint_labels(self) -> list[str]:
        return [f"{j.name} ({'mm' if j.prismatic else '°'})" for j in self.robot.joints]

    def commanded_user(self) -> list[float]:
        return operations.joints_to_user(self.robot, self.commanded)

    def frames(self, q: FloatArray) -> FloatArray:
        """``(n + 2, 4, 4)`` world transforms: base frame, link frames 1..n, tool (m)."""
        return np.asarray(self.robot.fk(q, frames=True))

    def link_shapes(self) -> tuple[LinkShapes, ...]:
        """The arm's shapes, one entry per link, in its own frame (what the 3D view draws
        posed by :meth:`frames`)."""
        return link_shapes(self.robot.model)

    def tool_pose(self, q: FloatArray) -> operations.Pose:
        """The tool's position (mm) and roll-pitch-yaw (degrees) at ``q``."""
        return operations.pose(self.robot.fk(q))

    def _user(self, q: FloatArray) -> list[float]:
        return operations.joints_to_user(self.robot, q)

    def outside_limits(self, values_user: Sequence[float]) -> list[str]:
        """The joints of ``values_user`` (degrees, mm) outside their limits, by name."""
        return operations.outside_limits(self.robot, values_user)

    # --- actions: robot and port --------------------------------------------------------
    def set_robot(self, name: str) -> bool:
        """Switch to the offered arm ``name``: a new session state, on the new arm's
        simulated bus (or the same URL when one was given). False (and a message why)
        for a name the offer does not hold."""
        with self._lock:
            try:
                robot = self.offer.robot(name)
            except ArmlabError as exc:
                self._say(str(exc), "error")
                return False
            if robot.name == self.robot.name:
                return True
            was_connected, recorded = self.connected, len(self.recorded)
            old, old_name = self.worker, self.robot.name
            self._setup(robot)
            self._changed("robot", "target", "solutions", "commanded", "plan", "connection",
                          "recording")
        old.close()        # outside the lock: its thread may be waiting for it
        if was_connected:
            self.open_port()
        closed = (f"; the recording closed with the {old_name}'s port: {self.recorded[-1]}"
                  if len(self.recorded) > recorded else "")
        self._say(f"{robot.model.title}{closed}")
        return True

    def open_port(self, url: str | None = None) -> bool:
        """Connect (default: this session's bus, or the simulated arm). ``url`` is what
        a tab typed ("" = the simulated arm): False (and a message why) when the offer
        does not accept it."""
        with self._lock:
            if url is not None:
                try:
                    self.bus_url = self.offer.bus_url(url)
                except ArmlabError as exc:
                    self._say(str(exc), "error")
                    return False
            url = self._port_url()
            self.port_error = None
            self.settled.clear()
            self._opening = True
            self._ready_changed()
            self._say(f"opening {url or self.offer.sim_url(self.robot.name)} …")
            self.worker.connect(url)
        return True

    @property
    def simulated(self) -> bool:
        """The port is the simulated arm (``sim://``, the default): the one a payload
        can be given to."""
        url = (self.bus_url or "sim://").lower().removeprefix("legacy+")
        return url.startswith("sim://")

    def _port_url(self) -> str | None:
        """What the worker opens: the session's bus (None: the simulated arm), the
        simulated arm carrying the payload when there is one."""
        if not self.simulated or self.inputs.payload_kg == 0.0:
            return self.bus_url
        return with_payload(self.bus_url or self.offer.sim_url(self.robot.name),
                            self.inputs.payload_kg)

    def set_payload(self, kg: float) -> bool:
        """The simulated arm carries ``kg`` at its tool from now on (its bus opened again
        with the payload: the arm starts again where the simulator puts it). False (and a
        message why) for a value outside :data:`PAYLOAD_RANGE` or a real arm's port."""
        with self._lock:
            try:
                kg = checks.real("the payload", kg, lo=PAYLOAD_RANGE[0], hi=PAYLOAD_RANGE[1],
                                 unit="kg")
            except ArmlabError as exc:
                self._say(str(exc), "error")
                return False
            if not self.simulated:
                self._say(f"the payload is the simulated arm's: the arm on {self.bus_url} "
                          "carries what it carries", "error")
                return False
            if kg == self.inputs.payload_kg:
                return True
            self.inputs.payload_kg = kg
            self._reopening = self.connected
        self._changed("payload")
        if self._reopening:
            self.open_port()
        return True

    def close_port(self) -> None:
        self.worker.stop()
        self.worker.disconnect()

    def stop(self) -> None:
        """The stop button: halt a move now; the arm holds where it is."""
        with self._lock:
            self._say("stopped: the arm holds where it is", "warning")
            worker = self.worker
        worker.stop()        # may say more: a queued move dropped before it started

    def close(self, timeout: float = 10.0) -> None:
        """Stop the worker (closing the port), the publisher and the warm-up, and wait for
        them (each up to ``timeout`` s: a warm-up finishes the kernel it is compiling)."""
        self._closed.set()
        self._measured_ready.set()
        with self._lock:
            worker = self.worker
        worker.close(timeout)
        for thread in self._threads:
            if thread is not threading.current_thread():
                thread.join(timeout)

    @property
    def threads(self) -> list[threading.Thread]:
        """The threads this session started that are still alive (its worker's too)."""
        found = [*self._threads, self.worker.thread]
        return [t for t in found if t.is_alive()]

    # --- actions: targets ---------------------------------------------------------------
    def set_target(self, xyz_mm: Sequence[float], rpy_deg: Sequence[float] | None = None,
                   automatic: bool | None = None) -> None:
        with self._lock:
            self.inputs.target_mm = [float(v) for v in xyz_mm]
            if rpy_deg is not None:
                self.inputs.rpy_deg = [float(v) for v in rpy_deg]
            if automatic is not None:
                self.inputs.automatic = automatic
        self._changed("target")

    def calculate(self) -> bool:
        """IK of the typed target: every solution, the nearest in-limits one selected, and
        the move to it planned. False (and a message saying why) when there is none."""
        with self._lock, self.busy("calculating"):
            rpy = None if self.inputs.automatic else self.inputs.rpy_deg
            try:
                result = operations.inverse(self.robot, self.inputs.target_mm, rpy, True,
                                            self._user(self._start()))
            except ArmlabError as exc:
                self.solutions, self.selected, self.plan = [], None, None
                self._changed("solutions", "plan")
                self._say(str(exc), "error")
                return False
            self.solutions = result.solutions or []
            best = operations.joints_from_user(self.robot, result.q)
            self.selected = self._index_of(best)
            self._command(best)
            err = result.orientation_error_deg
            note = f" (orientation off by {err:.2f}°: this arm cannot take it)" if err > 0.01 \
                else ""
            valid = sum(1 for s in self.solutions if s.within_limits)
            self._say_with_plan(f"{valid} of {len(self.solutions)} solutions respect the "
                                f"limits; selected {self._branch()}{note}")
        self._changed("solutions")
        return True

    def _index_of(self, q: FloatArray) -> int | None:
        for i, s in enumerate(self.solutions):
            if np.allclose(operations.joints_from_user(self.robot, s.q), q, atol=1e-9):
                return i
        return None

    def _branch(self) -> str:
        if self.selected is None:
            return "the nearest solution"
        return f"solution {self.selected + 1} ({self.solutions[self.selected].branch})"

    def select(self, index: int) -> bool:
        """Choose solution ``index``; one outside the limits is refused with a message."""
        with self._lock:
            if not 0 <= index < len(self.solutions):
                self._say(f"no solution {index + 1}", "error")
                return False
            s = self.solutions[index]
            if not s.within_limits:
                self._say(f"solution {index + 1} ({s.branch}) is outside the joint "
                          "limits; choose one marked ok", "error")
                return False
            self.selected = index
            self._command(operations.joints_from_user(self.robot, s.q))
            self._say_with_plan(f"selected {self._branch()}")
        self._changed("solutions")
        return True

    def set_joints(self, values_user: Sequence[float]) -> bool:
        """The forward-kinematics panel: the arm at these joint values (degrees, mm)."""
        with self._lock, self.busy("computing the pose"):
            try:
                report = operations.forward(self.robot, list(values_user))
            except ArmlabError as exc:
                self._say(str(exc), "error")
                return False
            if report.outside_limits:
                self._say(f"outside the limits: {', '.join(report.outside_limits)}",
                          "error")
                return False
            self.solutions, self.selected = [], None
            self._command(operations.joints_from_user(self.robot, values_user))
            p = report.tool
            self._say_with_plan(f"tool at {_fmt(p.xyz)} mm, rpy {_fmt(p.rpy)}°")
        self._changed("solutions")
        return True

    def preview(self, xyz_mm: Sequence[float]) -> bool:
        """The gizmo: live IK of a dragged target (the current orientation mode), shown as
        the commanded arm; planned like a calculated target."""
        self.set_target(xyz_mm)
        return self.calculate()

    def named_pose(self, name: str) -> None:
        """Initial position (``home``) or Rest position (``rest``): planned and, with the
        port open, moved to."""
        with self._lock:
            self.solutions, self.selected = [], None
            self._command(self.robot.pose(name))
        self._changed("solutions")
        if self.connected:
            self.move()

    def clear(self) -> None:
        with self._lock:
            self.solutions, self.selected, self.plan = [], None, None
            self.commanded = (self.measured if self.measured is not None
                              else self.robot.home).copy()
        self._changed("solutions", "commanded", "plan")
        self._say("")

    def set_period(self, period: float) -> None:
        with self._lock:
            self.inputs.period = float(period)
            if self.plan is not None:
                self._command(self.commanded)
                self._say_with_plan(f"period {period:g} s")

    def set_gripper(self, aperture_mm: float) -> None:
        with self._lock:
            self.inputs.gripper_mm = float(aperture_mm)
            aperture = float(units.length_from_user(aperture_mm))
            if self.robot.model.gripper is None:
                self._say(f"{self.robot.name} has no gripper", "error")
                return
            try:
                self.robot.model.gripper.angle_for_aperture(aperture)
            except ArmlabError as exc:
                self._say(str(exc), "error")
                return
        if self.connected:
            self.worker.gripper(aperture)

    def move(self) -> bool:
        """Send the planned move to the worker (the button is enabled only when it can)."""
        with self._lock:
            if not self.connected:
                self._say("the port is closed: open it to move the arm", "error")
                return False
            if self.moving:
                self._say("a move is running: wait, or stop it", "error")
                return False
            if self.plan is None:
                self._say("nothing to move to: calculate a target first", "error")
                return False
            start, tolerance = self._start(), self.worker.tolerance
            if tolerance is None:                  # the port closed meanwhile
                self._say("the port is closed: open it to move the arm", "error")
                return False
            # the driver refuses a motion that does not start where the arm is (within
            # its tolerance); a planned move is planned again from the arm well before
            if np.any(np.abs(self.plan.q[0] - start) > 0.5 * tolerance):
                if self._given_plan:
                    self._say("the arm is not at the start of the given motion: move it "
                              "there first", "error")
                    return False
                self._command(self.commanded)      # the arm moved since: plan again
            if self.plan is None:
                return False
            self.moving = True
            plan = self.plan
            self.sent = np.array(plan.q[-1])
        self._changed("moving", "sent")
        self.worker.follow(plan)
        return True

    # --- planning -----------------------------------------------------------------------
    def _start(self) -> FloatArray:
        measured = self.measured
        q = measured if measured is not None else self.robot.home
        return np.asarray(np.clip(np.where(np.isnan(q), self.commanded, q),
                                  self.robot.lower, self.robot.upper))

    def _command(self, q: FloatArray) -> None:
        """Show ``q`` as the commanded arm and plan the move there; a plan that had to be
        stretched or failed leaves a note for the next message (:meth:`_say_with_plan`)."""
        self.commanded = np.array(q, dtype=float)
        self._plan_note = None
        self._given_plan = False
        try:
            plan = point_to_point(self.robot, self._start(), self.commanded,
                                  self.inputs.period, profile="quartic-blend", fit=True)
        except ArmlabError as exc:
            self.plan = None
            self._plan_note = Message(f"no move planned: {exc}", "error")
        else:
            self.plan = plan
            if plan.fitted:
                self._plan_note = Message(
                    f"period {self.inputs.period:g} s is too short for the servos: the "
                    f"move is stretched to {plan.duration:.2f} s", "warning")
        self._changed("commanded", "plan")

    def _say_with_plan(self, text: str) -> None:
        note = self._plan_note
        if note is None:
            self._say(text)
        else:
            self._say(f"{text}; {note.text}", note.kind)

    def set_plan(self, motion: Motion) -> bool:
        """Make ``motion`` (any motion of this arm: a Cartesian line, samples read from a
        file) the planned move: commanded at its end, plotted, and sent by :meth:`move`
        once the arm is at its start. False (and a message why) when it does not fit."""
        with self._lock:
            try:
                plan = SampledMotion.of(motion, self.robot.model)
            except ArmlabError as exc:
                self._say(str(exc), "error")
                return False
            self.solutions, self.selected = [], None
            self.commanded = plan.q[-1].copy()
            self.plan, self._given_plan, self._plan_note = plan, True, None
        self._changed("solutions", "commanded", "plan")
        self._say(f"planned {plan.source}: {plan.t.size} samples over {plan.duration:.2f} s")
        return True

    def plot_data(self) -> PlotData | None:
        """The planned move's samples in user units (None: no plan)."""
        plan = self.plan
        if plan is None:
            return None
        prismatic = plan.prismatic
        return PlotData(np.asarray(plan.t), units.joints_to_user(plan.q, prismatic),
                        units.joints_to_user(plan.qd, prismatic),
                        units.joints_to_user(plan.qdd, prismatic), self.joint_labels)

    def tracking_data(self) -> TrackingData | None:
        """Measured − commanded (q − q_ref, as :class:`armlab.control.Tracking` has it) at
        each joint reading since the last move started (the
        commanded value: the move's sample at the reading's time, its last one after it
        ends), in user units; None before any move."""
        with self._measured_lock:
            track = self._track
            if track is None or not track.t:
                return None
            t, q = np.array(track.t), np.array(track.q)
        m = track.motion
        since = t - track.start
        reference = np.column_stack([np.interp(since, m.t - m.t[0], m.q[:, j])
                                     for j in range(m.n)])
        return TrackingData(since, units.joints_to_user(q - reference, m.prismatic),
                            self.joint_labels)

    def _publish_measured(self) -> None:
        """Tell the listeners about the latest measured pose, on a thread of its own,
        until the session closes."""
        while True:
            self._measured_ready.wait()
            if self._closed.is_set():
                return
            self._measured_ready.clear()
            with self._lock:
                self._changed("measured")

    # --- the worker's events (its thread) -----------------------------------------------
    def _on_worker(self, generation: int, event: Event) -> None:
        if generation != self._generation:
            if isinstance(event, RecordEnded):  # a replaced worker's recording: kept
                with self._lock:
                    self._record_ended(event)
            return                              # a replaced worker's farewell
        if isinstance(event, Measured):
            # the bus thread only drops the pose off: drawing it is not its business
            with self._measured_lock:
                self.measured = np.array(event.q, dtype=float)
                if self._track is not None:
                    self._track.add(event.t, self.measured)
            self._measured_ready.set()
            return
        if isinstance(event, Moving):
            with self._measured_lock:
                self._track = _Track(event.motion, event.start)
            return
        with self._lock:
            if generation == self._generation:      # checked again: set_robot may have run
                self._on_event(event)

    def _on_event(self, event: Event) -> None:
        match event:
            case Connected(url=url):
                self.connected_url = url
                self._reopening = False
                self._opening = False
                self.settled.set()
                self._ready_changed()
                self._changed("connection")
                note = latency_warning(url)     # a 16 ms FTDI latency timer: say so
                if note:
                    self._say(note, "warning")
                elif self.message.text.startswith("opening "):   # never over a newer result
                    self._say(f"port open: {url}")
            case Disconnected(reason=reason):
                self.connected_url = None
                self.moving, self._moving_job = False, None
                with self._measured_lock:
                    self.measured = None        # nothing is read from a closed port
                self._changed("connection", "moving", "measured")
                if reason is None and self._reopening:
                    return                      # closed to open again: "opening …" stands
                self._say("port closed" + (f": {reason}" if reason else ""),
                          "error" if reason else "info")
            # a move's end: its result is the message before ``moving`` falls, so a
            # reader that sees the arm stopped reads why
            case Done(report=report):
                self.last_report = report
                self._say(("arrived: " if report.arrived else "did not arrive: ")
                          + report.summary(), "info" if report.arrived else "warning")
                self._stopped()
            case Cancelled():
                self._say("stopped before the move started: the arm holds where it is",
                          "warning")
                self._stopped()
            case Stopped(text=text):         # the move that STOP ended: no failure
                self._say(text, "warning")
                self._stopped()
            case RecordStarted(path=path):
                if str(self.recording) == path:
                    self.recording_started = True
                    self._changed("recording")
                    self._say(f"recording to {path}")
            case RecordEnded() as ended:
                self._record_ended(ended)
            case JobFailed(job=job, text=text):
                self._say(text, "error")
                if job == "record":         # the recording did not start: the toggle off
                    self.recording, self.recording_started = None, False
                    self._changed("recording")
                # other jobs' errors leave a running move alone
                if job == "follow" or (job == self._moving_job and job is not None):
                    self.moving, self._moving_job = False, None
                    self._changed("moving")
                if job == "connect":        # the port is not connected: say why, once
                    self._reopening = False
                    self._opening = False
                    self.port_error = text
                    self.settled.set()
                    self._ready_changed()
                    self._changed("connection")

    def _stopped(self) -> None:
        self.moving = False
        self._changed("moving")

    # --- recording ----------------------------------------------------------------------
    def set_recording(self, on: bool) -> bool:
        """The Record toggle (module docstring). False (and a message why) when it
        cannot go on: the port is closed."""
        with self._lock:
            if on == (self.recording is not None):
                return True
            if on and not self.connected:
                self._say("the port is closed: open it to record", "error")
                self._changed("recording")          # the toggle shown off again
                return False
            if on:
                self.recording = self._new_recording_path()
                self.worker.record(self.recording, self.record_options)
                self._say(f"starting a recording in {self.recording} …")
            else:
                self.recording, self.recording_started = None, False
                self.worker.stop_recording()        # its summary follows
            self._changed("recording")
        return True

    def _new_recording_path(self) -> Path:
        """``record_dir/ROBOT-YYYYMMDDTHHMMSSZ`` (UTC now), ``-2``, ``-3`` … when taken."""
        name = re.sub(r"[^A-Za-z0-9_-]", "_", self.robot.name)
        base = f"{name}-{datetime.now(UTC):%Y%m%dT%H%M%SZ}"
        path, k = self.record_dir / base, 1
        while path.exists() or path.is_symlink():
            k += 1
            path = self.record_dir / f"{base}-{k}"
        return path

    def _record_ended(self, ended: RecordEnded) -> None:
        """A recording closed (under the lock): its summary said and kept."""
        self.recorded.append(ended.summary)
        self._changed("recorded")
        if str(self.recording) == ended.path:
            self.recording, self.recording_started = None, False
            self._changed("recording")
        if ended.error is not None:
            held = ("; the move stopped and the arm holds where it is"
                    if ended.move_stopped else "")
            self._say(f"recording stopped early: {ended.summary}{held}", "error")
        elif ended.with_port:
            self._say(f"the recording closed with the port: {ended.summary}")
        else:
            self._say(ended.summary)


def _fmt(values: Sequence[float]) -> str:
    return ", ".join(f"{v:.1f}" for v in values)


def _record_dir(path: Path | str) -> Path:
    """The recordings' folder, absolute; one that is a file: InputError."""
    folder = Path(path).absolute()
    if folder.exists() and not folder.is_dir():
        raise InputError(f"--record-dir {folder}: not a directory (the folder the "
                         "recordings go in)")
    return folder


def with_payload(url: str, kg: float) -> str:
    """The ``sim://`` URL ``url`` with its ``payload`` option set to ``kg`` (0: none)."""
    base, _, query = url.partition("?")
    options = [o for o in query.split("&") if o and not o.startswith("payload=")]
    if kg > 0:
        options.append(f"payload={kg:.12g}")
    return base + ("?" + "&".join(options) if options else "")

"""The lab GUI on viser: :func:`serve_gui` shows a :class:`~armlab.app.gui.session.Session`
in the browser and wires its controls to the session's actions.

Threads. viser runs a browser's callbacks on its thread pool, and a value assigned from
Python fires the same callbacks at once, on the assigning thread (``client_id`` None: the
program, always obeyed). The session's listeners run on the caller's thread or on the bus
worker's. The view takes its lock only to show the session (never while calling one of the
session's actions, which hold the session's lock while they notify: one lock order), and
marks the values it shows as its own (``_quiet``) so showing them fires no action.

What a tab sends is checked first (:mod:`.widgets`: finite numbers in range, one of the
options) against the view's own record of each control; a refused value is set back and
the message says why, in one line. A failure of ours is logged in one line on
``armlab.gui`` (:mod:`.server` guards the web server itself: same-origin websockets, no
share tunnel).

A typed number (:func:`.widgets.typed`) that is empty, not a number or out of range is
not sent on: the note under its field says why in one line, and Calculate or Apply FK
says which field to fix. Until the session is ready (its arm's kernels compiled, the
port's opening settled) every control is disabled and the status says "starting"; an
action that arrives meanwhile (viser delivers events from disabled controls too) is
checked at once and queued until the session is ready (:meth:`Session.when_ready`).

One tab controls, the others watch: the first browser tab to connect, or the one that
presses "Take control", is the controller; an event from any other tab is ignored and its
control set back, and that tab reads "watching — another tab has control".
"""

from __future__ import annotations

import contextlib
import sys
import threading
import time
import webbrowser
from collections.abc import Callable, Iterator, Sequence
from typing import Any, ClassVar, Protocol, TypeVar

import numpy as np
import viser
from numpy.typing import NDArray

from armlab import units
from armlab.app.gui import widgets
from armlab.app.gui.diagnostics import DiagnosticsTab
from armlab.app.gui.jog import JogTab
from armlab.app.gui.panels import (
    ORIENTATIONS,
    PERIOD_RANGE,
    PORT_ACTIONS,
    POSES,
    Panels,
    assign,
    solution_option,
)
from armlab.app.gui.program import ProgramTab
from armlab.app.gui.replaying import ReplayTab
from armlab.app.gui.scene import ArmScene
from armlab.app.gui.server import LOG, GuiServer, open_server
from armlab.app.gui.session import PAYLOAD_RANGE, Session
from armlab.app.gui.teach import TeachTab
from armlab.checks import quote
from armlab.errors import ArmlabError
from armlab.robot import Robot
from armlab.trajectory import sample_workspace

__all__ = ["BENCH", "WATCHING", "BenchTab", "GuiApp", "serve_gui"]

WATCHING = "watching — another tab has control"
CONTROLLING = "this tab controls the arm"
WORKSPACE_SAMPLES = 100_000
PREVIEW_PERIOD = 0.15         # s between live IK previews while the gizmo is dragged
READOUT_PERIOD = 0.2          # s between joint-table refreshes from measured joints



class BenchTab(Protocol):
    """A bench tool's tab (diagnostics, programs, teach, jog, replay), in its own module:
    ``Tab(app, tab)`` adds its controls inside ``tab`` (a tab of the bench panel),
    wiring them through :meth:`GuiApp.guard`; the app then calls :meth:`on_session`
    with what the session says changed (its lock held, values assigned quietly) and
    :meth:`rebuild` when the robot changes."""

    TITLE: ClassVar[str]
    ICON: ClassVar[viser.IconName]

    def __init__(self, app: GuiApp, tab: viser.GuiTabHandle) -> None: ...
    def on_session(self, what: str) -> None: ...
    def rebuild(self) -> None: ...


#: the bench tools' tabs, in the order shown
BENCH: tuple[type[BenchTab], ...] = (DiagnosticsTab, ProgramTab, TeachTab, JogTab, ReplayTab)


class _Event(Protocol):
    """What the view reads of a viser event: a control's, or the gizmo's."""

    @property
    def client(self) -> viser.ClientHandle | None: ...
    @property
    def client_id(self) -> int | None: ...
    @property
    def target(self) -> object: ...


E = TypeVar("E", bound=_Event)
T = TypeVar("T")


def _name(control: object) -> str:
    """A control's label without its unit ("X (mm)" -> "X")."""
    label = str(getattr(control, "label", None) or type(control).__name__)
    return label.split(" (")[0]


def serve_gui(session: Session, *, host: str = "127.0.0.1", port: int = 8080,
              open_browser: bool = True, allow_origins: Sequence[str] = ()) -> GuiApp:
    """Serve the GUI for ``session`` on ``host:port`` (0: any free port, then
    :attr:`GuiApp.url` is the one bound) and open the browser when asked. Websockets
    from the page's own origin and ``allow_origins`` only (:func:`.server.open_server`);
    InputError when the host or the port cannot be served."""
    server = open_server(host, port, allow_origins)
    app = GuiApp(session, server)
    if open_browser:
        webbrowser.open(app.url)
    return app


class GuiApp:
    """The GUI of one session on one viser server: :attr:`panels` (the controls),
    :attr:`scene` (the 3D view), :attr:`controller` (the client id of the controlling
    tab, None before any tab connects)."""

    def __init__(self, session: Session, server: GuiServer):
        self.session = session
        self.server = server
        host = server.get_host()
        host = "127.0.0.1" if host in ("", "0.0.0.0") else f"[{host}]" if ":" in host else host
        self.url = f"http://{host}:{server.get_port()}"
        self.controller: int | None = None
        self.refused = 0                             # events ignored from watching tabs
        self._stopped = False
        self._lock = threading.RLock()
        self._local = threading.local()
        self._accepted: dict[int, object] = {}       # id(handle) -> last value obeyed
        self._checks: dict[int, widgets.Check] = {}  # id(handle) -> what it may send
        self._fields: dict[int, widgets.Check] = {}  # id(typed field) -> its number's check
        self._field_errors: dict[int, str] = {}      # id(typed field) -> what is wrong
        self._tabs: dict[int, tuple[viser.GuiMarkdownHandle, viser.GuiButtonHandle]] = {}
        self._warned: dict[int, float] = {}
        self._dragging = False
        self._last_preview = 0.0
        self._last_readout = 0.0
        self._cloud_robot: str | None = None
        self._sampling = False
        self._drawn_measured: NDArray[np.float64] | None = None
        server.gui.configure_theme(control_width="large", dark_mode=False,
                                   show_share_button=False, show_logo=False)
        server.gui.main_panel.dock_right()
        server.gui.main_panel.set_width(500)
        with self._lock:
            self.panels = Panels(server, session)
            self.panels.status_panel.dock_left()
            self.panels.status_panel.set_width(400)
            self.panels.plots_panel.dock_below(self.panels.status_panel)
            self.scene = ArmScene(server, session.link_shapes(), self._target_m(),
                                  self._control(self._on_drag))
            self._drawn = session.robot
            self._wire()
            self.bench: list[BenchTab] = [
                tab(self, self.panels.bench_tab(tab.TITLE, tab.ICON)) for tab in BENCH]
        session.subscribe(self._on_session)
        with self._lock:
            self._rebuild()      # after subscribing: nothing the session says is missed
        server.on_client_connect(self._on_connect)
        server.on_client_disconnect(self._on_disconnect)

    @property
    def stopped(self) -> bool:
        """:meth:`stop` was called (a bench tab's own thread ends then)."""
        return self._stopped

    def stop(self) -> None:
        """Stop serving (the session stays: the caller closes it)."""
        self._stopped = True
        self.session.unsubscribe(self._on_session)
        with contextlib.redirect_stdout(sys.stderr):
            self.server.stop()

    # --- the guard: who may act ---------------------------------------------------------
    @contextlib.contextmanager
    def _quiet(self) -> Iterator[None]:
        """Values assigned inside show the session; they are not the user's."""
        before = getattr(self._local, "quiet", False)
        self._local.quiet = True
        try:
            yield
        finally:
            self._local.quiet = before

    def _control(self, action: Callable[[E], object]) -> Callable[[E], None]:
        """``action(event)`` for the controlling tab (or the program); any other tab's
        event is set back."""
        def callback(event: E) -> None:
            target = event.target
            if getattr(self._local, "quiet", False):
                self._remember(target)
                self._field_errors.pop(id(target), None)    # the session's value
                return
            self._connecting(event)
            if event.client_id is not None and event.client_id != self.controller:
                self.refused += 1
                self._refuse(event)
                return
            # starting while the session is, or while the view still shows it (the
            # session's readiness flips before its listeners have enabled the controls)
            starting = not self.session.ready or self.panels.starting is not None
            if getattr(target, "disabled", False) and not starting:   # viser delivers
                self._refuse_disabled(event)                           # their clicks too
                return
            if not self._accept(event):
                return
            if starting:
                self.session.when_ready(_name(target), lambda: self._perform(action, event))
                return
            self._perform(action, event)
        return callback

    def _refuse_disabled(self, event: _Event) -> None:
        """An event of a disabled control is set back; a value no control of ours sends
        (a tab's own message) says why, as it would on an enabled control."""
        try:
            self._check(event.target)
        except ArmlabError as exc:
            self._refuse(event, notify=False)
            self.session.say(str(exc), "error")
            return
        self._refuse(event, notify=False)

    def _connecting(self, event: _Event) -> None:
        """A tab's event can come before viser has run our connect callback for it: its
        connection is handled first (or the tab would be taken for a watcher)."""
        client = event.client
        if client is not None and client.client_id not in self._tabs:
            self._on_connect(client)

    def _accept(self, event: _Event) -> bool:
        """Check what ``event``'s control sent: a typed field's error is its note, any
        other control's refusal sets it back and says why."""
        target = event.target
        field = self._fields.get(id(target))
        if field is not None:
            value = getattr(target, "value", None)
            try:
                field(value)
            except ArmlabError as exc:
                if not isinstance(value, str):     # no field of ours sends that: set back
                    self._refuse(event, notify=False)
                    self.session.say(str(exc), "error")
                    return False
                self._field_errors[id(target)] = str(exc)
                with self._lock:
                    self.panels.show_field(target, str(exc), self._keeps(target))
                return False
            self._field_errors.pop(id(target), None)
            with self._lock:
                self.panels.show_field(target, None)
        try:
            self._check(target)
        except ArmlabError as exc:      # no control of ours sends that: set it back
            self._refuse(event, notify=False)
            self.session.say(str(exc), "error")
            return False
        self._remember(target)
        return True

    def _keeps(self, field: object) -> str:
        kept = self._accepted.get(id(field))
        return ("" if kept is None else
                f"{_name(field)} keeps its last valid value, {kept}, until this is fixed")

    def _perform(self, action: Callable[[E], object], event: E) -> None:
        try:
            action(event)
        except Exception as exc:    # a bug must not leave the user without a word
            LOG.error("armlab gui: internal error: %s: %s", type(exc).__name__,
                      quote(str(exc)))
            self.session.say(f"internal error ({type(exc).__name__}); the terminal has a "
                             "line about it", "error")

    def field_error(self, *fields: object) -> str | None:
        """The first of ``fields`` whose entry is wrong: what is wrong (None: none is)."""
        for field in fields:
            error = self._field_errors.get(id(field))
            if error is not None:
                return error
        return None

    def _fields_ok(self, action: str, *fields: object) -> bool:
        """False (and the message says which field to fix) when one of ``fields`` is wrong."""
        error = self.field_error(*fields)
        if error is not None:
            self.session.say(f"{action} not done: {error}", "error")
        return error is None

    def guard(self, action: Callable[[E], object]) -> Callable[[E], None]:
        """The callback to give a bench tab's control: ``action(event)`` for the
        controlling tab only, after the control's check (:meth:`accepts`); a watching
        tab's event is set back, a failure of ours is one line."""
        return self._control(action)

    def typed(self, label: str, value: float, unit: str, lo: float, hi: float,
              hint: str = "") -> viser.GuiTextHandle:
        """A typed number for a bench tab (made inside its ``with tab:``), as the main
        panels' are: a text field whose entry, when empty, not a number or outside
        ``lo..hi`` (user units, ``unit``), says so in a note under it and is not obeyed;
        :meth:`number` reads its last valid value, :meth:`field_error` what is wrong."""
        handle = self.panels.field(label, value, hint)
        self._fields[id(handle)] = widgets.typed(_name(handle), unit, lo, hi)
        self._remember(handle)
        return handle

    def number(self, handle: viser.GuiInputHandle[Any]) -> float:
        """A typed field's last valid value (user units)."""
        return self._number(handle)

    def forget(self, *handles: object) -> None:
        """Drop what the view keeps of ``handles`` (about to be removed): its records are
        keyed by ``id()``, which a control made later may reuse."""
        for handle in handles:
            for record in (self._accepted, self._checks, self._fields, self._field_errors):
                record.pop(id(handle), None)
            self.panels.forget(handle)

    def accepts(self, handle: object, check: widgets.Check) -> None:
        """What ``handle`` may send (:mod:`.widgets`), checked before its action runs;
        its present value is the one a refused value is set back to."""
        self._checks[id(handle)] = check
        self._remember(handle)

    def quiet(self) -> contextlib.AbstractContextManager[None]:
        """Inside, values assigned to controls show the session (no action runs)."""
        return self._quiet()

    def _check(self, target: object) -> None:
        """InputError when ``target``'s new value is not one its control may send."""
        check = self._checks.get(id(target))
        if check is not None:
            value = (target.position if isinstance(target, viser.TransformControlsHandle)
                     else getattr(target, "value", None))
            check(value)

    def _remember(self, handle: object) -> None:
        if isinstance(handle, viser.GuiInputHandle):      # buttons have nothing to undo
            self._accepted[id(handle)] = handle.value

    def _value(self, handle: viser.GuiInputHandle[T]) -> T:
        """The control's last value obeyed (a tab's refused value may still be in the
        handle while it is being set back)."""
        value = self._accepted.get(id(handle), handle.value)
        return value  # type: ignore[return-value]   # what the handle held

    def _refuse(self, event: _Event, notify: bool = True) -> None:
        target = event.target
        with self._lock, self._quiet():
            if isinstance(target, viser.TransformControlsHandle):
                self._dragging = False
                self.scene.move_target(self._target_m())
            elif id(target) in self._accepted:
                assign(target, self._accepted[id(target)])
        now = time.monotonic()
        client, client_id = event.client, event.client_id
        if notify and client is not None and client_id is not None \
                and now - self._warned.get(client_id, 0) > 3:
            self._warned[client_id] = now
            client.add_notification("Watching", "Another tab has control: press "
                                    "“Take control” to drive the arm from this one.",
                                    auto_close_seconds=4.0, color="yellow")

    # --- tabs ---------------------------------------------------------------------------
    def _on_connect(self, client: viser.ClientHandle) -> None:
        with self._lock:
            if client.client_id not in self.server.get_clients() \
                    or client.client_id in self._tabs:
                return                                   # closed already, or handled
            if self.controller is None:
                self.controller = client.client_id
            with self.panels.status_tab:
                banner = client.gui.add_markdown("", order=-2.0)
                take = client.gui.add_button("Take control", color="yellow", order=-1.0,
                                             icon=viser.Icon.STEERING_WHEEL)
            self._tabs[client.client_id] = (banner, take)
            take.on_click(lambda _: self.take_control(client.client_id))
            self._show_control()

    def _on_disconnect(self, client: viser.ClientHandle) -> None:
        with self._lock:
            self._tabs.pop(client.client_id, None)
            if self.controller == client.client_id:
                self.controller = min(self._tabs) if self._tabs else None
            self._show_control()

    @property
    def tabs(self) -> list[int]:
        """The client ids of the connected browser tabs."""
        with self._lock:
            return list(self._tabs)

    def control_text(self, client_id: int) -> str:
        """What tab ``client_id`` reads about control (it controls, or it watches)."""
        with self._lock:
            return self._tabs[client_id][0].content

    def take_control(self, client_id: int) -> None:
        """Make tab ``client_id`` the controller (its "Take control" button)."""
        with self._lock:
            self.controller = client_id
            self._show_control()

    def _show_control(self) -> None:
        connected = self.server.get_clients()
        for client_id, (banner, take) in list(self._tabs.items()):
            if client_id not in connected:
                continue                                 # closing: its disconnect follows
            mine = client_id == self.controller
            with contextlib.suppress(RuntimeError):    # the tab just closed
                banner.content = f"● **{CONTROLLING}**" if mine else f"◌ **{WATCHING}**"
                take.visible = not mine

    # --- controls -> session ------------------------------------------------------------
    def _wire(self) -> None:
        p, s = self.panels, self.session
        self._wire_checks()
        p.stop.on_click(self._control(lambda _: s.stop()))
        p.record.on_update(self._control(
            lambda _: s.set_recording(bool(self._value(p.record)))))
        p.robot.on_update(self._control(lambda _: s.set_robot(str(self._value(p.robot)))))
        p.port.on_click(self._control(self._on_port))
        for handle in (p.x, p.y, p.z, p.roll, p.pitch, p.yaw, p.orientation):
            handle.on_update(self._control(lambda _: self._set_target()))
        p.calculate.on_click(self._control(lambda _: self._calculate()))
        p.clear.on_click(self._control(lambda _: s.clear()))
        p.solution.on_update(self._control(self._on_solution))
        p.apply_fk.on_click(self._control(lambda _: self._apply_fk()))
        p.period.on_update(self._control(lambda _: s.set_period(self._number(p.period))))
        p.gripper.on_update(self._control(self._on_gripper))
        p.payload.on_update(self._control(lambda _: s.set_payload(self._number(p.payload))))
        p.move.on_click(self._control(lambda _: s.move()))
        p.go_to.on_click(self._control(
            lambda _: s.named_pose("home" if p.go_to.value == POSES[0] else "rest")))
        p.show_workspace.on_update(self._control(lambda _: self._toggle_workspace()))
        p.show_frames.on_update(self._control(lambda _: self._draw_commanded()))
        p.url.on_update(self._control(lambda _: None))     # read by Open; watchers undone
        remembered: tuple[object, ...] = (
            p.url, p.robot, p.x, p.y, p.z, p.roll, p.pitch, p.yaw, p.orientation, p.solution,
            p.period, p.gripper, p.payload, p.show_workspace, p.show_frames, p.record)
        for control in remembered:
            self._remember(control)

    def _wire_checks(self) -> None:
        """What each fixed control may send (the joints' and the gripper's follow the
        robot: :meth:`_rebuild`)."""
        p, s, c = self.panels, self.session, self._checks
        far, turn, f = widgets.TARGET_LIMIT_MM, widgets.ANGLE_LIMIT_DEG, self._fields
        for handle in (p.x, p.y, p.z):
            f[id(handle)] = widgets.typed(_name(handle), "mm", -far, far)
        for handle in (p.roll, p.pitch, p.yaw):
            f[id(handle)] = widgets.typed(_name(handle), "°", -turn, turn)
        f[id(p.period)] = widgets.typed(_name(p.period), "s", *PERIOD_RANGE)
        f[id(p.payload)] = widgets.typed(_name(p.payload), "kg", *PAYLOAD_RANGE)
        c[id(p.robot)] = widgets.choice("Robot", lambda: s.offer.names)
        c[id(p.orientation)] = widgets.choice("Orientation", lambda: ORIENTATIONS)
        c[id(p.solution)] = widgets.choice("Solution", lambda: p.solution_choices)
        c[id(p.port)] = widgets.choice("Open/close", lambda: PORT_ACTIONS)
        c[id(p.go_to)] = widgets.choice("Go to", lambda: POSES)
        c[id(p.url)] = widgets.text("URL")
        for box in (p.show_workspace, p.show_frames, p.record):
            c[id(box)] = widgets.flag(box.label)
        c[id(self.scene.gizmo)] = widgets.position("the target", far / 1000.0)

    def _number(self, handle: viser.GuiInputHandle[Any]) -> float:
        return float(self._value(handle))          # checked on the way in: finite

    def _on_port(self, event: _Event) -> None:
        if self.panels.port.value != PORT_ACTIONS[0]:
            self.session.close_port()
            return
        self.session.open_port(str(self._value(self.panels.url)))    # "": simulated

    def _set_target(self) -> None:
        p = self.panels
        if self.field_error(p.x, p.y, p.z, p.roll, p.pitch, p.yaw) is not None:
            return                   # the field's note says why; Calculate refuses
        self.session.set_target([self._number(h) for h in (p.x, p.y, p.z)],
                                [self._number(h) for h in (p.roll, p.pitch, p.yaw)],
                                automatic=self._value(p.orientation) == ORIENTATIONS[0])

    def _calculate(self) -> None:
        p = self.panels
        if not self._fields_ok("Calculate", p.x, p.y, p.z, p.roll, p.pitch, p.yaw):
            return
        self._set_target()        # the typed values, even if their own events are late
        self.session.calculate()

    def _apply_fk(self) -> None:
        joints = self.panels.joints
        if self._fields_ok("Apply FK", *joints):
            self.session.set_joints([self._number(h) for h in joints])

    def _on_solution(self, event: _Event) -> None:
        for i, s in enumerate(self.session.solutions):
            if solution_option(i, s) == self._value(self.panels.solution):
                if i != self.session.selected:
                    self.session.select(i)
                return

    def _on_gripper(self, event: _Event) -> None:
        self.session.set_gripper(self._number(self.panels.gripper))
        self._draw_commanded()

    def _on_drag(self, event: viser.TransformControlsEvent) -> None:  # checked: _control
        """The gizmo: a live IK preview while it is dragged (throttled), and at release."""
        self._dragging = event.phase != "end"
        now = time.monotonic()
        if event.phase == "start" or (event.phase == "update"
                                      and now - self._last_preview < PREVIEW_PERIOD):
            return
        self._last_preview = now
        xyz = [float(v) for v in units.length_to_user(np.asarray(event.target.position))]
        self.session.preview(xyz)

    def _toggle_workspace(self) -> None:
        on = bool(self._value(self.panels.show_workspace))
        robot = self.session.robot
        if not on or self._cloud_robot == robot.name or self._sampling:
            with self._lock:
                self.scene.show_workspace(None, on)
            return
        self._sampling = True
        self.session.say(f"sampling the {robot.name}'s workspace …")
        threading.Thread(target=self._sample_workspace, args=(robot,), daemon=True,
                         name="armlab-workspace").start()

    def _sample_workspace(self, robot: Robot) -> None:
        try:
            points = sample_workspace(robot, WORKSPACE_SAMPLES).points
        except ArmlabError as exc:
            self.session.say(str(exc), "error")
            return
        finally:
            self._sampling = False
        with self._lock:
            if robot is not self.session.robot:
                return                       # switched arms meanwhile
            self._cloud_robot = robot.name
            self.scene.show_workspace(points, bool(self._value(self.panels.show_workspace)))
        self.session.say(f"workspace: {len(points):,} reachable tool positions")

    # --- session -> view ----------------------------------------------------------------
    def _on_session(self, what: str) -> None:
        if self._stopped:
            return
        if what == "measured":
            self._on_measured()
            return
        if what == "sent":
            with self._lock:
                self.panels.show_measured(self.session)
            return
        p, s = self.panels, self.session
        with self._lock, self._quiet():
            for tab in self.bench:
                tab.on_session(what)
            if what == "robot":
                self._rebuild()
            elif what in ("target", "payload"):
                p.show_target(s)
                if not self._dragging:
                    self.scene.move_target(self._target_m())
            elif what == "solutions":
                p.show_solutions(s)
            elif what == "commanded":
                p.show_commanded(s)
                self._draw_commanded()
            elif what == "plan":
                p.show_plan(s)
            elif what in ("connection", "moving"):
                p.show_port(s)
                p.show_status(s)
                p.show_recording(s)
                if what == "connection" and not s.connected:
                    self._drawn_measured = None
                    self.scene.draw_measured(None)
            elif what == "message":
                p.show_message(s.message)
            elif what == "ready":
                p.show_ready(s)
            elif what == "busy":
                p.show_busy(s)
            elif what == "recording":
                p.show_recording(s)

    def _on_measured(self) -> None:
        s, q = self.session, self.session.measured
        with self._lock:
            if q is None:                        # the port closed: nothing measured
                self._drawn_measured = None
                self.scene.draw_measured(None)
                self.panels.show_measured(s)
                return
            if len(q) != s.robot.n:
                return
            drawn = self._drawn_measured
            if drawn is None or not np.array_equal(q, drawn):    # idle reads repeat
                self._drawn_measured = q
                self.scene.draw_measured(s.frames(q))
            now = time.monotonic()
            if now - self._last_readout >= READOUT_PERIOD or not s.moving:
                self._last_readout = now
                self.panels.show_measured(s)
                self.panels.show_tracking(s)
                with self._quiet():
                    for tab in self.bench:      # a tab's live readout (teach)
                        tab.on_session("measured")

    def _rebuild(self) -> None:
        """Everything for the session's (new) robot."""
        s, p = self.session, self.panels
        robot = s.robot
        with self._quiet():
            p.robot.options = s.offer.names
            assign(p.robot, robot.name)
            assign(p.show_workspace, False)
            self.server.gui.set_panel_label(f"armlab — {robot.model.title.split(',')[0]}")
            if robot is not self._drawn:
                self.scene.rebuild(s.link_shapes())
                self._drawn, self._cloud_robot = robot, None
            self.forget(*p.joints)
            p.rebuild_joints(s)
            for handle, joint, (lo, hi) in zip(p.joints, s.robot.joints, p.joint_ranges(s),
                                               strict=True):
                self._fields[id(handle)] = widgets.typed(
                    joint.name, "mm" if joint.prismatic else "°", lo, hi, "limits")
                handle.on_update(self._control(lambda _: None))    # read by Apply FK
                self._remember(handle)
            self._checks[id(p.gripper)] = widgets.number(p.gripper.label, 0.0,
                                                         p.gripper_max(s))
            p.rebuild_plots(s)
            p.show_all(s)
            self._draw_commanded()
            self.scene.move_target(self._target_m())
            self._drawn_measured = None
            self.scene.draw_measured(None if s.measured is None else s.frames(s.measured))
            for tab in getattr(self, "bench", ()):
                tab.rebuild()

    def _draw_commanded(self) -> None:
        s = self.session
        with self._lock:
            frames = s.frames(s.commanded)
            self.scene.draw_commanded(frames, float(units.length_from_user(
                self._number(self.panels.gripper))))
            self.scene.show_frames(frames if self._value(self.panels.show_frames) else None)

    def _target_m(self) -> NDArray[np.float64]:
        return units.length_from_user(self.session.inputs.target_mm)

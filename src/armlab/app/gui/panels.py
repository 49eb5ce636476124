"""The GUI's panels: the controls on the right (robot, port, inverse and forward kinematics,
move) and the arm's status on the left (stop, the Record toggle, state, message, joints,
plots).

:class:`Panels` builds the viser handles and shows a :class:`~armlab.app.gui.session.Session`
in them (``show_*``); what the controls *do* is wired by :mod:`armlab.app.gui.view`. Values
are shown in user units (mm, degrees) as the session gives them; joint limits and the
gripper's range go through :mod:`armlab.units`.

Typed numbers are text fields (:data:`Panels.fields`), each with a note under it that says
what is wrong with its entry (:meth:`Panels.show_field`). Until the session is ready every
control is disabled and the status says why (:meth:`Panels.show_ready`); while an action
runs the status says what it does and its button is relabelled (:meth:`Panels.show_busy`).
"""

from __future__ import annotations

import html
from collections.abc import Sequence
from typing import Any

import numpy as np
import viser
import viser.uplot

from armlab import units
from armlab.app.gui.session import PAYLOAD_RANGE, Message, Session
from armlab.app.gui.widgets import ANGLE_LIMIT_DEG, TARGET_LIMIT_MM, field_text
from armlab.app.operations import Solution

__all__ = ["BUSY_LABELS", "MESSAGE_LIMIT", "NO_SOLUTION", "ORIENTATIONS", "PERIOD_RANGE",
           "PORT_ACTIONS", "POSES", "Panels", "assign", "solution_option", "summary"]

PERIOD_RANGE = (0.1, 60.0)          # s, the period a move may be asked for
MESSAGE_LIMIT = 600                 # characters of a message shown (the rest: …)
SUMMARY_LIMIT = 140                 # characters of a message's first line (the rest: details)
#: the buttons relabelled while the session does what they started
BUSY_LABELS = {"calculating": ("calculate", "Calculate", "Calculating…"),
               "computing the pose": ("apply_fk", "Apply FK", "Applying…")}
ORIENTATIONS = ("automatic", "manual")
PORT_ACTIONS = ("Open", "Close")
POSES = ("Initial position", "Rest position")
NO_SOLUTION = "—"
PALETTE = ("#2563eb", "#dc2626", "#16a34a", "#9333ea", "#ea580c", "#0891b2")
_NOTE_STYLE = ("color:#b91c1c;font-size:0.8em;margin:-6px 0 6px 0;padding-left:7.6em;"
               "overflow-wrap:anywhere")
_MESSAGE_STYLE = {
    "info": "background:#eef2f7;color:#1f2937;border-left:4px solid #64748b",
    "warning": "background:#fff7e6;color:#7c2d12;border-left:4px solid #f59e0b",
    "error": "background:#fdecec;color:#991b1b;border-left:4px solid #dc2626",
}


def assign(handle: Any, value: object) -> None:
    """``handle.value = value``: viser's setter takes more than its getter gives (arrays
    too), which mypy reads as a read-only property: the one untyped parameter left."""
    handle.value = value


def summary(text: str) -> tuple[str, str]:
    """A message's short first line, and the rest of it ("" when it fits the line): cut
    at the first "; " within :data:`SUMMARY_LIMIT` characters, else at a word."""
    if len(text) <= SUMMARY_LIMIT:
        return text, ""
    cut = text.find("; ", 0, SUMMARY_LIMIT)
    if cut < 0:
        cut = text.rfind(" ", 0, SUMMARY_LIMIT)
    if cut <= 0:
        cut = SUMMARY_LIMIT
    return text[:cut].rstrip(";: ") + " …", text


def solution_option(index: int, solution: Solution) -> str:
    """The solution dropdown's label for solution ``index`` (0-based)."""
    return f"{index + 1} · {solution.branch}"


def _num(value: float) -> str:
    text = f"{value:.1f}"
    return "0.0" if text == "-0.0" else text


def _fmt(values: Sequence[float]) -> str:
    return ", ".join(_num(v) for v in values)


class Panels:
    """Every control and readout, for one session's robot (:meth:`rebuild_joints` and
    :meth:`rebuild_plots` for another)."""

    def __init__(self, server: viser.ViserServer, session: Session):
        self.server = server
        gui = server.gui
        #: the typed fields (id of the handle -> the note under it)
        self.notes: dict[int, viser.GuiHtmlHandle] = {}
        self.starting: str | None = session.starting
        self._wanted: dict[int, bool] = {}      # id(control) -> enabled once ready
        self.status_panel = gui.add_panel()
        self.status_tab = self.status_panel.add_tab("Arm", viser.Icon.ROBOT)
        with self.status_tab:
            self._build_status(gui)
        self.plots_panel = gui.add_panel()
        with self.plots_panel.add_tab("Planned move", viser.Icon.CHART_LINE):
            self._build_plots(gui)
        with self.plots_panel.add_tab("Tracking error", viser.Icon.WAVE_SINE):
            self._build_tracking(gui)
        self.bench_panel: viser.PanelHandle | None = None    # made with its first tab
        names = session.offer.names
        self.robot = gui.add_dropdown("Robot", names, initial_value=session.robot.name,
                                      hint="switch arms: " + ", ".join(names))
        with gui.add_folder("Port"):
            self._build_port(gui)
        with gui.add_folder("Inverse kinematics"):
            self._build_ik(gui, session)
        with gui.add_folder("Move"):
            self._build_move(gui, session)
        with gui.add_folder("Forward kinematics"):
            self.joints_group = gui.add_folder(None)
            self.joints: list[viser.GuiTextHandle] = []
            self.apply_fk = gui.add_button("Apply FK", icon=viser.Icon.ARROW_RIGHT,
                                           hint="the arm at these joint values")
            self.tool_pose = gui.add_markdown("")
        with gui.add_folder("View"):
            self.show_workspace = gui.add_checkbox(
                "Workspace cloud", False, hint="100 000 reachable tool positions")
            self.show_frames = gui.add_checkbox("DH frames", False,
                                                hint="axes at every link frame")
            gui.add_markdown("*Blue: the commanded arm; orange ghost: the measured arm. "
                             "Drag the gizmo to preview a target.*")
        self.rebuild_joints(session)
        self.rebuild_plots(session)

    def bench_tab(self, title: str, icon: viser.IconName) -> viser.GuiTabHandle:
        """A new tab of the bench panel (diagnostics, programs, teach, jog, replay), the panel
        docked below the controls on the right."""
        if self.bench_panel is None:
            self.bench_panel = self.server.gui.add_panel()
            self.bench_panel.dock_below(self.server.gui.main_panel)
        return self.bench_panel.add_tab(title, icon)

    # --- building -----------------------------------------------------------------------
    def field(self, label: str, value: float, hint: str = "") -> viser.GuiTextHandle:
        """A typed number and, under it, the note that says what is wrong with it."""
        handle = self.server.gui.add_text(label, field_text(value), hint=hint)
        self.notes[id(handle)] = self.server.gui.add_html("", visible=False)
        return handle

    def show_field(self, handle: object, error: str | None, keeps: str = "") -> None:
        """The note under a typed field: ``error`` in one line (details: the value the
        field ``keeps``), or none."""
        note = self.notes.get(id(handle))
        if note is None:
            return
        if error is None:
            note.visible = False
            note.content = ""
            return
        more = f"<details><summary>details</summary>{html.escape(keeps)}</details>" \
            if keeps else ""
        note.content = (f'<div class="armlab-field-error" role="alert" '
                        f'style="{_NOTE_STYLE}">{html.escape(error)}{more}</div>')
        note.visible = True

    def _build_status(self, gui: viser.GuiApi) -> None:
        self.stop = gui.add_button("STOP", color="red", icon=viser.Icon.HAND_STOP,
                                   hint="stop the arm now; it holds where it is")
        self.record = gui.add_checkbox(
            "Record", False, hint="record the arm (goals, joints, /tf, plans, diagnostics) to "
            "a new rosbag2 directory; untick to close it")
        self.record_state = gui.add_html("")
        self.status = gui.add_markdown("")
        self.message = gui.add_html("")
        self.readout = gui.add_markdown("")

    def _build_plots(self, gui: viser.GuiApi) -> None:
        self.plots_note = gui.add_markdown("*Calculate a target to plan a move: its "
                                           "position, velocity and acceleration show here.*")
        self.plots_group = gui.add_folder(None)
        self.plots: list[viser.GuiUplotHandle] = []

    def _build_tracking(self, gui: viser.GuiApi) -> None:
        self.tracking_note = gui.add_markdown("*Move the arm: measured − commanded, per "
                                              "joint, shows here while it moves.*")
        self.tracking_group = gui.add_folder(None)
        self.tracking: viser.GuiUplotHandle | None = None
        self._tracking_shown = (0, 0.0)      # (readings, first time) last sent

    def _build_port(self, gui: viser.GuiApi) -> None:
        self.port_state = gui.add_markdown("closed")
        self.url = gui.add_text("URL", "", hint="empty: the simulated arm (sim://ROBOT); "
                                "or /dev/ttyUSB0, socket://127.0.0.1:PORT")
        self.port = gui.add_button_group("Open/close", PORT_ACTIONS)

    def _build_ik(self, gui: viser.GuiApi, session: Session) -> None:
        x, y, z = session.inputs.target_mm
        far, turn = TARGET_LIMIT_MM, ANGLE_LIMIT_DEG
        self.x = self.field("X (mm)", x, f"the target's x, ±{far:g} mm")
        self.y = self.field("Y (mm)", y, f"the target's y, ±{far:g} mm")
        self.z = self.field("Z (mm)", z, f"the target's z, ±{far:g} mm")
        self.orientation = gui.add_dropdown(
            "Orientation", ORIENTATIONS,
            hint="automatic: the arm's own orientation (as the CLI); manual: roll, pitch, yaw")
        roll, pitch, yaw = session.inputs.rpy_deg
        reached = "; greyed in automatic mode: the orientation the arm reaches"
        self.roll = self.field("Roll (°)", roll, f"±{turn:g}°{reached}")
        self.pitch = self.field("Pitch (°)", pitch, f"±{turn:g}°{reached}")
        self.yaw = self.field("Yaw (°)", yaw, f"±{turn:g}°{reached}")
        self.calculate = gui.add_button("Calculate", icon=viser.Icon.CALCULATOR,
                                        hint="every IK solution, and the move planned")
        self.clear = gui.add_button("Clear", color="gray", icon=viser.Icon.ERASER)
        self.solutions = gui.add_markdown("")
        self.solution = gui.add_dropdown("Solution", (NO_SOLUTION,), disabled=True,
                                         hint="the solutions that respect the joint limits")
        self.solution_choices: tuple[str, ...] = (NO_SOLUTION,)    # what it may send

    def _build_move(self, gui: viser.GuiApi, session: Session) -> None:
        lo, hi = PERIOD_RANGE
        self.period = self.field("Period T (s)", session.inputs.period,
                                  f"the move's duration, {lo:g} to {hi:g} s")
        self.gripper = gui.add_slider("Gripper (mm)", 0.0, 100.0, 1.0, 0.0,
                                      hint="aperture: 0 mm = closed")
        lo, hi = PAYLOAD_RANGE
        self.payload = self.field("Payload (kg)", session.inputs.payload_kg,
                                   f"a point mass at the simulated arm's tool, {lo:g} to "
                                   f"{hi:g} kg")
        self.move = gui.add_button("Move", color="green", icon=viser.Icon.PLAYER_PLAY,
                                   disabled=True,
                                   hint="needs a valid solution and an open port")
        self.go_to = gui.add_button_group("Go to", POSES, hint="initial: all joints zero; "
                                          "rest: a parked pose safe for power-off")

    @staticmethod
    def joint_ranges(session: Session) -> list[tuple[float, float]]:
        """Each joint's limits in user units (degrees, mm), as its number shows them."""
        robot = session.robot
        lower = units.joints_to_user(robot.lower, robot.model.prismatic)
        upper = units.joints_to_user(robot.upper, robot.model.prismatic)
        return [(round(float(lo), 3), round(float(hi), 3))
                for lo, hi in zip(lower, upper, strict=True)]

    @staticmethod
    def gripper_max(session: Session) -> float:
        """The gripper slider's top (mm): the largest aperture, 100 without a gripper."""
        gripper = session.robot.model.gripper
        return 100.0 if gripper is None else float(units.length_to_user(
            gripper.max_aperture))

    def rebuild_joints(self, session: Session) -> None:
        """One number per joint (degrees; mm for a prismatic joint), within its limits."""
        for handle in self.joints:
            handle.remove()
            self.notes.pop(id(handle)).remove()
        values = session.commanded_user()
        with self.joints_group:
            self.joints = [
                self.field(label, value, f"{lo:g} to {hi:g}")
                for label, value, (lo, hi) in zip(session.joint_labels, values,
                                                  self.joint_ranges(session), strict=True)]
        self._enable(self.gripper, session.robot.model.gripper is not None)
        self.gripper.max = self.gripper_max(session)
        assign(self.gripper, min(session.inputs.gripper_mm, self.gripper.max))

    def rebuild_plots(self, session: Session) -> None:
        """Position, velocity and acceleration of the planned move, one line per joint."""
        for plot in self.plots:
            plot.remove()
        labels = session.joint_labels
        series = [viser.uplot.Series(label="t (s)")]
        series += [viser.uplot.Series(label=label, stroke=PALETTE[i % len(PALETTE)], width=1.5)
                   for i, label in enumerate(labels)]
        empty = tuple(np.zeros(2) for _ in range(len(labels) + 1))
        with self.plots_group:
            self.plots = [
                self.server.gui.add_uplot(empty, tuple(series), title=title, height=170,
                                          scales={"x": {"time": False}},
                                          legend={"live": False}, visible=False)
                for title in ("Position (°, mm)", "Velocity (°/s, mm/s)",
                              "Acceleration (°/s², mm/s²)")]
        if self.tracking is not None:
            self.tracking.remove()
        self._tracking_shown = (0, 0.0)
        with self.tracking_group:
            self.tracking = self.server.gui.add_uplot(
                empty, tuple(series), title="Measured − commanded (°, mm)", height=240,
                scales={"x": {"time": False}}, legend={"live": False}, visible=False)
        self.show_plan(session)
        self.show_tracking(session)

    # --- showing the session ------------------------------------------------------------
    def show_all(self, session: Session) -> None:
        assign(self.robot, session.robot.name)
        for show in (self.show_target, self.show_solutions, self.show_commanded,
                     self.show_plan, self.show_port, self.show_measured, self.show_ready,
                     self.show_busy, self.show_recording):
            show(session)
        self.show_message(session.message)

    def controls(self) -> list[Any]:
        """Every control a starting session disables: STOP stays enabled, and viser's
        button groups (Open/close, Go to) cannot be disabled (their clicks wait)."""
        return [self.robot, self.url, self.x, self.y, self.z, self.orientation, self.roll,
                self.pitch, self.yaw, self.calculate, self.clear, self.solution, self.period,
                self.gripper, self.payload, self.move, *self.joints, self.apply_fk,
                self.show_workspace, self.show_frames, self.record]

    def forget(self, handle: object) -> None:
        """Drop what the panels keep of ``handle`` (about to be removed; keyed by
        ``id()``, which a later control may reuse)."""
        self._wanted.pop(id(handle), None)

    def _enable(self, handle: Any, wanted: bool) -> None:
        """``handle`` enabled when ``wanted`` and the session is ready."""
        self._wanted[id(handle)] = wanted
        handle.disabled = self.starting is not None or not wanted

    def show_ready(self, session: Session) -> None:
        """Every control disabled while the session starts; as the session has them once
        it is ready."""
        self.starting = session.starting
        for handle in self.controls():
            self._enable(handle, self._wanted.get(id(handle), not handle.disabled))
        self.show_status(session)

    def show_busy(self, session: Session) -> None:
        """What the session does, in the status; the button that started it relabelled
        and disabled until it is done."""
        busy = session.busy_with
        for what, (name, label, busy_label) in BUSY_LABELS.items():
            button = getattr(self, name)
            button.label = busy_label if busy == what else label
            self._enable(button, busy != what)
        self.show_status(session)

    def show_status(self, session: Session) -> None:
        busy = session.busy_with
        state = (f"{session.starting}…" if session.starting else
                 f"busy: {busy}…" if busy else "moving…" if session.moving else "idle")
        port = (f"port open: {session.connected_url}" if session.connected
                else "not connected" if session.port_error else "port closed")
        self.status.content = f"**{session.robot.model.title}**  \n{port} · **{state}**"

    def show_port(self, session: Session) -> None:
        self.port_state.content = (
            f"**open**: {session.connected_url}" if session.connected
            else f"**not connected**: {session.port_error}" if session.port_error
            else "**closed**")
        self._enable(self.move, session.can_move)

    def show_recording(self, session: Session) -> None:
        """The Record toggle as the session has it (enabled with the port open or a
        recording on) and, beside it, where it records."""
        path = session.recording
        assign(self.record, path is not None)
        self._enable(self.record, session.connected or path is not None)
        where = "" if path is None else html.escape(str(path))
        self.record_state.content = (
            "" if path is None else
            f'<div style="font-size:0.85em;overflow-wrap:anywhere"><span style="color:'
            f'#dc2626">●</span> <b>recording</b> to <code>{where}</code></div>'
            if session.recording_started else
            f'<div style="font-size:0.85em;overflow-wrap:anywhere">starting a recording '
            f'in <code>{where}</code> …</div>')

    def show_target(self, session: Session) -> None:
        inputs = session.inputs
        for handle, value in zip((self.x, self.y, self.z), inputs.target_mm, strict=True):
            self._show_number(handle, value)
        self.show_orientation(session)
        assign(self.orientation, ORIENTATIONS[0] if inputs.automatic else ORIENTATIONS[1])
        self._show_number(self.period, inputs.period)
        self._show_number(self.payload, inputs.payload_kg)
        self._enable(self.payload, session.simulated)

    def show_orientation(self, session: Session) -> None:
        """Roll, pitch, yaw: typed in manual mode; greyed in automatic mode, showing the
        orientation the arm reaches at the commanded joints."""
        inputs = session.inputs
        rpy = session.tool_pose(session.commanded).rpy if inputs.automatic else inputs.rpy_deg
        for handle, value in zip((self.roll, self.pitch, self.yaw), rpy, strict=True):
            self._show_number(handle, value)
            self._enable(handle, not inputs.automatic)

    def _show_number(self, handle: Any, value: float) -> None:
        """A typed field showing the session's value (its note cleared)."""
        assign(handle, field_text(value))
        self.show_field(handle, None)

    def show_solutions(self, session: Session) -> None:
        solutions = session.solutions
        if not solutions:
            self.solutions.content = ""
            self.solution_choices = (NO_SOLUTION,)
            self.solution.options = self.solution_choices
            self._enable(self.solution, False)
            return
        unit = "mm, °" if any(session.robot.model.prismatic) else "°"
        errors = any(s.orientation_error_deg > 0.005 for s in solutions)
        rows = ["| # | branch | joints (" + unit + ") | limits |" + (" orient. err |" if errors
                                                                      else ""),
                "|:-:|:--|:--|:--|" + ("--:|" if errors else "")]
        for i, s in enumerate(solutions):
            mark = "▶ " if i == session.selected else ""
            ok = "✓ ok" if s.within_limits else \
                f"✗ outside: {', '.join(session.outside_limits(s.q))}"
            note = ", singular" if s.singular else ""
            err = f" {s.orientation_error_deg:.2f}° |" if errors else ""
            rows.append(f"| {mark}{i + 1} | {s.branch} | {_fmt(s.q)} | {ok}{note} |{err}")
        self.solutions.content = "\n".join(rows)
        valid = [solution_option(i, s) for i, s in enumerate(solutions) if s.within_limits]
        self.solution_choices = tuple(valid) or (NO_SOLUTION,)
        self.solution.options = self.solution_choices
        self._enable(self.solution, bool(valid))
        if session.selected is not None and solutions[session.selected].within_limits:
            assign(self.solution, solution_option(session.selected,
                                                  solutions[session.selected]))

    def show_commanded(self, session: Session) -> None:
        for handle, value in zip(self.joints, session.commanded_user(), strict=True):
            self._show_number(handle, value)
        pose = session.tool_pose(session.commanded)
        self.tool_pose.content = (f"Tool at **{_fmt(pose.xyz)}** mm,  \n"
                                  f"roll-pitch-yaw **{_fmt(pose.rpy)}**°")
        if session.inputs.automatic:
            self.show_orientation(session)
        self.show_measured(session)

    def show_plan(self, session: Session) -> None:
        self._enable(self.move, session.can_move)
        data = session.plot_data()
        self.plots_note.visible = data is None
        series = (None,) * 3 if data is None else (data.q, data.qd, data.qdd)
        for plot, values in zip(self.plots, series, strict=True):
            if data is None or values is None:
                plot.visible = False
                continue
            plot.data = (np.asarray(data.t, dtype=float),
                         *(values[:, j] for j in range(values.shape[1])))
            plot.visible = True

    def show_tracking(self, session: Session) -> None:
        """The tracking error since the last move started, one line per joint (sent
        again only when a reading was added)."""
        data = session.tracking_data()
        self.tracking_note.visible = data is None
        if self.tracking is None:
            return
        if data is None:
            self.tracking.visible = False
            self._tracking_shown = (0, 0.0)
            return
        shown = (data.t.size, float(data.t[0]))
        if shown == self._tracking_shown:
            return
        self._tracking_shown = shown
        self.tracking.data = (np.asarray(data.t, dtype=float),
                              *(data.error[:, j] for j in range(data.error.shape[1])))
        self.tracking.visible = True

    def show_measured(self, session: Session) -> None:
        """The joints table, in user units: the target (planned, not yet sent), the goal
        of the last motion sent to the arm, and the joints measured (— for none)."""
        target = session.commanded_user()
        prismatic = session.robot.model.prismatic
        sent, q = session.sent, session.measured
        shown = [None if v is None or len(v) != session.robot.n
                 else units.joints_to_user(v, prismatic) for v in (sent, q)]
        rows = ["| joint | target | sent | measured |", "|:--|--:|--:|--:|"]
        for j, label in enumerate(session.joint_labels):
            s, m = ("—" if v is None else _num(v[j]) for v in shown)
            rows.append(f"| {label} | {_num(target[j])} | {s} | {m} |")
        self.readout.content = "\n".join(rows)

    def show_message(self, message: Message) -> None:
        if not message.text:
            self.message.content = ""
            return
        style = _MESSAGE_STYLE.get(message.kind, _MESSAGE_STYLE["info"])
        text = message.text if len(message.text) <= MESSAGE_LIMIT else \
            message.text[:MESSAGE_LIMIT - 1] + "…"
        line, details = summary(text)
        more = (f'<details><summary>details</summary><div style="max-height:8em;'
                f'overflow-y:auto">{html.escape(details)}</div></details>' if details else "")
        # capped and scrolled: a long error never pushes the joints table off the panel
        self.message.content = (
            f'<div class="armlab-message" data-kind="{message.kind}" style="{style};'
            f'padding:6px 10px;margin:4px 0;border-radius:4px;font-size:0.85em;'
            f'max-height:12em;overflow-y:auto;overflow-wrap:anywhere">'
            f'{html.escape(line)}{more}</div>')

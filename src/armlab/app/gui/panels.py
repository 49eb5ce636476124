"""The GUI's panels: the controls on the right (robot, port, inverse and forward kinematics,
move) and the arm's status on the left (stop, state, message, joints, plots).

:class:`Panels` builds the viser handles and shows a :class:`~armlab.app.gui.session.Session`
in them (``show_*``); what the controls *do* is wired by :mod:`armlab.app.gui.view`. Values
are shown in user units (mm, degrees) as the session gives them; joint limits and the
gripper's range go through :mod:`armlab.units`.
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
from armlab.app.gui.widgets import ANGLE_LIMIT_DEG, TARGET_LIMIT_MM
from armlab.app.operations import Solution

__all__ = ["MESSAGE_LIMIT", "NO_SOLUTION", "ORIENTATIONS", "PERIOD_RANGE", "PORT_ACTIONS",
           "POSES", "Panels", "assign", "solution_option"]

PERIOD_RANGE = (0.1, 60.0)          # s, the period a move may be asked for
MESSAGE_LIMIT = 600                 # characters of a message shown (the rest: …)
ORIENTATIONS = ("automatic", "manual")
PORT_ACTIONS = ("Open", "Close")
POSES = ("Initial position", "Rest position")
NO_SOLUTION = "—"
PALETTE = ("#2563eb", "#dc2626", "#16a34a", "#9333ea", "#ea580c", "#0891b2")
_MESSAGE_STYLE = {
    "info": "background:#eef2f7;color:#1f2937;border-left:4px solid #64748b",
    "warning": "background:#fff7e6;color:#7c2d12;border-left:4px solid #f59e0b",
    "error": "background:#fdecec;color:#991b1b;border-left:4px solid #dc2626",
}


def assign(handle: Any, value: object) -> None:
    """``handle.value = value``: viser's setter takes more than its getter gives (arrays
    too), which mypy reads as a read-only property: the one untyped parameter left."""
    handle.value = value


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
            self.joints: list[viser.GuiNumberHandle[float]] = []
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
        """A new tab of the bench panel (jog, teach, programs, diagnostics), the panel
        docked below the controls on the right."""
        if self.bench_panel is None:
            self.bench_panel = self.server.gui.add_panel()
            self.bench_panel.dock_below(self.server.gui.main_panel)
        return self.bench_panel.add_tab(title, icon)

    # --- building -----------------------------------------------------------------------
    def _build_status(self, gui: viser.GuiApi) -> None:
        self.stop = gui.add_button("STOP", color="red", icon=viser.Icon.HAND_STOP,
                                   hint="stop the arm now; it holds where it is")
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
        self.x = gui.add_number("X (mm)", x, min=-far, max=far, step=0.1)
        self.y = gui.add_number("Y (mm)", y, min=-far, max=far, step=0.1)
        self.z = gui.add_number("Z (mm)", z, min=-far, max=far, step=0.1)
        self.orientation = gui.add_dropdown(
            "Orientation", ORIENTATIONS,
            hint="automatic: the arm's own orientation (as the CLI); manual: roll, pitch, yaw")
        roll, pitch, yaw = session.inputs.rpy_deg
        self.roll = gui.add_number("Roll (°)", roll, min=-turn, max=turn, step=0.1)
        self.pitch = gui.add_number("Pitch (°)", pitch, min=-turn, max=turn, step=0.1)
        self.yaw = gui.add_number("Yaw (°)", yaw, min=-turn, max=turn, step=0.1)
        self.calculate = gui.add_button("Calculate", icon=viser.Icon.CALCULATOR,
                                        hint="every IK solution, and the move planned")
        self.clear = gui.add_button("Clear", color="gray", icon=viser.Icon.ERASER)
        self.solutions = gui.add_markdown("")
        self.solution = gui.add_dropdown("Solution", (NO_SOLUTION,), disabled=True,
                                         hint="the solutions that respect the joint limits")
        self.solution_choices: tuple[str, ...] = (NO_SOLUTION,)    # what it may send

    def _build_move(self, gui: viser.GuiApi, session: Session) -> None:
        lo, hi = PERIOD_RANGE
        self.period = gui.add_number("Period T (s)", session.inputs.period, min=lo, max=hi,
                                     step=0.1)
        self.gripper = gui.add_slider("Gripper (mm)", 0.0, 100.0, 1.0, 0.0,
                                      hint="aperture: 0 mm = closed")
        lo, hi = PAYLOAD_RANGE
        self.payload = gui.add_number("Payload (kg)", session.inputs.payload_kg, min=lo,
                                      max=hi, step=0.05,
                                      hint="a point mass at the simulated arm's tool")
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
        values = session.commanded_user()
        with self.joints_group:
            self.joints = [
                self.server.gui.add_number(label, round(value, 3), min=lo, max=hi, step=0.1)
                for label, value, (lo, hi) in zip(session.joint_labels, values,
                                                  self.joint_ranges(session), strict=True)]
        self.gripper.disabled = session.robot.model.gripper is None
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
                     self.show_plan, self.show_port, self.show_measured):
            show(session)
        self.show_message(session.message)
        self.show_status(session)

    def show_status(self, session: Session) -> None:
        state = "moving…" if session.moving else "idle"
        port = (f"port open: {session.connected_url}" if session.connected
                else "not connected" if session.port_error else "port closed")
        self.status.content = f"**{session.robot.model.title}**  \n{port} · **{state}**"

    def show_port(self, session: Session) -> None:
        self.port_state.content = (
            f"**open**: {session.connected_url}" if session.connected
            else f"**not connected**: {session.port_error}" if session.port_error
            else "**closed**")
        self.move.disabled = not session.can_move

    def show_target(self, session: Session) -> None:
        inputs = session.inputs
        for handle, value in zip((self.x, self.y, self.z), inputs.target_mm, strict=True):
            assign(handle, value)
        for handle, value in zip((self.roll, self.pitch, self.yaw), inputs.rpy_deg,
                                 strict=True):
            assign(handle, value)
            handle.disabled = inputs.automatic
        assign(self.orientation, ORIENTATIONS[0] if inputs.automatic else ORIENTATIONS[1])
        assign(self.period, inputs.period)
        assign(self.payload, inputs.payload_kg)
        self.payload.disabled = not session.simulated

    def show_solutions(self, session: Session) -> None:
        solutions = session.solutions
        if not solutions:
            self.solutions.content = ""
            self.solution_choices = (NO_SOLUTION,)
            self.solution.options = self.solution_choices
            self.solution.disabled = True
            return
        unit = "mm, °" if any(session.robot.model.prismatic) else "°"
        errors = any(s.orientation_error_deg > 0.005 for s in solutions)
        rows = ["| # | branch | joints (" + unit + ") | limits |" + (" orient. err |" if errors
                                                                      else ""),
                "|:-:|:--|:--|:--|" + ("--:|" if errors else "")]
        for i, s in enumerate(solutions):
            mark = "▶ " if i == session.selected else ""
            ok = "✓ ok" if s.within_limits else "✗ outside"
            note = ", singular" if s.singular else ""
            err = f" {s.orientation_error_deg:.2f}° |" if errors else ""
            rows.append(f"| {mark}{i + 1} | {s.branch} | {_fmt(s.q)} | {ok}{note} |{err}")
        self.solutions.content = "\n".join(rows)
        valid = [solution_option(i, s) for i, s in enumerate(solutions) if s.within_limits]
        self.solution_choices = tuple(valid) or (NO_SOLUTION,)
        self.solution.options = self.solution_choices
        self.solution.disabled = not valid
        if session.selected is not None and solutions[session.selected].within_limits:
            assign(self.solution, solution_option(session.selected,
                                                  solutions[session.selected]))

    def show_commanded(self, session: Session) -> None:
        for handle, value in zip(self.joints, session.commanded_user(), strict=True):
            assign(handle, round(value, 3))
        pose = session.tool_pose(session.commanded)
        self.tool_pose.content = (f"Tool at **{_fmt(pose.xyz)}** mm,  \n"
                                  f"roll-pitch-yaw **{_fmt(pose.rpy)}**°")
        self.show_measured(session)

    def show_plan(self, session: Session) -> None:
        self.move.disabled = not session.can_move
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
        """The joints table: commanded and measured, in user units."""
        commanded = session.commanded_user()
        q = session.measured
        measured = (None if q is None else
                    units.joints_to_user(q, session.robot.model.prismatic))
        rows = ["| joint | commanded | measured |", "|:--|--:|--:|"]
        for j, label in enumerate(session.joint_labels):
            m = "—" if measured is None else _num(measured[j])
            rows.append(f"| {label} | {_num(commanded[j])} | {m} |")
        self.readout.content = "\n".join(rows)

    def show_message(self, message: Message) -> None:
        if not message.text:
            self.message.content = ""
            return
        style = _MESSAGE_STYLE.get(message.kind, _MESSAGE_STYLE["info"])
        text = message.text if len(message.text) <= MESSAGE_LIMIT else \
            message.text[:MESSAGE_LIMIT - 1] + "…"
        self.message.content = (
            f'<div class="armlab-message" data-kind="{message.kind}" style="{style};'
            f'padding:6px 10px;margin:4px 0;border-radius:4px;font-size:0.85em;'
            f'overflow-wrap:anywhere">{html.escape(text)}</div>')

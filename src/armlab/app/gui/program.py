"""The Programs tab: edit a project's programs, run them on the arm, pause, step, stop.

Choose a program (or name a new one), see its steps (the running one marked ▶), add a
step (a move to a saved pose, the joints where the arm is now, a line to the typed
target, the gripper, a wait), remove or move the chosen one, and save the project
(:meth:`Session.save_project`). Run, Pause, Resume, Step and Stop drive a
:class:`~armlab.app.programs.ProgramRunner` on the bus thread
(:meth:`Session.on_arm`): the whole program is planned and checked before anything is
sent, a refusal is the session's message; a pause holds the arm and frees the bus, and
resume plans the rest again from where it holds. Edits are the tab's until saved; a
program that runs is the one shown.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import TYPE_CHECKING, ClassVar

import numpy as np
import viser

from armlab import units
from armlab.app.gui import widgets
from armlab.app.gui.panels import assign
from armlab.app.gui.session import Session
from armlab.app.gui.worker import Measured
from armlab.app.programs import ProgramRunner, RunState, StepProgress
from armlab.bus import Arm, MoveStopped
from armlab.errors import ArmlabError, InputError
from armlab.model.project import (
    DEFAULT_PERIOD,
    MAX_PERIOD,
    MAX_WAIT,
    GripperStep,
    JointMove,
    LineMove,
    Program,
    Project,
    Step,
    Wait,
)
from armlab.trajectory.program import describe_step

if TYPE_CHECKING:                   # the view imports this module for its BENCH
    from armlab.app.gui.view import GuiApp

__all__ = ["KINDS", "ProgramTab"]

#: what "Add step" adds, as the kind dropdown offers it
KINDS = ("move to pose", "joints here", "line to target", "gripper", "wait")
NONE = "(none)"


class ProgramTab:
    TITLE: ClassVar[str] = "Programs"
    ICON: ClassVar[viser.IconName] = viser.Icon.LIST_NUMBERS

    def __init__(self, app: GuiApp, tab: viser.GuiTabHandle) -> None:
        self.app, self.session = app, app.session
        self._edits: dict[str, Program] = {}     # unsaved programs, by name
        self._runner: ProgramRunner | None = None
        self._queued = False                     # a run job is posted and not yet over
        self._progress: StepProgress | None = None
        gui = app.server.gui
        with tab:
            self._build_choice(gui)
            self.steps = gui.add_markdown("")
            self.state = gui.add_markdown("")
            self._build_runs(gui)
            self._build_edits(gui)
            with gui.add_folder("Add a step"):
                self._build_add(gui)
        self.rebuild()

    # --- building -----------------------------------------------------------------------
    def _build_choice(self, gui: viser.GuiApi) -> None:
        self.choose = gui.add_dropdown("Program", (NONE,), hint="the project's programs")
        self.choose.on_update(self.app.guard(lambda _: self._show()))
        self.new_name = gui.add_text("New program", "", hint="a name: letters, digits, _ -")
        self.app.accepts(self.new_name, widgets.text("the program's name", 64))
        self.new = gui.add_button("New program", icon=viser.Icon.PLUS)
        self.new.on_click(self.app.guard(lambda _: self._create()))
        self.save = gui.add_button("Save project", icon=viser.Icon.DEVICE_FLOPPY)
        self.save.on_click(self.app.guard(lambda _: self._save()))

    def _build_runs(self, gui: viser.GuiApi) -> None:
        self.run = gui.add_button("Run", icon=viser.Icon.PLAYER_PLAY, color="green",
                                  hint="plan the whole program, check it, then run it")
        self.pause = gui.add_button("Pause", icon=viser.Icon.PLAYER_PAUSE,
                                    hint="hold the arm in the running step")
        self.resume = gui.add_button("Resume", icon=viser.Icon.PLAYER_TRACK_NEXT,
                                     hint="plan the rest again from where the arm holds")
        self.step = gui.add_button("Step", icon=viser.Icon.PLAYER_SKIP_FORWARD,
                                   hint="run the next step, then pause")
        self.stop = gui.add_button("Stop program", icon=viser.Icon.PLAYER_STOP, color="red",
                                   hint="end the program; the arm holds")
        self.run.on_click(self.app.guard(lambda _: self._start(single=False, fresh=True)))
        self.pause.on_click(self.app.guard(lambda _: self._ask("pause")))
        self.resume.on_click(self.app.guard(lambda _: self._start(single=False)))
        self.step.on_click(self.app.guard(lambda _: self._start(single=True)))
        self.stop.on_click(self.app.guard(lambda _: self._ask("stop")))

    def _build_edits(self, gui: viser.GuiApi) -> None:
        self.selected = gui.add_dropdown("Step", (NONE,), hint="the step to remove or move")
        self.edits: dict[str, viser.GuiButtonHandle] = {}
        for action, icon in (("Remove", viser.Icon.TRASH), ("Up", viser.Icon.ARROW_UP),
                             ("Down", viser.Icon.ARROW_DOWN)):
            button = gui.add_button(f"{action} step", icon=icon)
            button.on_click(self.app.guard(self._editor(action)))
            self.edits[action] = button

    def _editor(self, action: str) -> Callable[[object], None]:
        def edit(_: object) -> None:
            self._edit(action)
        return edit

    def _build_add(self, gui: viser.GuiApi) -> None:
        s = self.session
        self.kind = gui.add_dropdown("Kind", KINDS)
        self.pose = gui.add_dropdown("Pose", (NONE,), hint="a saved pose, or home / rest")
        x, y, z = s.inputs.target_mm
        self.target = gui.add_vector3("Line to (mm)", (x, y, z), step=1.0)
        app = self.app
        self.period = app.typed("Period (s)", DEFAULT_PERIOD, "s", 0.05, MAX_PERIOD,
                                hint="a move's or a line's duration; the servos' limits "
                                "may stretch it")
        self.gripper = app.typed("Gripper (mm)", 20.0, "mm", 0.0, 1000.0)
        self.wait = app.typed("Wait (s)", 0.5, "s", 0.0, MAX_WAIT)
        app.accepts(self.target, _mm_target)     # a bad value is set back, with its message
        for handle in (self.target, self.period, self.gripper, self.wait):
            handle.on_update(app.guard(lambda _: None))
        self.add = gui.add_button("Add step", icon=viser.Icon.ROW_INSERT_BOTTOM)
        self.add.on_click(self.app.guard(lambda _: self._add()))

    # --- the protocol -------------------------------------------------------------------
    def on_session(self, what: str) -> None:
        if what in ("project", "message", "connection", "moving"):
            self._show()

    def rebuild(self) -> None:
        """A new arm: its project's programs; the old arm's runner and edits dropped."""
        self._edits, self._runner, self._progress = {}, None, None
        names = self._names()
        with self.app.quiet():
            self.choose.options = names or (NONE,)
            assign(self.choose, (names or (NONE,))[0])
            poses = sorted({*self.session.project.poses, *self.session.robot.model.poses})
            self.pose.options = poses
            assign(self.pose, poses[0])
        self._show()

    # --- what the tab shows ---------------------------------------------------------------
    def _project(self) -> Project:
        """The session's project with the tab's unsaved programs."""
        project = self.session.project
        for program in self._edits.values():
            project = project.with_program(program)
        return project

    def _names(self) -> tuple[str, ...]:
        return tuple(sorted(self._project().programs))

    def _program(self) -> Program | None:
        return self._project().programs.get(self.choose.value)

    def _show(self) -> None:
        with self.app.quiet():
            names = self._names() or (NONE,)
            if tuple(self.choose.options) != names:
                self.choose.options = names
            program = self._program()
            count = 0 if program is None else len(program.steps)
            options = tuple(str(k) for k in range(1, count + 1)) or (NONE,)
            if tuple(self.selected.options) != options:
                self.selected.options = options
            self.steps.content = self._steps_text(program)
            self.state.content = self._state_text(program)
            self._enable(program)

    def _steps_text(self, program: Program | None) -> str:
        if program is None:
            return "*No program: name one and press New program.*"
        if not program.steps:
            return f"**{program.name}**: no steps yet: add one below."
        now = self._progress
        running = (now.index if now is not None and self._runner is not None
                   and self._runner.program == program and now.state != "done" else None)
        rows = [f"**{program.name}**" + (" (unsaved)" if program.name in self._edits else "")]
        for k, step in enumerate(program.steps, 1):
            text = describe_step(self.session.robot, step)
            rows.append(f"- ▶ **{k} · {text}**" if k == running else f"- {k} · {text}")
        return "\n".join(rows)

    def _state_text(self, program: Program | None) -> str:
        runner, now = self._runner, self._progress
        if runner is None or program is None or runner.program != program or now is None:
            return ""
        return f"*{runner.state}: {now.line()}*"

    def _enable(self, program: Program | None) -> None:
        runner = self._runner
        state: RunState = "ready" if runner is None else runner.state
        # a queued run the STOP button dropped never ran: the worker is idle then
        busy = (self._queued and self.session.worker.busy) or state == "running"
        mine = runner is not None and program is not None and runner.program == program
        has_steps = program is not None and bool(program.steps)
        self.run.disabled = busy or not has_steps
        self.step.disabled = busy or not has_steps
        self.pause.disabled = not (mine and state == "running")
        self.resume.disabled = busy or not (mine and state == "paused")
        self.stop.disabled = not (mine and state in ("running", "paused"))
        for handle in (self.new, self.add, self.choose, *self.edits.values()):
            handle.disabled = busy

    # --- editing --------------------------------------------------------------------------
    def _create(self) -> None:
        name = str(self.new_name.value).strip()
        if not name:
            _refuse(self.session, "the new program needs a name")
            return
        if name in self._project().programs:
            _refuse(self.session, f"there is a program {name!r} already")
            return
        self._edits[name] = Program(name, ())
        with self.app.quiet():
            self.choose.options = self._names()
            assign(self.choose, name)
        self._show()

    def _change(self, steps: tuple[Step, ...]) -> None:
        program = self._program()
        assert program is not None
        self._edits[program.name] = replace(program, steps=steps)
        self._runner, self._progress = None, None
        self._show()

    def _add(self) -> None:
        program = self._program()
        if program is None:
            _refuse(self.session, "name a program first (New program)")
            return
        try:
            step = self._new_step()
        except ArmlabError as exc:
            _refuse(self.session, str(exc))
            return
        self._change((*program.steps, step))
        self.session.say(f"{program.name}: added {describe_step(self.session.robot, step)}")

    def _value(self, name: str) -> float:
        """A typed field's value (its own unit): InputError when its entry is wrong."""
        handle = getattr(self, name)
        error = self.app.field_error(handle)
        if error is not None:
            raise InputError(error)
        return self.app.number(handle)

    def _new_step(self) -> Step:
        s, kind = self.session, self.kind.value
        period = self._value("period")
        if kind == "move to pose":
            return JointMove(np.array(s.project.pose(s.robot.model, self.pose.value)), period,
                             self.pose.value)
        if kind == "joints here":
            if s.measured is None or np.isnan(s.measured).any():
                raise InputError("the arm's joints are not read: open the port first")
            return JointMove(np.array(s.measured), period)
        if kind == "line to target":
            mm = _mm_target(self.target.value)
            return LineMove(units.length_from_user(np.asarray(mm, dtype=float)), period)
        if kind == "gripper":
            aperture = float(units.length_from_user(self._value("gripper")))
            if s.robot.model.gripper is None:
                raise InputError(f"{s.robot.name} has no gripper")
            s.robot.model.gripper.angle_for_aperture(aperture)
            return GripperStep(aperture)
        return Wait(self._value("wait"))

    def _edit(self, action: str) -> None:
        program = self._program()
        if program is None or self.selected.value == NONE:
            _refuse(self.session, "no step to edit: add one first")
            return
        k = int(self.selected.value) - 1
        steps = list(program.steps)
        to = {"Remove": k, "Up": k - 1, "Down": k + 1}[action]
        if not 0 <= to < len(steps):
            return
        if action == "Remove":
            del steps[k]
        else:
            steps[k], steps[to] = steps[to], steps[k]
        self._change(tuple(steps))
        if action != "Remove":
            with self.app.quiet():
                assign(self.selected, str(to + 1))

    def _save(self) -> None:
        if self.session.save_project(self._project()):
            saved = ", ".join(sorted(self._edits)) or "nothing changed"
            self._edits = {}
            self.session.say(f"project saved to {self.session.project.path} ({saved})")
        self._show()

    # --- running ----------------------------------------------------------------------------
    def _start(self, *, single: bool, fresh: bool = False) -> None:
        program, s = self._program(), self.session
        if program is None or not program.steps:
            _refuse(s, "no steps to run: add one first")
            return
        runner = self._runner
        if runner is None or runner.program != program or (fresh and runner.state != "paused"):
            runner = ProgramRunner(s.robot, program, on_progress=self._on_progress)
        elif fresh:                                       # Run while paused: from the start
            runner.stop()
        self._runner, self._queued = runner, True
        if not s.on_arm_moving("program", lambda arm: self._run(runner, arm, single)):
            self._queued = False
        self._show()

    def _run(self, runner: ProgramRunner, arm: Arm, single: bool) -> None:
        """On the bus thread: the runner, its joint readings shown as the measured arm;
        how it ended (a refused plan, a stop) is the session's message."""
        listener = self.session.worker.listener
        runner.on_measure = lambda q: listener(Measured(q, arm.clock.now()))
        name = runner.program.name
        try:
            state = runner.run(arm, single=single)
        except MoveStopped as exc:
            self._finish(f"program {name!r} stopped: {exc}", "warning")
        except ArmlabError as exc:
            self._finish(str(exc), "error")
        except BaseException:
            self._queued = False
            raise
        else:
            where = "" if state == "done" else f" at step {runner.current}"
            self._finish(f"program {name!r}: {state}{where}",
                         "warning" if state == "stopped" else "info")

    def _finish(self, text: str, kind: str) -> None:
        self._queued = False
        self.session.say(text, kind)

    def _on_progress(self, progress: StepProgress) -> None:
        self._progress = progress
        self.session.say(f"program {progress.program!r}: {progress.line()}")

    def _ask(self, what: str) -> None:
        runner = self._runner
        if runner is None:
            return
        if what == "pause":
            runner.pause()
        else:
            runner.stop()
            self.session.say(f"program {runner.program.name!r}: stopped; the arm holds",
                             "warning")
        self._show()


def _refuse(session: Session, text: str) -> None:
    """A refusal of the tab's, as the session's message."""
    session.say(text, "error")


def _mm_target(value: object) -> object:
    """A line's end (mm): three finite numbers, each within ±TARGET_LIMIT_MM."""
    try:
        mm = np.asarray(value, dtype=float).reshape(3)
    except (TypeError, ValueError):
        mm = np.full(3, np.nan)
    if not (np.all(np.isfinite(mm)) and np.all(np.abs(mm) <= widgets.TARGET_LIMIT_MM)):
        raise InputError(f"the line's end is x, y, z within ±{widgets.TARGET_LIMIT_MM:g} mm; "
                         f"got {value!r}")
    return mm

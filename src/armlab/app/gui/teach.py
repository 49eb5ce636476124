"""The Teach tab: limp chosen joints, move the arm by hand, save the pose by name, go back.

A checkbox per joint chooses which joints "Limp" switches the torque off on
(:meth:`armlab.bus.Arm.limp`, on the bus thread through :meth:`Session.on_arm`); "Hold
here" switches it back on where the arm is (:meth:`armlab.bus.Arm.hold`: goal = present
first, nothing jumps). The live pose is the session's measured joints, in degrees and mm,
as the hand moves the arm. "Save pose" writes the pose under the typed name into the
arm's project file (:meth:`Session.save_project`; a name or a pose the file refuses is
said beside the field): limp joints where they are, holding ones at their goals, which
a loaded servo rests short of (:meth:`armlab.bus.Arm.teach_pose`). A saved pose is
listed with "Go to pose", planned and moved as the FK panel's values are
(:meth:`Session.set_joints`, then :meth:`Session.move`), and "Delete pose".
"""

from __future__ import annotations

import html
from typing import TYPE_CHECKING, ClassVar

import numpy as np
import viser

from armlab.app import operations
from armlab.app.gui import widgets
from armlab.app.gui.panels import assign
from armlab.app.text import format_joints

if TYPE_CHECKING:
    from armlab.app.gui.view import GuiApp

__all__ = ["NO_POSES", "TeachTab"]

NO_POSES = "(no saved poses)"
NAME_LIMIT = 64          # characters of a pose name


class TeachTab:
    """The bench's Teach tab (module docstring; :class:`armlab.app.gui.view.BenchTab`)."""

    TITLE: ClassVar[str] = "Teach"
    ICON: ClassVar[viser.IconName] = viser.Icon.HAND_GRAB

    def __init__(self, app: GuiApp, tab: viser.GuiTabHandle) -> None:
        self.app, self.session = app, app.session
        gui = app.server.gui
        #: the joints the driver reports limp (set on the bus thread by Limp and Hold)
        self.limp_joints: frozenset[int] = frozenset()
        self.boxes: list[viser.GuiCheckboxHandle] = []
        with tab:
            self.group = gui.add_folder("Joints to limp")
            self.limp = gui.add_button("Limp", icon=viser.Icon.HAND_GRAB, hint=(
                "torque off on the ticked joints: move them by hand (a loaded joint "
                "falls unless you hold it)"))
            self.hold = gui.add_button("Hold here", icon=viser.Icon.LOCK,
                                       hint="torque back on, holding where the arm is")
            self.state = gui.add_markdown("")
            self.live = gui.add_markdown("")
            self.name = gui.add_text("Pose name", "", hint="the name to save the pose as")
            self.name_note = gui.add_html("")
            self.save = gui.add_button("Save pose", icon=viser.Icon.DEVICE_FLOPPY,
                                       hint="the live pose, into the project file")
            self.poses = gui.add_dropdown("Saved poses", (NO_POSES,))
            self.go = gui.add_button("Go to pose", icon=viser.Icon.PLAYER_PLAY,
                                     hint="plan the move to the chosen pose and move there")
            self.delete = gui.add_button("Delete pose", icon=viser.Icon.TRASH,
                                         hint="remove the chosen pose from the project file")
            self.listing = gui.add_markdown("")
        self._wire()
        self.rebuild()

    def _wire(self) -> None:
        app = self.app
        self.limp.on_click(app.guard(lambda _: self._on_limp()))
        self.hold.on_click(app.guard(lambda _: self._on_hold()))
        self.save.on_click(app.guard(lambda _: self._on_save()))
        self.go.on_click(app.guard(lambda _: self._on_go()))
        self.delete.on_click(app.guard(lambda _: self._on_delete()))
        self.name.on_update(app.guard(lambda _: None))         # read by Save pose
        self.poses.on_update(app.guard(lambda _: None))        # read by Go to, Delete
        app.accepts(self.name, widgets.text("Pose name", NAME_LIMIT))
        app.accepts(self.poses, widgets.choice("Saved poses", lambda: self.poses.options))

    # --- actions ------------------------------------------------------------------------
    def _on_limp(self) -> None:
        chosen = [j for j, box in enumerate(self.boxes) if box.value]
        if not chosen:
            self.session.say("Limp: tick the joints to limp first", "error")
            return
        if self.session.moving:
            self.session.say("a move is running: wait, or stop it (limp)", "error")
            return
        self.session.on_arm("limp", lambda arm: arm.limp(chosen), self._limped)

    def _limped(self, result: object) -> None:
        """On the bus thread: the driver limped these joints."""
        self.limp_joints = self.limp_joints | frozenset(_indices(result))
        names = ", ".join(self.session.robot.joints[j].name for j in sorted(self.limp_joints))
        self.session.say(f"limp: {names}; move the arm by hand, then Save pose or Hold here")

    def _on_hold(self) -> None:
        self.session.on_arm("hold", lambda arm: arm.hold(), self._held)

    def _held(self, result: object) -> None:
        """On the bus thread: every joint holds where it is."""
        self.limp_joints = frozenset()
        q = np.asarray(result, dtype=float)
        self.session.say(f"holding here: {self._pose_text(q)}")

    def _on_save(self) -> None:
        name = str(self.name.value).strip()
        if not name:
            self._note("name the pose first")
            return
        if not self.session.connected:
            self._note("no live pose: open the port first")
            return
        self.session.on_arm("save pose", lambda arm: arm.teach_pose(),
                            lambda q: self._save(name, np.asarray(q, dtype=float)))

    def _save(self, name: str, q: np.ndarray) -> None:
        """On the bus thread: the pose the driver read (:meth:`armlab.bus.Arm.teach_pose`:
        limp joints where they are, holding ones at their goals) into the project."""
        s = self.session
        if np.isnan(q).any():
            unread = [s.robot.joints[j].name for j in np.flatnonzero(np.isnan(q))]
            self._note(f"{', '.join(unread)} is not read on this port: no pose to save")
            return
        replaced = name in s.project.poses
        if not s.save_project(s.project.with_pose(name, q)):
            self._note(s.message.text)
            return
        self._note("")
        s.say(f"pose {name!r} {'replaced' if replaced else 'saved'} in {s.project.path}: "
              f"{self._pose_text(q)}")

    def _chosen(self) -> str | None:
        name = str(self.poses.value)
        if name not in self.session.project.poses:
            self.session.say("no saved pose chosen: save one first", "error")
            return None
        return name

    def _on_go(self) -> None:
        s, name = self.session, self._chosen()
        if name is None:
            return
        if self.limp_joints:
            s.say(f"Go to {name!r}: joints are limp; press Hold here first", "error")
            return
        values = operations.joints_to_user(s.robot, s.project.poses[name])
        if s.set_joints(values) and s.connected:
            s.move()

    def _on_delete(self) -> None:
        s, name = self.session, self._chosen()
        if name is not None and s.save_project(s.project.without_pose(name)):
            s.say(f"pose {name!r} deleted from {s.project.path}")

    # --- session -> tab -----------------------------------------------------------------
    def on_session(self, what: str) -> None:
        if what == "measured":
            self._show_live()
        elif what == "project":
            self._show_poses()
        elif what == "connection" and not self.session.connected:
            self.limp_joints = frozenset()
            self._show_state()
        elif what == "message":
            self._show_state()

    def rebuild(self) -> None:
        """A checkbox per joint of the session's robot; its poses."""
        self.app.forget(*self.boxes)
        for box in self.boxes:
            box.remove()
        s = self.session
        with self.group:
            self.boxes = [self.app.server.gui.add_checkbox(
                j.name, False, hint=f"limp {j.name}" + (
                    " (the board's torque: the gripper lets go too)" if j.servo is None
                    else "")) for j in s.robot.joints]
        for box in self.boxes:
            box.on_update(self.app.guard(lambda _: None))     # read by Limp
            self.app.accepts(box, widgets.flag(box.label))
        self.limp_joints = frozenset()
        self._show_state()
        self._show_live()
        self._show_poses()

    def _show_state(self) -> None:
        limp = sorted(self.limp_joints)
        names = ", ".join(self.session.robot.joints[j].name for j in limp)
        self.state.content = f"**Limp:** {names}" if limp else "*All joints hold.*"

    def _show_live(self) -> None:
        q = self.session.measured
        if q is None or len(q) != self.session.robot.n:
            self.live.content = "**Live pose:** — (port closed)"
            return
        self.live.content = f"**Live pose:** {self._pose_text(q)}"

    def _show_poses(self) -> None:
        poses = self.session.project.poses
        names = tuple(poses) or (NO_POSES,)
        chosen = self.poses.value
        self.poses.options = names
        assign(self.poses, chosen if chosen in names else names[0])
        self.app.accepts(self.poses, widgets.choice("Saved poses", lambda: names))
        lines = [f"- **{html.escape(n)}**: {self._pose_text(q)}" for n, q in poses.items()]
        self.listing.content = "\n".join(lines) or "*No saved poses yet.*"

    def _pose_text(self, q: np.ndarray) -> str:
        return format_joints(self.session.robot.joints, q)

    def _note(self, text: str) -> None:
        """Why the pose was not saved, beside the name field (empty: nothing to say)."""
        self.name_note.content = "" if not text else (
            f'<div class="armlab-field-note" style="color:#c92a2a;font-size:0.85em">'
            f"{html.escape(text)}</div>")


def _indices(result: object) -> tuple[int, ...]:
    return tuple(int(j) for j in result) if isinstance(result, tuple) else ()

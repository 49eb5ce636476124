"""The bench's Replay tab: drive the arm again with a recording the Record toggle made.

The list is the closed recordings in the session's recordings folder (``--record-dir``,
:func:`armlab.app.replay.recordings`, newest first), read again by "Refresh list" and
whenever a recording closes. The browser picks one of those names and nothing else: the
server joins the name it listed to its own folder, and reads no path a client names.

"Replay" loads the chosen recording and plans the replay at the typed speed (×, the
recorded pace times it) as ``armlab replay`` does (:func:`armlab.app.replay.replay_plan`:
the recording's joints must be the robot's, it must hold commanded samples, and faster
than recorded every joint must stay within its servo's speed); a refusal is the session's
one-line message and nothing is sent. The replay then runs on the bus thread as a move of
its own (:meth:`Session.on_arm_moving`): every sample checked against the limits and the
envelope before anything is sent, a planned move to the first sample, then the samples at
their times (:func:`armlab.app.replay.replay`), the joints read shown as the measured
arm. STOP stops it and the arm holds; with Record on, the replay is recorded too.
"""

from __future__ import annotations

import html
from typing import TYPE_CHECKING, ClassVar

import viser

from armlab.app.gui import widgets
from armlab.app.gui.panels import assign
from armlab.app.gui.worker import Measured
from armlab.app.replay import MAX_SPEED, ReplayPlan, recordings, replay, replay_plan
from armlab.bus import Arm, MoveStopped
from armlab.errors import ArmlabError
from armlab.recording import load

if TYPE_CHECKING:
    from armlab.app.gui.view import GuiApp

__all__ = ["MIN_SPEED", "NO_RECORDINGS", "ReplayTab"]

NO_RECORDINGS = "(no recordings)"
MIN_SPEED = 0.1             # × the recorded pace: the slowest the tab offers


class ReplayTab:
    """The bench's Replay tab (module docstring; :class:`armlab.app.gui.view.BenchTab`)."""

    TITLE: ClassVar[str] = "Replay"
    ICON: ClassVar[viser.IconName] = viser.Icon.PLAYER_PLAY

    def __init__(self, app: GuiApp, tab: viser.GuiTabHandle) -> None:
        self.app, self.session = app, app.session
        gui = app.server.gui
        self.names: tuple[str, ...] = ()
        with tab:
            self.folder = gui.add_markdown("")
            self.choose = gui.add_dropdown("Recording", (NO_RECORDINGS,),
                                           hint="a recording in the folder, newest first")
            self.refresh = gui.add_button("Refresh list", icon=viser.Icon.REFRESH,
                                          hint="read the recordings folder again")
            self.speed = gui.add_number("Speed (×)", 1.0, min=MIN_SPEED, max=MAX_SPEED,
                                        step=0.1, hint="the recorded pace times this")
            self.start = gui.add_button("Replay", icon=viser.Icon.PLAYER_PLAY, hint=(
                "move to the recording's first goal, then send its goals at their times "
                "(all checked first; STOP stops it)"))
            self.info = gui.add_markdown("")
        self._wire()
        self.rebuild()

    def _wire(self) -> None:
        app = self.app
        self.refresh.on_click(app.guard(lambda _: self._show_list()))
        self.start.on_click(app.guard(lambda _: self._on_replay()))
        self.choose.on_update(app.guard(lambda _: None))       # read by Replay
        self.speed.on_update(app.guard(lambda _: None))        # read by Replay
        app.accepts(self.choose, widgets.choice("Recording", lambda: self.names
                                                or (NO_RECORDINGS,)))
        app.accepts(self.speed, widgets.number("Speed", MIN_SPEED, MAX_SPEED))

    # --- actions ------------------------------------------------------------------------
    def _on_replay(self) -> None:
        s, name = self.session, str(self.choose.value)
        if name not in self.names:
            s.say("no recording chosen: record one with the Record toggle first", "error")
            return
        try:
            plan = replay_plan(load(s.record_dir / name), s.robot, float(self.speed.value))
        except ArmlabError as exc:
            s.say(str(exc), "error")
            return
        self.info.content = _plan_text(name, plan)
        s.on_arm_moving("replay", lambda arm: self._run(arm, plan, name))

    def _run(self, arm: Arm, plan: ReplayPlan, name: str) -> None:
        """On the bus thread: the replay, its joint readings shown as the measured arm;
        how it ended (a refused sample, a stop) is the session's message."""
        s = self.session
        listener = s.worker.listener
        try:
            _, stream = replay(arm, plan, say=s.say,
                               on_measure=lambda q: listener(Measured(q, arm.clock.now())))
        except MoveStopped as exc:
            s.say(f"replay of {name} stopped: {exc}", "warning")
        except ArmlabError as exc:
            s.say(str(exc), "error")
        else:
            s.say(f"replayed {name}: {stream.summary()}",
                  "info" if stream.arrived else "warning")

    # --- session -> tab -----------------------------------------------------------------
    def on_session(self, what: str) -> None:
        if what == "recorded":           # a recording closed: the list has grown
            self._show_list()

    def rebuild(self) -> None:
        self.folder.content = (f"Recordings in `{html.escape(str(self.session.record_dir))}`"
                               " (the Record toggle writes them).")
        self.info.content = ""
        self._show_list()

    def _show_list(self) -> None:
        self.names = tuple(recordings(self.session.record_dir))
        options = self.names or (NO_RECORDINGS,)
        chosen = self.choose.value
        with self.app.quiet():
            self.choose.options = options
            assign(self.choose, chosen if chosen in options else options[0])


def _plan_text(name: str, plan: ReplayPlan) -> str:
    return (f"**{html.escape(name)}**: {len(plan.rows)} goals over "
            f"{plan.motion.duration:.2f} s at {plan.speed:g}× the recorded pace, recorded "
            f"on {html.escape(plan.recorded_robot or 'an unnamed robot')}")

"""The bench's Jog tab: −/+ per joint and per tool axis (x, y, z, roll, pitch, yaw in the
base or the tool frame), a step (° or mm) and a speed (°/s or mm/s), from the mouse and
the keyboard.

A press plans one step (:func:`armlab.app.jogging.plan_step`, the same as ``armlab
jog``'s) on the bus thread (:meth:`Session.on_arm`) from where the arm holds
(:meth:`armlab.bus.Arm.holding`), and streams it with :meth:`Session.send`: a refused
step (a limit, the envelope, out of reach) is the session's one-line message and
nothing is sent; with the port closed, or while another move runs, the press is refused
with a message. A press while this tab's own step still runs is dropped: that is how a
held button or key repeats steps, one after the other at the chosen speed, until it is
released.

viser has no key or press-and-release events, so a small script of ours (:data:`SCRIPT`,
run by the ``onerror`` of an image in the tab's HTML: React does not run ``<script>``
tags) maps them onto clicks of the tab's own −/+ buttons and nothing else: a digit picks
a joint, ``x y z`` a tool axis, ``X Y Z`` a turn about it, the arrows (↑ → +, ↓ ← −)
click the picked row's button (never while typing in a field, never with the tab
hidden), and a button held down is clicked again every 100 ms until it is released. It
loads nothing and sends nothing but those clicks.
"""

from __future__ import annotations

import html
import json
from dataclasses import replace
from typing import TYPE_CHECKING, ClassVar, cast

import viser

from armlab.app.gui import widgets
from armlab.app.jogging import AXES, FRAMES, SPEED_RANGE, STEP_RANGE, Jog, plan_step
from armlab.bus import Arm
from armlab.model import Motion

if TYPE_CHECKING:
    from armlab.app.gui.view import GuiApp

__all__ = ["SCRIPT", "SIGNS", "JogTab", "row_label"]

#: the two buttons of a row
SIGNS = ("−", "+")
#: the keys that turn the tool, and the turn each picks
TURN_KEYS = {"X": "roll", "Y": "pitch", "Z": "yaw"}

#: the keyboard and hold-to-move script (module doc): ``this`` is the image whose
#: ``data-keys`` maps a key to the label of the row it picks
SCRIPT = """
var w=window,m=JSON.parse(this.dataset.keys),shown=this.nextElementSibling;
w.armlabJogKeys=m;w.armlabJogShown=shown;
if(!w.armlabJog){var s=w.armlabJog={sel:m['1'],timer:null,held:false,own:false};
var rowOf=function(b){var f=b.closest('.mantine-Flex-root');f=f&&f.parentElement;
 f=f&&f.closest('.mantine-Flex-root');var l=f&&f.querySelector('label');
 return l&&/ ±$/.test(l.textContent)?l.textContent:null;};
var find=function(label,sign){var ls=document.querySelectorAll('label');
 for(var i=0;i<ls.length;i++){if(ls[i].textContent!==label)continue;
  var f=ls[i].closest('.mantine-Flex-root');if(!f||f.offsetParent===null)return null;
  var bs=f.querySelectorAll('button');
  for(var k=0;k<bs.length;k++){if(bs[k].textContent.trim()===sign)return bs[k];}}
 return null;};
var press=function(b){if(b.disabled)return;s.own=true;b.click();s.own=false;};
var halt=function(){clearTimeout(s.timer);clearInterval(s.timer);s.timer=null;};
var say=function(){if(w.armlabJogShown)w.armlabJogShown.textContent='keys jog: '+s.sel;};
say();
document.addEventListener('keydown',function(e){var t=e.target;
 if(t&&(t.tagName==='INPUT'||t.tagName==='TEXTAREA'||t.isContentEditable))return;
 if(e.ctrlKey||e.altKey||e.metaKey)return;
 var k=w.armlabJogKeys[e.key];
 if(k){if(find(k,'+')){s.sel=k;say();e.preventDefault();}return;}
 var sign={ArrowUp:'+',ArrowRight:'+',ArrowDown:'\u2212',ArrowLeft:'\u2212'}[e.key];
 var b=sign&&find(s.sel,sign);if(b){e.preventDefault();press(b);}});
document.addEventListener('pointerdown',function(e){
 var b=e.target.closest&&e.target.closest('button');if(!b||!rowOf(b))return;halt();
 s.timer=setTimeout(function(){s.held=true;press(b);
  s.timer=setInterval(function(){press(b);},100);},400);});
var release=function(){halt();};
document.addEventListener('pointerup',release);
document.addEventListener('pointercancel',release);
w.addEventListener('blur',release);
document.addEventListener('click',function(e){if(s.held&&!s.own){s.held=false;
 e.stopPropagation();e.preventDefault();}},true);}
"""


def row_label(name: str) -> str:
    """The label of a jog row (unique on the page: the script finds rows by it)."""
    return f"{name} ±"


def _keys_html(app: GuiApp) -> str:
    robot = app.session.robot
    keys = {str(i): row_label(j.name) for i, j in enumerate(robot.joints[:9], start=1)}
    keys.update({a: row_label(a) for a in AXES[:3]})
    keys.update({k: row_label(a) for k, a in TURN_KEYS.items()})
    data = html.escape(json.dumps(keys), quote=True)
    script = html.escape(" ".join(SCRIPT.split()), quote=True)
    return (f'<div style="padding: 0 0.75em; font-size: 0.8em; color: #555">'
            f'<img src="data:," alt="" style="display:none" data-keys="{data}" '
            f'onerror="{script}"><span></span><br>keys: 1–{min(robot.n, 9)} a joint · '
            f'x y z the tool · X Y Z turn it · ↑ → + · ↓ ← − · hold a button or a key to '
            f'repeat</div>')


class JogTab:
    """The Jog tab (module doc), a :class:`~armlab.app.gui.view.BenchTab`."""

    TITLE: ClassVar[str] = "Jog"
    ICON: ClassVar[viser.IconName] = viser.Icon.ARROWS_MOVE

    def __init__(self, app: GuiApp, tab: viser.GuiTabHandle) -> None:
        self.app, self.tab, self.session = app, tab, app.session
        self.jog = Jog()
        self.busy = False       # this tab's step is being planned or runs
        gui = app.server.gui
        with tab:
            self.step = app.typed("Step (° or mm)", Jog.step, "° or mm", *STEP_RANGE)
            self.speed = app.typed("Speed (°/s, mm/s)", Jog.speed, "°/s or mm/s",
                                   *SPEED_RANGE)
            self.frame = gui.add_dropdown("Jog frame", FRAMES, initial_value=Jog.frame)
            self.keys = gui.add_html("")
            self.joints = gui.add_folder("Joints")
            with gui.add_folder("Tool"):
                for axis in AXES:
                    self._row(axis, Jog(axis=axis))
        self._rows: list[viser.GuiButtonGroupHandle] = []
        app.accepts(self.frame, widgets.choice(self.frame.label, lambda: FRAMES))
        self.step.on_update(app.guard(lambda _: self._set(step=app.number(self.step))))
        self.speed.on_update(app.guard(lambda _: self._set(speed=app.number(self.speed))))
        self.frame.on_update(app.guard(lambda _: self._set(frame=str(self.frame.value))))
        self.rebuild()

    def _set(self, **values: object) -> None:
        self.jog = replace(self.jog, **values)  # type: ignore[arg-type]  # checked values

    def _row(self, name: str, target: Jog) -> viser.GuiButtonGroupHandle:
        row = self.app.server.gui.add_button_group(row_label(name), SIGNS)
        self.app.accepts(row, widgets.choice(row.label, lambda: SIGNS))
        row.on_click(self.app.guard(
            lambda event: self.press(target, 1 if event.target.value == "+" else -1)))
        return row

    def rebuild(self) -> None:
        """The joints' rows and the keys of the session's (new) robot."""
        self.app.forget(*self._rows)
        for row in self._rows:
            row.remove()
        with self.tab, self.joints:
            self._rows = [self._row(j.name, Jog(joint=i))
                          for i, j in enumerate(self.session.robot.joints)]
        self.keys.content = _keys_html(self.app)
        self.busy = False

    def on_session(self, what: str) -> None:
        if what in ("moving", "connection", "robot") and not self.session.moving:
            self.busy = False

    def press(self, target: Jog, direction: int) -> bool:
        """One step of ``target`` (a joint, or a tool axis in the tab's frame) at the
        tab's step and speed; False when it is dropped or refused."""
        s = self.session
        if self.busy:
            return False                # a held button's repeat while our step runs
        if s.moving:
            s.say("a move is running: wait, or stop it (jog)", "error")
            return False
        jog = replace(self.jog, joint=target.joint, axis=target.axis)
        robot = s.robot
        self.busy = True

        def plan(arm: Arm) -> Motion:
            try:
                return plan_step(robot, arm.holding(), jog, direction)
            except BaseException:
                self.busy = False       # refused: its error is the session's message
                raise

        def send(motion: object) -> None:
            if not s.send(cast(Motion, motion), "jog"):     # what plan returned
                self.busy = False

        if not s.on_arm("jog", plan, send):
            self.busy = False
            return False
        return True

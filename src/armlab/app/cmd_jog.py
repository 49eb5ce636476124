"""``armlab jog ROBOT [--bus URL] [--step S] [--speed V]``: jog an arm from the keyboard.

The terminal is put in cbreak mode (keys arrive one by one, not echoed; Ctrl-C still
signals) through :mod:`termios` and :mod:`tty`, and restored on the way out, however
the command ends. Keys (:data:`KEYS`): a digit picks a joint, ``x y z`` a tool axis,
``X Y Z`` a turn of the tool about it (roll, pitch, yaw), ``f`` the base or tool frame;
the arrows (↑ → +, ↓ ← −) and ``+``/``-`` make one step, ``[``/``]`` halve or double
it; ``q`` quits; Ctrl-C stops a step (the arm holds where it is) and quits. Each step is
planned from where the arm holds (:meth:`armlab.bus.Arm.holding`) and checked before
anything is sent (:func:`armlab.app.jogging.plan_step`); a refused one is one line, and
the arm stays. After each step the joints read back and the tool pose are printed.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import termios
import tty
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace

from armlab.app.cli import Count, Number, Subcommands, add_command, on_ctrl_c
from armlab.app.jogging import AXES, SPEED_RANGE, STEP_RANGE, Jog, plan_step, pose_text
from armlab.bus import Arm
from armlab.errors import ArmlabError, InputError
from armlab.robot import Robot, load_robot
from armlab.units import joints_to_user

__all__ = ["ARROWS", "KEYS", "JogReport", "jog_loop", "read_keys", "register"]

#: the escape sequences of the arrow keys (normal and application cursor mode), by sign
ARROWS = {b"\x1b[A": 1, b"\x1b[C": 1, b"\x1b[B": -1, b"\x1b[D": -1,
          b"\x1bOA": 1, b"\x1bOC": 1, b"\x1bOB": -1, b"\x1bOD": -1}
#: the turns X, Y, Z pick (about the frame's x, y, z axes)
TURNS = {"X": "roll", "Y": "pitch", "Z": "yaw"}
KEYS = ("keys: 1-9 joint · x y z move the tool · X Y Z turn it (roll, pitch, yaw) · "
        "f base/tool frame · ↑ → + step up · ↓ ← - step down · [ ] halve/double the step · "
        "q quit · Ctrl-C hold and quit")


@dataclass(frozen=True)
class JogReport:
    """``armlab jog``: the steps made and refused, the joints at the end (degrees, mm)."""
    robot: str
    bus: str
    steps: int
    refused: int
    final: list[float]


def register(sub: Subcommands) -> None:
    p = add_command(sub, "jog", _jog)
    p.add_argument("robot", metavar="ROBOT")
    p.add_argument("--bus", default=None, metavar="URL",
                   help="the arm's bus (default: sim://ROBOT, the simulated arm)")
    p.add_argument("--baud", type=Count(1), default=None,
                   help="baud rate (default 1000000)")
    p.add_argument("--step", type=Number("deg or mm", "positive"), default=Jog.step,
                   metavar="S", help=f"the step, degrees (mm for a prismatic joint or a "
                   f"move of the tool; default {Jog.step:g})")
    p.add_argument("--speed", type=Number("deg/s or mm/s", "positive"), default=Jog.speed,
                   metavar="V", help=f"the speed of a step, °/s (mm/s; default "
                   f"{Jog.speed:g}, at most the servo's)")


def read_keys(data: bytes) -> list[str | int]:
    """The keys in ``data`` as typed: a character, or +1/−1 for an arrow (an unknown
    escape sequence is dropped)."""
    keys: list[str | int] = []
    i = 0
    while i < len(data):
        if data[i] == 0x1B:
            seq = data[i:i + 3]
            if seq in ARROWS:
                keys.append(ARROWS[seq])
            i += 3
            continue
        keys.append(chr(data[i]))
        i += 1
    return keys


def apply_key(robot: Robot, jog: Jog, key: str | int) -> tuple[Jog, int | None, str]:
    """What ``key`` does: the jog it leaves, a step's direction (None: no step) and
    what to say (empty: nothing)."""
    if key in (1, -1, "+", "-", "="):
        return jog, 1 if key in (1, "+", "=") else -1, ""
    if isinstance(key, int):
        return jog, None, ""
    if key.isdigit() and 1 <= int(key) <= robot.n:
        jog = jog.with_joint(int(key) - 1)
    elif key in AXES[:3] or key in TURNS:
        jog = jog.with_axis(TURNS.get(key, key))
    elif key == "f":
        jog = jog.other_frame()
    elif key in ("[", "]"):
        factor = 0.5 if key == "[" else 2.0
        jog = replace(jog, step=min(max(jog.step * factor, STEP_RANGE[0]), STEP_RANGE[1]))
    else:
        return jog, None, ""
    return jog, None, f"jog {jog.label(robot)}"


def jog_loop(arm: Arm, jog: Jog, next_key: Callable[[], str | int | None],
             say: Callable[[str], None],
             stepping: Callable[[], contextlib.AbstractContextManager[None]]
             = contextlib.nullcontext) -> JogReport:
    """Read keys with ``next_key`` (None: the input ended) until ``q``; each step
    planned, checked and followed on ``arm`` (inside ``stepping()``), the pose said
    after it."""
    robot = arm.robot
    steps = refused = 0
    say(KEYS)
    say(f"jog {jog.label(robot)}")
    say(pose_text(robot, arm.joints()))
    while (key := next_key()) not in (None, "q"):
        assert key is not None
        jog, direction, note = apply_key(robot, jog, key)
        if note:
            say(note)
        if direction is None:
            continue
        try:
            motion = plan_step(robot, arm.holding(), jog, direction)
        except ArmlabError as exc:
            refused += 1
            say(f"refused: {exc}")
            continue
        with stepping():
            report = arm.follow(motion)
        steps += 1
        say(("" if report.arrived else "did not arrive: ") + pose_text(robot, report.final))
    final = [float(v) for v in joints_to_user(arm.joints(), robot.model.prismatic)]
    return JogReport(robot.name, arm.link.url, steps, refused, final)


class _Keyboard:
    """Keys from terminal ``fd`` one at a time; ``stepping`` while a step streams (set by
    :func:`jog_loop` through :meth:`step`)."""

    def __init__(self, fd: int):
        self.fd = fd
        self.stepping = False
        self._pending: list[str | int] = []

    def next_key(self) -> str | int | None:
        while not self._pending:
            data = os.read(self.fd, 32)
            if not data:
                return None
            self._pending.extend(read_keys(data))
        return self._pending.pop(0)

    @contextlib.contextmanager
    def step(self) -> Iterator[None]:
        self.stepping = True
        try:
            yield
        finally:
            self.stepping = False


@contextlib.contextmanager
def _terminal(fd: int) -> Iterator[_Keyboard]:
    """The terminal ``fd`` in cbreak mode (keys one by one, not echoed, Ctrl-C still a
    signal), restored on exit however the jog ends."""
    if not os.isatty(fd):
        raise InputError("armlab jog reads keys from a terminal; its input is not one "
                         "(run it in a terminal)")
    saved = termios.tcgetattr(fd)
    tty.setcbreak(fd, termios.TCSANOW)
    try:
        yield _Keyboard(fd)
    finally:
        termios.tcsetattr(fd, termios.TCSADRAIN, saved)


@contextlib.contextmanager
def _ctrl_c_holds(arm: Arm, keyboard: _Keyboard) -> Iterator[None]:
    """Ctrl-C during a step asks it to stop at its next tick (the driver holds the arm
    and raises MoveStopped, never in the middle of a bus exchange); at any other time it
    holds the arm and interrupts the jog."""
    def interrupt() -> None:
        if keyboard.stepping:
            arm.request_stop()
            return
        raise KeyboardInterrupt

    try:
        with on_ctrl_c(interrupt):
            yield
    except KeyboardInterrupt:
        with contextlib.suppress(ArmlabError):
            arm.stop()          # the arm holds where it is
        raise


def _stdin_fd() -> int:
    """The standard input's descriptor, -1 when it has none (closed, or a stream of the
    host program's): :func:`_terminal` refuses that as it refuses a pipe."""
    try:
        return sys.stdin.fileno()
    except (AttributeError, OSError, ValueError):    # io.UnsupportedOperation is both
        return -1


def _jog(args: argparse.Namespace) -> tuple[JogReport, str]:
    robot = load_robot(args.robot)
    jog = Jog(step=min(args.step, STEP_RANGE[1]), speed=min(args.speed, SPEED_RANGE[1]))
    fd = _stdin_fd()

    def say(text: str) -> None:
        print(text, flush=True)

    with Arm.connect(robot, args.bus, baud=args.baud) as arm, _terminal(fd) as keyboard, \
            _ctrl_c_holds(arm, keyboard):
        report = jog_loop(arm, jog, keyboard.next_key, say, keyboard.step)
    fmt = ", ".join(f"{v:.1f}" for v in report.final)
    return report, (f"{robot.name} on {report.bus}: {report.steps} step(s), "
                    f"{report.refused} refused; final joints: {fmt}")

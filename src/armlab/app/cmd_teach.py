"""``armlab teach ROBOT [--bus URL] [--project FILE] [--limp J ...]``: teach poses by hand.

The chosen joints (default: every joint) go limp (:meth:`armlab.bus.Arm.limp`); move the
arm by hand. On a terminal the live pose is shown (degrees, mm) as it moves. A line with
a name saves the pose under that name into the project file (default: the arm's,
:func:`armlab.model.project.project_path`): limp joints where they are, holding joints at
their goals (:meth:`armlab.bus.Arm.teach_pose`); a name or a pose the file refuses is
said in one line, and teaching goes on. An empty line prints the pose. At the end of the
input (Ctrl-D) or on Ctrl-C the torque goes back on, holding where the arm is
(:meth:`armlab.bus.Arm.hold`). Default bus: the simulated arm, ``sim://ROBOT``.
"""

from __future__ import annotations

import argparse
import select
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

import numpy as np

from armlab import units
from armlab.app.cli import Count, Subcommands, add_command
from armlab.app.text import format_joints
from armlab.bus import Arm
from armlab.bus.torque import joint_indices
from armlab.errors import ArmlabError, InputError
from armlab.model.project import Project, load_project, project_path, save_project
from armlab.robot import Robot, load_robot

__all__ = ["TeachReport", "register", "teach", "teach_on"]

LIVE_PERIOD = 0.2        # s between live-pose refreshes on a terminal


@dataclass
class TeachReport:
    """``armlab teach``: the poses saved (name → joint values in degrees, mm), where, and
    the pose held at the end."""
    robot: str
    bus: str
    project: str
    limp: list[str]
    saved: dict[str, list[float]] = field(default_factory=dict)
    held: list[float] = field(default_factory=list)


def register(sub: Subcommands) -> None:
    p = add_command(sub, "teach", _run)
    p.add_argument("robot", metavar="ROBOT")
    p.add_argument("--bus", default=None, metavar="URL",
                   help="the arm's bus (default: sim://ROBOT, the simulated arm)")
    p.add_argument("--baud", type=Count(1), default=None, help="baud rate (default 1000000)")
    p.add_argument("--project", default=None, metavar="FILE",
                   help="the project file to save the poses in (default: the arm's)")
    p.add_argument("--limp", nargs="+", default=None, metavar="J",
                   help="the joints to limp: names or 1-based numbers (default: all)")


def _joints(robot: Robot, given: list[str] | None) -> list[int | str]:
    """``--limp`` as the driver takes it: names, or 1-based numbers as 0-based indices."""
    if given is None:
        return list(range(robot.n))
    names = [j.name for j in robot.joints]
    out: list[int | str] = []
    for j in given:
        if j.isdigit() and 1 <= int(j) <= robot.n:
            out.append(int(j) - 1)
        elif j in names:
            out.append(j)
        else:
            raise InputError(f"--limp: {j!r} is not a joint of {robot.name}: give 1..{robot.n} "
                             f"or one of {', '.join(names)}")
    return out


def teach(robot: Robot, url: str | None = None, *, project: str | Path | None = None,
          limp: list[str] | None = None, baud: int | None = None,
          lines: TextIO | None = None, out: TextIO | None = None) -> TeachReport:
    """Teach poses on ``robot`` at ``url`` (module docstring), reading names from
    ``lines`` (default stdin) and telling ``out`` (default stderr)."""
    path = project_path(robot.model) if project is None else Path(project)
    joints = _joints(robot, limp)
    load_project(robot.model, path)                  # a malformed file: before connecting
    with Arm.connect(robot, url, baud=baud) as arm:
        return teach_on(arm, path, joints, lines=lines, out=out)


def teach_on(arm: Arm, path: Path, joints: list[int | str], *, lines: TextIO | None = None,
             out: TextIO | None = None) -> TeachReport:
    """:func:`teach` on a connected ``arm``: limp ``joints``, save the poses named on
    ``lines`` into the project file ``path``, hold at the end (Ctrl-C too)."""
    lines = sys.stdin if lines is None else lines
    out = sys.stderr if out is None else out
    robot = arm.robot
    state = load_project(robot.model, path)
    chosen = joint_indices(robot.model, joints)      # refused before anything is sent
    report = TeachReport(robot.name, arm.link.url, str(path),
                         [robot.joints[j].name for j in chosen])
    try:                    # a Ctrl-C from the first limp on ends holding
        arm.limp(chosen)
        print(f"limp: {', '.join(report.limp)}. Move the arm by hand; a name and Enter "
              "saves the pose, Enter alone prints it, Ctrl-D ends (the arm holds).",
              file=out, flush=True)
        _loop(arm, state, path, lines, out, report)
    except KeyboardInterrupt:
        print(file=out)
    finally:
        held = arm.hold()
        report.held = _user(robot, held)
        print(f"holding: {_text(robot, held)}", file=out, flush=True)
    return report


def _loop(arm: Arm, state: Project, path: Path, lines: TextIO, out: TextIO,
          report: TeachReport) -> None:
    robot, live = arm.robot, lines.isatty()
    while True:
        if live and not _ready(lines):
            print(f"\r  live: {_text(robot, arm.joints())}\033[K", end="", file=out,
                  flush=True)
            continue
        line = lines.readline()
        if not line:
            return
        name = line.strip()
        q = arm.teach_pose()
        if not name:
            print(f"pose: {_text(robot, q)}", file=out, flush=True)
            continue
        candidate = state.with_pose(name, q)
        try:
            save_project(robot.model, candidate, path)
        except (ArmlabError, OSError) as exc:
            print(f"not saved: {exc}", file=out, flush=True)
            continue
        state = candidate
        report.saved[name] = _user(robot, q)
        print(f"saved {name!r} in {path}: {_text(robot, q)}", file=out, flush=True)


def _ready(lines: TextIO) -> bool:
    """A line waits on the terminal (within :data:`LIVE_PERIOD`)."""
    return bool(select.select([lines], [], [], LIVE_PERIOD)[0])


def _user(robot: Robot, q: np.ndarray) -> list[float]:
    return [round(float(v), 3) for v in units.joints_to_user(q, robot.model.prismatic)]


def _text(robot: Robot, q: np.ndarray) -> str:
    return format_joints(robot.joints, q)


def _run(args: argparse.Namespace) -> tuple[TeachReport, str]:
    robot = load_robot(args.robot)
    data = teach(robot, args.bus, project=args.project, limp=args.limp, baud=args.baud)
    saved = ", ".join(data.saved) or "none"
    return data, f"{robot.name} on {data.bus}: poses saved in {data.project}: {saved}"

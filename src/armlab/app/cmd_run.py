"""``armlab run FILE PROGRAM [--bus URL] [--check]``: a program of a project file, headless.

FILE is a project file (poses and programs, :mod:`armlab.model.project`); its
``[project] robot`` names the arm (a shipped one, or the model file beside the project).
The whole program is planned from where the arm is and checked (limits, speeds, the
safety envelope: :func:`armlab.trajectory.plan_program`) before anything is sent; a step
that fails is one line naming the program, the step and the cause, exit 2, nothing sent.
Then each step prints one line as it ends. ``--check`` plans and checks only (the arm's
joints are read, nothing is sent). Default bus: the simulated arm, ``sim://ROBOT``.
Ctrl-C stops the running step; the arm holds (exit 130).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

from armlab.app.cli import Count, Subcommands, add_command, on_ctrl_c
from armlab.app.programs import ProgramRunner, StepProgress, start_pose
from armlab.bus import Arm, MoveStopped
from armlab.bus.transport import latency_warning
from armlab.errors import InputError
from armlab.model.project import load_project, project_model
from armlab.robot import Robot

__all__ = ["RunReport", "StepRun", "register", "run_program"]


@dataclass(frozen=True)
class StepRun:
    """One step: planned ``duration_s``; ``took_s`` and ``arrived`` once it has run."""
    index: int
    kind: str
    what: str
    duration_s: float
    state: str
    took_s: float | None = None
    arrived: bool | None = None


@dataclass(frozen=True)
class RunReport:
    """``armlab run``: the program's steps as planned (``--check``) or as run."""
    robot: str
    bus: str
    program: str
    checked_only: bool
    state: str
    steps: list[StepRun]


def register(sub: Subcommands) -> None:
    p = add_command(sub, "run", _run)
    p.add_argument("file", metavar="FILE", help="the project file (its [project] robot "
                   "names the arm)")
    p.add_argument("program", metavar="PROGRAM", help="the program's name in FILE")
    p.add_argument("--bus", default=None, metavar="URL",
                   help="the arm's bus (default: sim://ROBOT, the simulated arm)")
    p.add_argument("--baud", type=Count(1), default=None, help="baud rate (default 1000000)")
    p.add_argument("--check", action="store_true",
                   help="plan and check the program only; nothing is sent")


def run_program(file: str | Path, name: str, url: str | None = None, *,
                baud: int | None = None, check: bool = False, echo: bool = True,
                out: TextIO | None = None) -> RunReport:
    """Run (or with ``check`` plan only) program ``name`` of the project ``file`` on
    ``url``; with ``echo`` each step's line is printed as it ends."""
    model = project_model(file)
    project = load_project(model, file)
    if name not in project.programs:
        known = ", ".join(sorted(project.programs)) or "none"
        raise InputError(f"{file}: no program {name!r}; its programs: {known}")
    robot = Robot(model)
    stream = sys.stdout if out is None else out
    steps: list[StepRun] = []

    def progress(p: StepProgress) -> None:
        if p.state == "running":
            return
        report = p.report
        steps.append(StepRun(p.index, p.kind, p.what, p.duration, p.state,
                             None if report is None else report.duration,
                             None if report is None else report.arrived))
        if echo:
            print(p.line(), file=stream, flush=True)

    runner = ProgramRunner(robot, project.programs[name], on_progress=progress)
    warning = None if url is None else latency_warning(url)
    if warning:
        print(f"armlab: note: {warning}", file=sys.stderr)
    with Arm.connect(robot, url, baud=baud) as arm:
        bus = arm.link.url
        if check:
            plan = runner.check(start_pose(arm))
            steps = [StepRun(s.index, s.kind, s.what, s.duration, "planned")
                     for s in plan.steps]
            return RunReport(robot.name, bus, name, True, "checked", steps)
        with on_ctrl_c(runner.stop):
            state = runner.run(arm)
    if state == "stopped":
        raise MoveStopped(robot=robot.name, sample=0, time=0.0, reason="by the user "
                          f"(Ctrl-C) in step {runner.current} of program {name!r}")
    return RunReport(robot.name, bus, name, False, state, steps)


def _run(args: argparse.Namespace) -> tuple[RunReport, str]:
    data = run_program(args.file, args.program, args.bus, baud=args.baud, check=args.check,
                       out=sys.stderr if args.json else None)
    if data.checked_only:
        lines = [f"step {s.index}/{len(data.steps)} {s.what}: {s.duration_s:.2f} s"
                 for s in data.steps]
        total = sum(s.duration_s for s in data.steps)
        lines.append(f"program {data.program!r} checked on {data.bus}: {len(data.steps)} "
                     f"steps, {total:.2f} s from where {data.robot} is; nothing was sent")
        return data, "\n".join(lines)
    return data, f"program {data.program!r} on {data.bus}: {data.state}"

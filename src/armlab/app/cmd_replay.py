"""``armlab replay DIR`` (drive an arm with a recording) and ``armlab plot DIR``.

``replay DIR [--bus URL] [--robot ROBOT] [--speed FACTOR] [--record DIR2]``: the
recording's commanded joint samples streamed to the arm at their recorded times (or
FACTOR times as fast: 0.5 is half speed; faster than recorded, every joint within its
servo's speed) (:mod:`armlab.app.replay`:
what is replayed, and the checks, all made before anything is sent). ROBOT defaults to
the recording's (``armlab.robot`` in its metadata), the bus to its simulated arm,
``sim://ROBOT``. The arm first moves to the first sample with a planned move, and says
so. ``--record DIR2`` records the replay (its summary on stderr, as ``armlab move
--record`` says it). Ctrl-C stops it; the arm holds (exit 130).

``plot DIR [-o FILE] [--joints NAME...]``: each joint commanded against measured, one
panel per joint, degrees (mm for a prismatic joint), written to FILE (``.png`` or
``.svg``; default ``DIR.png`` beside the directory).

A directory that is missing, is no recording or was never closed, another robot's
recording, a sample outside a joint's limits, a recording without samples: one line,
exit 2, nothing sent.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from armlab.app.cli import Count, Subcommands, add_command, on_ctrl_c
from armlab.app.output import check_writable, write_with
from armlab.app.replay import (
    MAX_SPEED,
    ReplayReport,
    check_plan,
    replay,
    replay_plan,
    replay_report,
)
from armlab.app.text import format_joints
from armlab.bus import Arm, MoveStopped
from armlab.bus.transport import latency_warning
from armlab.errors import InputError
from armlab.recording import Recorded, RecordingError, load
from armlab.recording.writer import check_destination
from armlab.robot import Robot, load_robot

__all__ = ["PlotReport", "plot", "register", "replay_recording"]


def register(sub: Subcommands) -> None:
    p = add_command(sub, "replay", _replay)
    p.add_argument("dir", metavar="DIR", help="the recording (a rosbag2 directory)")
    p.add_argument("--bus", default=None, metavar="URL",
                   help="the arm's bus (default: sim://ROBOT, the simulated arm)")
    p.add_argument("--baud", type=Count(1), default=None, help="baud rate (default 1000000)")
    p.add_argument("--robot", default=None, metavar="ROBOT",
                   help="the arm (default: the recording's robot); its joints must be "
                   "the recording's")
    p.add_argument("--speed", type=float, default=1.0, metavar="FACTOR",
                   help="the pace, times the recorded one (default 1; 0.5: half as fast; "
                   f"at most {MAX_SPEED:g}, each joint within its servo's speed)")
    p.add_argument("--record", type=Path, default=None, metavar="DIR2",
                   help="record the replay to DIR2, a new rosbag2 directory (MCAP)")
    p = add_command(sub, "plot", _plot)
    p.add_argument("dir", metavar="DIR", help="the recording (a rosbag2 directory)")
    p.add_argument("-o", "--output", default=None, metavar="FILE",
                   help="the image file, .png or .svg (default: DIR.png)")
    p.add_argument("--joints", nargs="+", default=None, metavar="NAME",
                   help="the joints to plot, by name (default: all)")


def _robot(recorded: Recorded, name: str | None) -> Robot:
    """``name``'s robot, else the recording's (a model file's arm is named by its model,
    not its file: then --robot gives the file)."""
    if name is not None:
        return load_robot(name)
    if not recorded.robot:
        raise RecordingError(f"{recorded.path}: the recording does not name its robot "
                             "(no armlab.robot in its metadata.yaml); give --robot")
    try:
        return load_robot(recorded.robot)
    except InputError as exc:
        raise InputError(f"{recorded.path}: recorded on {recorded.robot}: {exc}; give "
                         "its model file with --robot FILE") from None


def replay_recording(path: str | Path, url: str | None = None, robot: str | None = None, *,
                     baud: int | None = None, speed: float = 1.0,
                     record: str | Path | None = None,
                     say: Callable[[str], None] | None = None) -> ReplayReport:
    """Replay the recording in ``path`` on ``url`` (default: the simulated arm) at
    ``speed`` times its pace; the recording, the robot and the pace are checked before
    the bus opens, the samples against the arm's limits before anything is sent.
    ``record``: record the replay there."""
    recorded = load(path)
    arm_robot = _robot(recorded, robot)
    plan = replay_plan(recorded, arm_robot, speed)
    tell = say or (lambda line: None)
    if recorded.robot and arm_robot.name != recorded.robot:
        tell(f"note: a recording of {recorded.robot} replayed on {arm_robot.name} "
             "(the same joints)")
    if record is not None:
        check_destination(record)
    warning = None if url is None else latency_warning(url)
    if warning:
        print(f"armlab: note: {warning}", file=sys.stderr)
    with Arm.connect(arm_robot, url, baud=baud) as arm:
        if record is not None:
            check_plan(arm, plan)            # a refused replay starts no recording
        recording = None if record is None else arm.record(record)
        try:
            with on_ctrl_c(arm.request_stop):
                approach, stream = replay(arm, plan, say=tell)
        except MoveStopped as exc:
            raise _stopped(arm, recorded.path, exc) from None
        finally:
            if recording is not None:
                recording.close()
                print(f"armlab: {recording.summary()}", file=sys.stderr)
        return replay_report(plan, arm, approach, stream,
                             None if recording is None else recording.summary())


def _stopped(arm: Arm, path: Path, exc: MoveStopped) -> MoveStopped:
    """The stop, worded for the command line: where the arm holds, degrees and mm."""
    holds = "where it is" if exc.held is None else (
        f"at {format_joints(arm.model.joints, exc.held)}")
    return MoveStopped(robot=exc.robot, sample=exc.sample, time=exc.time, held=exc.held,
                       reason=f"by the user (Ctrl-C) replaying {path}", holds=holds)


def _replay(args: argparse.Namespace) -> tuple[ReplayReport, str]:
    out = sys.stderr if args.json else sys.stdout
    data = replay_recording(args.dir, args.bus, args.robot, baud=args.baud,
                            speed=args.speed, record=args.record,
                            say=lambda line: print(line, file=out, flush=True))
    return data, f"replayed {data.path} on {data.bus}: {data.summary}"


@dataclass(frozen=True)
class PlotReport:
    """``armlab plot``: the image written and what it shows."""
    path: str
    plot: str
    joints: list[str]
    commanded: int
    measured: int


def plot(path: str | Path, output: str | Path | None = None,
         joints: Sequence[str] | None = None) -> PlotReport:
    """Plot the recording in ``path``, commanded against measured per joint, to
    ``output`` (default: ``path`` + ``.png``, beside the directory)."""
    # matplotlib is imported only when a plot is asked for
    from armlab.recording.plots import plot_recording, selected_joints
    from armlab.trajectory.plots import plot_format
    target = Path(output) if output is not None else _beside(Path(path))
    plot_format(target)
    check_writable(target, "plot")
    recorded = load(path)
    chosen = [recorded.joints[j] for j in selected_joints(recorded, joints)]
    write_with(target, "plot", lambda: plot_recording(recorded, target, joints=chosen))
    return PlotReport(str(recorded.path), str(target), chosen, len(recorded.commanded),
                      len(recorded.measured))


def _beside(path: Path) -> Path:
    """``DIR.png`` beside the directory (``.`` or ``..``: the one they name)."""
    if path.name in ("", "..") or path == Path("."):
        path = path.resolve()
    return path.parent / f"{path.name}.png"


def _plot(args: argparse.Namespace) -> tuple[PlotReport, str]:
    data = plot(args.dir, args.output, args.joints)
    return data, (f"plotted {data.path} to {data.plot}: {', '.join(data.joints)}, "
                  f"{data.commanded} commanded and {data.measured} measured samples")

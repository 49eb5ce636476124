"""``armlab record``: record an arm that something else moves.

``armlab record DIR --bus URL [--robot ROBOT] [--rate HZ] [--duration S]`` connects to
the arm on ``URL`` (a serial port, ``socket://127.0.0.1:PORT`` of an ``armlab sim-bus``
another program drives, ``sim://ROBOT``), reads its joints ``HZ`` times a second and
every device's condition once a second, and writes them with their ``/tf`` and the URDF
to the new rosbag2 directory ``DIR`` (:mod:`armlab.recording`) until ``S`` seconds have
passed or Ctrl-C. It sends nothing to the arm but reads (:mod:`armlab.bus.watching`).
``ROBOT`` defaults to the name in a ``sim://ROBOT`` URL.
"""

from __future__ import annotations

import argparse
import sys
import threading
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import urlsplit

from armlab.app.cli import Number, Subcommands, add_command, on_ctrl_c
from armlab.bus import Arm
from armlab.bus.watching import check_rate, watch
from armlab.errors import InputError
from armlab.recording.writer import check_destination
from armlab.robot import load_robot

__all__ = ["RecordReport", "record", "register"]


@dataclass(frozen=True)
class RecordReport:
    """``armlab record``: where, what, for how long."""
    robot: str
    bus: str
    path: str
    readings: int
    missed: int
    duration_s: float
    summary: str


def register(sub: Subcommands) -> None:
    p = add_command(sub, "record", _run)
    p.add_argument("directory", type=Path, metavar="DIR",
                   help="a new directory for the recording (rosbag2, MCAP storage)")
    p.add_argument("--bus", required=True, metavar="URL",
                   help="the arm's bus: a serial device, socket://127.0.0.1:PORT, sim://ROBOT")
    p.add_argument("--robot", default=None, metavar="ROBOT",
                   help="the arm's model (default: the name in a sim://ROBOT URL)")
    p.add_argument("--rate", type=Number("Hz", "positive"), default=25.0, metavar="HZ",
                   help="joint readings per second (default 25, at most 100)")
    p.add_argument("--duration", type=Number("s", "positive"), default=None, metavar="S",
                   help="stop after S seconds (default: at Ctrl-C)")
    p.add_argument("--baud", type=int, default=None, help="baud rate (default 1000000)")


def robot_of(url: str, robot: str | None) -> str:
    """The model to watch ``url`` with: ``robot``, else a ``sim://`` URL's name."""
    if robot is not None:
        return robot
    parts = urlsplit(url)
    if parts.scheme == "sim" and parts.netloc:
        return parts.netloc
    raise InputError(f"--bus {url}: give --robot ROBOT, the model of the arm on that bus")


def record(directory: Path, url: str, robot_name: str | None = None, rate: float = 25.0,
           duration: float | None = None, baud: int | None = None,
           stop: threading.Event | None = None) -> RecordReport:
    """Watch the arm on ``url`` into the new recording ``directory`` (module docstring)."""
    robot = load_robot(robot_of(url, robot_name))
    rate = check_rate(rate, "--rate")
    check_destination(directory)              # before anything is opened
    stop = threading.Event() if stop is None else stop
    with (Arm.connect(robot, url, baud=baud) as arm, on_ctrl_c(stop.set),
          arm.record(directory) as recording):
        print(f"armlab: recording {robot.name} on {arm.link.url} to {directory} "
              "(Ctrl-C stops)", file=sys.stderr, flush=True)
        watched = watch(arm, 1.0 / rate, duration=duration, stop=stop)
    return RecordReport(robot.name, arm.link.url, str(directory), watched.readings,
                        watched.missed, watched.duration, recording.summary())


def _run(args: argparse.Namespace) -> tuple[RecordReport, str]:
    data = record(args.directory, args.bus, args.robot, args.rate, args.duration, args.baud)
    text = (f"{data.summary}\n{data.readings} readings in {data.duration_s:.1f} s, "
            f"{data.missed} missed")
    return data, text

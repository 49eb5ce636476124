"""``armlab foxglove ROBOT [--bus URL] [--port N] [--rate HZ]``: the live view of an arm.

Connects to the arm (default: the simulated arm, ``sim://ROBOT``), serves the Foxglove
live view on 127.0.0.1 (:mod:`armlab.app.foxglove`: ``/joint_states``, ``/tf``,
``/robot_description``) and prints its websocket URL on the first line; then reads the
joints ``--rate`` times a second (default 25) and publishes each reading, without moving
the arm: it watches an arm something else moves. Ctrl-C stops it (exit 0) and it says
how many readings it sent. Needs the Foxglove SDK (``pip install 'armlab[foxglove]'``);
without it the command says so in one line.
"""

from __future__ import annotations

import argparse
import sys
import threading
from dataclasses import dataclass

from armlab.app.cli import Count, Number, Subcommands, add_command, on_ctrl_c
from armlab.robot import load_robot

__all__ = ["DEFAULT_RATE", "Watched", "register"]

#: Hz, the default reading rate (the GUI's)
DEFAULT_RATE = 25.0


@dataclass(frozen=True)
class Watched:
    """What the live view served: where, which arm on which bus, how many readings
    (and reads that failed, skipped)."""
    url: str
    robot: str
    bus: str
    readings: int
    missed: int


def register(sub: Subcommands) -> None:
    p = add_command(sub, "foxglove", _run)
    p.add_argument("robot", metavar="ROBOT")
    p.add_argument("--bus", default=None, metavar="URL",
                   help="the arm's bus (default: sim://ROBOT, the simulated arm)")
    p.add_argument("--port", type=Count(0), default=8765, metavar="N",
                   help="the websocket port on 127.0.0.1 (default 8765; 0: any free port)")
    p.add_argument("--rate", type=Number("Hz", "positive"), default=DEFAULT_RATE,
                   metavar="HZ", help=f"joint readings per second (default {DEFAULT_RATE:g})")


def _run(args: argparse.Namespace) -> tuple[Watched, str]:
    from armlab.app.foxglove import LiveView, check_port, check_rate, import_foxglove, watch
    from armlab.bus import Arm
    import_foxglove()                   # the extra, the port and the rate before the bus
    check_port(args.port, "--port")
    rate = check_rate(args.rate, "--rate")
    robot = load_robot(args.robot)
    arm = Arm.connect(robot, args.bus)
    try:
        view = LiveView(robot, port=args.port)
    except BaseException:
        arm.close()
        raise
    bus = args.bus or f"sim://{robot.name}"
    stop = threading.Event()
    try:
        print(view.url, flush=True)
        print(f"armlab foxglove: {robot.name} on {bus} at {rate:g} Hz; open {view.app_url()} "
              f"(or connect Foxglove to {view.url}); Ctrl-C stops", file=sys.stderr,
              flush=True)
        with on_ctrl_c(stop.set):
            watched = watch(arm, view, rate, stop)
    finally:
        view.close()
        arm.close()
    return (Watched(view.url, robot.name, bus, watched.readings, watched.missed),
            f"armlab foxglove: stopped after {watched.readings} readings "
            f"({watched.missed} missed)")

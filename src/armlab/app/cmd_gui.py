"""``armlab gui [ROBOT ...] [--bus URL] [--http-port N] [--no-browser]``: the lab GUI.

Starts a local web server on 127.0.0.1 (``--host`` to change it: an IP address), prints
its URL, opens the browser unless ``--no-browser``, and is connected at start to the
simulated arm (``sim://ROBOT`` in this process) unless ``--bus`` names a port. The robot
selector offers the shipped arms and the model files named here (the first ROBOT is the
one shown at start). Only the page's own origin may open the GUI's websocket
(``--allow-origin`` adds others); a tab's port URL reaches TCP on this machine only
(``--allow-remote-bus`` for another host). ``--foxglove`` also serves the Foxglove live
view of the measured arm (:mod:`armlab.app.foxglove`, on 127.0.0.1, ``--foxglove-port``,
default 8765) and prints its websocket URL on the second line. The Record toggle records
the arm to a new directory under ``--record-dir`` (default ``./recordings``), named by the
GUI; each closed recording's summary is printed when the GUI stops. Ctrl-C stops it.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from armlab.app.cli import Count, Subcommands, add_command, on_ctrl_c
from armlab.app.results import OMIT_NONE

if TYPE_CHECKING:
    from armlab.app.foxglove import LiveView
    from armlab.app.gui.session import Session
    from armlab.robot import Robot

__all__ = ["Served", "register"]

#: s the start waits for the port to open (or fail) before it says which: a simulated
#: arm opens in well under a second, a serial device fails at once
OPEN_WAIT = 30.0
STOP_POLL = 0.05       # s between looks at a Ctrl-C while the port opens


@dataclass(frozen=True)
class Served:
    """Where the GUI was served (and the Foxglove live view, with ``--foxglove``)."""
    url: str
    foxglove: str | None = field(default=None, metadata=OMIT_NONE)


def register(sub: Subcommands) -> None:
    p = add_command(sub, "gui", _run)
    p.add_argument("robot", metavar="ROBOT", nargs="*", default=["puma"],
                   help="scara, anthropomorphic, puma (default) or model files: the first "
                        "is shown, all are offered by the robot selector")
    p.add_argument("--bus", default=None, metavar="URL",
                   help="the arm's bus (default: sim://ROBOT, the simulated arm)")
    p.add_argument("--http-port", type=Count(0), default=8080, metavar="N",
                   help="the web server's port (default 8080; 0: any free port)")
    p.add_argument("--host", default="127.0.0.1", metavar="H",
                   help="IP address to listen on (default 127.0.0.1: this machine only)")
    p.add_argument("--allow-origin", action="append", default=[], metavar="ORIGIN",
                   help="also accept the GUI's websocket from pages of ORIGIN, e.g. "
                        "http://192.168.1.5:8080 (repeatable)")
    p.add_argument("--allow-remote-bus", action="store_true",
                   help="let a tab's port URL reach socket:// on another host")
    p.add_argument("--project", default=None, metavar="FILE",
                   help="the first arm's poses and programs (default: beside its model "
                        "file; ROBOT.project.toml here for a shipped arm)")
    p.add_argument("--record-dir", default=None, metavar="PATH",
                   help="the folder the Record toggle's recordings go in, one new "
                        "directory ROBOT-UTCTIME each (default ./recordings)")
    p.add_argument("--no-browser", action="store_true", help="do not open a browser")
    p.add_argument("--foxglove", action="store_true",
                   help="also serve the measured arm to Foxglove (needs armlab[foxglove])")
    p.add_argument("--foxglove-port", type=Count(0), default=8765, metavar="N",
                   help="the Foxglove websocket's port on 127.0.0.1 (default 8765; 0: any "
                        "free port)")


def _run(args: argparse.Namespace) -> tuple[Served, str]:
    from armlab.app.gui.offer import Offer
    from armlab.app.gui.server import check_origin, check_port, parse_host
    from armlab.app.gui.session import RECORD_DIR, Session
    from armlab.app.gui.view import serve_gui
    from armlab.robot import load_robot
    parse_host(args.host)                   # before the arms load: a typo fails at once
    check_port(args.http_port)
    origins = [check_origin(o) for o in args.allow_origin]
    robots = [load_robot(r) for r in args.robot]
    offer = Offer(robots, bus=args.bus, allow_remote_bus=args.allow_remote_bus)
    view = _live_view(args, robots[0])      # the extra and the port, before the arm
    try:
        session = Session(robots[0], args.bus, offer=offer, project=args.project,
                          record_dir=args.record_dir or RECORD_DIR)
    except BaseException:
        _close(view)
        raise
    stop = threading.Event()
    try:
        app = serve_gui(session, host=args.host, port=args.http_port,
                        open_browser=not args.no_browser, allow_origins=origins)
    except BaseException:
        session.close()
        _close(view)
        raise
    unfollow = None
    # from here every way out stops the servers and closes the session; Ctrl-C sets
    # ``stop`` (a handler of our own: a program started with SIGINT ignored, as a
    # background job of a script is, stops too), also while the port is still opening
    try:
        with on_ctrl_c(stop.set):
            print(app.url, flush=True)
            if view is not None:
                from armlab.app.foxglove import follow_session
                unfollow = follow_session(view, session)
                print(view.url, flush=True)
                print(f"armlab gui: Foxglove live view on {view.url}", file=sys.stderr,
                      flush=True)
            line = _port_line(session, args.bus, stop)
            if not stop.is_set():
                print(f"armlab gui: {line}; Ctrl-C stops", file=sys.stderr, flush=True)
            stop.wait()
    except KeyboardInterrupt:
        pass
    finally:
        if unfollow is not None:
            unfollow()
        app.stop()
        session.close()
        _close(view)
        for line in session.recorded:
            print(f"armlab gui: {line}", file=sys.stderr, flush=True)
    return Served(app.url, None if view is None else view.url), "armlab gui: stopped"


def _live_view(args: argparse.Namespace, robot: Robot) -> LiveView | None:
    """The Foxglove live view ``--foxglove`` asks for (None without it)."""
    if not args.foxglove:
        return None
    from armlab.app.foxglove import LiveView, check_port
    return LiveView(robot, port=check_port(args.foxglove_port, "--foxglove-port"))


def _close(view: LiveView | None) -> None:
    if view is not None:
        view.close()


def _port_line(session: Session, bus: str | None, stop: threading.Event) -> str:
    """What the port is, once its opening is over (at most :data:`OPEN_WAIT` s, and not
    past ``stop``): connected, or not and why (the session's own message, the one line
    the GUI shows too)."""
    url = bus or f"sim://{session.robot.name}"
    deadline = time.monotonic() + OPEN_WAIT
    while not session.settled.wait(STOP_POLL):
        if stop.is_set() or time.monotonic() >= deadline:
            return f"{session.robot.name}, still opening {url}"
    if session.port_error is not None:
        return f"{session.robot.name}, not connected: {session.port_error}"
    return f"{session.robot.name} on {session.connected_url or url}"

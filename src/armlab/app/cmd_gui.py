"""``armlab gui [ROBOT] [--bus URL] [--http-port N] [--no-browser]``: the lab GUI.

Starts a local web server on 127.0.0.1 (``--host`` to change it), prints its URL, opens
the browser unless ``--no-browser``, and is connected at start to the simulated arm
(``sim://ROBOT`` in this process) unless ``--bus`` names a port. Ctrl-C stops it.
"""

from __future__ import annotations

import argparse
import sys
import threading
from dataclasses import dataclass

from armlab.app.cli import Subcommands, add_command
from armlab.errors import InputError

__all__ = ["Served", "register"]


@dataclass(frozen=True)
class Served:
    """Where the GUI was served."""
    url: str


def register(sub: Subcommands) -> None:
    p = add_command(sub, "gui", _run)
    p.add_argument("robot", metavar="ROBOT", nargs="?", default="puma",
                   help="scara, anthropomorphic, puma (default) or a model file")
    p.add_argument("--bus", default=None, metavar="URL",
                   help="the arm's bus (default: sim://ROBOT, the simulated arm)")
    p.add_argument("--http-port", type=int, default=8080, metavar="N",
                   help="the web server's port (default 8080; 0: any free port)")
    p.add_argument("--host", default="127.0.0.1", metavar="H",
                   help="address to listen on (default 127.0.0.1: this machine only)")
    p.add_argument("--no-browser", action="store_true", help="do not open a browser")


def _run(args: argparse.Namespace) -> tuple[Served, str]:
    from armlab.app.gui.session import Session
    from armlab.app.gui.view import serve_gui
    if not 0 <= args.http_port <= 65535:
        raise InputError(f"--http-port must be in 0..65535; got {args.http_port}")
    session = Session(args.robot, args.bus)
    stop = threading.Event()
    try:
        app = serve_gui(session, host=args.host, port=args.http_port,
                        open_browser=not args.no_browser)
    except OSError as exc:
        session.close()
        raise InputError(f"cannot serve on {args.host}:{args.http_port}: "
                         f"{exc.strerror or exc}") from exc
    print(app.url, flush=True)
    print(f"armlab gui: {session.robot.name} on "
          f"{args.bus or 'sim://' + session.robot.name}; Ctrl-C stops", file=sys.stderr,
          flush=True)
    try:
        stop.wait()
    except KeyboardInterrupt:
        pass
    finally:
        app.stop()
        session.close()
    return Served(app.url), "armlab gui: stopped"

"""The ``armlab`` command line. Millimetres and degrees, like the founding document.

Every command takes ``--json``. Bad input prints one line (``armlab: error: ...``) and
exits with status 2; a target that cannot be solved exits with status 1.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Callable, Sequence
from typing import Any

from armlab.app import operations
from armlab.app.text import format_describe, format_forward, format_inverse
from armlab.errors import ArmlabError, KinematicsError
from armlab.robot import Robot, load_robot

__all__ = ["main"]


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="armlab", description="Design, analyse and drive small servo-built arms. "
        "ROBOT is scara, anthropomorphic, puma or the path of a model file.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def command(name: str, help_text: str) -> argparse.ArgumentParser:
        p = sub.add_parser(name, help=help_text, description=help_text)
        p.add_argument("--json", action="store_true", help="print JSON instead of text")
        return p

    command("demo", "print the three arms and solve one IK for each")
    p = command("info", "describe an arm: joints, limits, servos, poses")
    p.add_argument("robot", metavar="ROBOT")
    p = command("fk", "forward kinematics: joint values (deg; mm for prismatic) to tool pose")
    p.add_argument("robot", metavar="ROBOT")
    p.add_argument("q", nargs="+", type=float, metavar="Q")
    p = command("ik", "inverse kinematics: target x y z (mm) to joint values")
    p.add_argument("robot", metavar="ROBOT")
    for axis in "xyz":
        p.add_argument(axis, type=float, metavar=axis.upper(), help=f"{axis} in mm")
    p.add_argument("--rpy", nargs=3, type=float, metavar=("ROLL", "PITCH", "YAW"),
                   help="orientation in degrees, R = Rz(yaw)·Ry(pitch)·Rx(roll); "
                   "default: the arm's automatic orientation (approach axis down)")
    p.add_argument("--all", action="store_true", help="list every branch")
    p.add_argument("--near", nargs="+", type=float, metavar="Q",
                   help="choose the solution nearest these joint values (default: home)")
    return parser


def _demo(args: argparse.Namespace) -> tuple[Any, str]:
    from armlab.app.demo import run_demo
    data = run_demo()
    return data, str(data.pop("text"))


def _info(args: argparse.Namespace) -> tuple[Any, str]:
    data = operations.describe(_robot(args.robot))
    return data, format_describe(data)


def _fk(args: argparse.Namespace) -> tuple[Any, str]:
    data = operations.forward(_robot(args.robot), args.q)
    return data, format_forward(data)


def _ik(args: argparse.Namespace) -> tuple[Any, str]:
    data = operations.inverse(_robot(args.robot), (args.x, args.y, args.z), args.rpy, args.all,
                              args.near)
    return data, format_inverse(data)


def _robot(name: str) -> Robot:
    return load_robot(name)


_COMMANDS: dict[str, Callable[[argparse.Namespace], tuple[Any, str]]] = {
    "demo": _demo, "info": _info, "fk": _fk, "ik": _ik,
}


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        data, text = _COMMANDS[args.command](args)
    except KinematicsError as exc:
        print(f"armlab: {exc}", file=sys.stderr)
        return 1
    except ArmlabError as exc:
        print(f"armlab: error: {exc}", file=sys.stderr)
        return 2
    try:
        print(json.dumps(data, indent=2) if args.json else text, flush=True)
    except BrokenPipeError:
        # the reader went away (armlab ... | head): not an error of ours
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

"""The ``armlab`` command line. Millimetres and degrees, like the founding document.

Every command takes ``--json``. An error prints one line and exits with the status
:data:`EXIT_STATUS` gives its class: 1 (``armlab: ...``) for a target or a line that
cannot be solved, 2 (``armlab: error: ...``) for bad input and everything else.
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
from armlab.errors import ArmlabError
from armlab.robot import load_robot

__all__ = ["EXIT_STATUS", "add_command", "exit_status", "main"]

#: the exit status of an error, by the first of its classes (most specific first, along
#: its MRO) listed here; named, not imported, so that no command loads another's layer
EXIT_STATUS: dict[str, int] = {
    "armlab.errors.KinematicsError": 1,         # no IK solution: reach, limits, numeric
    "armlab.trajectory.errors.LineError": 1,    # a Cartesian line leaves the workspace
    "armlab.errors.ArmlabError": 2,             # bad input, files, plans, limits, the bus
}


#: a command's handler takes the parsed arguments and returns (JSON-able data, text)
Handler = Callable[[argparse.Namespace], tuple[Any, str]]


def add_command(sub: Any, name: str, help_text: str, handler: Handler
                ) -> argparse.ArgumentParser:
    """Register a sub-command (every command takes ``--json``); used by the command
    modules' ``register(sub)``."""
    p: argparse.ArgumentParser = sub.add_parser(name, help=help_text, description=help_text)
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    p.set_defaults(handler=handler)
    return p


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="armlab", description="Design, analyse and drive small servo-built arms. "
        "ROBOT is scara, anthropomorphic, puma or the path of a model file.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in _command_modules():
        module.register(sub)
    return parser


def _register_kinematics(sub: Any) -> None:
    add_command(sub, "demo", "print the three arms and solve one IK for each", _demo)
    p = add_command(sub, "info", "describe an arm: joints, limits, servos, poses", _info)
    p.add_argument("robot", metavar="ROBOT")
    p = add_command(sub, "fk", "forward kinematics: joint values (deg; mm for prismatic) to "
                    "tool pose", _fk)
    p.add_argument("robot", metavar="ROBOT")
    p.add_argument("q", nargs="+", type=float, metavar="Q")
    p = add_command(sub, "ik", "inverse kinematics: target x y z (mm) to joint values", _ik)
    p.add_argument("robot", metavar="ROBOT")
    for axis in "xyz":
        p.add_argument(axis, type=float, metavar=axis.upper(), help=f"{axis} in mm")
    p.add_argument("--rpy", nargs=3, type=float, metavar=("ROLL", "PITCH", "YAW"),
                   help="orientation in degrees, R = Rz(yaw)·Ry(pitch)·Rx(roll); "
                   "default: the arm's automatic orientation (approach axis down)")
    p.add_argument("--all", action="store_true", help="list every branch")
    p.add_argument("--near", nargs="+", type=float, metavar="Q",
                   help="choose the solution nearest these joint values (default: home)")


def _demo(args: argparse.Namespace) -> tuple[Any, str]:
    from armlab.app.demo import run_demo
    data = run_demo()
    return data, str(data.pop("text"))


def _info(args: argparse.Namespace) -> tuple[Any, str]:
    data = operations.describe(load_robot(args.robot))
    return data, format_describe(data)


def _fk(args: argparse.Namespace) -> tuple[Any, str]:
    data = operations.forward(load_robot(args.robot), args.q)
    return data, format_forward(data)


def _ik(args: argparse.Namespace) -> tuple[Any, str]:
    data = operations.inverse(load_robot(args.robot), (args.x, args.y, args.z), args.rpy,
                              args.all, args.near)
    return data, format_inverse(data)


class _Kinematics:
    register = staticmethod(_register_kinematics)


def _command_modules() -> list[Any]:
    """Each layer's commands live in their own module with a ``register(sub)``."""
    from armlab.app import (
        cmd_bus,
        cmd_dynamics,
        cmd_equations,
        cmd_gui,
        cmd_simbus,
        cmd_size,
        cmd_traj,
        cmd_urdf,
        cmd_workspace,
    )
    return [_Kinematics, cmd_dynamics, cmd_equations, cmd_size, cmd_traj, cmd_workspace,
            cmd_urdf, cmd_bus, cmd_simbus, cmd_gui]


def exit_status(exc: ArmlabError) -> int:
    """The CLI's exit status for ``exc``, from :data:`EXIT_STATUS`."""
    for cls in type(exc).__mro__:
        status = EXIT_STATUS.get(f"{cls.__module__}.{cls.__qualname__}")
        if status is not None:
            return status
    raise AssertionError("unreachable: ArmlabError is in the table")  # pragma: no cover


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        data, text = args.handler(args)
    except ArmlabError as exc:
        status = exit_status(exc)
        print(f"armlab: {'error: ' if status == 2 else ''}{exc}", file=sys.stderr)
        return status
    try:
        print(json.dumps(data, indent=2) if args.json else text, flush=True)
    except BrokenPipeError:
        # the reader went away (armlab ... | head): not an error of ours
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

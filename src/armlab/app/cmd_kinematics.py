"""``armlab demo``, ``info``, ``fk`` and ``ik``: the arm's description and its kinematics
in millimetres and degrees (:mod:`armlab.app.operations`, rendered by
:mod:`armlab.app.text`)."""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field

from armlab.app import operations
from armlab.app.cli import Number, Subcommands, add_command
from armlab.app.results import INLINE
from armlab.app.text import format_describe, format_forward, format_inverse
from armlab.robot import load_robot

__all__ = ["DEMO_TARGETS", "Demo", "DemoArm", "register", "run_demo"]

#: one reachable target per arm, mm (automatic orientation)
DEMO_TARGETS = {"scara": (300.0, 150.0, 150.0), "anthropomorphic": (250.0, 50.0, 0.0),
                "puma": (300.0, 100.0, 200.0)}


@dataclass(frozen=True)
class DemoArm:
    info: operations.Description
    ik: operations.Inverse


@dataclass(frozen=True)
class Demo:
    """``armlab demo``: each shipped arm's description and its demo target's IK, keyed
    by the arm's name."""
    arms: dict[str, DemoArm] = field(metadata=INLINE)


def register(sub: Subcommands) -> None:
    add_command(sub, "demo", _demo)
    p = add_command(sub, "info", _info)
    p.add_argument("robot", metavar="ROBOT")
    p = add_command(sub, "fk", _fk)
    p.add_argument("robot", metavar="ROBOT")
    p.add_argument("q", nargs="+", type=Number("deg or mm"), metavar="Q")
    p = add_command(sub, "ik", _ik)
    p.add_argument("robot", metavar="ROBOT")
    for axis in "xyz":
        p.add_argument(axis, type=Number("mm"), metavar=axis.upper(), help=f"{axis} in mm")
    p.add_argument("--rpy", nargs=3, type=Number("deg"), metavar=("ROLL", "PITCH", "YAW"),
                   help="orientation in degrees, R = Rz(yaw)·Ry(pitch)·Rx(roll); "
                   "default: the arm's automatic orientation (approach axis down)")
    p.add_argument("--all", action="store_true", help="list every branch")
    p.add_argument("--near", nargs="+", type=Number("deg or mm"), metavar="Q",
                   help="choose the solution nearest these joint values (default: home)")


def run_demo() -> tuple[Demo, str]:
    """Describe each shipped arm and solve its demo target; the result and its text."""
    parts, arms = [], {}
    for name, xyz in DEMO_TARGETS.items():
        robot = load_robot(name)
        arm = DemoArm(operations.describe(robot),
                      operations.inverse(robot, xyz, all_branches=True))
        arms[name] = arm
        parts.append(format_describe(arm.info))
        parts.append(f"  IK of ({', '.join(f'{v:g}' for v in xyz)}) mm:")
        parts.append("  " + format_inverse(arm.ik).replace("\n", "\n  "))
        parts.append("")
    return Demo(arms), "\n".join(parts)


def _demo(args: argparse.Namespace) -> tuple[Demo, str]:
    return run_demo()


def _info(args: argparse.Namespace) -> tuple[operations.Description, str]:
    data = operations.describe(load_robot(args.robot))
    return data, format_describe(data)


def _fk(args: argparse.Namespace) -> tuple[operations.Forward, str]:
    data = operations.forward(load_robot(args.robot), args.q)
    return data, format_forward(data)


def _ik(args: argparse.Namespace) -> tuple[operations.Inverse, str]:
    data = operations.inverse(load_robot(args.robot), (args.x, args.y, args.z), args.rpy,
                              args.all, args.near)
    return data, format_inverse(data)

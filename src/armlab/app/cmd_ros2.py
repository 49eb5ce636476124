"""``armlab ros2`` and ``armlab ros2-control``: an arm for ROS 2.

``armlab ros2 ROBOT [--bus URL] [--rate HZ] [--duration S]`` runs the experimental bridge
(:mod:`armlab.app.ros2_bridge`, the ``ros2`` extra): it prints one line naming the node
and its topics (with ``--json``, a one-line JSON object), serves until Ctrl-C (or
``--duration``) and ends with the counts of joint states published (and of reads that
failed and were skipped) and of trajectories followed and refused. Without the extra it
says what to install in one line, exit 2, before it connects to the arm.

``armlab ros2-control ROBOT [-o FILE] [--controllers FILE] [--plugin NAME]`` exports the
URDF with its ``<ros2_control>`` block and the controllers' YAML
(:mod:`armlab.dynamics.ros2_control`): without ``-o`` it prints the URDF; ``-o`` writes it
to FILE and the YAML to ``--controllers`` (default: beside it, ``<stem>_controllers.yaml``)
and prints both paths. ``--json`` gives the texts or the paths.
"""

from __future__ import annotations

import argparse
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

from armlab.app.cli import Count, Number, Subcommands, add_command, on_ctrl_c
from armlab.app.output import check_writable, write_output
from armlab.app.results import OMIT_NONE, to_json
from armlab.dynamics.ros2_control import PLACEHOLDER_PLUGIN, controllers_yaml, ros2_control_urdf
from armlab.robot import load_robot

__all__ = ["BridgeReport", "Ros2Control", "Serving", "register", "ros2_control_report"]


@dataclass(frozen=True)
class Ros2Control:
    """The URDF and controllers texts, or the paths they were written to."""
    robot: str
    plugin: str
    urdf: str | None = field(default=None, metadata=OMIT_NONE)
    controllers: str | None = field(default=None, metadata=OMIT_NONE)
    path: str | None = field(default=None, metadata=OMIT_NONE)
    controllers_path: str | None = field(default=None, metadata=OMIT_NONE)


@dataclass(frozen=True)
class Serving:
    """``armlab ros2``'s first line: the node, where it is seen, its topics."""
    robot: str
    bus: str
    node: str
    domain: str
    discovery: str
    joint_states: str
    rate_hz: float
    description: str
    trajectory: str


@dataclass(frozen=True)
class BridgeReport:
    """``armlab ros2``: what the bridge did."""
    robot: str
    bus: str
    node: str
    joint_states: int
    missed_reads: int
    followed: int
    refused: int


def register(sub: Subcommands) -> None:
    p = add_command(sub, "ros2", _bridge)
    p.add_argument("robot", metavar="ROBOT")
    p.add_argument("--bus", default=None, metavar="URL",
                   help="the arm's bus (default: sim://ROBOT, the simulated arm)")
    p.add_argument("--baud", type=Count(1), default=None, help="baud rate (default 1000000)")
    p.add_argument("--rate", type=Number("Hz", "positive"), default=25.0, metavar="HZ",
                   help="joint states per second (default 25, at most 100)")
    p.add_argument("--duration", type=Number("s", "positive"), default=None, metavar="S",
                   help="serve S seconds, then end (default: until Ctrl-C)")
    p = add_command(sub, "ros2-control", _control)
    p.add_argument("robot", metavar="ROBOT")
    p.add_argument("-o", "--output", type=Path, default=None, metavar="FILE",
                   help="write the URDF to FILE (and the controllers beside it) and print "
                   "the paths (default: print the URDF)")
    p.add_argument("--controllers", type=Path, default=None, metavar="FILE",
                   help="write the controllers' YAML to FILE (default with -o: "
                   "<stem>_controllers.yaml beside it)")
    p.add_argument("--plugin", default=PLACEHOLDER_PLUGIN, metavar="NAME",
                   help=f"the hardware interface's class (default {PLACEHOLDER_PLUGIN}, a "
                   "placeholder; mock_components/GenericSystem runs without an arm)")


def ros2_control_report(robot_name: str, output: Path | None = None,
                        controllers: Path | None = None,
                        plugin: str = PLACEHOLDER_PLUGIN) -> Ros2Control:
    """Both texts, or the paths written (``controllers`` defaults beside ``output``)."""
    if controllers is None and output is not None:
        controllers = output.with_name(f"{output.stem}_controllers.yaml")
    check_writable(output, "URDF")
    check_writable(controllers, "controllers YAML")
    model = load_robot(robot_name).model
    urdf, yaml = ros2_control_urdf(model, plugin=plugin), controllers_yaml(model)
    path = None if output is None else write_output(output, urdf, "URDF")
    yaml_path = (None if controllers is None
                 else write_output(controllers, yaml, "controllers YAML"))
    return Ros2Control(model.name, plugin, urdf=urdf if path is None else None,
                       controllers=yaml if yaml_path is None else None, path=path,
                       controllers_path=yaml_path)


def _control(args: argparse.Namespace) -> tuple[Ros2Control, str]:
    data = ros2_control_report(args.robot, args.output, args.controllers, args.plugin)
    lines = [data.urdf.rstrip("\n") if data.urdf is not None else str(data.path)]
    if data.controllers_path is not None:
        lines.append(data.controllers_path)
    return data, "\n".join(lines)


def _bridge(args: argparse.Namespace) -> tuple[BridgeReport, str]:
    from armlab.app.ros2_bridge import DISCOVERY_RANGE, Ros2Bridge, import_rclpy
    from armlab.bus import Arm
    from armlab.bus.watching import check_rate
    from armlab.recording.messages import DESCRIPTION, JOINT_STATES

    import_rclpy()                       # the extra's absence costs no connection
    rate = check_rate(args.rate, "--rate")
    robot = load_robot(args.robot)
    bus = args.bus or f"sim://{robot.name}"
    with Arm.connect(robot, args.bus, baud=args.baud) as arm, \
            Ros2Bridge(arm, rate=rate) as bridge:
        where = Serving(robot.name, bus, bridge.node_name,
                        os.environ.get("ROS_DOMAIN_ID", "0"), os.environ[DISCOVERY_RANGE],
                        JOINT_STATES, rate, DESCRIPTION, bridge.topic)
        print(json.dumps(to_json(where)) if args.json else
              f"{robot.name} on {bus}: ROS 2 node {where.node} (domain {where.domain}, "
              f"discovery {where.discovery}): {JOINT_STATES} at {rate:g} Hz, {DESCRIPTION}, "
              f"following {bridge.topic}; Ctrl-C ends", flush=True)
        with on_ctrl_c(bridge.stop):
            bridge.run(args.duration)
        outcomes = [bridge.outcomes.get() for _ in range(bridge.outcomes.qsize())]
        followed = sum(o.followed for o in outcomes)
        report = BridgeReport(robot.name, bus, where.node, bridge.published, bridge.missed,
                              followed, len(outcomes) - followed)
    return report, (f"{report.node}: {report.joint_states} joint states published "
                    f"({report.missed_reads} reads missed), {report.followed} trajectories "
                    f"followed, {report.refused} refused or failed")

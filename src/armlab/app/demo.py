"""``armlab demo``: the three arms, one inverse kinematics each, on the console."""

from __future__ import annotations

from typing import Any

from armlab.app import operations
from armlab.app.text import format_describe, format_inverse
from armlab.robot import load_robot

__all__ = ["DEMO_TARGETS", "run_demo"]

#: one reachable target per arm, mm (automatic orientation)
DEMO_TARGETS = {"scara": (300.0, 150.0, 150.0), "anthropomorphic": (250.0, 50.0, 0.0),
                "puma": (300.0, 100.0, 200.0)}


def run_demo() -> dict[str, Any]:
    """Describe each shipped arm and solve its demo target; returns data and ``text``."""
    parts, data = [], {}
    for name, xyz in DEMO_TARGETS.items():
        robot = load_robot(name)
        info = operations.describe(robot)
        solved = operations.inverse(robot, xyz, all_branches=True)
        data[name] = {"info": info, "ik": solved}
        parts.append(format_describe(info))
        parts.append(f"  IK of ({', '.join(f'{v:g}' for v in xyz)}) mm:")
        parts.append("  " + format_inverse(solved).replace("\n", "\n  "))
        parts.append("")
    return {**data, "text": "\n".join(parts)}

"""``armlab urdf``: export an arm as URDF (SI units, as URDF requires).

``armlab urdf ROBOT`` prints the URDF; ``-o FILE`` writes it and prints the path;
``--payload KG`` lumps a point mass at the tool origin into the last link. With
``--json``: ``{"robot": ..., "payload_kg": ..., "urdf": text}`` or, with ``-o``,
``{"robot": ..., "payload_kg": ..., "path": ...}``. The frames and the placeholders are
described in :mod:`armlab.dynamics.urdf`.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from armlab.app.output import write_output
from armlab.dynamics.urdf import to_urdf
from armlab.robot import Robot, load_robot

__all__ = ["register", "urdf_report"]


def register(sub: Any) -> None:
    from armlab.app.cli import add_command
    p = add_command(sub, "urdf", "export an arm as URDF (links, joints, limits, inertials; "
                    "SI units)", _run)
    p.add_argument("robot", metavar="ROBOT")
    p.add_argument("--payload", type=float, default=0.0, metavar="KG",
                   help="point mass at the tool, kg, lumped into the last link (default 0)")
    p.add_argument("-o", "--output", type=Path, default=None, metavar="FILE",
                   help="write the URDF to FILE and print its path (default: print the URDF)")


def urdf_report(robot: Robot, payload: float = 0.0, output: Path | None = None
                ) -> dict[str, Any]:
    """The URDF text, or the path it was written to when ``output`` is given."""
    text = to_urdf(robot.model, payload=payload)
    data: dict[str, Any] = {"robot": robot.name, "payload_kg": payload}
    if output is None:
        data["urdf"] = text
        return data
    data["path"] = write_output(output, text, "URDF")
    return data


def _run(args: argparse.Namespace) -> tuple[Any, str]:
    data = urdf_report(load_robot(args.robot), args.payload, args.output)
    text = data["path"] if "path" in data else data["urdf"].rstrip("\n")
    return data, str(text)

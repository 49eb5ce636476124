"""``armlab urdf``: export an arm as URDF (SI units, as URDF requires).

``armlab urdf ROBOT`` prints the URDF; ``-o FILE`` writes it and prints the path;
``--payload KG`` lumps a point mass at the tool origin into the last link; ``--visuals``
adds the link shapes as ``<visual>`` geometry, for viewers (Foxglove, RViz). With
``--json``: ``{"robot": ..., "payload_kg": ..., "urdf": text}`` or, with ``-o``,
``{"robot": ..., "payload_kg": ..., "path": ...}``. The frames and the placeholders are
described in :mod:`armlab.dynamics.urdf`.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
from pathlib import Path

from armlab.app.cli import Number, Subcommands, add_command
from armlab.app.output import write_output
from armlab.app.results import OMIT_NONE
from armlab.dynamics.urdf import to_urdf
from armlab.robot import Robot, load_robot

__all__ = ["Urdf", "register", "urdf_report"]


@dataclass(frozen=True)
class Urdf:
    """The URDF text, or the path it was written to."""
    robot: str
    payload_kg: float
    urdf: str | None = field(default=None, metadata=OMIT_NONE)
    path: str | None = field(default=None, metadata=OMIT_NONE)


def register(sub: Subcommands) -> None:
    p = add_command(sub, "urdf", _run)
    p.add_argument("robot", metavar="ROBOT")
    p.add_argument("--payload", type=Number("kg", "non-negative"), default=0.0, metavar="KG",
                   help="point mass at the tool, kg, lumped into the last link (default 0)")
    p.add_argument("--visuals", action="store_true",
                   help="add the link shapes as visuals (cylinders, spheres, servo boxes)")
    p.add_argument("-o", "--output", type=Path, default=None, metavar="FILE",
                   help="write the URDF to FILE and print its path (default: print the URDF)")


def urdf_report(robot: Robot, payload: float = 0.0, output: Path | None = None, *,
                visuals: bool = False) -> Urdf:
    """The URDF text, or the path it was written to when ``output`` is given."""
    text = to_urdf(robot.model, payload=payload, visuals=visuals)
    if output is None:
        return Urdf(robot.name, payload, urdf=text)
    return Urdf(robot.name, payload, path=write_output(output, text, "URDF"))


def _run(args: argparse.Namespace) -> tuple[Urdf, str]:
    data = urdf_report(load_robot(args.robot), args.payload, args.output,
                       visuals=args.visuals)
    return data, data.urdf.rstrip("\n") if data.urdf is not None else str(data.path)

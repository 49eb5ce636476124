"""``armlab convert``: a Robotics Toolbox DH robot to an armlab model file, and back.

``armlab convert rtb:Puma560 -o puma560.toml`` writes the armlab file of
``roboticstoolbox.models.DH.Puma560()`` (checked by loading it first: a Toolbox value
armlab refuses is reported naming the field); ``armlab convert FILE --to rtb-python``
prints the Python that builds the Toolbox ``DHRobot`` of an armlab file (or a shipped
robot's name). ``--prismatic-limits LO HI`` (mm) serves a prismatic joint the Toolbox
gives no limits; a revolute one gets ±180° (the file says so). What the file holds:
:mod:`armlab.model.toolbox`. With ``--json``: ``{"source", "to", "text"}`` or, with
``-o``, ``{"source", "to", "path"}``.
"""

from __future__ import annotations

import argparse
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from armlab.app.cli import Number, Subcommands, add_command
from armlab.app.output import check_writable, write_output
from armlab.app.results import OMIT_NONE
from armlab.errors import InputError, ModelError
from armlab.model import from_toolbox, model_from_text, toolbox_code
from armlab.robot import load_robot
from armlab.units import length_from_user

__all__ = ["TARGETS", "TOOLBOX_PREFIX", "Conversion", "convert", "register", "toolbox_robot"]

TOOLBOX_PREFIX = "rtb:"
#: what ``--to`` takes: an armlab model file (from a Toolbox robot), the Toolbox's Python
TARGETS = ("armlab", "rtb-python")


@dataclass(frozen=True)
class Conversion:
    """The converted text, or the path it was written to."""
    source: str
    to: str
    text: str | None = field(default=None, metadata=OMIT_NONE)
    path: str | None = field(default=None, metadata=OMIT_NONE)


def register(sub: Subcommands) -> None:
    p = add_command(sub, "convert", _run)
    p.add_argument("source", metavar="SOURCE",
                   help="rtb:NAME (a Robotics Toolbox DH robot, e.g. rtb:Puma560), or an "
                        "armlab model file or shipped robot")
    p.add_argument("--to", choices=TARGETS, default=None,
                   help="armlab (the default for rtb:NAME) or rtb-python (the default for "
                        "a model file)")
    p.add_argument("--prismatic-limits", nargs=2, type=Number("mm"), default=None,
                   metavar=("LO", "HI"), help="limits (mm) for a Toolbox prismatic joint "
                                              "that has none")
    p.add_argument("-o", "--output", type=Path, default=None, metavar="FILE",
                   help="write to FILE and print its path (default: print the text)")


def toolbox_robot(name: str) -> Any:
    """``roboticstoolbox.models.DH.<name>()``; InputError naming the choices, or saying
    that the Toolbox is not installed."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")      # the Toolbox's own deprecation notices
            from roboticstoolbox.models import DH
            from roboticstoolbox.robot import DHRobot
    except ImportError as exc:
        raise InputError("converting a Toolbox robot needs the Robotics Toolbox "
                         "(pip install roboticstoolbox-python)") from exc
    choices = sorted(n for n in dir(DH) if isinstance(getattr(DH, n), type)
                     and issubclass(getattr(DH, n), DHRobot))
    if name not in choices:
        raise InputError(f"no Robotics Toolbox DH robot {name!r}; choices: "
                         f"{', '.join(choices)}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return getattr(DH, name)()


def convert(source: str, to: str | None = None,
            prismatic_limits: tuple[float, float] | None = None) -> tuple[str, str]:
    """``(target, text)``: ``source`` (``rtb:NAME``, or a model file or shipped robot)
    converted to ``to`` (module doc); ``prismatic_limits`` in m."""
    from_rtb = source.startswith(TOOLBOX_PREFIX)
    target = to if to is not None else ("armlab" if from_rtb else "rtb-python")
    if from_rtb != (target == "armlab"):
        raise InputError(f"--to {target} takes "
                         f"{'an armlab model file' if from_rtb else 'rtb:NAME'}, not "
                         f"{source!r}")
    if not from_rtb:
        return target, toolbox_code(load_robot(source).model)
    name = source[len(TOOLBOX_PREFIX):]
    text = from_toolbox(toolbox_robot(name), prismatic_limits=prismatic_limits)
    try:
        model_from_text(text)
    except ModelError as exc:
        raise InputError(f"the Toolbox's {name} converts to a file armlab refuses: "
                         f"{exc}") from exc
    return target, text


def _run(args: argparse.Namespace) -> tuple[Conversion, str]:
    check_writable(args.output, "converted file")
    limits = None
    if args.prismatic_limits is not None:
        lo, hi = (float(v) for v in length_from_user(args.prismatic_limits))
        limits = (lo, hi)
    to, text = convert(args.source, args.to, limits)
    if args.output is None:
        return Conversion(args.source, to, text=text), text.rstrip("\n")
    path = write_output(args.output, text, "converted file")
    return Conversion(args.source, to, path=path), path

"""``armlab equations``: the arm's dynamics τ = D·q̈ + H + C as formulas.

``armlab equations ROBOT [--format markdown|latex|python] [--payload KG] [-o FILE]
[--no-cache]`` derives D, H and C symbolically (:mod:`armlab.dynamics.symbolic`, g kept
as a symbol) and prints them as Markdown, as a LaTeX document or as generated numpy code;
``-o FILE`` writes the text to FILE and prints its path. A progress bar goes to stderr. A
repeat loads the derivation from the cache (``$ARMLAB_CACHE_DIR`` or ``~/.cache/armlab``)
unless ``--no-cache``. With ``--json``: ``{"robot", "format", "text", "seconds", ...}``.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from armlab.app.cli import Number, Subcommands, add_command
from armlab.app.output import check_writable, write_output
from armlab.app.results import OMIT_NONE
from armlab.dynamics.symbolic import FORMATS, TextProgress, load_or_derive, render
from armlab.errors import InputError
from armlab.robot import Robot, load_robot

__all__ = ["FORMATS", "Equations", "equations_report", "register"]


@dataclass(frozen=True)
class Equations:
    """The formulas as ``text`` in ``format``; ``path`` when they were written to a file."""
    robot: str
    format: str
    text: str
    seconds: float
    payload_kg: float
    from_cache: bool
    derive_seconds: float
    intermediates: int
    path: str | None = field(default=None, metadata=OMIT_NONE)


def register(sub: Subcommands) -> None:
    p = add_command(sub, "equations", _run)
    p.add_argument("robot", metavar="ROBOT")
    p.add_argument("--format", choices=FORMATS, default="markdown",
                   help="markdown (default), latex (a standalone document) or python "
                   "(a module defining dynamics(q, qd, g=9.81) -> (D, H, C))")
    p.add_argument("--payload", type=Number("kg", "non-negative"), default=0.0, metavar="KG",
                   help="point mass at the tool, kg, lumped into the last link (default 0)")
    p.add_argument("-o", "--output", type=Path, default=None, metavar="FILE",
                   help="write the text to FILE and print its path")
    p.add_argument("--no-cache", action="store_true",
                   help="derive from scratch, neither reading nor writing the cache")


def equations_report(robot: Robot, fmt: str = "markdown", payload: float = 0.0,
                     output: Path | None = None, use_cache: bool = True,
                     progress: bool = True) -> Equations:
    """The formulas as text in ``fmt``, with the time taken (s) and where they came from."""
    if fmt not in FORMATS:
        raise InputError(f"format must be one of {', '.join(FORMATS)}; got {fmt!r}")
    check_writable(output, "equations")   # before minutes of derivation, not after
    start = time.perf_counter()
    bar = TextProgress(sys.stderr) if progress else None
    result = load_or_derive(robot.model, payload=payload, progress=bar, use_cache=use_cache)
    text = render(result, fmt)
    path = None if output is None else write_output(output, text, "equations")
    return Equations(robot.name, fmt, text, time.perf_counter() - start, payload,
                     result.from_cache, result.seconds, len(result.assignments), path)


def _run(args: argparse.Namespace) -> tuple[Equations, str]:
    data = equations_report(load_robot(args.robot), args.format, args.payload, args.output,
                            use_cache=not args.no_cache)
    return data, data.path if data.path is not None else data.text.rstrip("\n")

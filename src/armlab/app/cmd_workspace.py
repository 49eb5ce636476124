"""``armlab line``, ``armlab workspace``, ``armlab reach``: where the tool can go.

``armlab line ROBOT --from-xyz X Y Z --to-xyz X Y Z [--rpy R P Y] [--duration S] [--dt S]
[--csv F] [--plot F] [--json]``: a Cartesian straight line solved by IK sample by sample
(exit 1 naming the sample where it leaves the workspace, crosses a limit or meets a
singularity). ``armlab workspace ROBOT [--samples N] [--resolution MM] [--seed K]
[--plot F] [--json]``: the sampled workspace beside the document's radii, with a progress
bar on stderr. ``armlab reach ROBOT X Y Z [--rpy R P Y]``: exit 0 when the target is
reachable within the limits, 1 with the reason when not.

Millimetres and degrees (their rates per second) at this edge, through
:mod:`armlab.units`; no robotics here, only calls into :mod:`armlab.trajectory`.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from armlab import units
from armlab.app.cli import Count, Number, Subcommands, add_command
from armlab.app.operations import joints_to_user
from armlab.app.output import check_writable, write_with
from armlab.dynamics.symbolic import TextProgress
from armlab.kinematics import OrientationWarning
from armlab.model import write_motion_csv
from armlab.robot import Robot, load_robot
from armlab.trajectory.line import CartesianLine, cartesian_line, reach
from armlab.trajectory.plots import plot_format, plot_trajectory, plot_workspace
from armlab.trajectory.workspace import Workspace, sample_workspace

__all__ = ["Analytic", "LineLimits", "LineReport", "Reach", "Sampled", "VolumeReport",
           "WorkspaceReport", "format_line", "format_workspace", "line_report", "reach_report",
           "register", "workspace_report"]

MM, DEG = units.USER_LENGTH, units.USER_ANGLE
Rows = list[list[float]]


@dataclass(frozen=True)
class LineLimits:
    """Per joint, deg/s and deg/s² (mm/s, mm/s²), and where each speed limit comes from."""
    speed: list[float]
    acceleration: list[float]
    speed_source: list[str]


@dataclass(frozen=True)
class LineReport:
    """``armlab line``: the line, its peaks beside the limits, and its samples (t s; q,
    qd, qdd per joint in deg and mm, per s, per s²); ``csv``/``plot`` the files written."""
    robot: str
    from_mm: list[float]
    to_mm: list[float]
    rpy_deg: list[float] | None
    length_mm: float
    duration_s: float
    dt_s: float
    samples: int
    joints: list[str]
    prismatic: list[bool]
    peak_speed: list[float]
    peak_acceleration: list[float]
    limits: LineLimits
    speed_use: list[float]
    max_orientation_error_deg: float
    t: list[float]
    q: Rows
    qd: Rows
    qdd: Rows
    csv: str | None = None
    plot: str | None = None


@dataclass(frozen=True)
class Analytic:
    """The document's radii (mm), its formula, the base's span (degrees)."""
    kind: str
    r_min_mm: float
    r_max_mm: float
    centre_mm: list[float]
    formula: str
    z_range_mm: list[float] | None
    base_span_deg: float


@dataclass(frozen=True)
class Sampled:
    """Sampled (min, max), mm: horizontal radius, height, distance from the centre."""
    r_mm: list[float]
    z_mm: list[float]
    d_mm: list[float]


@dataclass(frozen=True)
class VolumeReport:
    m3: float
    lower_m3: float
    upper_m3: float
    mm3: float
    resolution_mm: float
    angle_resolution_deg: float


@dataclass(frozen=True)
class WorkspaceReport:
    """``armlab workspace``: the sampled extremes beside the document's radii, the volume."""
    robot: str
    samples: int
    seed: int
    seconds: float
    samples_per_second: float | None
    document: Analytic | None
    sampled: Sampled
    volume: VolumeReport
    plot: str | None = None


@dataclass(frozen=True)
class Reach:
    """``armlab reach``: a reachable target and the joint values that reach it."""
    robot: str
    target_mm: list[float]
    rpy_deg: list[float] | None
    reachable: bool
    joints: list[str]
    q: list[float]


def register(sub: Subcommands) -> None:
    p = add_command(sub, "line", _line)
    p.add_argument("robot", metavar="ROBOT")
    for flag, what in (("--from-xyz", "start"), ("--to-xyz", "goal")):
        p.add_argument(flag, nargs=3, type=Number("mm"), required=True,
                       metavar=("X", "Y", "Z"),
                       help=f"{what} tool position, mm")
    _rpy_option(p)
    p.add_argument("--duration", type=Number("s", "positive"), default=2.0, metavar="S",
                   help="duration of the move, s (default 2)")
    p.add_argument("--dt", type=Number("s", "positive"), default=0.01, metavar="S",
                   help="sampling step, s (default 0.01, the document's)")
    p.add_argument("--csv", default=None, metavar="FILE",
                   help="write the samples as CSV (t s; q, qd, qdd in deg and mm)")
    p.add_argument("--plot", default=None, metavar="FILE",
                   help="plot position, velocity and acceleration (.png or .svg)")
    p = add_command(sub, "workspace", _workspace)
    p.add_argument("robot", metavar="ROBOT")
    p.add_argument("--samples", type=Count(1), default=1_000_000, metavar="N",
                   help="joint samples (default 1 000 000)")
    p.add_argument("--resolution", type=Number("mm", "positive"), default=5.0, metavar="MM",
                   help="side-view and volume cell size, mm (default 5)")
    p.add_argument("--seed", type=Count(0), default=0, metavar="K",
                   help="random seed, a whole number ≥ 0 (default 0)")
    p.add_argument("--plot", default=None, metavar="FILE",
                   help="plot the top and side views (.png or .svg)")
    p = add_command(sub, "reach", _reach)
    p.add_argument("robot", metavar="ROBOT")
    for axis in "xyz":
        p.add_argument(axis, type=Number("mm"), metavar=axis.upper(), help=f"{axis} in mm")
    _rpy_option(p)


def _rpy_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--rpy", nargs=3, type=Number("deg"), default=None,
                   metavar=("ROLL", "PITCH", "YAW"),
                   help="orientation in degrees, R = Rz(yaw)·Ry(pitch)·Rx(roll); default: "
                   "the arm's automatic orientation (approach axis down)")


def _rpy(values: Sequence[float] | None) -> np.ndarray | None:
    return None if values is None else units.angle_from_user(values)


# ------------------------------------------------------------------------------- line
def line_report(robot: Robot, from_mm: Sequence[float], to_mm: Sequence[float],
                rpy_deg: Sequence[float] | None, duration: float, dt: float
                ) -> tuple[CartesianLine, LineReport]:
    """The line and its report in user units; raises LineError (exit 1)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OrientationWarning)   # reported below instead
        line = cartesian_line(robot, units.length_from_user(from_mm),
                              units.length_from_user(to_mm), duration, dt,
                              rpy=_rpy(rpy_deg))
    pris = robot.model.prismatic
    vmax, amax = line.peaks

    def user(values: np.ndarray) -> list[float]:
        return list(units.joints_to_user(values, pris).tolist())

    def rows(values: np.ndarray) -> Rows:
        return list(units.joints_to_user(values, pris).tolist())

    length = np.linalg.norm(line.position[-1] - line.position[0])
    return line, LineReport(
        robot.name, list(from_mm), list(to_mm), None if rpy_deg is None else list(rpy_deg),
        float(units.length_to_user(length)), line.duration, dt, int(line.t.size),
        list(line.joint_names), list(pris), user(vmax), user(amax),
        LineLimits(user(line.limits.velocity), user(line.limits.acceleration),
                   list(line.limits.velocity_source)),
        line.speed_ratio.tolist(),
        float(units.angle_to_user(line.orientation_error.max())),
        line.t.tolist(), rows(line.q), rows(line.qd), rows(line.qdd))


def format_line(d: LineReport) -> str:
    def xyz(v: list[float]) -> str:
        return "(" + ", ".join(f"{c:.1f}" for c in v) + f") {MM}"
    orientation = ("automatic orientation" if d.rpy_deg is None
                   else "rpy (" + ", ".join(f"{c:g}" for c in d.rpy_deg) + f") {DEG}")
    lines = [f"{d.robot}: line {xyz(d.from_mm)} → {xyz(d.to_mm)}, "
             f"{d.length_mm:.1f} {MM}, {orientation}, {d.duration_s:.3f} s, "
             f"{d.samples} samples every {d.dt_s:g} s",
             f"  {'joint':<8} {'start':>10} {'end':>10} {'peak speed':>12} {'limit':>10} "
             f"{'use':>5} {'peak accel':>12} {'limit':>10}"]
    for j, name in enumerate(d.joints):
        u = MM if d.prismatic[j] else DEG
        warn = "  OVER" if d.speed_use[j] > 1.0 else ""
        lines.append(f"  {name:<8} {d.q[0][j]:10.3f} {d.q[-1][j]:10.3f} "
                     f"{d.peak_speed[j]:12.3f} {d.limits.speed[j]:10.3f} "
                     f"{100 * d.speed_use[j]:4.0f}% {d.peak_acceleration[j]:12.3f} "
                     f"{d.limits.acceleration[j]:10.3f}  {u}, {u}/s, {u}/s²{warn}")
    if d.max_orientation_error_deg > 1e-6:
        lines.append(f"  the arm cannot take the requested orientation: up to "
                     f"{d.max_orientation_error_deg:.3f}{DEG} not honoured (positions "
                     f"exact)")
    for path, what in ((d.csv, "samples written to"), (d.plot, "plot written to")):
        if path:
            lines.append(f"  {what} {path}")
    return "\n".join(lines)


def _line(args: argparse.Namespace) -> tuple[LineReport, str]:
    robot = load_robot(args.robot)
    check_writable(args.csv, "samples")
    _check_plot(args.plot)
    line, data = line_report(robot, args.from_xyz, args.to_xyz, args.rpy, args.duration,
                             args.dt)
    if args.csv:
        write_with(args.csv, "samples",
                   lambda: write_motion_csv(args.csv, line, degrees=True))
    if args.plot:
        write_with(args.plot, "plot", lambda: plot_trajectory(line, args.plot))
    data = dataclasses.replace(data, csv=args.csv, plot=args.plot)
    return data, format_line(data)


def _check_plot(path: str | None) -> None:
    """A bad extension or a missing directory fails before the work."""
    if path:
        plot_format(path)
        check_writable(path, "plot")


# -------------------------------------------------------------------------- workspace
def workspace_report(ws: Workspace) -> WorkspaceReport:
    """The sampled workspace beside the document's radii, in mm (volume in m³ and mm³)."""
    def mm(v: float) -> float:
        return float(units.length_to_user(v))

    def mms(v: Sequence[float]) -> list[float]:
        return [mm(c) for c in v]
    a, e, v = ws.analytic, ws.extremes, ws.volume
    mm3 = mm(1.0) ** 3
    return WorkspaceReport(
        ws.robot, ws.samples, ws.seed, ws.seconds,
        ws.samples / ws.seconds if ws.seconds > 0 else None,
        None if a is None else Analytic(
            a.kind, mm(a.r_min), mm(a.r_max), mms(a.centre), a.formula,
            None if a.z_range is None else mms(a.z_range),
            float(units.angle_to_user(a.base_span))),
        Sampled(mms(e.r), mms(e.z), mms(e.d)),
        VolumeReport(v.value, v.lower, v.upper, v.value * mm3, mm(v.resolution),
                     float(units.angle_to_user(v.angle_resolution))))


def format_workspace(d: WorkspaceReport) -> str:
    rate = d.samples_per_second
    lines = [f"{d.robot} workspace: {d.samples:,} samples in {d.seconds:.2f} s"
             + ("" if rate is None else f" ({rate / 1e6:.2f} M samples/s)")]
    doc, s = d.document, d.sampled
    if doc is not None:
        spheres = doc.kind == "spheres"
        found, where = ((s.d_mm, "distance from the shoulder ("
                         + ", ".join(f"{c:.1f}" for c in doc.centre_mm) + f") {MM}")
                        if spheres else (s.r_mm, "horizontal radius about the base axis"))
        lines += [f"  {where}: {doc.formula}",
                  f"    {'':<8} {'document':>10} {'sampled':>10}",
                  f"    {'r_min':<8} {doc.r_min_mm:10.3f} {found[0]:10.3f}  {MM}",
                  f"    {'r_max':<8} {doc.r_max_mm:10.3f} {found[1]:10.3f}  {MM}"]
        if spheres and found[0] < doc.r_min_mm:
            lines.append(f"    the tool comes {doc.r_min_mm - found[0]:.1f} {MM} inside "
                         f"the document's inner sphere (wrist beyond 90° within its limits)")
    lines.append(f"  horizontal radius {s.r_mm[0]:.1f}..{s.r_mm[1]:.1f} {MM}, height "
                 f"z {s.z_mm[0]:.1f}..{s.z_mm[1]:.1f} {MM}")
    v = d.volume
    lines.append(f"  volume {v.m3:.4f} m³ ({v.mm3:.4e} {MM}³), bracket "
                 f"[{v.lower_m3:.4f}, {v.upper_m3:.4f}] m³, at {v.resolution_mm:g} "
                 f"{MM} × {v.angle_resolution_deg:g}° cells")
    if d.plot:
        lines.append(f"  plot written to {d.plot}")
    return "\n".join(lines)


def _workspace(args: argparse.Namespace) -> tuple[WorkspaceReport, str]:
    robot = load_robot(args.robot)
    _check_plot(args.plot)
    ws = sample_workspace(robot, args.samples, seed=args.seed,
                          resolution=float(units.length_from_user(args.resolution)),
                          progress=TextProgress(sys.stderr))
    data = workspace_report(ws)
    if args.plot:
        write_with(args.plot, "plot", lambda: plot_workspace(ws, args.plot))
    data = dataclasses.replace(data, plot=args.plot)
    return data, format_workspace(data)


# ------------------------------------------------------------------------------ reach
def reach_report(robot: Robot, xyz_mm: Sequence[float], rpy_deg: Sequence[float] | None
                 ) -> Reach:
    """Reachability in user units; raises the IK's error (exit 1) when not reachable."""
    result = reach(robot, units.length_from_user(xyz_mm), _rpy(rpy_deg))
    if not result.ok:
        assert result.error is not None
        raise result.error
    assert result.q is not None
    return Reach(robot.name, list(xyz_mm), None if rpy_deg is None else list(rpy_deg), True,
                 [j.name for j in robot.joints], joints_to_user(robot, result.q))


def _reach(args: argparse.Namespace) -> tuple[Reach, str]:
    robot = load_robot(args.robot)
    data = reach_report(robot, (args.x, args.y, args.z), args.rpy)
    units_of = [MM if j.prismatic else DEG for j in robot.joints]
    q = ", ".join(f"{n} = {v:.3f} {u}" for n, v, u in zip(data.joints, data.q, units_of,
                                                           strict=True))
    target = ", ".join(f"{c:g}" for c in data.target_mm)
    return data, f"{data.robot}: ({target}) {MM} is reachable: {q}"


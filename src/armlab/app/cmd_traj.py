"""``armlab traj``: a point-to-point joint trajectory, checked against the servos' limits.

``armlab traj ROBOT --from Q... --to Q... [--to Q...] [--period S...] [--profile P]
[--dt S] [--fit] [--velocity V...] [--acceleration A...] [--csv F] [--plot F] [--json]``

Joint values in degrees (mm for prismatic joints), speeds in deg/s (mm/s), accelerations
in deg/s² (mm/s²); converted to SI here, through :mod:`armlab.units`. A repeated ``--to``
adds via points (one ``--period`` per segment). ``--csv`` writes the samples in the
layout ``armlab size --trajectory`` reads, with ``_deg``/``_mm`` columns.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field

import numpy as np

from armlab import units
from armlab.app.cli import Number, Subcommands, add_command
from armlab.app.operations import joints_from_user
from armlab.app.output import check_writable, write_with
from armlab.app.results import INLINE, JSON
from armlab.model import write_motion_csv
from armlab.robot import Robot, load_robot
from armlab.trajectory import PROFILE_ALIASES, PROFILES, Trajectory, point_to_point

__all__ = ["TrajectoryReport", "format_trajectory", "register", "trajectory_report"]


@dataclass(frozen=True)
class TrajectoryReport:
    """``armlab traj``: the trajectory's export (:meth:`Trajectory.to_dict`, degrees and
    mm; it carries each joint's prismatic flag) and, per joint, its peak speed over the
    limit (``speed_use``); ``csv``/``plot`` the files written."""
    export: dict[str, JSON] = field(metadata=INLINE)
    fitted: bool
    speed_use: list[float]
    csv: str | None = None
    plot: str | None = None


def register(sub: Subcommands) -> None:
    p = add_command(sub, "traj", _run)
    p.add_argument("robot", metavar="ROBOT")
    p.add_argument("--from", dest="q_from", nargs="+", type=Number("deg or mm"), required=True,
                   metavar="Q", help="start joint values, deg (mm for prismatic joints)")
    p.add_argument("--to", dest="q_to", nargs="+", type=Number("deg or mm"), action="append",
                   required=True, metavar="Q",
                   help="goal joint values; repeat for via points, the last is the goal")
    p.add_argument("--period", nargs="+", type=Number("s", "positive"), default=None,
                   metavar="S",
                   help="duration of each segment, s (quartic-blend and quintic need it; "
                   "trapezoid: default the shortest; min-time ignores it)")
    p.add_argument("--profile", choices=(*PROFILES, *PROFILE_ALIASES), default="quartic-blend",
                   help="quartic-blend (the founding document's line with quartic blends, "
                   "default; also called document), quintic, trapezoid or min-time")
    p.add_argument("--dt", type=Number("s", "positive"), default=0.01, metavar="S",
                   help="sampling step, s (default 0.01, the document's)")
    p.add_argument("--fit", action="store_true",
                   help="stretch a period that is too short to the shortest that works")
    p.add_argument("--velocity", nargs="+", type=Number("deg/s or mm/s", "positive"),
                   default=None, metavar="V",
                   help="speed limit per joint, deg/s (mm/s); default each servo's "
                   "no-load speed at the supply")
    p.add_argument("--acceleration", nargs="+", type=Number("deg/s² or mm/s²", "positive"),
                   default=None, metavar="A",
                   help="acceleration limit per joint, deg/s² (mm/s²); default the speed "
                   "limit reached in 0.1 s")
    p.add_argument("--csv", default=None, metavar="FILE", help="write the samples as CSV")
    p.add_argument("--plot", default=None, metavar="FILE",
                   help="plot position, velocity and acceleration to an image file")


def _limits(robot: Robot, args: argparse.Namespace) -> dict[str, np.ndarray]:
    out = {}
    for name in ("velocity", "acceleration"):
        values = getattr(args, name)
        if values is not None:
            out[name] = joints_from_user(robot, values)   # deg→rad and mm→m, per second
    return out


def _run(args: argparse.Namespace) -> tuple[TrajectoryReport, str]:
    robot = load_robot(args.robot)
    check_writable(args.csv, "samples")
    if args.plot:
        _check_plot(args.plot)
    goals = np.array([joints_from_user(robot, q) for q in args.q_to])
    period = None if args.period is None else (
        args.period[0] if len(args.period) == 1 else args.period)
    traj = point_to_point(robot, joints_from_user(robot, args.q_from),
                          goals[0] if len(goals) == 1 else goals, period=period,
                          profile=args.profile, dt=args.dt, fit=args.fit,
                          **_limits(robot, args))
    if args.csv:
        write_with(args.csv, "samples", lambda: write_motion_csv(args.csv, traj, degrees=True))
    if args.plot:
        write_with(args.plot, "plot", lambda: _plot(traj, args.plot))
    data = trajectory_report(traj, args.csv, args.plot)
    return data, format_trajectory(traj, data)


def _check_plot(path: str) -> None:
    """A plot file's format and directory, checked before the work."""
    from armlab.trajectory.plots import plot_format
    plot_format(path)
    check_writable(path, "plot")


def _plot(traj: Trajectory, path: str) -> None:
    # matplotlib is imported only when a plot is asked for
    from armlab.trajectory.plots import plot_trajectory
    plot_trajectory(traj, path)


def _user(traj: Trajectory, values: np.ndarray) -> np.ndarray:
    return units.joints_to_user(values, traj.model.prismatic)


def trajectory_report(traj: Trajectory, csv: str | None = None, plot: str | None = None
                      ) -> TrajectoryReport:
    """The trajectory in user units (deg, mm; per second), with its samples and, per
    joint, its peak speed against the limit."""
    speed_use = ([] if traj.limits is None
                 else (traj.peaks()[0] / traj.limits.velocity).tolist())
    return TrajectoryReport(traj.to_dict(degrees=True), traj.fitted, speed_use, csv, plot)


def _unit(prismatic: bool) -> str:
    return units.USER_LENGTH if prismatic else units.USER_ANGLE


def format_trajectory(traj: Trajectory, d: TrajectoryReport) -> str:
    def seconds(values: tuple[float, ...]) -> str:
        return ", ".join(f"{p:.3f}" for p in values) + " s"
    head = f"{traj.model.name}: {traj.profile} profile, {traj.duration:.3f} s"
    if len(traj.periods) > 1:
        head += f" in {len(traj.periods)} segments of {seconds(traj.periods)}"
    if d.fitted and traj.requested_periods is not None:
        head += f" (asked {seconds(traj.requested_periods)}, stretched to fit)"
    lines = [f"{head}, {traj.samples().t.size} samples every {traj.dt:g} s",
             f"  {'joint':<8} {'from':>10} {'to':>10} {'peak speed':>12} {'limit':>10} "
             f"{'use':>5} {'peak accel':>12} {'limit':>10}"]
    assert traj.waypoints is not None and traj.limits is not None   # point_to_point's
    ends = _user(traj, traj.waypoints[[0, -1]])
    vmax, amax = (_user(traj, v) for v in traj.peaks())
    vlim, alim = _user(traj, traj.limits.velocity), _user(traj, traj.limits.acceleration)
    for j, name in enumerate(traj.model.joint_names):
        u = _unit(traj.model.prismatic[j])
        lines.append(
            f"  {name:<8} {ends[0, j]:10.3f} {ends[1, j]:10.3f} {vmax[j]:12.3f} "
            f"{vlim[j]:10.3f} {100 * d.speed_use[j]:4.0f}% {amax[j]:12.3f} "
            f"{alim[j]:10.3f}  {u}, {u}/s, {u}/s²")
    if d.csv:
        lines.append(f"  samples written to {d.csv} (t s; q, qd, qdd in deg and mm)")
    if d.plot:
        lines.append(f"  plot written to {d.plot}")
    return "\n".join(lines)

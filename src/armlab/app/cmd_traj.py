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
from typing import Any

import numpy as np

from armlab import units
from armlab.app.operations import joints_from_user
from armlab.robot import Robot, load_robot
from armlab.trajectory import PROFILE_ALIASES, PROFILES, Trajectory, point_to_point

__all__ = ["format_trajectory", "register", "trajectory_report"]


def register(sub: Any) -> None:
    from armlab.app.cli import add_command
    p = add_command(sub, "traj", "point-to-point joint trajectory (deg; mm for prismatic "
                    "joints) checked against every servo's speed", _run)
    p.add_argument("robot", metavar="ROBOT")
    p.add_argument("--from", dest="q_from", nargs="+", type=float, required=True,
                   metavar="Q", help="start joint values, deg (mm for prismatic joints)")
    p.add_argument("--to", dest="q_to", nargs="+", type=float, action="append",
                   required=True, metavar="Q",
                   help="goal joint values; repeat for via points, the last is the goal")
    p.add_argument("--period", nargs="+", type=float, default=None, metavar="S",
                   help="duration of each segment, s (quartic-blend and quintic need it; "
                   "trapezoid: default the shortest; min-time ignores it)")
    p.add_argument("--profile", choices=(*PROFILES, *PROFILE_ALIASES), default="quartic-blend",
                   help="quartic-blend (the founding document's line with quartic blends, "
                   "default; also called document), quintic, trapezoid or min-time")
    p.add_argument("--dt", type=float, default=0.01, metavar="S",
                   help="sampling step, s (default 0.01, the document's)")
    p.add_argument("--fit", action="store_true",
                   help="stretch a period that is too short to the shortest that works")
    p.add_argument("--velocity", nargs="+", type=float, default=None, metavar="V",
                   help="speed limit per joint, deg/s (mm/s); default each servo's "
                   "no-load speed at the supply")
    p.add_argument("--acceleration", nargs="+", type=float, default=None, metavar="A",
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


def _run(args: argparse.Namespace) -> tuple[Any, str]:
    robot = load_robot(args.robot)
    goals = np.array([joints_from_user(robot, q) for q in args.q_to])
    period = None if args.period is None else (
        args.period[0] if len(args.period) == 1 else args.period)
    traj = point_to_point(robot, joints_from_user(robot, args.q_from),
                          goals[0] if len(goals) == 1 else goals, period=period,
                          profile=args.profile, dt=args.dt, fit=args.fit,
                          **_limits(robot, args))
    if args.csv:
        traj.write_csv(args.csv, degrees=True)
    if args.plot:
        _plot(traj, args.plot)
    data = trajectory_report(traj)
    data["csv"], data["plot"] = args.csv, args.plot
    return data, format_trajectory(data)


def _plot(traj: Trajectory, path: str) -> None:
    # matplotlib is imported only when a plot is asked for
    from armlab.trajectory.plots import plot_trajectory
    plot_trajectory(traj, path)


def trajectory_report(traj: Trajectory) -> dict[str, Any]:
    """The trajectory in user units (deg, mm; per second), with its samples and, per
    joint, its peak speed and acceleration beside the limits."""
    data = traj.to_dict(degrees=True)
    prismatic = traj.model.prismatic
    data["prismatic"] = list(prismatic)
    data["fitted"] = traj.fitted
    data["speed_use"] = (np.asarray(data["peak_speed"])
                         / np.asarray(data["limits"]["speed"])).tolist()
    return data


def _unit(prismatic: bool) -> str:
    return units.USER_LENGTH if prismatic else units.USER_ANGLE


def format_trajectory(d: dict[str, Any]) -> str:
    def seconds(values: list[float]) -> str:
        return ", ".join(f"{p:.3f}" for p in values) + " s"
    head = f"{d['robot']}: {d['profile']} profile, {d['duration_s']:.3f} s"
    if len(d["periods_s"]) > 1:
        head += f" in {len(d['periods_s'])} segments of {seconds(d['periods_s'])}"
    if d["fitted"]:
        head += f" (asked {seconds(d['requested_periods_s'])}, stretched to fit)"
    lines = [f"{head}, {d['samples']} samples every {d['dt_s']:g} s",
             f"  {'joint':<8} {'from':>10} {'to':>10} {'peak speed':>12} {'limit':>10} "
             f"{'use':>5} {'peak accel':>12} {'limit':>10}"]
    for j, name in enumerate(d["joints"]):
        u = _unit(d["prismatic"][j])
        lines.append(
            f"  {name:<8} {d['waypoints'][0][j]:10.3f} {d['waypoints'][-1][j]:10.3f} "
            f"{d['peak_speed'][j]:12.3f} {d['limits']['speed'][j]:10.3f} "
            f"{100 * d['speed_use'][j]:4.0f}% {d['peak_acceleration'][j]:12.3f} "
            f"{d['limits']['acceleration'][j]:10.3f}  {u}, {u}/s, {u}/s²")
    if d["csv"]:
        lines.append(f"  samples written to {d['csv']} (t s; q, qd, qdd in deg and mm)")
    if d["plot"]:
        lines.append(f"  plot written to {d['plot']}")
    return "\n".join(lines)

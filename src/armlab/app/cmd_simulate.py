"""``armlab simulate``: a point-to-point move on the simulated, physical arm.

``armlab simulate ROBOT --to Q... --period S [--from Q...] [--payload KG] [--control
none|feedforward|computed-torque] [--engine own|mujoco] [--dt S] [--settle S] [--plot F]
[--record DIR] [--json]``

The move is planned as ``armlab traj`` plans it (joint values in degrees, mm for a
prismatic joint; from the arm's home unless ``--from``), then followed on the plant
(:func:`armlab.app.simulation.simulate_motion`) and held at the goal for ``--settle`` s.
The report: each joint commanded against simulated, the largest tracking error and the
error at the end (the sag under the payload), and the peak torque against the servo's
limit; ``--plot`` draws them over time. ``--engine mujoco`` needs the optional extra
(``pip install 'armlab[mujoco]'``); without it the command says so in one line, exit 2.
``--record DIR`` writes the simulated move as a recording (a new rosbag2 directory, MCAP:
:func:`armlab.app.simulation.record_simulation`) on the simulation's clock; a DIR that
exists is refused in one line before anything is simulated.
"""

from __future__ import annotations

import argparse
import contextlib
from dataclasses import replace

from armlab.app.cli import Number, Subcommands, add_command
from armlab.app.operations import joints_from_user
from armlab.app.output import check_writable, write_with
from armlab.app.simulation import (
    CONTROLS,
    DT,
    ENGINES,
    SETTLE,
    Simulation,
    record_simulation,
    settled,
    simulate_motion,
    simulation_recording,
    simulation_report,
)
from armlab.robot import load_robot
from armlab.trajectory import PROFILE_ALIASES, PROFILES, point_to_point

__all__ = ["format_simulation", "register"]


def register(sub: Subcommands) -> None:
    p = add_command(sub, "simulate", _run)
    p.add_argument("robot", metavar="ROBOT")
    p.add_argument("--to", dest="q_to", nargs="+", type=Number("deg or mm"), required=True,
                   metavar="Q", help="goal joint values, deg (mm for prismatic joints)")
    p.add_argument("--from", dest="q_from", nargs="+", type=Number("deg or mm"),
                   default=None, metavar="Q", help="start joint values (default: home)")
    p.add_argument("--period", type=Number("s", "positive"), required=True, metavar="S",
                   help="duration of the move, s")
    p.add_argument("--profile", choices=(*PROFILES, *PROFILE_ALIASES),
                   default="quartic-blend", help="the move's profile, as armlab traj "
                   "(default quartic-blend, the founding document's)")
    p.add_argument("--fit", action="store_true",
                   help="stretch a period that is too short to the shortest that works")
    p.add_argument("--payload", type=Number("kg", "non-negative"), default=0.0,
                   metavar="KG", help="point mass at the tool, kg (default 0)")
    p.add_argument("--control", choices=CONTROLS, default="none",
                   help="none: the servos' own position control (default); feedforward: "
                   "goals pre-compensated for the sag and lag the servo model predicts; "
                   "computed-torque: torque-controlled joints, inverse dynamics")
    p.add_argument("--engine", choices=ENGINES, default="own",
                   help="own: armlab's dynamics (default); mujoco: MuJoCo, the optional "
                   "extra armlab[mujoco]")
    p.add_argument("--supply", type=Number("V", "positive"), default=None, metavar="V",
                   help="servo supply voltage (default: the model's)")
    p.add_argument("--dt", type=Number("s", "positive"), default=DT, metavar="S",
                   help=f"the plant's step, s (default {DT:g}: the servos' 1 kHz tick)")
    p.add_argument("--settle", type=Number("s", "non-negative"), default=SETTLE,
                   metavar="S", help=f"hold the goal this long after the move, s (default "
                   f"{SETTLE:g}): the error at the end is then the sag")
    p.add_argument("--plot", default=None, metavar="FILE",
                   help="plot commanded vs simulated joints, the error and torque/limit "
                   "over time to an image file (.png, .svg)")
    p.add_argument("--record", default=None, metavar="DIR",
                   help="write the simulated move as a recording: a new rosbag2 directory "
                   "(MCAP) with the commanded and simulated joints, /tf and the plan, "
                   "stamped in simulated time")


def _run(args: argparse.Namespace) -> tuple[Simulation, str]:
    robot = load_robot(args.robot)
    model = robot.model
    if args.plot:
        from armlab.trajectory.plots import plot_format
        plot_format(args.plot)
        check_writable(args.plot, "plot")
    start = robot.home if args.q_from is None else joints_from_user(robot, args.q_from)
    goal = joints_from_user(robot, args.q_to)
    traj = point_to_point(robot, start, goal, period=args.period, profile=args.profile,
                          fit=args.fit)
    motion = settled(model, traj, args.settle)
    with contextlib.ExitStack() as stack:
        recording = None if args.record is None else stack.enter_context(
            simulation_recording(args.record, robot, motion.start_time))  # DIR refused here
        tracking = simulate_motion(model, motion, control=args.control, engine=args.engine,
                                   payload=args.payload, dt=args.dt, supply=args.supply)
        if recording is not None:
            record_simulation(recording, traj, motion, tracking)
    if recording is not None and recording.error is not None:
        raise recording.error          # the part written is closed and readable
    data = simulation_report(model, tracking, engine=args.engine, control=args.control,
                             payload=args.payload, dt=args.dt, duration=traj.duration,
                             settle=args.settle, plot=args.plot)
    if recording is not None:
        data = replace(data, recording=str(recording.path))
    if args.plot:
        from armlab.app.simulation_plot import plot_simulation
        write_with(args.plot, "plot", lambda: plot_simulation(data, args.plot))
    return data, format_simulation(data)


def _num(value: float, width: int, digits: int) -> str:
    """``value`` right-aligned, a negative zero shown as zero."""
    text = f"{value:{width}.{digits}f}"
    return text.replace("-", " ") if float(text) == 0 else text


def _pct(use: float | None) -> str:
    return "—" if use is None else f"{100 * use:.0f}%"


def format_simulation(d: Simulation) -> str:
    """The simulated move as a terminal report."""
    lines = [f"{d.robot}: a {d.duration_s:.3f} s move held {d.settle_s:g} s, simulated on "
             f"{d.engine} (step {d.dt_s:g} s), control {d.control}, payload "
             f"{d.payload_kg:g} kg",
             f"  {'joint':<8} {'start':>9} {'goal':>9} {'simulated':>10} {'max error':>10} "
             f"{'end error':>10} {'peak |τ|':>9} {'limit':>8} {'use':>5}"]
    for j in d.joints:
        limit = "—" if j.torque_limit is None else f"{j.torque_limit:.3f}"
        lines.append(f"  {j.name:<8} {_num(j.start, 9, 3)} {_num(j.goal, 9, 3)} "
                     f"{_num(j.simulated, 10, 3)} {_num(j.max_error, 10, 4)} "
                     f"{_num(j.end_error, 10, 4)} {j.peak_torque:9.3f} "
                     f"{limit:>8} {_pct(j.torque_use):>5}  {j.unit}, {j.torque_unit}")
    for unit, sag, worst in (("°", d.sag_deg, d.max_error_deg),
                             (" mm", d.sag_mm, d.max_error_mm)):
        if sag is not None and worst is not None:
            lines.append(f"  sag at the end {sag:.4f}{unit}, largest tracking error "
                         f"{worst:.4f}{unit} (|simulated − commanded|, worst joint)")
    over = [j.name for j in d.joints if j.torque_use is not None and j.torque_use > 1.0]
    if over:
        lines.append(f"  OVER THE TORQUE LIMIT: {', '.join(over)}")
    if d.plot:
        lines.append(f"  plot written to {d.plot}")
    if d.recording:
        lines.append(f"  recording written to {d.recording}")
    return "\n".join(lines)

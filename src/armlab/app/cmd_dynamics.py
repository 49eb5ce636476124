"""``armlab dynamics``: inverse dynamics at one state, in the document's terms.

Joint values in degrees (mm for prismatic joints), rates in deg/s and deg/s² (mm/s,
mm/s²); torques out in N·m (N for prismatic joints): τ = D·q̈ + H + C.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import numpy as np

from armlab.app.cli import Number, Subcommands, add_command
from armlab.app.operations import joints_from_user
from armlab.robot import Robot, load_robot

__all__ = ["DynamicsReport", "dynamics_report", "register"]


@dataclass(frozen=True)
class DynamicsReport:
    """τ and its parts at one state, per joint (N·m; N for a prismatic joint): the
    inertial torque D·q̈, the velocity terms H, gravity C, and the mass matrix D."""
    robot: str
    joints: list[str]
    units: list[str]
    payload_kg: float
    gravity: float
    tau: list[float]
    inertial: list[float]
    H: list[float]
    C: list[float]
    D: list[list[float]]


def register(sub: Subcommands) -> None:
    p = add_command(sub, "dynamics", _run)
    p.add_argument("robot", metavar="ROBOT")
    p.add_argument("--q", nargs="+", type=Number("deg or mm"), required=True, metavar="Q",
                   help="joint values, deg (mm for prismatic joints)")
    p.add_argument("--qd", nargs="+", type=Number("deg/s or mm/s"), metavar="QD",
                   help="joint velocities, deg/s (mm/s); default 0")
    p.add_argument("--qdd", nargs="+", type=Number("deg/s² or mm/s²"), metavar="QDD",
                   help="joint accelerations, deg/s² (mm/s²); default 0")
    p.add_argument("--payload", type=Number("kg", "non-negative"), default=0.0, metavar="KG",
                   help="point mass at the tool, kg (default 0)")
    p.add_argument("--gravity", type=Number("m/s²"), default=9.81, metavar="G",
                   help="m/s², along −z of the base (default 9.81)")


def dynamics_report(robot: Robot, q_user: list[float], qd_user: list[float] | None,
                    qdd_user: list[float] | None, payload: float = 0.0,
                    gravity: float = 9.81) -> DynamicsReport:
    """τ and its parts at one state given in user units."""
    q = joints_from_user(robot, q_user)
    qd = np.zeros(robot.n) if qd_user is None else joints_from_user(robot, qd_user)
    qdd = np.zeros(robot.n) if qdd_user is None else joints_from_user(robot, qdd_user)
    D = robot.mass_matrix(q, payload=payload)
    H = robot.coriolis_torques(q, qd, payload=payload)
    C = robot.gravity_torques(q, gravity=gravity, payload=payload)
    tau = robot.inverse_dynamics(q, qd, qdd, gravity=gravity, payload=payload)
    units = ["N" if j.prismatic else "N·m" for j in robot.joints]
    return DynamicsReport(robot.name, [j.name for j in robot.joints], units, payload, gravity,
                          tau.tolist(), (D @ qdd).tolist(), H.tolist(), C.tolist(),
                          D.tolist())


def _run(args: argparse.Namespace) -> tuple[DynamicsReport, str]:
    d = dynamics_report(load_robot(args.robot), args.q, args.qd, args.qdd, args.payload,
                        args.gravity)
    lines = [f"{d.robot}: τ = D·q̈ + H + C (payload {d.payload_kg:g} kg, "
             f"g = {d.gravity:g} m/s²)",
             f"  {'joint':<8} {'τ':>12} {'D·q̈':>12} {'H':>12} {'C':>12}"]
    for i, name in enumerate(d.joints):
        lines.append(f"  {name:<8} {d.tau[i]:12.6f} {d.inertial[i]:12.6f} "
                     f"{d.H[i]:12.6f} {d.C[i]:12.6f}  {d.units[i]}")
    lines.append("  D (mass matrix):")
    lines += ["    " + " ".join(f"{v:11.6f}" for v in row) for row in d.D]
    return d, "\n".join(lines)

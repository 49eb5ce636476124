"""What the CLI and the GUI do, in user units (mm, degrees), as plain JSON-able data.

Each function converts at the edge with :mod:`armlab.units`, calls the library, and
returns dicts; the CLI prints them (text or ``--json``) and the GUI shows them. No
robotics maths lives here.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np

from armlab import units
from armlab.errors import InputError
from armlab.kinematics import OrientationWarning, SingularityReport
from armlab.kinematics.targets import solve_automatic
from armlab.robot import Robot
from armlab.spatial import pose_from_transform, rotation_angle

__all__ = ["describe", "forward", "inverse", "joints_from_user", "joints_to_user"]


def joints_from_user(robot: Robot, values: Sequence[float]) -> np.ndarray:
    """Typed joint values (deg; mm for prismatic joints) to SI, checked for count."""
    if len(values) != robot.n:
        raise InputError(f"{robot.name} has {robot.n} joints "
                         f"({', '.join(j.name for j in robot.joints)}); got {len(values)} "
                         f"values")
    return units.joints_from_user(values, robot.model.prismatic)


def joints_to_user(robot: Robot, q: np.ndarray) -> list[float]:
    return [float(v) for v in units.joints_to_user(q, robot.model.prismatic)]


def _joint_unit(prismatic: bool) -> str:
    return units.USER_LENGTH if prismatic else units.USER_ANGLE


def _pose(T: np.ndarray) -> dict[str, Any]:
    """A pose in user units; the matrix's translation column in mm too."""
    xyz, rpy = pose_from_transform(T)
    matrix = np.array(T, dtype=float)
    matrix[:3, 3] = units.length_to_user(matrix[:3, 3])
    return {"xyz": [float(v) for v in units.length_to_user(xyz)],
            "rpy": [float(v) for v in units.angle_to_user(rpy)],
            "matrix": [[float(v) for v in row] for row in matrix]}


def _singularity(report: SingularityReport) -> dict[str, Any]:
    conditions = []
    for c in report.conditions:
        metres = c.unit == "m"
        conditions.append({
            "name": c.name, "singular": c.singular, "meaning": c.meaning,
            "measure": float(units.length_to_user(c.measure)) if metres else c.measure,
            "unit": units.USER_LENGTH if metres else c.unit})
    return {"singular": report.singular, "rank": report.rank, "full_rank": report.full_rank,
            "condition_number": report.condition_number,
            "translational_manipulability": report.manipulability,
            "conditions": conditions}


def describe(robot: Robot) -> dict[str, Any]:
    """The arm's description: joints, limits, servos, links, poses, reach."""
    m = robot.model
    joints = []
    for j in m.joints:
        unit = _joint_unit(j.prismatic)
        lo, hi = units.joints_to_user([j.lower, j.upper], [j.prismatic] * 2)
        joints.append({
            "name": j.name, "type": j.kind.value, "unit": unit,
            "limits": [float(lo), float(hi)], "limit_source": j.limit_source,
            "dh": {"d_mm": float(units.length_to_user(j.dh.d)),
                   "theta_deg": float(units.angle_to_user(j.dh.theta)),
                   "a_mm": float(units.length_to_user(j.dh.a)),
                   "alpha_deg": float(units.angle_to_user(j.dh.alpha)),
                   "variable": "d" if j.prismatic else "theta",
                   "sign": j.sign,
                   "offset": float(units.joints_to_user([j.offset], [j.prismatic])[0])},
            "actuator": (f"{j.servo.model.model} (bus ID {j.servo.bus_id}"
                         f"{', reversed' if j.servo.reversed else ''})"
                         if j.servo else "controller board"),
            "link_mass_g": units.from_si(j.link.mass, "g", units.MASS_UNITS, "mass"),
        })
    poses = {name: joints_to_user(robot, q) for name, q in m.poses.items()}
    return {"name": m.name, "title": m.title, "dof": m.n, "ik": m.ik_family or "numeric",
            "source": str(m.source) if m.source else None, "joints": joints, "poses": poses,
            "placeholders": {p: float(units.length_to_user(m.parameters[p]))
                             for p in m.placeholders},
            "home_tool_pose": _pose(robot.fk(robot.home))}


def forward(robot: Robot, values: Sequence[float]) -> dict[str, Any]:
    """Forward kinematics of typed joint values."""
    q = joints_from_user(robot, values)
    T = robot.fk(q)
    report = robot.singularities(q)
    outside = [j.name for j, out in zip(robot.joints, robot.model.limits.outside(q),
                                        strict=True) if out]
    return {"robot": robot.name, "q": joints_to_user(robot, q), "tool": _pose(T),
            "outside_limits": outside, "singular": report.singular,
            "singularity": _singularity(report)}


def inverse(robot: Robot, xyz_user: Sequence[float], rpy_user: Sequence[float] | None = None,
            all_branches: bool = False, near_user: Sequence[float] | None = None
            ) -> dict[str, Any]:
    """Inverse kinematics of a typed target (mm; roll-pitch-yaw in degrees, or the
    automatic orientation when ``rpy_user`` is None). Raises the kinematics errors."""
    if len(xyz_user) != 3 or (rpy_user is not None and len(rpy_user) != 3):
        raise InputError("a target is x y z in mm and, optionally, roll pitch yaw in degrees")
    xyz = units.length_from_user(xyz_user)
    near = None if near_user is None else joints_from_user(robot, near_user)
    out: dict[str, Any] = {"robot": robot.name, "target_mm": [float(v) for v in xyz_user],
                           "orientation": "automatic" if rpy_user is None else "manual"}
    if rpy_user is None:
        q = solve_automatic(robot.model, xyz, near)
        T = robot.fk(q)   # the orientation the automatic mode settled on
    else:
        T = robot.target(xyz, units.angle_from_user(rpy_user))
        out["target_rpy_deg"] = [float(v) for v in rpy_user]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", OrientationWarning)
            q = np.asarray(robot.ik(T, q_near=near))
    reached = robot.fk(q)
    out["q"] = joints_to_user(robot, q)
    out["reached"] = _pose(reached)
    out["orientation_error_deg"] = (0.0 if rpy_user is None else float(
        units.angle_to_user(rotation_angle(T[:3, :3], reached[:3, :3]))))
    if all_branches:
        solutions = robot.ik(T, all=True)
        out["solutions"] = [
            {"branch": label, "q": joints_to_user(robot, row), "within_limits": bool(ok),
             "orientation_error_deg": float(units.angle_to_user(err)),
             "singular": bool(sing)}
            for label, row, ok, err, sing in zip(
                solutions.branches, solutions.q, solutions.within_limits,
                solutions.orientation_error, solutions.singular, strict=True)]
    return out

"""What the CLI and the GUI do, in user units (mm, degrees), as typed results.

Each function converts at the edge with :mod:`armlab.units`, calls the library, and
returns a frozen result (:class:`Description`, :class:`Forward`, :class:`Inverse`); the
CLI prints it (text, or ``--json`` through :func:`armlab.app.results.to_json`) and the GUI
shows it. No robotics maths lives here.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from armlab import units
from armlab.app.results import OMIT_NONE
from armlab.errors import InputError
from armlab.kinematics import OrientationWarning, SingularityReport
from armlab.kinematics.targets import solve_automatic
from armlab.model import Joint
from armlab.robot import Robot
from armlab.spatial import pose_from_transform, rotation_angle

__all__ = ["DH", "Condition", "Description", "Forward", "Inverse", "JointInfo", "Pose",
           "Singularity", "Solution", "describe", "forward", "inverse", "joints_from_user",
           "joints_to_user", "outside_limits", "pose"]


@dataclass(frozen=True)
class Pose:
    """A tool pose: position (mm), roll-pitch-yaw (degrees), the 4×4 matrix (its
    translation column in mm)."""
    xyz: list[float]
    rpy: list[float]
    matrix: list[list[float]]


@dataclass(frozen=True)
class Condition:
    """One singularity condition and its measure (lengths in mm)."""
    name: str
    singular: bool
    meaning: str
    measure: float
    unit: str


@dataclass(frozen=True)
class Singularity:
    singular: bool
    rank: int
    full_rank: int
    condition_number: float
    translational_manipulability: float
    conditions: list[Condition]


@dataclass(frozen=True)
class DH:
    """A joint's DH row in user units; ``variable`` is "theta" or "d"."""
    d_mm: float
    theta_deg: float
    a_mm: float
    alpha_deg: float
    variable: str
    sign: float
    offset: float


@dataclass(frozen=True)
class JointInfo:
    name: str
    type: str
    unit: str
    limits: list[float]
    limit_source: str
    dh: DH
    actuator: str
    link_mass_g: float


@dataclass(frozen=True)
class Description:
    """``armlab info``: the arm's joints, limits, servos, links, poses, reach."""
    name: str
    title: str
    dof: int
    ik: str
    source: str | None
    joints: list[JointInfo]
    poses: dict[str, list[float]]
    placeholders: dict[str, float]
    home_tool_pose: Pose
    ik_solver: str = ""        # the family and what it solves, or why there is none


@dataclass(frozen=True)
class Forward:
    """``armlab fk``: the tool pose at joint values, the joints outside their limits, and
    the singularity report."""
    robot: str
    q: list[float]
    tool: Pose
    outside_limits: list[str]
    singular: bool
    singularity: Singularity


@dataclass(frozen=True)
class Solution:
    """One IK branch: its joint values and whether they respect the limits."""
    branch: str
    q: list[float]
    within_limits: bool
    orientation_error_deg: float
    singular: bool


@dataclass(frozen=True)
class Inverse:
    """``armlab ik``: the chosen joint values, the pose they reach and, when asked, every
    branch. ``orientation`` is "automatic" or "manual" (then ``target_rpy_deg``)."""
    robot: str
    target_mm: list[float]
    orientation: str
    q: list[float]
    reached: Pose
    orientation_error_deg: float
    target_rpy_deg: list[float] | None = field(default=None, metadata=OMIT_NONE)
    solutions: list[Solution] | None = field(default=None, metadata=OMIT_NONE)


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


def _floats(values: np.ndarray) -> list[float]:
    return [float(v) for v in values]


def pose(T: np.ndarray) -> Pose:
    """A pose in user units; the matrix's translation column in mm too."""
    xyz, rpy = pose_from_transform(T)
    matrix = np.array(T, dtype=float)
    matrix[:3, 3] = units.length_to_user(matrix[:3, 3])
    return Pose(_floats(units.length_to_user(xyz)), _floats(units.angle_to_user(rpy)),
                [_floats(row) for row in matrix])


def _singularity(report: SingularityReport) -> Singularity:
    conditions = []
    for c in report.conditions:
        metres = c.unit == "m"
        conditions.append(Condition(
            c.name, c.singular, c.meaning,
            float(units.length_to_user(c.measure)) if metres else c.measure,
            units.USER_LENGTH if metres else c.unit))
    return Singularity(report.singular, report.rank, report.full_rank,
                       report.condition_number, report.manipulability, conditions)


def _dh(j: Joint) -> DH:
    return DH(float(units.length_to_user(j.dh.d)), float(units.angle_to_user(j.dh.theta)),
              float(units.length_to_user(j.dh.a)), float(units.angle_to_user(j.dh.alpha)),
              "d" if j.prismatic else "theta", j.sign,
              float(units.joints_to_user([j.offset], [j.prismatic])[0]))


def _actuator(j: Joint) -> str:
    """What drives joint ``j``, in a few words (mm and degrees, N·m or N)."""
    if j.servo is not None:
        return (f"{j.servo.model.model} (bus ID {j.servo.bus_id}"
                f"{', reversed' if j.servo.reversed else ''})")
    if j.drive is None:
        return "controller board"
    force = "N" if j.prismatic else "N·m"
    parts = [f"{j.drive.effort:g} {force}" if j.drive.effort is not None else "",
             (f"{float(units.joints_to_user([j.drive.velocity], [j.prismatic])[0]):g} "
              f"{_joint_unit(j.prismatic)}/s") if j.drive.velocity is not None else "",
             f"gear {j.drive.gear_ratio:g}" if j.drive.gear_ratio != 1.0 else ""]
    details = ", ".join(p for p in parts if p)
    return f"generic actuator ({details})" if details else "generic actuator"


def _joint(j: Joint) -> JointInfo:
    lo, hi = units.joints_to_user([j.lower, j.upper], [j.prismatic] * 2)
    return JointInfo(j.name, j.kind.value, _joint_unit(j.prismatic), [float(lo), float(hi)],
                     j.limit_source, _dh(j), _actuator(j),
                     units.from_si(j.link.mass, "g", units.MASS_UNITS, "mass"))


def describe(robot: Robot) -> Description:
    """The arm's description: joints, limits, servos, links, poses, reach."""
    m = robot.model
    return Description(
        m.name, m.title, m.n, robot.ik_family or "numeric", str(m.source) if m.source else None,
        [_joint(j) for j in m.joints],
        {name: joints_to_user(robot, q) for name, q in m.poses.items()},
        {p: float(units.length_to_user(m.parameters[p])) for p in m.placeholders},
        pose(robot.fk(robot.home)), robot.ik_description)


def forward(robot: Robot, values: Sequence[float]) -> Forward:
    """Forward kinematics of typed joint values."""
    q = joints_from_user(robot, values)
    report = robot.singularities(q)
    return Forward(robot.name, joints_to_user(robot, q), pose(robot.fk(q)),
                   outside_limits(robot, values), report.singular, _singularity(report))


def outside_limits(robot: Robot, values: Sequence[float]) -> list[str]:
    """The names of the joints whose typed values (degrees; mm for prismatic joints) are
    outside their limits."""
    q = joints_from_user(robot, values)
    return [j.name for j, out in zip(robot.joints, robot.model.limits.outside(q),
                                     strict=True) if out]


def inverse(robot: Robot, xyz_user: Sequence[float], rpy_user: Sequence[float] | None = None,
            all_branches: bool = False, near_user: Sequence[float] | None = None
            ) -> Inverse:
    """Inverse kinematics of a typed target (mm; roll-pitch-yaw in degrees, or the
    automatic orientation when ``rpy_user`` is None). Raises the kinematics errors."""
    if len(xyz_user) != 3 or (rpy_user is not None and len(rpy_user) != 3):
        raise InputError("a target is x y z in mm and, optionally, roll pitch yaw in degrees")
    xyz = units.length_from_user(xyz_user)
    near = None if near_user is None else joints_from_user(robot, near_user)
    if rpy_user is None:
        q = solve_automatic(robot.model, xyz, near)
        T = robot.fk(q)   # the orientation the automatic mode settled on
    else:
        T = robot.target(xyz, units.angle_from_user(rpy_user))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", OrientationWarning)
            q = np.asarray(robot.ik(T, q_near=near))
    reached = robot.fk(q)
    error = (0.0 if rpy_user is None else float(
        units.angle_to_user(rotation_angle(T[:3, :3], reached[:3, :3]))))
    return Inverse(robot.name, [float(v) for v in xyz_user],
                   "automatic" if rpy_user is None else "manual",
                   joints_to_user(robot, q), pose(reached), error,
                   None if rpy_user is None else [float(v) for v in rpy_user],
                   _solutions(robot, T) if all_branches else None)


def _solutions(robot: Robot, T: np.ndarray) -> list[Solution]:
    found = robot.ik(T, all=True)
    return [Solution(label, joints_to_user(robot, row), bool(ok),
                     float(units.angle_to_user(err)), bool(sing))
            for label, row, ok, err, sing in zip(
                found.branches, found.q, found.within_limits, found.orientation_error,
                found.singular, strict=True)]

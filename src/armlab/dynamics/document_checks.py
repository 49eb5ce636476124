"""The founding document's static checks: its "arm horizontal" check pose of each
shipped arm (:func:`check_pose`) and its hand-computed lumped-figure checks, recomputed
from its numbers and set beside the model's gravity torque at the same pose and payload
(:func:`document_checks`). SI inside; the published figures are converted on the way in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from armlab import units
from armlab.dynamics.ratings import nominal_torque
from armlab.dynamics.rnea import G, gravity_torques
from armlab.model import RobotModel, servo_catalog
from armlab.model.robot import frozen_array

__all__ = ["CheckPose", "DocumentCheck", "LumpedComparison", "LumpedLoad", "check_pose",
           "document_checks"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class CheckPose:
    """The document's "arm horizontal" static-check configuration of one arm."""

    robot: str
    q: FloatArray          # (n,), SI
    description: str


# Joint values as a user types them (deg; mm for a prismatic joint) and why.
_CHECK_POSES: dict[str, tuple[tuple[float, ...], str]] = {
    "anthropomorphic": (
        (0, 90, 0, 0, 0),
        "θ2 = 90° lays the upper arm horizontal (row 2 turns by θ2 + 90°, so θ2 = 0 is "
        "upright); θ3 = θ4 = 0 keep the forearm and the approach axis in line with it: "
        "the arm stretched horizontally, tool point l2 + l3 + l4 from the shoulder axis"),
    "puma": (
        (0, 90, 0, 0, 0, 0),
        "θ2 = 90° lays the upper arm horizontal (row 2 turns by θ2 − 90°, so θ2 = 0 is "
        "upright); θ3 = 0 puts the forearm in line and θ4 = θ5 = 0 keep z6 along it: the "
        "arm stretched horizontally, tool point l2 + l3 + l4 from the shoulder axis"),
    "scara": (
        (0, 0, 20, 0),
        "home, the arm stretched out with the prismatic axis at its top; the SCARA's "
        "revolute axes are vertical, so gravity loads only the (board-driven) prismatic "
        "axis; the document makes no static check for this arm"),
}


def check_pose(model: RobotModel) -> CheckPose | None:
    """The document's horizontal check pose for a shipped arm (by model name); ``None``
    for an arm the table does not know or whose joint count differs."""
    entry = _CHECK_POSES.get(model.name)
    if entry is None or len(entry[0]) != model.n:
        return None
    values, text = entry
    return CheckPose(model.name, frozen_array(units.joints_from_user(values, model.prismatic)),
                     text)


@dataclass(frozen=True)
class LumpedLoad:
    """A weight the document places on a horizontal lever arm: kg, m."""

    mass: float
    lever: float
    what: str


@dataclass(frozen=True)
class DocumentCheck:
    """One of the document's hand-computed static checks, as published (SI)."""

    robot: str
    joint: str
    servo: str
    loads: tuple[LumpedLoad, ...]       # the arm's lumped weight, then the payload
    published_torque: float             # N·m, the document's figure
    published_factor: float | None      # the document's safety factor, where it gives one

    @property
    def payload(self) -> float:
        """The design payload (kg) among the loads."""
        return self.loads[-1].mass

    @property
    def lumped_torque(self) -> float:
        """Σ weight × lever arm (N·m), the weights in kgf as the document's "kg·cm"."""
        return sum(load.mass * units.G0 * load.lever for load in self.loads)


# The founding document, as published: (joint, servo, ((g, mm) arm, (g, mm) payload), kgf·cm,
# factor). The PUMA checks give no factor.
_DOCUMENT: dict[str, tuple[tuple[str, str, tuple[tuple[float, float], ...], float,
                                 float | None], ...]] = {
    "anthropomorphic": (
        ("theta2", "RX-64", ((579.1, 321.88), (250.0, 556.3)), 32.54, 1.96),
        ("theta3", "RX-28", ((428.28, 199.8), (250.0, 358.0)), 17.5, 1.59),
    ),
    "puma": (
        ("theta2", "RX-64", ((657.66, 331.84), (250.0, 602.0)), 36.88, None),
        ("theta3", "RX-28", ((450.85, 168.03), (250.0, 353.2)), 16.405, None),
    ),
}


def _document_check(robot: str, row: tuple[str, str, tuple[tuple[float, float], ...], float,
                                          float | None]) -> DocumentCheck:
    joint, servo, loads, torque, factor = row
    names = ("arm (lumped CAD weight)", "payload")
    return DocumentCheck(
        robot, joint, servo,
        tuple(LumpedLoad(units.to_si(g, "g", units.MASS_UNITS, "mass"),
                         units.to_si(mm, "mm", units.LENGTH_UNITS, "length"), what)
              for (g, mm), what in zip(loads, names, strict=True)),
        units.to_si(torque, "kgf*cm", units.TORQUE_UNITS, "torque"), factor)


@dataclass(frozen=True)
class LumpedComparison:
    """A document check recomputed from its numbers, beside the model at the same pose."""

    check: DocumentCheck
    lumped_torque: float        # N·m, Σ weight × lever from the document's numbers
    nominal_torque: float       # N·m, the servo's nominal torque (the document's divisor)
    lumped_factor: float        # nominal / lumped: the document's factor, recomputed
    model_torque: float         # N·m, |C_j| of the model at the check pose, same payload
    model_factor: float         # nominal / model
    model_arm_mass: float       # kg, the model's links outboard of the joint
    model_arm_lever: float      # m, where their weight acts at the check pose
    model_payload_lever: float  # m, where the model's payload (tool point) acts
    reason: str


def document_checks(model: RobotModel, *, gravity: float = G) -> tuple[LumpedComparison, ...]:
    """The document's static checks for this arm (by model name), each recomputed as
    Σ weight × lever arm from the published numbers and set beside the model's gravity
    torque at :func:`check_pose` with the same payload. Empty for other arms."""
    pose = check_pose(model)
    rows = _DOCUMENT.get(model.name, ())
    if pose is None or not rows:
        return ()
    return tuple(_compare(model, pose, _document_check(model.name, row), gravity)
                 for row in rows if row[0] in model.joint_names)


def _compare(model: RobotModel, pose: CheckPose, check: DocumentCheck, gravity: float
             ) -> LumpedComparison:
    j = model.joint_names.index(check.joint)
    bare = float(gravity_torques(model, pose.q, gravity=gravity)[j])
    loaded = float(gravity_torques(model, pose.q, gravity=gravity, payload=check.payload)[j])
    arm_mass = sum(joint.link.mass for joint in model.joints[j:])
    arm_lever = abs(bare) / (arm_mass * gravity)
    payload_lever = abs(loaded - bare) / (check.payload * gravity)
    nominal, _ = nominal_torque(servo_catalog()[check.servo])
    lumped = check.lumped_torque
    reason = _reason(check, arm_mass, arm_lever, payload_lever, abs(loaded), gravity)
    return LumpedComparison(check, lumped, nominal, nominal / lumped, abs(loaded),
                            nominal / abs(loaded), arm_mass, arm_lever, payload_lever, reason)


def _reason(check: DocumentCheck, arm_mass: float, arm_lever: float, payload_lever: float,
            model_torque: float, gravity: float) -> str:
    """Why the model's figure differs from the document's: where each puts the weights,
    and a g other than the standard gravity of kgf."""
    arm, load = check.loads[0], check.loads[-1]

    def g(m: float) -> str:
        return f"{units.from_si(m, 'g', units.MASS_UNITS, 'mass'):.1f} g"

    def mm(x: float) -> str:
        return units.format_length(x, 1)

    pct = 100.0 * (model_torque / check.lumped_torque - 1.0)
    reason = (f"the document lumps the arm as {g(arm.mass)} at {mm(arm.lever)}, weights "
              f"from its CAD model; the model's listed links outboard of {check.joint} weigh "
              f"{g(arm_mass)} and act {mm(arm_lever)} out at the check pose, and its payload "
              f"sits at the tool point, {mm(payload_lever)} out (document: "
              f"{mm(load.lever)}); so the model's figure is {abs(pct):.1f} % "
              f"{'above' if pct >= 0 else 'below'} the document's")
    if not math.isclose(gravity, units.G0):
        reason += (f" (the model's g = {gravity:g} m/s², against the standard gravity of "
                   f"kgf, accounts for {100.0 * (gravity / units.G0 - 1.0):+.2f} %)")
    return reason

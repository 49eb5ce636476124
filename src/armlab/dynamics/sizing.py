"""Actuator sizing: do the servos hold and move the arm, and which catalog servo would?

For every joint of a model (SI inside: torques N·m, N for a prismatic joint; speeds rad/s):

- the worst holding torque over the joint limits, max |C_j(q)| for q inside the limits
  (C = :func:`~armlab.dynamics.gravity_torques`), see :func:`worst_holding_torques`;
- the torque at the document's horizontal check pose (:func:`check_pose`);
- along a motion (any :class:`~armlab.model.motion.Motion`: a planned trajectory, a
  Cartesian line, samples from arrays or from the CSV file of
  :func:`~armlab.model.motion_files.read_motion_csv`), the peak |τ| of inverse dynamics
  (the joints' armature included, as the model holds it) and the peak |q̇|;

each against the joint's servo at the supply voltage (``ServoModel.rating_at``; a rating
outside the listed voltages is extrapolated and flagged) with safety factors three ways
(:class:`Factors`), or against a generic actuator's ``effort`` and ``velocity``
(:class:`ActuatorCheck`: enough, or short by how much). The supply voltage is needed only
where a Dynamixel servo is sized. The document's own lumped-figure checks are recomputed from its
numbers beside the model's figure at the same pose and payload (:func:`document_checks`),
and :func:`recommend_servo` picks the lightest catalog servo that meets a required factor.

The motion protocol lives in the model layer, so this layer reads any motion without
importing the trajectory layer that plans them.

This module holds the trajectory peaks and the report (:func:`size_actuators`) and
re-exports the rest: the search in :mod:`armlab.dynamics.holding`, the servo side in
:mod:`armlab.dynamics.ratings` and the document's checks in
:mod:`armlab.dynamics.document_checks`.
"""

from __future__ import annotations

import math
from collections.abc import Collection
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from armlab.dynamics.document_checks import (
    CheckPose,
    DocumentCheck,
    LumpedComparison,
    LumpedLoad,
    check_pose,
    document_checks,
)
from armlab.dynamics.holding import HoldingTorque, worst_holding_torques
from armlab.dynamics.ratings import (
    BASES,
    STEADY_FRACTION,
    Basis,
    Candidate,
    Factors,
    Recommendation,
    ServoAtSupply,
    factor_basis,
    nominal_torque,
    recommend_servo,
    safety_factors,
    safety_ratio,
    servo_at_supply,
    supply_volts,
)
from armlab.dynamics.rnea import G, gravity_torques, inverse_dynamics
from armlab.errors import InputError
from armlab.model import Actuator, RobotModel
from armlab.model.motion import Motion, SampledMotion
from armlab.model.motion_files import read_motion_csv

__all__ = [
    "BASES",
    "STEADY_FRACTION",
    "ActuatorCheck",
    "Basis",
    "Candidate",
    "CheckPose",
    "DocumentCheck",
    "Factors",
    "HoldingTorque",
    "JointSizing",
    "LumpedComparison",
    "LumpedLoad",
    "Recommendation",
    "ServoAtSupply",
    "SizingReport",
    "TrajectoryPeak",
    "actuator_check",
    "check_pose",
    "document_checks",
    "nominal_torque",
    "recommend_servo",
    "servo_at_supply",
    "size_actuators",
    "trajectory_peaks",
    "worst_holding_torques",
]

# --------------------------------------------------------------------------------------
# Peaks along a trajectory
# --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class TrajectoryPeak:
    """Peaks of one joint along a trajectory: |τ| (N·m; N) and |q̇| (rad/s; m/s) with the
    times (s) they occur, and, for a servo joint, the peak use of the servo's linear
    torque-speed envelope, max over samples of |τ|/τ_stall + |q̇|/ω_no-load (≤ 1: every
    sample lies under the line from stall torque to no-load speed)."""

    torque: float
    torque_time: float
    speed: float
    speed_time: float
    envelope: float | None


def trajectory_peaks(model: RobotModel, motion: Motion, *, payload: float = 0.0,
                     gravity: float = G, supply: float | None = None
                     ) -> tuple[TrajectoryPeak, ...]:
    """Per joint, the peak |τ| of :func:`~armlab.dynamics.inverse_dynamics` along the
    samples of ``motion`` (one of ``model``'s, :meth:`SampledMotion.of`) and the peak |q̇|
    (servo ratings at ``supply``, default the model's; needed only with servo ratings)."""
    volts = _supply(model, supply)
    trajectory = SampledMotion.of(motion, model)
    tau = np.abs(inverse_dynamics(model, trajectory.q, trajectory.qd, trajectory.qdd,
                                  gravity=gravity, payload=payload))
    speed = np.abs(trajectory.qd)
    peaks = []
    for j, joint in enumerate(model.joints):
        kt, ks = int(np.argmax(tau[:, j])), int(np.argmax(speed[:, j]))
        envelope = None
        if joint.servo is not None and joint.servo.model.ratings and volts is not None:
            r = joint.servo.model.rating_at(volts)
            envelope = float(np.max(tau[:, j] / r.stall_torque + speed[:, j] / r.no_load_speed))
        peaks.append(TrajectoryPeak(float(tau[kt, j]), float(trajectory.t[kt]),
                                    float(speed[ks, j]), float(trajectory.t[ks]), envelope))
    return tuple(peaks)


def _supply(model: RobotModel, supply: float | None) -> float | None:
    """The supply (V) the servos are rated at: ``supply``, else the model's; None when no
    joint has a rated Dynamixel servo and none is given (nothing reads it)."""
    if supply is not None:
        return supply_volts(supply)
    rated = any(j.servo is not None and j.servo.model.ratings for j in model.joints)
    return supply_volts(model.servo_supply) if rated else model.supply_voltage


# --------------------------------------------------------------------------------------
# A generic actuator against its requirement
# --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class ActuatorCheck:
    """A generic actuator's ``effort`` (N·m; N) against the governing torque ``required``
    and its ``velocity`` (rad/s; m/s) against the trajectory's peak speed ``speed``
    (None: not given, or no trajectory). ``torque_short``/``speed_short`` say by how much
    it falls short (0: enough; None: nothing to compare)."""

    effort: float | None
    velocity: float | None
    required: float
    speed: float | None

    @property
    def torque_factor(self) -> float | None:
        return None if self.effort is None else safety_ratio(self.effort, self.required)

    @property
    def torque_short(self) -> float | None:
        return None if self.effort is None else max(self.required - self.effort, 0.0)

    @property
    def speed_short(self) -> float | None:
        if self.velocity is None or self.speed is None:
            return None
        return max(self.speed - self.velocity, 0.0)

    @property
    def ok(self) -> bool:
        """Neither the torque nor the speed falls short (an unknown figure does not)."""
        return not (self.torque_short or self.speed_short)


def actuator_check(drive: Actuator, required: float, peak: TrajectoryPeak | None
                   ) -> ActuatorCheck:
    """``drive``'s effort and velocity against ``required`` and ``peak``'s speed."""
    return ActuatorCheck(drive.effort, drive.velocity, required,
                         None if peak is None else peak.speed)


# --------------------------------------------------------------------------------------
# The whole report
# --------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class JointSizing:
    """One joint's requirements against its servo (``servo`` None: no Dynamixel drives it,
    e.g. the SCARA's prismatic axis; then no factors and no recommendation)."""

    name: str
    prismatic: bool
    servo: ServoAtSupply | None
    holding: HoldingTorque
    check: float | None                 # |C_j| at the check pose
    trajectory: TrajectoryPeak | None
    required: float                     # governing: max(worst holding, trajectory peak)
    holding_factors: Factors | None
    check_factors: Factors | None
    trajectory_factors: Factors | None
    speed_factor: float | None          # no-load speed at the supply / peak |q̇|
    recommendation: Recommendation | None
    actuator: ActuatorCheck | None = None   # a generic actuator's effort and velocity


@dataclass(frozen=True, eq=False)
class SizingReport:
    """Everything :func:`size_actuators` found, SI."""

    robot: str
    payload: float
    supply: float | None                # None: no servo sized and no supply given
    gravity: float
    required_factor: float
    basis: str
    check_pose: CheckPose | None
    trajectory: SampledMotion | None
    joints: tuple[JointSizing, ...]
    document: tuple[LumpedComparison, ...]


def size_actuators(model: RobotModel, *, payload: float = 0.0, supply: float | None = None,
                   trajectory: Motion | str | Path | None = None,
                   required_factor: float = 2.0, basis: Basis = "stall",
                   protocols: Collection[int] | None = None, gravity: float = G,
                   samples: int = 4096, seed: int = 0) -> SizingReport:
    """Size every joint's actuator of ``model`` carrying ``payload`` kg at the tool.

    ``supply`` (V) defaults to the model's supply voltage, needed only when a Dynamixel
    servo is sized (an arm of generic actuators has none); ``trajectory`` is a motion of
    ``model`` (:class:`~armlab.model.motion.Motion`) or the path of a CSV file
    (:func:`~armlab.model.motion_files.read_motion_csv`).
    The governing torque of a joint is its worst holding torque or, if larger, its peak
    along the trajectory; the recommendation needs ``required_factor`` on ``basis``
    against it (and the trajectory's peak speed). See :func:`worst_holding_torques` for
    the search and :func:`document_checks` for the document's lumped figures.
    """
    volts = _supply(model, supply)
    factor_basis(basis)
    if not math.isfinite(required_factor) or required_factor <= 0:
        raise InputError(f"required factor must be a positive number, got {required_factor!r}")
    traj = (None if trajectory is None
            else read_motion_csv(trajectory, model) if isinstance(trajectory, str | Path)
            else SampledMotion.of(trajectory, model))
    pose = check_pose(model)
    extra = [] if pose is None else [pose.q]
    holding = worst_holding_torques(model, payload=payload, gravity=gravity, samples=samples,
                                    seed=seed, extra=extra)
    at_check = (None if pose is None else
                np.abs(gravity_torques(model, pose.q, gravity=gravity, payload=payload)))
    peaks = (None if traj is None else
             trajectory_peaks(model, traj, payload=payload, gravity=gravity, supply=volts))
    joints = []
    for j, joint in enumerate(model.joints):
        servo = (servo_at_supply(joint.servo.model, volts) if volts is not None and
                 joint.servo is not None and joint.servo.model.ratings else None)
        peak = None if peaks is None else peaks[j]
        check = None if at_check is None else float(at_check[j])
        sized = _joint_sizing(joint.name, joint.prismatic, servo, holding[j], check, peak,
                              volts, required_factor, basis, protocols)
        if joint.drive is not None:
            sized = replace(sized, actuator=actuator_check(joint.drive, sized.required,
                                                           peak))
        joints.append(sized)
    return SizingReport(model.name, payload, volts, gravity, required_factor, basis, pose,
                        traj, tuple(joints), document_checks(model, gravity=gravity))


def _joint_sizing(name: str, prismatic: bool, servo: ServoAtSupply | None,
                  holding: HoldingTorque, check: float | None, peak: TrajectoryPeak | None,
                  supply: float | None, factor: float, basis: Basis,
                  protocols: Collection[int] | None) -> JointSizing:
    required = max(holding.torque, 0.0 if peak is None else peak.torque)
    if servo is None or supply is None:
        return JointSizing(name, prismatic, None, holding, check, peak, required,
                           None, None, None, None, None)
    speed_factor = None if peak is None else safety_ratio(servo.no_load_speed, peak.speed)
    recommendation = recommend_servo(required, supply=supply, factor=factor, basis=basis,
                                     min_speed=0.0 if peak is None else peak.speed,
                                     protocols=protocols)
    return JointSizing(
        name, prismatic, servo, holding, check, peak, required,
        safety_factors(servo, holding.torque),
        None if check is None else safety_factors(servo, check),
        None if peak is None else safety_factors(servo, peak.torque),
        speed_factor, recommendation)

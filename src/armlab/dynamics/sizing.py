"""Actuator sizing: do the servos hold and move the arm, and which catalog servo would?

For every joint of a model (SI inside: torques N·m, N for a prismatic joint; speeds rad/s):

- the worst holding torque over the joint limits, max |C_j(q)| for q inside the limits
  (C = :func:`~armlab.dynamics.gravity_torques`), see :func:`worst_holding_torques`;
- the torque at the document's horizontal check pose (:func:`check_pose`);
- along a trajectory (:class:`SampledTrajectory`, from arrays or from the CSV file of
  :func:`read_trajectory_csv`), the peak |τ| of inverse dynamics and the peak |q̇|;

each against the joint's servo at the supply voltage (``ServoModel.rating_at``; a rating
outside the listed voltages is extrapolated and flagged) with safety factors three ways
(:class:`Factors`). The document's own lumped-figure checks are recomputed from its
numbers beside the model's figure at the same pose and payload (:func:`document_checks`),
and :func:`recommend_servo` picks the lightest catalog servo that meets a required factor.

This layer reads trajectories as samples; it does not import the trajectory layer (which
writes them, with :func:`write_trajectory_csv`).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Collection, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import minimize
from scipy.stats import qmc

from armlab import units
from armlab.dynamics.rnea import G, gravity_torques, inverse_dynamics
from armlab.dynamics.samples import (
    SampledTrajectory,
    read_trajectory_csv,
    sampled_trajectory,
    trajectory_columns,
    write_trajectory_csv,
)
from armlab.errors import InputError
from armlab.model import RobotModel, ServoModel, servo_catalog
from armlab.model.robot import frozen_array

__all__ = [
    "BASES",
    "STEADY_FRACTION",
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
    "SampledTrajectory",
    "ServoAtSupply",
    "SizingReport",
    "TrajectoryPeak",
    "check_pose",
    "document_checks",
    "nominal_torque",
    "read_trajectory_csv",
    "recommend_servo",
    "sampled_trajectory",
    "servo_at_supply",
    "size_actuators",
    "trajectory_columns",
    "trajectory_peaks",
    "worst_holding_torques",
    "write_trajectory_csv",
]

FloatArray = NDArray[np.float64]

#: ROBOTIS (spec dynamixel.md): stall torque is an instantaneous maximum; steady motion
#: should load a servo with at most a fifth of it
STEADY_FRACTION = 0.2

#: which torque a required safety factor is measured on: the stall torque at the supply,
#: the document's nominal torque, or the steady-motion fifth of the stall torque
Basis = Literal["stall", "nominal", "steady"]
BASES: tuple[str, ...] = ("stall", "nominal", "steady")

_ZERO = 1e-12       # N·m: a holding torque below this is an axis gravity cannot load
_STARTS = 3         # local refinements per joint and per sign of C_j
_AGREE = 1e-6       # relative: refinements that agree with the best


# --------------------------------------------------------------------------------------
# The document's check pose and its lumped-figure static checks (data, per arm)
# --------------------------------------------------------------------------------------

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


# Spec robots.md, as published: (joint, servo, ((g, mm) arm, (g, mm) payload), kgf·cm,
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
    arm, load = check.loads[0], check.loads[-1]

    def g(m: float) -> str:
        return f"{units.from_si(m, 'g', units.MASS_UNITS, 'mass'):.1f} g"

    def mm(x: float) -> str:
        return units.format_length(x, 1)

    pct = 100.0 * (abs(loaded) / lumped - 1.0)
    reason = (f"the document lumps the arm as {g(arm.mass)} at {mm(arm.lever)}, weights "
              f"from its CAD model; the model's listed links outboard of {check.joint} weigh "
              f"{g(arm_mass)} and act {mm(arm_lever)} out at the check pose, and its payload "
              f"sits at the tool point, {mm(payload_lever)} out (document: "
              f"{mm(load.lever)}); so the model's figure is {abs(pct):.1f} % "
              f"{'above' if pct >= 0 else 'below'} the document's")
    if not math.isclose(gravity, units.G0):
        reason += (f" (the model's g = {gravity:g} m/s², against the standard gravity of "
                   f"kgf, accounts for {100.0 * (gravity / units.G0 - 1.0):+.2f} %)")
    return LumpedComparison(check, lumped, nominal, nominal / lumped, abs(loaded),
                            nominal / abs(loaded), arm_mass, arm_lever, payload_lever, reason)


# --------------------------------------------------------------------------------------
# Servos at the supply voltage, and safety factors
# --------------------------------------------------------------------------------------

def nominal_torque(servo: ServoModel) -> tuple[float, str]:
    """The torque the document's safety factors divide by (N·m) and where it comes from:
    the catalog's ``nominal_torque`` (RX-28 28, RX-64 64 kgf·cm); else the stall torque at
    the lowest voltage the founding document lists (AX-12A: 12 kgf·cm at 7 V); else, for
    servos the document does not cover, at the lowest voltage ROBOTIS lists."""
    if servo.nominal_torque is not None:
        return servo.nominal_torque, "the catalog's nominal torque, the document's figure"
    document = [r for r in servo.ratings if r.source == "founding document"]
    pool, whose = (document, "the founding document's") if document else (
        list(servo.ratings), "the data sheet's")
    if not pool:
        raise InputError(f"servo {servo.model} has no torque ratings")
    lowest = min(pool, key=lambda r: r.voltage)
    return lowest.stall_torque, (f"stall torque at {lowest.voltage:g} V, {whose} lowest "
                                 f"listed voltage (the catalog has no nominal torque)")


@dataclass(frozen=True)
class ServoAtSupply:
    """A servo's figures at one supply voltage (N·m, rad/s, kg)."""

    model: str
    protocol: int
    mass: float
    voltage: float
    stall_torque: float
    no_load_speed: float
    extrapolated: bool
    rating_source: str
    in_voltage_range: bool
    nominal_torque: float
    nominal_basis: str


def _volts(supply: object) -> float:
    if isinstance(supply, bool) or not isinstance(supply, int | float) or not (
            math.isfinite(supply) and supply > 0):
        raise InputError(f"supply voltage must be a positive number of volts, got {supply!r}")
    return float(supply)


def servo_at_supply(servo: ServoModel, supply: float) -> ServoAtSupply:
    """``servo`` rated at ``supply`` volts (see ``ServoModel.rating_at``)."""
    supply = _volts(supply)
    rating = servo.rating_at(supply)
    nominal, basis = nominal_torque(servo)
    lo, hi = servo.voltage_range
    return ServoAtSupply(servo.model, servo.protocol, servo.mass, supply, rating.stall_torque,
                         rating.no_load_speed, rating.extrapolated, rating.source,
                         lo <= supply <= hi, nominal, basis)


@dataclass(frozen=True)
class Factors:
    """Safety factors of one servo against one required torque (``inf`` where nothing is
    required): ``nominal`` = nominal torque / required (the document's way), ``stall`` =
    stall torque at the supply / required, ``steady`` = the steady-motion fifth of that
    stall torque / required (≥ 1 meets ROBOTIS's advice)."""

    nominal: float
    stall: float
    steady: float

    def on(self, basis: str) -> float:
        return float(getattr(self, _basis(basis)))

    @property
    def meets_steady_advice(self) -> bool:
        return self.steady >= 1.0


def _ratio(available: float, required: float) -> float:
    return math.inf if required <= _ZERO else available / required


def _factors(servo: ServoAtSupply, required: float) -> Factors:
    return Factors(_ratio(servo.nominal_torque, required),
                   _ratio(servo.stall_torque, required),
                   _ratio(STEADY_FRACTION * servo.stall_torque, required))


def _basis(basis: str) -> str:
    if basis not in BASES:
        raise InputError(f"factor basis must be one of {', '.join(BASES)}; got {basis!r}")
    return basis


# --------------------------------------------------------------------------------------
# The worst holding torque over the joint limits
# --------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class HoldingTorque:
    """max |C_j(q)| over the limits (N·m; N for a prismatic joint), where it is attained
    (``q (n,)``, inside the limits), the best of the ``evaluated`` sampled configurations
    before refinement, and, on the side (sign of C_j) that holds the maximum, how many of
    its ``starts`` local refinements reached the best within 1e-6 (relative)."""

    torque: float
    q: FloatArray
    sampled: float
    evaluated: int
    starts: int
    agreeing: int


def worst_holding_torques(model: RobotModel, *, payload: float = 0.0, gravity: float = G,
                          samples: int = 4096, seed: int = 0,
                          extra: Sequence[ArrayLike] = ()) -> tuple[HoldingTorque, ...]:
    """The worst holding torque of every joint over the box of joint limits.

    How the maximum is found: C_j(q) is smooth, and in any one revolute joint value q_k it
    has the form a + b·cos q_k + c·sin q_k (every link position is of degree one in the
    cosine and sine of each joint angle; linear in a prismatic variable): smooth, with at
    most one maximum per turn along any one coordinate, so sampling finds the basins and a
    bounded local search finishes them (at a stationary point inside or on a face).
    C is evaluated in one batch on every corner of the box (2^n, up to n = 12), on a
    scrambled Sobol sequence of ``samples`` points (rounded up to a power of two; ``seed``
    fixes it), on the model's named poses and on ``extra`` configurations (the check pose).
    Then, for each joint and each sign of C_j, the best distinct sampled points (up to
    3 per sign) are refined with L-BFGS-B inside the limits (gradients by central
    differences). The figure is the best refined value: a lower bound on the true
    maximum, exact to the optimiser's tolerance when several distinct starts agree
    (``agreeing`` of ``starts``); ``sampled`` shows what sampling alone reached. Checked
    against a dense grid and random sampling in tests/test_sizing.py.
    """
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise InputError(f"samples must be a positive integer, got {samples!r}")
    lo, hi = np.asarray(model.lower), np.asarray(model.upper)
    Q = _sample_box(model, samples, seed, extra)
    C = gravity_torques(model, Q, gravity=gravity, payload=payload)
    return tuple(_worst_for_joint(model, j, Q, C[:, j], lo, hi, payload, gravity)
                 for j in range(model.n))


def _sample_box(model: RobotModel, samples: int, seed: int, extra: Sequence[ArrayLike]
                ) -> FloatArray:
    n = model.n
    lo, hi = np.asarray(model.lower), np.asarray(model.upper)
    sobol = qmc.Sobol(d=n, scramble=True, seed=seed)
    parts = [lo + np.asarray(sobol.random_base2(max(0, math.ceil(math.log2(samples)))))
             * (hi - lo)]
    if n <= 12:
        parts.append(lo + np.array(list(itertools.product((0.0, 1.0), repeat=n))) * (hi - lo))
    named = [np.asarray(q, dtype=float).reshape(1, n) for q in model.poses.values()]
    named += [np.asarray(q, dtype=float).reshape(1, n) for q in extra]
    parts += [q for q in named if model.within_limits(q)[0]]
    return np.vstack(parts)


def _distinct_best(Q: FloatArray, score: FloatArray, lo: FloatArray, hi: FloatArray,
                   count: int) -> list[int]:
    """Indices of the ``count`` best points, each a quarter of the box away from the rest."""
    picked: list[int] = []
    span = np.where(hi > lo, hi - lo, 1.0)
    for i in np.argsort(score)[::-1][:256]:
        if score[i] <= _ZERO:
            break
        u = (Q[i] - lo) / span
        if all(np.linalg.norm(u - (Q[k] - lo) / span) >= 0.25 for k in picked):
            picked.append(int(i))
        if len(picked) == count:
            break
    return picked


def _worst_for_joint(model: RobotModel, j: int, Q: FloatArray, c: FloatArray,
                     lo: FloatArray, hi: FloatArray, payload: float, gravity: float
                     ) -> HoldingTorque:
    a = np.abs(c)
    best_i = int(np.argmax(a))
    sampled = float(a[best_i])
    if sampled <= _ZERO:           # an axis gravity cannot load (a vertical revolute axis)
        return HoldingTorque(0.0, frozen_array(Q[best_i]), 0.0, len(Q), 0, 0)
    value, q = sampled, Q[best_i]
    starts = agreeing = 0
    for sign in (1.0, -1.0):
        refined = [_refine(model, j, sign, Q[i], lo, hi, payload, gravity)
                   for i in _distinct_best(Q, sign * c, lo, hi, _STARTS)]
        if refined and max(v for v, _ in refined) > value:
            value, q = max(refined, key=lambda r: r[0])
        if refined and max(v for v, _ in refined) >= value:
            # the side (sign of C_j) that holds the maximum: how many of its starts agree
            starts = len(refined)
            agreeing = sum(1 for v, _ in refined if v >= value * (1.0 - _AGREE))
    return HoldingTorque(float(value), frozen_array(q), sampled, len(Q), starts, agreeing)


def _refine(model: RobotModel, j: int, sign: float, q0: FloatArray, lo: FloatArray,
            hi: FloatArray, payload: float, gravity: float) -> tuple[float, FloatArray]:
    """Maximise sign·C_j from q0 inside the limits; returns (|C_j|, q)."""
    n = model.n
    h = 1e-6
    steps = np.vstack([np.eye(n) * h, -np.eye(n) * h])

    def objective(x: FloatArray) -> tuple[float, FloatArray]:
        pts = np.vstack([x[None, :], x + steps])
        v = sign * gravity_torques(model, pts, gravity=gravity, payload=payload)[:, j]
        return -float(v[0]), -(v[1:n + 1] - v[n + 1:]) / (2.0 * h)

    res = minimize(objective, q0, jac=True, method="L-BFGS-B",
                   bounds=list(zip(lo, hi, strict=True)))
    q = np.clip(np.asarray(res.x, dtype=float), lo, hi)
    return abs(float(gravity_torques(model, q, gravity=gravity, payload=payload)[j])), q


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


def trajectory_peaks(model: RobotModel, trajectory: SampledTrajectory, *,
                     payload: float = 0.0, gravity: float = G,
                     supply: float | None = None) -> tuple[TrajectoryPeak, ...]:
    """Per joint, the peak |τ| of :func:`~armlab.dynamics.inverse_dynamics` along the
    samples and the peak |q̇| (servo ratings at ``supply``, default the model's)."""
    volts = _volts(model.supply_voltage if supply is None else supply)
    tau = np.abs(inverse_dynamics(model, trajectory.q, trajectory.qd, trajectory.qdd,
                                  gravity=gravity, payload=payload))
    speed = np.abs(trajectory.qd)
    peaks = []
    for j, joint in enumerate(model.joints):
        kt, ks = int(np.argmax(tau[:, j])), int(np.argmax(speed[:, j]))
        envelope = None
        if joint.servo is not None and joint.servo.model.ratings:
            r = joint.servo.model.rating_at(volts)
            envelope = float(np.max(tau[:, j] / r.stall_torque + speed[:, j] / r.no_load_speed))
        peaks.append(TrajectoryPeak(float(tau[kt, j]), float(trajectory.t[kt]),
                                    float(speed[ks, j]), float(trajectory.t[ks]), envelope))
    return tuple(peaks)


# --------------------------------------------------------------------------------------
# The lightest catalog servo that meets a factor
# --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Candidate:
    """One catalog servo weighed against a joint's requirement."""

    servo: ServoAtSupply
    factor: float          # on the recommendation's basis
    meets: bool
    why_not: str           # "" when it meets every condition


@dataclass(frozen=True)
class Recommendation:
    """The lightest catalog Dynamixel whose torque on ``basis`` at the supply is at least
    ``factor`` × ``required`` and whose no-load speed covers ``min_speed`` (``servo`` None:
    none does). ``candidates`` lists every catalog Dynamixel, lightest first."""

    required: float
    factor: float
    basis: str
    min_speed: float
    servo: ServoAtSupply | None
    achieved: float | None
    candidates: tuple[Candidate, ...]


def recommend_servo(required: float, *, supply: float, factor: float = 2.0,
                    basis: Basis = "stall", min_speed: float = 0.0,
                    protocols: Collection[int] | None = None) -> Recommendation:
    """The lightest catalog servo meeting ``factor`` against ``required`` (N·m).

    A candidate is every Dynamixel in the catalog with ratings. It must take ``supply``
    within its voltage range, speak one of ``protocols`` (None: any), reach ``factor`` on
    ``basis`` (see :class:`Factors`) and have a no-load speed at the supply of at least
    ``min_speed`` (rad/s). Ties in mass go to the smaller stall torque.
    """
    _basis(basis)
    supply = _volts(supply)
    if not math.isfinite(factor) or factor <= 0:
        raise InputError(f"required factor must be a positive number, got {factor!r}")
    for name, value in (("required torque", required), ("minimum speed", min_speed)):
        if not (math.isfinite(value) and value >= 0):
            raise InputError(f"{name} must be a finite number ≥ 0, got {value!r}")
    servos = [servo_at_supply(s, supply) for s in servo_catalog().values()
              if s.kind == "dynamixel" and s.ratings]
    servos.sort(key=lambda s: (s.mass, s.stall_torque, s.model))
    candidates = []
    for s in servos:
        achieved = _factors(s, required).on(basis)
        problems = []
        if not s.in_voltage_range:
            problems.append(f"supply {s.voltage:g} V outside its rated range")
        if protocols is not None and s.protocol not in protocols:
            problems.append(f"Protocol {s.protocol}.0 not allowed")
        if achieved < factor:
            problems.append(f"factor {achieved:.2f} < {factor:g}")
        if s.no_load_speed < min_speed:
            problems.append("no-load speed below the trajectory's peak")
        candidates.append(Candidate(s, achieved, not problems, "; ".join(problems)))
    chosen = next((c for c in candidates if c.meets), None)
    return Recommendation(required, factor, basis, min_speed,
                          None if chosen is None else chosen.servo,
                          None if chosen is None else chosen.factor, tuple(candidates))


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


@dataclass(frozen=True, eq=False)
class SizingReport:
    """Everything :func:`size_actuators` found, SI."""

    robot: str
    payload: float
    supply: float
    gravity: float
    required_factor: float
    basis: str
    check_pose: CheckPose | None
    trajectory: SampledTrajectory | None
    joints: tuple[JointSizing, ...]
    document: tuple[LumpedComparison, ...]


def size_actuators(model: RobotModel, *, payload: float = 0.0, supply: float | None = None,
                   trajectory: SampledTrajectory | str | Path | None = None,
                   required_factor: float = 2.0, basis: Basis = "stall",
                   protocols: Collection[int] | None = None, gravity: float = G,
                   samples: int = 4096, seed: int = 0) -> SizingReport:
    """Size every joint's actuator of ``model`` carrying ``payload`` kg at the tool.

    ``supply`` (V) defaults to the model's supply voltage; ``trajectory`` is a
    :class:`SampledTrajectory` or the path of a CSV file (:func:`read_trajectory_csv`).
    The governing torque of a joint is its worst holding torque or, if larger, its peak
    along the trajectory; the recommendation needs ``required_factor`` on ``basis``
    against it (and the trajectory's peak speed). See :func:`worst_holding_torques` for
    the search and :func:`document_checks` for the document's lumped figures.
    """
    volts = _volts(model.supply_voltage if supply is None else supply)
    _basis(basis)
    if not math.isfinite(required_factor) or required_factor <= 0:
        raise InputError(f"required factor must be a positive number, got {required_factor!r}")
    traj = (read_trajectory_csv(trajectory, model) if isinstance(trajectory, str | Path)
            else trajectory)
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
        servo = (servo_at_supply(joint.servo.model, volts)
                 if joint.servo is not None and joint.servo.model.ratings else None)
        peak = None if peaks is None else peaks[j]
        check = None if at_check is None else float(at_check[j])
        joints.append(_joint_sizing(joint.name, joint.prismatic, servo, holding[j], check,
                                    peak, volts, required_factor, basis, protocols))
    return SizingReport(model.name, payload, volts, gravity, required_factor, basis, pose,
                        traj, tuple(joints), document_checks(model, gravity=gravity))


def _joint_sizing(name: str, prismatic: bool, servo: ServoAtSupply | None,
                  holding: HoldingTorque, check: float | None, peak: TrajectoryPeak | None,
                  supply: float, factor: float, basis: Basis,
                  protocols: Collection[int] | None) -> JointSizing:
    required = max(holding.torque, 0.0 if peak is None else peak.torque)
    if servo is None:
        return JointSizing(name, prismatic, None, holding, check, peak, required,
                           None, None, None, None, None)
    speed_factor = None if peak is None else _ratio(servo.no_load_speed, peak.speed)
    recommendation = recommend_servo(required, supply=supply, factor=factor, basis=basis,
                                     min_speed=0.0 if peak is None else peak.speed,
                                     protocols=protocols)
    return JointSizing(
        name, prismatic, servo, holding, check, peak, required,
        _factors(servo, holding.torque),
        None if check is None else _factors(servo, check),
        None if peak is None else _factors(servo, peak.torque),
        speed_factor, recommendation)

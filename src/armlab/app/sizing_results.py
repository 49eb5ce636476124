"""``armlab size``'s typed result: the sizing report in user units.

Torques as :class:`Torque` (N·m beside kgf·cm; a prismatic joint's force in N), speeds as
:class:`Speed` (deg/s beside rpm; mm/s), joint values in degrees (mm), masses in g,
unbounded safety factors as None (JSON has no infinity).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

from armlab import units
from armlab.app.results import OMIT_NONE, finite
from armlab.dynamics import sizing
from armlab.model import RobotModel

__all__ = ["ActuatorReport", "Candidate", "DocumentCheck", "FactorSet", "Holding", "JointFactors",
           "JointReport", "Load", "Peak", "Pick", "PoseInfo", "Servo", "SimulationInfo",
           "Sizing", "Speed", "Torque", "TrajectoryInfo", "sizing_data"]


@dataclass(frozen=True)
class Torque:
    """A torque (``N_m``, ``kgf_cm``) or, for a prismatic joint, a force (``N``)."""
    N: float | None = field(default=None, metadata=OMIT_NONE)
    N_m: float | None = field(default=None, metadata=OMIT_NONE)
    kgf_cm: float | None = field(default=None, metadata=OMIT_NONE)


@dataclass(frozen=True)
class Speed:
    """A joint speed: ``deg_s`` and ``rpm``, or ``mm_s`` for a prismatic joint."""
    mm_s: float | None = field(default=None, metadata=OMIT_NONE)
    deg_s: float | None = field(default=None, metadata=OMIT_NONE)
    rpm: float | None = field(default=None, metadata=OMIT_NONE)


@dataclass(frozen=True)
class Servo:
    model: str
    protocol: int
    mass_g: float
    voltage: float
    stall: Torque
    no_load_speed: Speed
    extrapolated: bool
    rating_source: str
    in_voltage_range: bool
    nominal: Torque
    nominal_basis: str


@dataclass(frozen=True)
class FactorSet:
    """Safety factors on the nominal, stall and steady (1/5 of stall) torques."""
    nominal: float | None
    stall: float | None
    steady: float | None
    meets_steady_advice: bool


@dataclass(frozen=True)
class Candidate:
    servo: str
    mass_g: float
    protocol: int
    factor: float | None
    meets: bool
    why_not: str


@dataclass(frozen=True)
class Pick:
    """The lightest catalog servo that meets ``required_factor`` (``servo`` None: none)."""
    servo: str | None
    mass_g: float | None
    protocol: int | None
    stall: Torque | None
    factor: float | None
    required_factor: float
    basis: str
    candidates: list[Candidate]


@dataclass(frozen=True)
class Holding:
    """The worst holding torque, where it is (``q``), and how the search found it."""
    torque: Torque
    q: list[float]
    sampled: Torque
    evaluated: int
    starts: int
    agreeing: int


@dataclass(frozen=True)
class Peak:
    """A trajectory's peak torque and speed, their times (s), its torque-speed use."""
    torque: Torque
    torque_time_s: float
    speed: Speed
    speed_time_s: float
    envelope: float | None


@dataclass(frozen=True)
class JointFactors:
    holding: FactorSet | None
    check: FactorSet | None
    trajectory: FactorSet | None


@dataclass(frozen=True)
class ActuatorReport:
    """A generic actuator's effort and velocity (None: not given) against the governing
    torque and the peak speed: ``ok``, or short by ``torque_short`` / ``speed_short``."""
    effort: Torque | None
    velocity: Speed | None
    factor: float | None
    torque_short: Torque | None
    speed_short: Speed | None
    ok: bool


@dataclass(frozen=True)
class JointReport:
    name: str
    unit: str
    servo: Servo | None
    holding: Holding
    check: Torque | None
    trajectory: Peak | None
    required: Torque
    factors: JointFactors | None
    speed_factor: float | None
    recommendation: Pick | None
    simulated: Torque | None = field(default=None, metadata=OMIT_NONE)
    actuator: ActuatorReport | None = field(default=None, metadata=OMIT_NONE)


@dataclass(frozen=True)
class Load:
    what: str
    mass_g: float
    lever_mm: float


@dataclass(frozen=True)
class DocumentCheck:
    """One of the document's lumped static checks beside the model at the check pose."""
    joint: str
    servo: str
    loads: list[Load]
    published: Torque
    published_factor: float | None
    lumped: Torque
    nominal: Torque
    lumped_factor: float
    model: Torque
    model_factor: float
    model_arm_mass_g: float
    model_arm_lever_mm: float
    model_payload_lever_mm: float
    reason: str


@dataclass(frozen=True)
class PoseInfo:
    q: list[float]
    description: str


@dataclass(frozen=True)
class TrajectoryInfo:
    source: str
    samples: int
    duration_s: float


@dataclass(frozen=True)
class SimulationInfo:
    """``armlab size --simulate``: the trajectory followed on the simulated arm, by
    ``control`` on the ``engine``'s plant stepping every ``dt_s``; each joint's peak
    actuator torque is its ``simulated`` torque."""
    engine: str
    control: str
    dt_s: float


@dataclass(frozen=True)
class Sizing:
    """``armlab size``: every joint against its servo, and the document's checks."""
    robot: str
    payload_kg: float
    supply_v: float | None              # None: no servo sized and no supply given
    gravity: float
    required_factor: float
    basis: str
    steady_fraction: float
    check_pose: PoseInfo | None
    trajectory: TrajectoryInfo | None
    joints: list[JointReport]
    document_checks: list[DocumentCheck]
    simulation: SimulationInfo | None = field(default=None, metadata=OMIT_NONE)


def _torque(value: float, prismatic: bool = False) -> Torque:
    if prismatic:
        return Torque(N=float(value))
    return Torque(N_m=float(value),
                  kgf_cm=units.from_si(value, "kgf*cm", units.TORQUE_UNITS, "torque"))


def _speed(value: float, prismatic: bool) -> Speed:
    user = float(units.joints_to_user([value], [prismatic])[0])
    if prismatic:
        return Speed(mm_s=user)
    return Speed(deg_s=user, rpm=value / units.speed_to_si(1.0, "rpm"))


def _grams(mass: float) -> float:
    return units.from_si(mass, "g", units.MASS_UNITS, "mass")


def _mm(length: float) -> float:
    return float(units.length_to_user(length))


def _servo(s: sizing.ServoAtSupply) -> Servo:
    return Servo(s.model, s.protocol, _grams(s.mass), s.voltage, _torque(s.stall_torque),
                 _speed(s.no_load_speed, False), s.extrapolated, s.rating_source,
                 s.in_voltage_range, _torque(s.nominal_torque), s.nominal_basis)


def _factors(f: sizing.Factors | None) -> FactorSet | None:
    if f is None:
        return None
    return FactorSet(finite(f.nominal), finite(f.stall), finite(f.steady),
                     f.meets_steady_advice)


def _pick(r: sizing.Recommendation | None) -> Pick | None:
    if r is None:
        return None
    s = r.servo
    return Pick(None if s is None else s.model, None if s is None else _grams(s.mass),
                None if s is None else s.protocol,
                None if s is None else _torque(s.stall_torque), finite(r.achieved),
                r.factor, r.basis,
                [Candidate(c.servo.model, _grams(c.servo.mass), c.servo.protocol,
                           finite(c.factor), c.meets, c.why_not) for c in r.candidates])


def _actuator(a: sizing.ActuatorCheck | None, p: bool) -> ActuatorReport | None:
    if a is None:
        return None
    short = a.torque_short
    return ActuatorReport(
        None if a.effort is None else _torque(a.effort, p),
        None if a.velocity is None else _speed(a.velocity, p), finite(a.torque_factor),
        None if short is None else _torque(short, p),
        None if a.speed_short is None else _speed(a.speed_short, p), a.ok)


def _joint(j: sizing.JointSizing, model: RobotModel, simulated: float | None
           ) -> JointReport:
    p, h, peak = j.prismatic, j.holding, j.trajectory
    holding = Holding(_torque(h.torque, p),
                      [float(v) for v in units.joints_to_user(h.q, model.prismatic)],
                      _torque(h.sampled, p), h.evaluated, h.starts, h.agreeing)
    return JointReport(
        j.name, "N" if p else "N·m", None if j.servo is None else _servo(j.servo), holding,
        None if j.check is None else _torque(j.check, p),
        None if peak is None else Peak(_torque(peak.torque, p), peak.torque_time,
                                       _speed(peak.speed, p), peak.speed_time,
                                       peak.envelope),
        _torque(j.required, p),
        None if j.servo is None else JointFactors(_factors(j.holding_factors),
                                                  _factors(j.check_factors),
                                                  _factors(j.trajectory_factors)),
        finite(j.speed_factor), _pick(j.recommendation),
        None if simulated is None else _torque(simulated, p), _actuator(j.actuator, p))


def _document(d: sizing.LumpedComparison) -> DocumentCheck:
    c = d.check
    return DocumentCheck(
        c.joint, c.servo,
        [Load(load.what, _grams(load.mass), _mm(load.lever)) for load in c.loads],
        _torque(c.published_torque), c.published_factor, _torque(d.lumped_torque),
        _torque(d.nominal_torque), d.lumped_factor, _torque(d.model_torque), d.model_factor,
        _grams(d.model_arm_mass), _mm(d.model_arm_lever), _mm(d.model_payload_lever),
        d.reason)


def sizing_data(report: sizing.SizingReport, model: RobotModel,
                simulated: Sequence[float] | None = None,
                simulation: SimulationInfo | None = None) -> Sizing:
    """The report in user units; ``simulated``: each joint's peak torque along the
    trajectory on the simulated arm (N·m; N), as ``simulation`` ran it."""
    pose, traj = report.check_pose, report.trajectory
    peaks = [None] * model.n if simulated is None else [float(v) for v in simulated]
    return Sizing(
        report.robot, report.payload, report.supply, report.gravity, report.required_factor,
        report.basis, sizing.STEADY_FRACTION,
        None if pose is None else PoseInfo(
            [float(v) for v in units.joints_to_user(pose.q, model.prismatic)],
            pose.description),
        None if traj is None else TrajectoryInfo(traj.source, int(traj.t.size),
                                                 float(traj.t[-1] - traj.t[0])),
        [_joint(j, model, peak) for j, peak in zip(report.joints, peaks, strict=True)],
        [_document(d) for d in report.document], simulation)

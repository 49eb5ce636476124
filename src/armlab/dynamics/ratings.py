"""Servos at the supply voltage: their ratings (:func:`servo_at_supply`), the torque the
document's safety factors divide by (:func:`nominal_torque`), safety factors three ways
(:class:`Factors`), and the lightest catalog servo that meets a factor
(:func:`recommend_servo`). Torques N·m (N for a prismatic joint), speeds rad/s, mass kg.
"""

from __future__ import annotations

import math
from collections.abc import Collection
from dataclasses import dataclass
from typing import Literal

from armlab.dynamics.holding import NEGLIGIBLE_TORQUE
from armlab.errors import InputError
from armlab.model import ServoModel, servo_catalog

__all__ = [
    "BASES",
    "STEADY_FRACTION",
    "Basis",
    "Candidate",
    "Factors",
    "Recommendation",
    "ServoAtSupply",
    "factor_basis",
    "nominal_torque",
    "recommend_servo",
    "safety_factors",
    "safety_ratio",
    "servo_at_supply",
    "supply_volts",
]

#: ROBOTIS's e-Manual: stall torque is an instantaneous maximum; steady motion
#: should load a servo with at most a fifth of it
STEADY_FRACTION = 0.2

#: which torque a required safety factor is measured on: the stall torque at the supply,
#: the document's nominal torque, or the steady-motion fifth of the stall torque
Basis = Literal["stall", "nominal", "steady"]
BASES: tuple[str, ...] = ("stall", "nominal", "steady")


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


def supply_volts(supply: object) -> float:
    """``supply`` as volts, validated: a positive finite number (not a bool)."""
    if isinstance(supply, bool) or not isinstance(supply, int | float) or not (
            math.isfinite(supply) and supply > 0):
        raise InputError(f"supply voltage must be a positive number of volts, got {supply!r}")
    return float(supply)


def servo_at_supply(servo: ServoModel, supply: float) -> ServoAtSupply:
    """``servo`` rated at ``supply`` volts (see ``ServoModel.rating_at``)."""
    supply = supply_volts(supply)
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
        return float(getattr(self, factor_basis(basis)))

    @property
    def meets_steady_advice(self) -> bool:
        return self.steady >= 1.0


def safety_ratio(available: float, required: float) -> float:
    """``available / required``; ``inf`` where nothing (a negligible torque) is required."""
    return math.inf if required <= NEGLIGIBLE_TORQUE else available / required


def safety_factors(servo: ServoAtSupply, required: float) -> Factors:
    """The :class:`Factors` of ``servo`` against ``required`` (N·m)."""
    return Factors(safety_ratio(servo.nominal_torque, required),
                   safety_ratio(servo.stall_torque, required),
                   safety_ratio(STEADY_FRACTION * servo.stall_torque, required))


def factor_basis(basis: str) -> str:
    """``basis``, validated: one of :data:`BASES`."""
    if basis not in BASES:
        raise InputError(f"factor basis must be one of {', '.join(BASES)}; got {basis!r}")
    return basis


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
    factor_basis(basis)
    supply = supply_volts(supply)
    if not math.isfinite(factor) or factor <= 0:
        raise InputError(f"required factor must be a positive number, got {factor!r}")
    for name, value in (("required torque", required), ("minimum speed", min_speed)):
        if not (math.isfinite(value) and value >= 0):
            raise InputError(f"{name} must be a finite number ≥ 0, got {value!r}")
    servos = [servo_at_supply(s, supply) for s in servo_catalog().values()
              if s.kind == "dynamixel" and s.ratings]
    servos.sort(key=lambda s: (s.mass, s.stall_torque, s.model))
    candidates = [_candidate(s, required, factor, basis, min_speed, protocols)
                  for s in servos]
    chosen = next((c for c in candidates if c.meets), None)
    return Recommendation(required, factor, basis, min_speed,
                          None if chosen is None else chosen.servo,
                          None if chosen is None else chosen.factor, tuple(candidates))


def _candidate(s: ServoAtSupply, required: float, factor: float, basis: Basis,
               min_speed: float, protocols: Collection[int] | None) -> Candidate:
    """``s`` weighed against the requirement, with every condition it fails."""
    achieved = safety_factors(s, required).on(basis)
    problems = []
    if not s.in_voltage_range:
        problems.append(f"supply {s.voltage:g} V outside its rated range")
    if protocols is not None and s.protocol not in protocols:
        problems.append(f"Protocol {s.protocol}.0 not allowed")
    if achieved < factor:
        problems.append(f"factor {achieved:.2f} < {factor:g}")
    if s.no_load_speed < min_speed:
        problems.append("no-load speed below the trajectory's peak")
    return Candidate(s, achieved, not problems, "; ".join(problems))


"""The servo catalog: actuator data every later layer uses (sizing, trajectories, bus).

The catalog is data (``data/servos.toml``), loaded once into frozen :class:`ServoModel`
values. Torques are N·m, speeds rad/s, masses kg, inertias kg·m² after loading.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from functools import cache
from importlib import resources
from pathlib import Path

from armlab import units
from armlab.errors import InputError
from armlab.model._fields import Fields, read_toml

__all__ = ["Rating", "ServoModel", "get_servo", "servo_catalog"]


@dataclass(frozen=True)
class Rating:
    """Stall torque (N·m) and no-load speed (rad/s) at one supply voltage (V)."""

    voltage: float
    stall_torque: float
    no_load_speed: float
    source: str
    extrapolated: bool = False


@dataclass(frozen=True)
class ServoModel:
    """One catalog entry. Position data describe the raw control-table scale."""

    model: str
    number: int
    kind: str               # "dynamixel" or "pwm"
    protocol: int
    bus: str
    gear_ratio: float
    mass: float             # kg
    position_max: int       # raw positions run 0..position_max
    position_centre: int
    position_range: float   # rad spanned by 0..position_max
    voltage_range: tuple[float, float]
    armature: float         # kg·m², reflected rotor inertia (estimate)
    ratings: tuple[Rating, ...]
    nominal_torque: float | None = None   # N·m, the figure the document's safety factors use

    @property
    def resolution(self) -> float:
        """Radians per raw position unit."""
        return self.position_range / self.position_max

    def rating_at(self, voltage: float) -> Rating:
        """Stall torque and no-load speed at ``voltage``.

        A listed voltage returns its rating (the data sheet's where two sources list it);
        between listed voltages the figures are interpolated linearly; outside them they
        are scaled in proportion to the voltage from the nearest rating, and the result
        is marked ``extrapolated``.
        """
        if not self.ratings:
            raise InputError(f"servo {self.model} has no torque/speed ratings")
        if not (math.isfinite(voltage) and voltage > 0):
            raise InputError(f"servo {self.model}: supply voltage must be a positive number "
                             f"of volts, got {voltage!r}")
        rs = sorted(self.ratings, key=lambda r: (r.voltage, r.source != "ROBOTIS data sheet"))
        for r in rs:
            if math.isclose(r.voltage, voltage):
                return r
        if voltage < rs[0].voltage or voltage > rs[-1].voltage:
            near = rs[0] if voltage < rs[0].voltage else rs[-1]
            k = voltage / near.voltage
            return Rating(voltage, near.stall_torque * k, near.no_load_speed * k,
                          f"{near.source}, scaled from {near.voltage:g} V", extrapolated=True)
        for lo, hi in itertools.pairwise(rs):
            if lo.voltage <= voltage <= hi.voltage:
                w = (voltage - lo.voltage) / (hi.voltage - lo.voltage)
                return Rating(voltage,
                              lo.stall_torque + w * (hi.stall_torque - lo.stall_torque),
                              lo.no_load_speed + w * (hi.no_load_speed - lo.no_load_speed),
                              f"interpolated between {lo.voltage:g} V ({lo.source}) and "
                              f"{hi.voltage:g} V ({hi.source})")
        raise AssertionError("unreachable")  # pragma: no cover


def _load_rating(f: Fields, i: int) -> Rating:
    where = Fields(f.data["ratings"][i], f.path, f"{f.where}.ratings[{i}]")
    torque_unit = where.string("torque_unit", choices=list(units.TORQUE_UNITS))
    speed_unit = where.string("speed_unit", choices=list(units.SPEED_UNITS))
    return Rating(
        voltage=where.number("voltage", positive=True),
        stall_torque=units.to_si(where.number("stall_torque", positive=True), torque_unit,
                                 units.TORQUE_UNITS, "torque"),
        no_load_speed=units.speed_to_si(where.number("no_load_speed", positive=True),
                                        speed_unit),
        source=where.string("source"),
    )


def _load_servo(f: Fields) -> ServoModel:
    ratings = f.data.get("ratings", [])
    if not isinstance(ratings, list):
        raise f.error("ratings", ratings, "expected an array of tables")
    nominal = None
    if f.has("nominal_torque"):
        unit = f.string("nominal_torque_unit", choices=list(units.TORQUE_UNITS))
        nominal = units.to_si(f.number("nominal_torque", positive=True), unit,
                              units.TORQUE_UNITS, "torque")
    vr = f.numbers("voltage_range", length=2)
    return ServoModel(
        model=f.string("model"),
        number=f.integer("number", lo=0, hi=65535),
        kind=f.string("kind", choices=["dynamixel", "pwm"]),
        protocol=f.integer("protocol", lo=0, hi=2),
        bus=f.string("bus"),
        gear_ratio=f.number("gear_ratio", nonnegative=True),
        mass=units.to_si(f.number("mass", positive=True), "g", units.MASS_UNITS, "mass"),
        position_max=f.integer("position_max", lo=1),
        position_centre=f.integer("position_centre", lo=0),
        position_range=units.to_si(f.number("position_range", positive=True), "deg",
                                   units.ANGLE_UNITS, "angle"),
        voltage_range=(vr[0], vr[1]),
        armature=f.number("armature", nonnegative=True),
        ratings=tuple(_load_rating(f, i) for i in range(len(ratings))),
        nominal_torque=nominal,
    )


def load_catalog(path: Path) -> dict[str, ServoModel]:
    """Read a servo catalog file into ``{model name: ServoModel}``."""
    root = Fields(read_toml(path), path)
    servos = [_load_servo(f) for f in root.tables("servo")]
    return {s.model: s for s in servos}


@cache
def servo_catalog() -> dict[str, ServoModel]:
    """The catalog shipped with armlab, by model name."""
    with resources.as_file(resources.files("armlab.model") / "data" / "servos.toml") as p:
        return load_catalog(p)


def get_servo(model: str) -> ServoModel:
    """One catalog entry by model name, e.g. ``"AX-12A"``."""
    catalog = servo_catalog()
    try:
        return catalog[model]
    except KeyError:
        raise InputError(f"unknown servo model {model!r}; the catalog has "
                         f"{', '.join(sorted(catalog))}") from None

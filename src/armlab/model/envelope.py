"""The safety envelope: where the arm's link frames and tool may go, in the base frame.

The base frame is the one forward kinematics reports in (``T_world_*``, its z axis up);
its z = 0 is where the arm stands, the table top. A model file's ``[envelope]`` gives,
lengths in the file's ``[units]``::

    [envelope]
    floor = 0                                  # z of the table top; everything stays above
    [[envelope.boxes]]                         # optional keep-out boxes, axis-aligned
    name = "camera"  min = [x, y, z]  max = [x, y, z]
    [[envelope.cylinders]]                     # optional keep-out cylinders, axis along z
    name = "column"  centre = [x, y]  radius = r  z = [bottom, top]

A point is legal above the floor (or on it) and outside every keep-out (or on its
surface). :meth:`Envelope.depths` gives, per point, how far inside a forbidden region it
is (m, > 0 inside); the check over link frames and samples is
:func:`armlab.kinematics.envelope.envelope_violation`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from armlab.model._fields import Fields
from armlab.units import format_length

__all__ = ["Envelope", "KeepOutBox", "KeepOutCylinder", "parse_envelope"]

FloatArray = NDArray[np.float64]

#: at most this many keep-outs of each kind are read
MAX_KEEP_OUTS = 64


@dataclass(frozen=True)
class KeepOutBox:
    """An axis-aligned box of the base frame no point may enter; corners in m."""

    name: str
    lower: tuple[float, float, float]
    upper: tuple[float, float, float]

    def depths(self, p: FloatArray) -> FloatArray:
        """``(...,)`` m: for points ``p (..., 3)``, the distance to the nearest face from
        inside (> 0), or ≤ 0 outside."""
        inside = np.minimum(p - np.asarray(self.lower), np.asarray(self.upper) - p)
        return np.asarray(inside.min(axis=-1))


@dataclass(frozen=True)
class KeepOutCylinder:
    """A cylinder of the base frame with its axis along z no point may enter; m."""

    name: str
    centre: tuple[float, float]
    radius: float
    bottom: float
    top: float

    def depths(self, p: FloatArray) -> FloatArray:
        """``(...,)`` m: for points ``p (..., 3)``, the distance to the nearest surface
        from inside (> 0), or ≤ 0 outside."""
        r = np.hypot(p[..., 0] - self.centre[0], p[..., 1] - self.centre[1])
        z = p[..., 2]
        return np.asarray(np.minimum(self.radius - r, np.minimum(z - self.bottom,
                                                                 self.top - z)))


@dataclass(frozen=True)
class Envelope:
    """A floor plane (z, m, or None: none) and keep-out regions, in the base frame."""

    floor: float | None = None
    boxes: tuple[KeepOutBox, ...] = ()
    cylinders: tuple[KeepOutCylinder, ...] = ()

    @property
    def regions(self) -> tuple[str, ...]:
        """The name of each region, in :meth:`depths`' order: the floor first (when
        there is one), then the boxes and the cylinders."""
        floor = () if self.floor is None else (f"the floor z = {format_length(self.floor, 1)}",)
        return (*floor, *(f"keep-out box {b.name!r}" for b in self.boxes),
                *(f"keep-out cylinder {c.name!r}" for c in self.cylinders))

    def depths(self, p: FloatArray) -> FloatArray:
        """``(..., R)`` m: for points ``p (..., 3)``, how far each is inside each region
        (:attr:`regions`): below the floor, inside a keep-out; ≤ 0 where it is legal."""
        cols = [] if self.floor is None else [self.floor - p[..., 2]]
        cols += [b.depths(p) for b in self.boxes]
        cols += [c.depths(p) for c in self.cylinders]
        if not cols:
            return np.zeros((*p.shape[:-1], 0))
        return np.stack(cols, axis=-1)


def parse_envelope(f: Fields, length: float, bound: float) -> Envelope:
    """The ``[envelope]`` table; ``length``: metres per file unit; ``bound``: the largest
    magnitude of a length (m). Every malformed entry raises a ModelError naming the field."""
    f.reject_unknown(["floor", "boxes", "cylinders"])
    most = bound / length
    floor = f.number("floor", at_most=most) * length if f.has("floor") else None
    boxes = tuple(_box(b, length, most) for b in
                  (f.tables("boxes", most=MAX_KEEP_OUTS) if f.has("boxes") else []))
    cylinders = tuple(_cylinder(c, length, most) for c in
                      (f.tables("cylinders", most=MAX_KEEP_OUTS)
                       if f.has("cylinders") else []))
    return Envelope(floor, boxes, cylinders)


def _box(f: Fields, length: float, most: float) -> KeepOutBox:
    f.reject_unknown(["name", "min", "max"])
    lo = f.numbers("min", length=3, at_most=most)
    hi = f.numbers("max", length=3, at_most=most)
    if not all(a < b for a, b in zip(lo, hi, strict=True)):
        raise f.error("max", f.data["max"], f"every coordinate must exceed min's {lo}")
    x0, y0, z0 = (v * length for v in lo)
    x1, y1, z1 = (v * length for v in hi)
    return KeepOutBox(f.label("name"), (x0, y0, z0), (x1, y1, z1))


def _cylinder(f: Fields, length: float, most: float) -> KeepOutCylinder:
    f.reject_unknown(["name", "centre", "radius", "z"])
    x, y = (v * length for v in f.numbers("centre", length=2, at_most=most))
    radius = f.number("radius", positive=True, at_most=most) * length
    bottom, top = f.numbers("z", length=2, at_most=most)
    if not bottom < top:
        raise f.error("z", f.data["z"], "expected [bottom, top] with bottom < top")
    return KeepOutCylinder(f.label("name"), (x, y), radius, bottom * length, top * length)

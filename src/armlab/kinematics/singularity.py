"""Singularity report: where an arm loses a direction of motion, and which one.

:func:`singularity_report` gives the Jacobian's singular values, rank and condition and,
for the closed-form families, the named conditions the solvers branch on (shoulder:
wrist point on the first axis, or with a shoulder offset (and for the "ur" family) in
the plane of axes 1 and 2; elbow: arm stretched or folded, the Stanford arm's wrist
centre level with joint 2's axis along the slide; wrist: θ5 = 0 on the spherical-wrist
and "ur" families).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armlab.errors import InputError
from armlab.kinematics.fk import fk_packed, packed
from armlab.kinematics.ik import family_of
from armlab.kinematics.jacobian import jacobian_from_frames
from armlab.model import RobotModel
from armlab.spatial import invert_transform

__all__ = ["SingularityCondition", "SingularityReport", "singularity_report"]

FloatArray = NDArray[np.float64]

#: a named condition whose measure is below this counts as singular
NAMED_TOL = 1e-6


@dataclass(frozen=True)
class SingularityCondition:
    name: str
    measure: float        # distance from the singularity (|sin| or metres, see unit)
    unit: str
    singular: bool
    meaning: str


@dataclass(frozen=True)
class SingularityReport:
    singular_values: tuple[float, ...]
    rank: int
    condition_number: float
    manipulability: float           # translation part, m
    conditions: tuple[SingularityCondition, ...]
    full_rank: int                  # the rank the arm has away from singularities

    @property
    def singular(self) -> bool:
        return self.rank < self.full_rank or any(c.singular for c in self.conditions)

    def __str__(self) -> str:
        lines = [f"rank {self.rank} of {self.full_rank}, condition number "
                 f"{self.condition_number:.3g}, translational manipulability "
                 f"{self.manipulability:.4g}"]
        for c in self.conditions:
            state = "SINGULAR" if c.singular else "ok"
            lines.append(f"  {c.name}: {state} ({c.measure:.3g} {c.unit}; {c.meaning})")
        return "\n".join(lines)


def singularity_report(model: RobotModel, q: ArrayLike, tol: float = 1e-9
                       ) -> SingularityReport:
    """Report for one configuration ``q (n,)`` (SI)."""
    arr = np.asarray(q, dtype=float)
    if arr.shape != (model.n,):
        raise InputError(f"{model.name}: singularity_report takes one configuration of "
                         f"shape ({model.n},), got {arr.shape}")
    frames = fk_packed(packed(model), arr, frames=True)
    J = jacobian_from_frames(model, frames)
    sv = np.linalg.svd(J, compute_uv=False)
    rank = int(np.sum(sv > tol * max(1.0, sv[0])))
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf
    manip = float(np.prod(np.linalg.svd(J[:3], compute_uv=False)))
    # the full rank: at a generic configuration (the middle of the limits, nudged)
    mid = 0.5 * (model.lower + model.upper) + 0.1234 * (model.upper - model.lower)
    J_mid = jacobian_from_frames(model, fk_packed(packed(model), mid, frames=True))
    sv_mid = np.linalg.svd(J_mid, compute_uv=False)
    full_rank = int(np.sum(sv_mid > tol * max(1.0, sv_mid[0])))
    return SingularityReport(tuple(float(s) for s in sv), rank, cond, manip,
                             _named(model, arr, frames), full_rank)


def _named(model: RobotModel, q: FloatArray, frames: FloatArray
           ) -> tuple[SingularityCondition, ...]:
    dh = model.dh_table
    phi = dh.sign * q + dh.offset
    in_base = invert_transform(model.base) @ frames   # frames in frame 0
    out = []

    def add(name: str, measure: float, unit: str, meaning: str) -> None:
        out.append(SingularityCondition(name, measure, unit, measure < NAMED_TOL, meaning))

    family = family_of(model)
    if family == "scara":
        add("elbow", _scara_elbow(model, in_base), "|sin θ2|",
            "links 1 and 2 aligned: no radial motion")
    elif family in ("anthropomorphic", "anthropomorphic4"):
        wrist = in_base[3, :3, 3]
        add("shoulder", float(math.hypot(wrist[0], wrist[1])), "m",
            "wrist point on the first joint's axis: θ1 is free")
        add("elbow", abs(math.sin(phi[2])), "|sin|",
            "arm stretched or folded: no motion along it")
    elif family in ("puma", "stanford"):
        out.extend(_spherical_wrist_conditions(in_base, phi, family == "stanford"))
    elif family == "ur":
        _parallel_axes(in_base, phi, add)
    return tuple(out)


def _scara_elbow(model: RobotModel, in_base: FloatArray) -> float:
    """|sin| of the angle between the SCARA's two links seen from above: each link runs
    from one revolute axis to the next (row i turns about frame i's z axis, through
    frame i's origin; ``in_base`` holds frames 0 to n + 1)."""
    axes = [in_base[i, :2, 3] for i, joint in enumerate(model.joints) if not joint.prismatic]
    first, second = axes[1] - axes[0], axes[2] - axes[1]
    cross = first[0] * second[1] - first[1] * second[0]
    return float(abs(cross) / (np.linalg.norm(first) * np.linalg.norm(second)))


def _spherical_wrist_conditions(in_base: FloatArray, phi: FloatArray, slide: bool
                                ) -> list[SingularityCondition]:
    """Shoulder, elbow (the Stanford arm's: the slide) and wrist of a spherical-wrist arm
    from its frames in frame 0 (the wrist centre is frame 4's origin)."""
    wrist = in_base[4, :3, 3]
    x1, z1 = in_base[1, :3, 0], in_base[1, :3, 2]
    offset = abs(float(wrist @ z1))     # the shoulder offset along z1: K
    front = abs(float(wrist[0] * x1[0] + wrist[1] * x1[1]))
    found = [SingularityCondition(
        "shoulder", front, "m", front < NAMED_TOL,
        "wrist centre on the first joint's axis: θ1 is free" if offset < NAMED_TOL else
        "wrist centre in the plane of the first two axes: the two shoulders meet")]
    # in the plane normal to joint 2's axis, from the shoulder (frame 1's origin)
    reach = wrist - in_base[1, :3, 3]
    reach -= (reach @ z1) * z1
    if slide:       # the wrist centre's offset along the slide
        measure = abs(float(reach @ in_base[2, :3, 2]))
        found.append(SingularityCondition(
            "elbow", measure, "m", measure < NAMED_TOL,
            "slide normal to the line from joint 2's axis to the wrist centre: no motion "
            "along that line"))
    else:
        upper = in_base[2, :3, 3] - in_base[1, :3, 3]
        upper -= (upper @ z1) * z1
        fore = reach - upper
        measure = float(np.linalg.norm(np.cross(upper, fore))
                        / max(float(np.linalg.norm(upper) * np.linalg.norm(fore)), 1e-300))
        found.append(SingularityCondition("elbow", measure, "|sin|", measure < NAMED_TOL,
                                          "arm stretched or folded: no motion along it"))
    measure = abs(math.sin(phi[4]))
    found.append(SingularityCondition("wrist", measure, "|sin θ5|", measure < NAMED_TOL,
                                      "axes 4 and 6 aligned: only θ4 + θ6 matters"))
    return found


def _parallel_axes(in_base: FloatArray, phi: FloatArray,
                   add: Callable[[str, float, str, str], None]) -> None:
    """The "ur" family's conditions: frame 5's origin (the wrist-2 point) in the plane of
    the first axis and the parallel ones (x1 = 0 in frame 1), elbow and wrist."""
    R1, o1 = in_base[1, :3, :3], in_base[1, :3, 3]
    along_x1 = float(R1[:, 0] @ (in_base[5, :3, 3] - o1))
    add("shoulder", abs(along_x1), "m",
        "wrist-2 point in the plane of axes 1 and 2: the two θ1 branches meet")
    add("elbow", abs(math.sin(phi[2])), "|sin θ3|",
        "arm stretched or folded: no motion along it")
    add("wrist", abs(math.sin(phi[4])), "|sin θ5|",
        "axes 4 and 6 parallel: only θ4 + θ6 matters")

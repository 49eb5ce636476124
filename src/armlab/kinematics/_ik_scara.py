"""Closed-form IK of the SCARA family (revolute, revolute, prismatic, revolute), compiled.

DH shape (d, a, α): (d1, l3, 0), (0, l4, 0), (variable, 0, 0), (d4, 0, 0), all α = 0,
so the tool's z axis is the base's. The founding document's closed form: the prismatic value from z,
θ2 by the law of cosines (two elbow branches), θ1 from the 2×2 system, and the roll
from the yaw. A requested orientation that is not a pure yaw gets the yaw that
minimises the remaining rotation (ψ maximising tr(RotZ(ψ)ᵀ·R)); the rest is reported.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from armlab.kinematics._ik_common import (
    REACHABLE,
    drive,
    match_template,
    planar_2r,
    reach_status,
    rotation_angle_of,
    rotz_t_times,
)
from armlab.kinematics.kernels import THETA, A, D, kernel
from armlab.model import RobotModel

FloatArray = NDArray[np.float64]

#: seen from above, with the elbow to the right (θ2 > 0) or left of the line to the target
BRANCHES = ("right", "left")
TEMPLATE = ((None, None, 0.0), (0.0, None, 0.0), (0.0, 0.0, 0.0), (None, 0.0, 0.0))
PRISMATIC = (False, False, True, False)
POINT = "tool axis"


def geometry(model: RobotModel) -> FloatArray:
    """The family's geometry for the kernel; raises ShapeError unless the DH table is of
    this family's shape (here: exactly :data:`TEMPLATE`)."""
    match_template(model.joints, TEMPLATE, PRISMATIC)
    return np.zeros(1)


def reach(P: FloatArray, G: FloatArray) -> tuple[float, float]:
    l3, l4 = P[A, 0], P[A, 1]
    return abs(l3 - l4), l3 + l4


@kernel(cache=True)
def solve(T: FloatArray, P: FloatArray, G: FloatArray, Binv: FloatArray, Tinv: FloatArray,
          lower: FloatArray, upper: FloatArray, tol: float, q_near: FloatArray,
          q_out: FloatArray, ok: NDArray[np.bool_], within: NDArray[np.bool_],
          singular: NDArray[np.bool_], ori: FloatArray, status: NDArray[np.int64],
          dist: FloatArray, best: NDArray[np.int64]) -> None:
    """The closed-form IK of every target: :func:`~armlab.kinematics._ik_common.drive`
    with this family's branches."""
    drive(_branches, np.empty((2, 4)), T, P, G, Binv, Tinv, lower, upper, tol, q_near, q_out,
          ok, within, singular, ori, status, dist, best)


@kernel(cache=True, inline="always")
def _branches(M: FloatArray, P: FloatArray, G: FloatArray, finite: bool, qn: FloatArray,
              phi: FloatArray,
              ok: NDArray[np.bool_], singular: NDArray[np.bool_], ori: FloatArray,
              W: FloatArray) -> tuple[int, float]:
    """Every branch of one target M (the flange in frame 0) into phi, ok, singular, ori;
    returns (reach status, distance of the reach point). ``W`` is 3×3 scratch."""
    l3, l4 = P[A, 0], P[A, 1]
    fixed_d = P[D, 0] + P[D, 3]
    R = W[0]
    E = W[1]
    x, y = M[0, 3], M[1, 3]
    dist = math.hypot(x, y)
    status = reach_status(finite, dist, l3, l4)
    if status != REACHABLE:
        return status, dist
    yaw = math.atan2(M[1, 0] - M[0, 1], M[0, 0] + M[1, 1])
    R[:] = M[:3, :3]
    rotz_t_times(yaw, R, E)
    residual = rotation_angle_of(E)
    for e in range(2):
        phi1, phi2, elbow_singular = planar_2r(x, y, l3, l4, 1.0 if e == 0 else -1.0)
        phi[e, 0] = phi1
        phi[e, 1] = phi2
        phi[e, 2] = M[2, 3] - fixed_d
        phi[e, 3] = yaw - phi1 - phi2 - P[THETA, 2]
        ok[e] = True
        singular[e] = elbow_singular
        ori[e] = residual
    return REACHABLE, dist


__all__ = ["BRANCHES", "POINT", "PRISMATIC", "TEMPLATE", "geometry", "reach", "solve"]

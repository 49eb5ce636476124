"""Closed-form IK of the SCARA family (revolute, revolute, prismatic, revolute), compiled.

DH shape (d, a, α): (d1, l3, 0), (0, l4, 0), (variable, 0, 0), (d4, 0, 0), all α = 0,
so the tool's z axis is the base's. The founding document's closed form: the prismatic value from z,
θ2 by the law of cosines (two elbow branches), θ1 from the 2×2 system, and the roll
from the yaw. A requested orientation that is not a pure yaw gets the yaw that
minimises the remaining rotation (ψ maximising tr(RotZ(ψ)ᵀ·R)); the rest is reported.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from numpy.typing import NDArray

from armlab.kinematics._ik_common import (
    chain_target,
    finish_target,
    is_plain,
    planar_2r,
    reach_status,
    rotation_angle_of,
    rotz_t_times,
)
from armlab.kinematics.fk import _A, _D, _THETA

FloatArray = NDArray[np.float64]

#: seen from above, with the elbow to the right (θ2 > 0) or left of the line to the target
BRANCHES = ("right", "left")
TEMPLATE = ((None, None, 0.0), (0.0, None, 0.0), (0.0, 0.0, 0.0), (None, 0.0, 0.0))
PRISMATIC = (False, False, True, False)
POINT = "tool axis"


def reach(P: FloatArray) -> tuple[float, float]:
    l3, l4 = P[_A, 0], P[_A, 1]
    return abs(l3 - l4), l3 + l4


@nb.njit(cache=True)
def solve(T: FloatArray, P: FloatArray, Binv: FloatArray, Tinv: FloatArray,
          lower: FloatArray, upper: FloatArray, tol: float, q_near: FloatArray,
          q_out: FloatArray,
          ok: NDArray[np.bool_], within: NDArray[np.bool_], singular: NDArray[np.bool_],
          ori: FloatArray, status: NDArray[np.int64], dist: FloatArray,
          best: NDArray[np.int64]) -> None:
    l3, l4 = P[_A, 0], P[_A, 1]
    fixed_d = P[_D, 0] + P[_D, 3]
    inv_range = 1.0 / (upper - lower)
    plain = is_plain(Binv, Tinv)
    M = np.empty((4, 4))
    tmp = np.empty((4, 4))
    R = np.empty((3, 3))
    E = np.empty((3, 3))
    phi = np.empty((2, 4))
    for k in range(T.shape[0]):
        qn = q_near[k if q_near.shape[0] > 1 else 0]
        finite = chain_target(T, k, Binv, Tinv, plain, M, tmp)
        x, y = M[0, 3], M[1, 3]
        dist[k] = math.hypot(x, y)
        status[k] = reach_status(finite, dist[k], l3, l4)
        if status[k] != 0:
            ok[k, :] = False
            singular[k, :] = False
            ori[k, :] = np.nan
            best[k] = finish_target(phi, ok[k], P, lower, upper, tol, inv_range, qn, q_out[k],
                                within[k])
            continue
        yaw = math.atan2(M[1, 0] - M[0, 1], M[0, 0] + M[1, 1])
        R[:] = M[:3, :3]
        rotz_t_times(yaw, R, E)
        residual = rotation_angle_of(E)
        for e in range(2):
            phi1, phi2, elbow_singular = planar_2r(x, y, l3, l4, 1.0 if e == 0 else -1.0)
            phi[e, 0] = phi1
            phi[e, 1] = phi2
            phi[e, 2] = M[2, 3] - fixed_d
            phi[e, 3] = yaw - phi1 - phi2 - P[_THETA, 2]
            ok[k, e] = True
            singular[k, e] = elbow_singular
            ori[k, e] = residual
        best[k] = finish_target(phi, ok[k], P, lower, upper, tol, inv_range, qn, q_out[k],
                                within[k])


__all__ = ["BRANCHES", "POINT", "PRISMATIC", "TEMPLATE", "reach", "solve"]

"""Closed-form IK of the 4-DOF anthropomorphic family (waist, shoulder, elbow, wrist
pitch), compiled.

DH shape: rows 0 to 2 as the 5-DOF anthropomorphic family's (a waist with α = ±90° and any
d and a, a shoulder and an elbow on parallel horizontal axes with nonzero a, their d's
adding up to 0 with row 3's), and a wrist pitch on the same axis direction (row 3: any a,
d and α), any signs and offsets: the Orion 5 or OpenManipulator-X class. The arm reaches
a position and the pitch ψ of its last link in its vertical plane: in frame 1 the flange
turns RotZ(ψ)·RotX(π)^m·RotX(α3) (m rows among 1 and 2 with α = π).

The closed form: the plane is the vertical one through the target point (θ0 its azimuth
or the opposite: two shoulder branches; on the base axis, the plane the orientation
gives); ψ is the in-plane turn nearest the requested orientation (the rest is reported),
the wrist point is the target less row 3's a along x4, and the shoulder and elbow follow
by the law of cosines (two elbow branches) as in the 5-DOF family.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from armlab.kinematics._ik_anthropomorphic import (
    FLIP,
    arm_branches,
    arm_geometry,
    plane_azimuth,
    reach,
    to_frame1,
)
from armlab.kinematics._ik_common import REACHABLE, chain_rotation, drive, rotation_angle_of
from armlab.kinematics.kernels import COS_ALPHA, OFFSET, SIGN, SIN_ALPHA, A, kernel, sincos
from armlab.model import RobotModel

FloatArray = NDArray[np.float64]

#: as the 5-DOF family's: b = 2·shoulder + elbow
BRANCHES = ("front/up", "front/down", "back/up", "back/down")
#: what a target fixes (the rest of a requested orientation is reported)
SOLVES = "position and the pitch in the arm's plane"
POINT = "wrist point"
#: a shoulder leaving this much more of the orientation (rad) than the other is dropped
KEEP_TOL = 1e-9


def geometry(model: RobotModel) -> FloatArray:
    """The family's geometry for the kernel; raises ShapeError unless the DH table is of
    this family's shape (module doc)."""
    return arm_geometry(model, 4, "any")


@kernel(cache=True)
def solve(T: FloatArray, P: FloatArray, G: FloatArray, Binv: FloatArray, Tinv: FloatArray,
          lower: FloatArray, upper: FloatArray, tol: float, q_near: FloatArray,
          q_out: FloatArray, ok: NDArray[np.bool_], within: NDArray[np.bool_],
          singular: NDArray[np.bool_], ori: FloatArray, status: NDArray[np.int64],
          dist: FloatArray, best: NDArray[np.int64]) -> None:
    """The closed-form IK of every target: :func:`~armlab.kinematics._ik_common.drive`
    with this family's branches."""
    drive(_branches, np.empty((4, 4)), T, P, G, Binv, Tinv, lower, upper, tol, q_near, q_out,
          ok, within, singular, ori, status, dist, best)


@kernel(cache=True, inline="always")
def _branches(M: FloatArray, P: FloatArray, G: FloatArray, finite: bool, qn: FloatArray,
              phi: FloatArray,
              ok: NDArray[np.bool_], singular: NDArray[np.bool_], ori: FloatArray,
              W: FloatArray) -> tuple[int, float]:
    """Every branch of one target M (the flange in frame 0) into phi, ok, singular, ori;
    returns (reach status, distance of the reach point). ``W`` is 3×3 scratch."""
    R04 = W[0]
    E = W[1]
    wrist = W[2, :2]
    sigma = G[FLIP]
    s3, c3 = sigma * P[SIN_ALPHA, 3], sigma * P[COS_ALPHA, 3]
    # the plane's normal z1 = (−1)^m·R·RotX(−α3)·z, horizontal: (cos θ0, sin θ0) ⟂ it
    n = E[0]
    for r in range(3):
        n[r] = M[r, 1] * s3 + M[r, 2] * c3
    s0 = P[SIN_ALPHA, 0]
    azimuth = plane_azimuth(M, -n[1] * s0, n[0] * s0, P[SIGN, 0] * qn[0] + P[OFFSET, 0])
    for c in range(2):
        phi0 = azimuth + c * math.pi
        k00, k10 = to_frame1(P, phi0, M[:3, 0], False)
        k01, k11 = to_frame1(P, phi0, M[:3, 1], False)
        k02, k12 = to_frame1(P, phi0, M[:3, 2], False)
        # N = R1ᵀ·R·RotX(α3)ᵀ·RotX(π)^m = RotZ(ψ) when the orientation is reachable
        n01 = k01 * c3 - k02 * s3
        n11 = k11 * c3 - k12 * s3
        psi = math.atan2(k10 - n01, k00 + n11)
        sp, cp = sincos(psi)
        x1, y1 = to_frame1(P, phi0, M[:3, 3], True)
        wrist[c, 0] = x1 - P[A, 3] * cp
        wrist[c, 1] = y1 - P[A, 3] * sp
        wrist[c, 2] = psi
    status, dist = arm_branches(M, P, G, finite, azimuth, wrist, phi, ok, singular, False)
    if status != REACHABLE:
        return status, dist
    for b in range(4):
        if not ok[b]:
            ori[b] = np.nan
            continue
        chain_rotation(P, phi[b], 4, R04)
        for i in range(3):   # E = R04ᵀ·R: what the branch leaves of the orientation
            for j in range(3):
                E[i, j] = R04[0, i] * M[0, j] + R04[1, i] * M[1, j] + R04[2, i] * M[2, j]
        ori[b] = rotation_angle_of(E)
    # the two shoulders turn the plane's normal opposite ways: a shoulder that leaves
    # more of the orientation than the other is no solution
    least = min(ori[0] if ok[0] else np.inf, ori[2] if ok[2] else np.inf)
    for b in range(4):
        if ok[b] and ori[b] > least + KEEP_TOL:
            ok[b] = False
            ori[b] = np.nan
    return REACHABLE, dist


__all__ = ["BRANCHES", "KEEP_TOL", "POINT", "SOLVES", "geometry", "reach", "solve"]

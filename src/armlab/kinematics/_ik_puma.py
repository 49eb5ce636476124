"""Closed-form IK of the PUMA family (6 revolute joints, spherical wrist), compiled.

DH shape (d, a, α): (l1, 0, −90°), (0, l2, 0), (0, 0, 90°), (l3, 0, −90°), (0, 0, 90°),
(l4, 0, 0). Kinematic decoupling as the founding document solves it: the wrist centre Pm = P −
l4·z6 fixes θ1 (two shoulder branches), then θ2, θ3 from the planar shoulder-elbow triangle (two
elbow branches); R36 = R03ᵀ·R is RotZ(φ4)·RotY(φ5)·RotZ(φ6) (row 4's RotX(−90°) and
row 5's RotX(90°) conjugate RotZ(φ5) into RotY(φ5)), which gives the two wrist branches.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from armlab.kinematics._ik_common import (
    REACHABLE,
    SINGULAR_TOL,
    drive,
    match_template,
    reach_status,
)
from armlab.kinematics.kernels import OFFSET, SIGN, A, D, kernel, sincos
from armlab.model import RobotModel

FloatArray = NDArray[np.float64]
HALF_PI = 0.5 * math.pi

#: branch b = 4·shoulder + 2·elbow + wrist
BRANCHES = tuple(f"{s}/{e}/{w}" for s in ("front", "back") for e in ("up", "down")
                 for w in ("noflip", "flip"))
#: (d, a, α) per row, m and rad; None = any length (must be nonzero)
TEMPLATE = ((None, 0.0, -HALF_PI), (0.0, None, 0.0), (0.0, 0.0, HALF_PI), (None, 0.0, -HALF_PI),
            (0.0, 0.0, HALF_PI), (None, 0.0, 0.0))
POINT = "wrist centre"


def geometry(model: RobotModel) -> FloatArray:
    """The family's geometry for the kernel; raises ShapeError unless the DH table is of
    this family's shape (here: exactly :data:`TEMPLATE`)."""
    match_template(model.joints, TEMPLATE)
    return np.zeros(1)


def reach(P: FloatArray, G: FloatArray) -> tuple[float, float]:
    """(inner, outer) distance of the wrist centre from the shoulder, m."""
    l2, l3 = P[A, 1], P[D, 3]
    return abs(l2 - l3), l2 + l3


@kernel(cache=True)
def solve(T: FloatArray, P: FloatArray, G: FloatArray, Binv: FloatArray, Tinv: FloatArray,
          lower: FloatArray, upper: FloatArray, tol: float, q_near: FloatArray,
          q_out: FloatArray, ok: NDArray[np.bool_], within: NDArray[np.bool_],
          singular: NDArray[np.bool_], ori: FloatArray, status: NDArray[np.int64],
          dist: FloatArray, best: NDArray[np.int64]) -> None:
    """The closed-form IK of every target: :func:`~armlab.kinematics._ik_common.drive`
    with this family's branches."""
    drive(_branches, np.empty((8, 6)), T, P, G, Binv, Tinv, lower, upper, tol, q_near, q_out,
          ok, within, singular, ori, status, dist, best)


@kernel(cache=True, inline="always")
def _branches(M: FloatArray, P: FloatArray, G: FloatArray, finite: bool, qn: FloatArray,
              phi: FloatArray,
              ok: NDArray[np.bool_], singular: NDArray[np.bool_], ori: FloatArray,
              W: FloatArray) -> tuple[int, float]:
    """Every branch of one target M (the flange in frame 0) into phi, ok, singular, ori;
    returns (reach status, distance of the reach point). ``W`` is 3×3 scratch."""
    l1, l2, l3, l4 = P[D, 0], P[A, 1], P[D, 3], P[D, 5]
    wx = M[0, 3] - l4 * M[0, 2]
    wy = M[1, 3] - l4 * M[1, 2]
    wz = M[2, 3] - l4 * M[2, 2]
    rho = math.hypot(wx, wy)
    h = wz - l1
    dist = math.hypot(rho, h)
    status = reach_status(finite, dist, l2, l3)
    if status != REACHABLE:
        return status, dist
    ori[:] = 0.0   # a 6-DOF arm honours the whole orientation
    shoulder_singular = rho < SINGULAR_TOL
    if shoulder_singular:
        phi1 = P[SIGN, 0] * qn[0] + P[OFFSET, 0]
        c1, s1 = math.cos(phi1), math.sin(phi1)
    else:
        phi1 = math.atan2(wy, wx)
        c1, s1 = wx / rho, wy / rho
    phi4_near = P[SIGN, 3] * qn[3] + P[OFFSET, 3]
    # the shoulder-elbow triangle, in angles from the vertical (ψ2 = φ2 + 90°,
    # ψ3 = φ3 − 90°): ρ = l2 sin ψ2 + l3 sin ψ23, h = l2 cos ψ2 + l3 cos ψ23
    cos3 = min(1.0, max(-1.0, (rho * rho + h * h - l2 * l2 - l3 * l3) / (2.0 * l2 * l3)))
    psi3 = math.acos(cos3)
    s3 = math.sin(psi3)
    elbow_singular = s3 < SINGULAR_TOL
    beta = math.atan2(l3 * s3, l2 + l3 * cos3)
    gamma_front = math.atan2(rho, h)
    for s in range(2):
        gamma = gamma_front if s == 0 else -gamma_front   # atan2(−ρ, h)
        cs1 = c1 if s == 0 else -c1
        ss1 = s1 if s == 0 else -s1
        for e in range(2):
            # elbow up: ψ3 > 0 on the front shoulder, ψ3 < 0 on the back one
            sgn = 1.0 if s == e else -1.0
            b = 4 * s + 2 * e
            phi[b, 0] = phi1 + s * math.pi
            phi[b, 1] = gamma - sgn * beta - 0.5 * math.pi
            phi[b, 2] = sgn * psi3 + 0.5 * math.pi
            phi[b + 1, 0] = phi[b, 0]
            phi[b + 1, 1] = phi[b, 1]
            phi[b + 1, 2] = phi[b, 2]
            for w in range(2):
                ok[b + w] = True
                singular[b + w] = shoulder_singular or elbow_singular
            # R03 = RotZ(φ1)·RotX(−90°)·RotZ(φ23)·RotX(90°); R36 = R03ᵀ·R
            s23, c23 = sincos(phi[b, 1] + phi[b, 2])
            u0 = cs1 * M[0, 0] + ss1 * M[1, 0]
            u1 = cs1 * M[0, 1] + ss1 * M[1, 1]
            u2 = cs1 * M[0, 2] + ss1 * M[1, 2]
            r00 = c23 * u0 - s23 * M[2, 0]
            r01 = c23 * u1 - s23 * M[2, 1]
            r02 = c23 * u2 - s23 * M[2, 2]
            r10 = -ss1 * M[0, 0] + cs1 * M[1, 0]
            r11 = -ss1 * M[0, 1] + cs1 * M[1, 1]
            r12 = -ss1 * M[0, 2] + cs1 * M[1, 2]
            r22 = s23 * u2 + c23 * M[2, 2]
            wrist_singular = _wrist(r00, r01, r02, r10, r11, r12, r22, phi4_near, phi[b])
            # the flipped wrist: RotZ(φ4+π)·RotY(−φ5)·RotZ(φ6+π) is the same rotation
            phi[b + 1, 3] = phi[b, 3] + math.pi
            phi[b + 1, 4] = -phi[b, 4]
            phi[b + 1, 5] = phi[b, 5] + math.pi
            if wrist_singular:
                singular[b] = True
                singular[b + 1] = True
    return REACHABLE, dist


@kernel(cache=True, inline="always")
def _wrist(r00: float, r01: float, r02: float, r10: float, r11: float, r12: float,
           r22: float, phi4_near: float, out: FloatArray) -> bool:
    """(φ4, φ5, φ6) of R36 = RotZ(φ4)·RotY(φ5)·RotZ(φ6) with φ5 ≥ 0 into out[3:6].

    φ4 = atan2(r12, r02) is ill-conditioned as sin φ5 → 0, but only its product with
    sin φ5 matters there; φ6 comes from the well-conditioned sum φ4 + φ6 =
    atan2(r10 − r01, r00 + r11) (or the difference, near φ5 = π), so the rotation stays
    exact. At the singularity φ4 keeps its q_near value. Returns True when singular.
    """
    sb = math.hypot(r02, r12)
    singular = sb < SINGULAR_TOL
    a = phi4_near if singular else math.atan2(r12, r02)
    out[3] = a
    out[4] = math.atan2(sb, r22)
    if r22 >= 0.0:
        out[5] = math.atan2(r10 - r01, r00 + r11) - a
    else:
        out[5] = a - math.atan2(-(r10 + r01), r11 - r00)
    return singular


__all__ = ["BRANCHES", "POINT", "TEMPLATE", "geometry", "reach", "solve"]

"""Closed-form IK of 6R arms with a spherical wrist (the PUMA family), compiled.

DH shape: joint 2 perpendicular to joint 1 (α1 = ±90°), joints 2 and 3 parallel
(α2 = 0° or 180°), a spherical wrist (rows 4 and 5: a = 0, d5 = 0, α = ±90°); any other
entry is free: the shoulder offsets a1, d2 + d3, the elbow offset a3, any α3, d6, a6 and
α6 (the shipped PUMA, the Puma 560, IRB 140, KR 5 are of it).

Kinematic decoupling: the wrist centre Pw (see :mod:`._ik_spherical`) fixes θ1 (two
shoulder branches, from the constant offset K = d2 + ε2·(d3 + d4·cos α3) of Pw along z1,
ε2 = cos α2); in the plane of joints 2 and 3, Pw − O1 = a2·e(φ2) + L·e(φ2 + ε2·φ3 + β), the
upper arm a2 and the forearm (a3, −ε2·d4·sin α3) of length L at angle β: a two-link arm
(two elbow branches; "up" puts the elbow above the shoulder–wrist line). Since
Rx(α2)·Rz(φ3) = Rz(ε2·φ3)·Rx(α2), R03 = Rz(φ1)·Rx(α1)·Rz(φ2 + ε2·φ3)·Rx(α2 + α3), and the
wrist's ZYZ triple of R03ᵀ·R06 gives the two wrist branches.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from armlab.kinematics._ik_common import (
    INSIDE_AXIS,
    INVALID_TARGET,
    REACHABLE,
    ShapeError,
    drive,
    planar_2r_both,
    reach_status,
)
from armlab.kinematics._ik_spherical import (
    A1,
    ARM,
    D1,
    KS,
    SA1,
    axis_reach,
    shoulder,
    shoulder_geometry,
    shoulder_rotation,
    wrist_centre,
    wrist_geometry,
    wrist_pair,
    wrist_rotation,
)
from armlab.kinematics.kernels import OFFSET, SIGN, kernel, sincos
from armlab.model import RobotModel
from armlab.units import angle_to_user

FloatArray = NDArray[np.float64]

#: branch b = 4·shoulder + 2·elbow + wrist
BRANCHES = tuple(f"{s}/{e}/{w}" for s in ("front", "back") for e in ("up", "down")
                 for w in ("noflip", "flip"))
POINT = "wrist centre"
SOLVES = "position and orientation"

# the arm's entries of the geometry array, after the wrist's
LA, LB, BETA, EPS2, SHIFT2, C23, S23 = range(ARM, ARM + 7)


def geometry(model: RobotModel) -> FloatArray:
    """The family's geometry for the kernel (indices above); raises ShapeError unless the
    DH table is of this family's shape (see the module doc)."""
    wrist = wrist_geometry(model)
    for i in (1, 2):
        if model.joints[i].prismatic:
            raise ShapeError(f"joints[{i}].type", model.joints[i].kind.value,
                             "expected revolute")
    dh = [j.dh for j in model.joints]
    if abs(math.sin(dh[1].alpha)) > 1e-12:
        raise ShapeError("joints[1].dh.alpha", float(angle_to_user(dh[1].alpha)),
                         "must be 0° or 180° (joints 2 and 3 parallel)")
    eps2 = 1.0 if math.cos(dh[1].alpha) > 0 else -1.0
    if abs(dh[1].a) < 1e-12:
        raise ShapeError("joints[1].dh.a", dh[1].a, "must be nonzero (the upper arm)")
    fx, fy = dh[2].a, -eps2 * dh[3].d * math.sin(dh[2].alpha)
    if math.hypot(fx, fy) < 1e-12:
        raise ShapeError("joints[3].dh.d", dh[3].d, "the forearm (joints[2].dh.a, "
                         "joints[3].dh.d) must not be zero")
    K = dh[1].d + eps2 * (dh[2].d + dh[3].d * math.cos(dh[2].alpha))
    a23 = dh[1].alpha + dh[2].alpha
    arm = [abs(dh[1].a), math.hypot(fx, fy),
           math.atan2(fy, fx), eps2, 0.0 if dh[1].a > 0 else math.pi, math.cos(a23),
           math.sin(a23)]
    return np.array(wrist + shoulder_geometry(model, K) + arm)


def reach(P: FloatArray, G: FloatArray) -> tuple[float, float]:
    """(inner, outer) distance of the wrist centre from the shoulder (joint 2's axis), m."""
    la, lb = G[LA], G[LB]
    return abs(la - lb), la + lb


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
    returns (reach status, distance of the reach point: the front shoulder's).
    ``W`` is (3, 3, 3) scratch."""
    if not finite:
        return INVALID_TARGET, 0.0
    wx, wy, wz = wrist_centre(M, G)
    phi1_near = P[SIGN, 0] * qn[0] + P[OFFSET, 0]
    y = G[SA1] * (wz - G[D1])
    ori[:] = 0.0   # a 6-DOF arm honours the whole orientation
    R = W[0]
    wrist_rotation(M, G, R)
    phi4_near = P[SIGN, 3] * qn[3] + P[OFFSET, 3]
    first_status, first_dist, reached = REACHABLE, 0.0, False
    for s in range(2):
        phi1, c1, s1, u, shoulder_singular, around = shoulder(wx, wy, G[KS], phi1_near,
                                                               1.0 - 2.0 * s)
        if not around:      # inside the cylinder of radius |K| about the base axis
            return INSIDE_AXIS, math.hypot(wx, wy)
        x = (u if s == 0 else -u) - G[A1]
        r = math.hypot(x, y)
        st = reach_status(True, r, G[LA], G[LB])
        if s == 0:
            first_status, first_dist = st, r
        for b in range(4 * s, 4 * s + 4):
            ok[b] = st == REACHABLE
        if st != REACHABLE:
            continue
        reached = True
        shoulder_rotation(c1, s1, R, G, W[1])
        _shoulder_branches(phi1, s, x, y, W[1], G, phi4_near, shoulder_singular, phi,
                           singular)
    return (REACHABLE if reached else first_status), first_dist


@kernel(cache=True, inline="always")
def _shoulder_branches(phi1: float, s: int, x: float, y: float, U: FloatArray,
                       G: FloatArray, phi4_near: float, shoulder_singular: bool,
                       phi: FloatArray, singular: NDArray[np.bool_]) -> None:
    """The four branches 4s .. 4s + 3 of shoulder s at φ1, the wrist centre at (x, y) in
    the arm's plane; ``U`` = Rx(α1)ᵀ·Rz(φ1)ᵀ·R06·C."""
    sa1 = G[SA1]
    ca, sa = G[C23], G[S23]
    base, spread, turn, elbow_singular = planar_2r_both(x, y, G[LA], G[LB])
    for e in range(2):
        # elbow up: the turn at the elbow is clockwise seen with the arm's plane's
        # vertical up, which is t2 < 0 times sin α1, reversed on the back shoulder
        sgn = -sa1 * (1.0 if s == 0 else -1.0) * (1.0 if e == 0 else -1.0)
        t2 = sgn * turn
        t1 = base - sgn * spread      # the upper arm's direction: φ2, or φ2 + π if a2 < 0
        b = 4 * s + 2 * e
        phi[b, 0] = phi1
        phi[b, 1] = t1 + G[SHIFT2]
        phi[b, 2] = G[EPS2] * (t2 - G[BETA] - G[SHIFT2])
        phi[b + 1, 0] = phi1
        phi[b + 1, 1] = phi[b, 1]
        phi[b + 1, 2] = phi[b, 2]
        s23, c23 = sincos(t1 + t2 - G[BETA])
        # V = Rx(α2 + α3)ᵀ·Rz(φ2 + ε2·φ3)ᵀ·U = R03ᵀ·R06·C, the entries the wrist needs
        y10 = -s23 * U[0, 0] + c23 * U[1, 0]
        y11 = -s23 * U[0, 1] + c23 * U[1, 1]
        y12 = -s23 * U[0, 2] + c23 * U[1, 2]
        wrist_singular = wrist_pair(
            c23 * U[0, 0] + s23 * U[1, 0], c23 * U[0, 1] + s23 * U[1, 1],
            c23 * U[0, 2] + s23 * U[1, 2], ca * y10 + sa * U[2, 0], ca * y11 + sa * U[2, 1],
            ca * y12 + sa * U[2, 2], -sa * y12 + ca * U[2, 2], G, phi4_near, phi, b)
        flag = shoulder_singular or elbow_singular or wrist_singular
        singular[b] = flag
        singular[b + 1] = flag


__all__ = ["BRANCHES", "POINT", "SOLVES", "axis_reach", "geometry", "reach", "solve"]

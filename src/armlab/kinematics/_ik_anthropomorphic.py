"""Closed-form IK of the anthropomorphic family (5 revolute joints), compiled.

DH shape: a waist (row 0, α = ±90°, any d and a: a shoulder offset), a shoulder and an
elbow on parallel horizontal axes (rows 1 and 2, α ∈ {0, π}, nonzero a: the upper arm and
the forearm), a wrist pitch on the same axis direction (row 3, α = ±90°, any a) and a
roll about the approach axis (row 4, a = 0, any d and α); any signs and offsets. The d's
of rows 1 to 3 lie along the horizontal axes: their sum (signed by the axes' directions)
must be 0, so the arm moves in a vertical plane through the base axis.

In frame 1 the arm is planar: with s1, s2 = cos α1, cos α2, x2, x3 and x4 make the angles
φ1, φ1 + s1·φ2 and ψ = φ1 + s1·φ2 + s1·s2·φ3 with x1, and the approach axis z4 is ±x4
turned by 90° in the plane. The closed form: the plane is the vertical one through the
target point (θ0 its azimuth or the opposite: two shoulder branches); a requested
approach axis is projected onto it (position stays exact), which gives ψ; the wrist point
(the end of the forearm) is the target less the roll row's d along the approach and row
3's a along x4; the law of cosines gives φ1, φ2 (two elbow branches), ψ gives φ3, and the
roll φ4 is the rotation about the approach axis that minimises the remaining orientation
error; that error is reported, never dropped.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from armlab.kinematics._ik_common import (
    INSIDE_INNER,
    REACHABLE,
    SINGULAR_TOL,
    ShapeError,
    chain_rotation,
    drive,
    planar_2r,
    reach_status,
    rotation_angle_of,
    rotz_t_times,
)
from armlab.kinematics.kernels import COS_ALPHA, OFFSET, SIGN, SIN_ALPHA, A, D, kernel, sincos
from armlab.model import RobotModel
from armlab.units import angle_to_user, format_length

FloatArray = NDArray[np.float64]

#: branch b = 2·shoulder + elbow; "front" has the wrist point behind x1 (θ0 = the
#: azimuth of the wrist point + 180°), "up" the elbow above the shoulder–wrist line
BRANCHES = ("front/up", "front/down", "back/up", "back/down")
#: what a target fixes (the rest of a requested orientation is reported)
SOLVES = "position, the approach axis in the arm's plane and the roll"
POINT = "wrist point"

# the geometry array G
S1, S2, FLIP, UP, APPROACH = range(5)   # cos α1, cos α2, (−1)^m, sign sin α0, z4 = ±(x4 ⟂)


def _angle(model: RobotModel, row: int, right: bool, why: str) -> float:
    """cos α of ``row``; ShapeError unless α is a right angle (``right``) or 0°/180°."""
    alpha = model.joints[row].dh.alpha
    c, s = math.cos(alpha), math.sin(alpha)
    if abs(c if right else s) > 1e-12:
        raise ShapeError(f"joints[{row}].dh.alpha", float(angle_to_user(alpha)), why)
    return c if not right else s


def arm_geometry(model: RobotModel, n: int, wrist: str) -> FloatArray:
    """Rows 0 to 3 (waist, shoulder, elbow, pitch) of this family and of the 4-DOF
    one; ``wrist`` the rule row 3's α must meet ("right": ±90°, else any)."""
    joints = model.joints
    if len(joints) != n:
        raise ShapeError("joints", len(joints), f"{len(joints)} joints, expected {n}")
    for i, joint in enumerate(joints):
        if joint.prismatic:
            raise ShapeError(f"joints[{i}].type", joint.kind.value, "expected revolute")
    G = np.zeros(5)
    G[UP] = _angle(model, 0, True, "must be ±90° (the waist's axis at right angles to "
                   "the shoulder's)")
    G[S1] = _angle(model, 1, False, "must be 0° or 180° (shoulder and elbow axes parallel)")
    G[S2] = _angle(model, 2, False, "must be 0° or 180° (elbow and wrist axes parallel)")
    G[FLIP] = G[S1] * G[S2]
    for row in (1, 2):
        if abs(joints[row].dh.a) < 1e-12:
            raise ShapeError(f"joints[{row}].dh.a", joints[row].dh.a, "must be nonzero")
    lateral = joints[1].dh.d + G[S1] * joints[2].dh.d + G[FLIP] * joints[3].dh.d
    if abs(lateral) > 1e-12:
        raise ShapeError("joints[3].dh.d", joints[3].dh.d, "the d's of rows 1 to 3 move "
                         f"the arm {format_length(lateral)} off the base axis's plane; "
                         "they must add up to 0")
    if wrist == "right":
        G[APPROACH] = -G[FLIP] * _angle(model, 3, True, "must be ±90° (the roll axis in "
                                        "the arm's plane)")
    return G


def geometry(model: RobotModel) -> FloatArray:
    """The family's geometry for the kernel (indexed by the constants above); raises
    ShapeError unless the DH table is of this family's shape (module doc)."""
    G = arm_geometry(model, 5, "right")
    if abs(model.joints[4].dh.a) > 1e-12:
        raise ShapeError("joints[4].dh.a", model.joints[4].dh.a, "must be 0 (the tool on "
                         "the roll axis)")
    return G


def reach(P: FloatArray, G: FloatArray) -> tuple[float, float]:
    l2, l3 = abs(P[A, 1]), abs(P[A, 2])
    return abs(l2 - l3), l2 + l3


@kernel(cache=True)
def solve(T: FloatArray, P: FloatArray, G: FloatArray, Binv: FloatArray, Tinv: FloatArray,
          lower: FloatArray, upper: FloatArray, tol: float, q_near: FloatArray,
          q_out: FloatArray, ok: NDArray[np.bool_], within: NDArray[np.bool_],
          singular: NDArray[np.bool_], ori: FloatArray, status: NDArray[np.int64],
          dist: FloatArray, best: NDArray[np.int64]) -> None:
    """The closed-form IK of every target: :func:`~armlab.kinematics._ik_common.drive`
    with this family's branches."""
    drive(_branches, np.empty((4, 5)), T, P, G, Binv, Tinv, lower, upper, tol, q_near, q_out,
          ok, within, singular, ori, status, dist, best)


@kernel(cache=True, inline="always")
def to_frame1(P: FloatArray, phi0: float, v: FloatArray, point: bool) -> tuple[float, float]:
    """The in-plane (x1, y1) coordinates of ``v`` (3, frame 0): a point (less frame 1's
    origin) or a direction."""
    s, c = sincos(phi0)
    x = c * v[0] + s * v[1] - (P[A, 0] if point else 0.0)
    y = -s * v[0] + c * v[1]
    z = v[2] - (P[D, 0] if point else 0.0)
    return x, P[COS_ALPHA, 0] * y + P[SIN_ALPHA, 0] * z


@kernel(cache=True, inline="always")
def plane_azimuth(M: FloatArray, ux: float, uy: float, phi0_near: float) -> float:
    """The azimuth of the arm's plane: the target point's, else that of the in-plane
    direction (ux, uy) the orientation gives, else θ0's q_near value's opposite."""
    if math.hypot(M[0, 3], M[1, 3]) > SINGULAR_TOL:
        return math.atan2(M[1, 3], M[0, 3])
    if math.hypot(ux, uy) > SINGULAR_TOL:
        return math.atan2(uy, ux)
    return phi0_near - math.pi


@kernel(cache=True, inline="always")
def arm_branches(M: FloatArray, P: FloatArray, G: FloatArray, finite: bool, azimuth: float,
                 wrist: FloatArray, phi: FloatArray, ok: NDArray[np.bool_],
                 singular: NDArray[np.bool_], flagged: bool) -> tuple[int, float]:
    """Rows 0 to 3 of every branch from the plane's ``azimuth`` and ``wrist (2, 3)``, per
    candidate θ0 (the azimuth, its opposite): the wrist point (x1, y1) and ψ. Returns the
    reach status and distance (the front shoulder's when neither reaches)."""
    # front: the wrist point behind x1 (the founding document's θ1 = atan2(−Pm_y, −Pm_x))
    first = 1 if wrist[0, 0] + P[A, 0] >= 0.0 else 0
    shoulder_singular = math.hypot(M[0, 3], M[1, 3]) < SINGULAR_TOL
    status, dist = INSIDE_INNER, 0.0
    for s in range(2):
        c = first ^ s   # the candidate: 0 the azimuth, 1 its opposite
        wx, wy, psi = wrist[c, 0], wrist[c, 1], wrist[c, 2]
        ds = math.hypot(wx, wy)
        st = reach_status(finite, ds, abs(P[A, 1]), abs(P[A, 2]))
        if s == 0 or st == REACHABLE:
            status, dist = st, ds
        # the wrist point on the base axis: the shipped arm's shoulder singularity
        rho = math.hypot(wx + P[A, 0], P[COS_ALPHA, 0] * wy)
        for e in range(2):
            b = 2 * s + e
            ok[b] = st == REACHABLE
            singular[b] = False
            if not ok[b]:
                continue
            up = G[UP] * (1.0 if s == e else -1.0)
            t1, t2, elbow_singular = planar_2r(wx, wy, P[A, 1], P[A, 2], up)
            phi[b, 0] = azimuth + c * math.pi
            phi[b, 1] = t1
            phi[b, 2] = G[S1] * t2
            phi[b, 3] = G[FLIP] * (psi - t1 - t2)
            singular[b] = (shoulder_singular or elbow_singular or flagged
                           or rho < SINGULAR_TOL)
    return (REACHABLE if ok[0] or ok[2] else status), dist


@kernel(cache=True, inline="always")
def _branches(M: FloatArray, P: FloatArray, G: FloatArray, finite: bool, qn: FloatArray,
              phi: FloatArray,
              ok: NDArray[np.bool_], singular: NDArray[np.bool_], ori: FloatArray,
              W: FloatArray) -> tuple[int, float]:
    """Every branch of one target M (the flange in frame 0) into phi, ok, singular, ori;
    returns (reach status, distance of the reach point). ``W`` is 3×3 scratch."""
    R04 = W[0]
    Q = W[1]
    E = W[2]
    s4, c4 = P[SIN_ALPHA, 4], P[COS_ALPHA, 4]
    u = E[0]   # the approach axis z4 = R·RotX(−α4)·z
    for r in range(3):
        u[r] = M[r, 1] * s4 + M[r, 2] * c4
    azimuth = plane_azimuth(M, u[0], u[1], P[SIGN, 0] * qn[0] + P[OFFSET, 0])
    wrist = Q[:2]
    flagged = False
    for c in range(2):
        phi0 = azimuth + c * math.pi
        ax, ay = to_frame1(P, phi0, u, False)
        norm = math.hypot(ax, ay)
        if norm < 1e-9:   # an approach normal to the plane has no projection: down
            flagged = True
            ax, ay = 0.0, -P[SIN_ALPHA, 0]
        # z4 = APPROACH·(−sin ψ, cos ψ) in the plane
        psi = math.atan2(-G[APPROACH] * ax, G[APPROACH] * ay)
        sp, cp = sincos(psi)
        x1, y1 = to_frame1(P, phi0, M[:3, 3], True)
        wrist[c, 0] = x1 + P[D, 4] * G[APPROACH] * sp - P[A, 3] * cp
        wrist[c, 1] = y1 - P[D, 4] * G[APPROACH] * cp - P[A, 3] * sp
        wrist[c, 2] = psi
    status, dist = arm_branches(M, P, G, finite, azimuth, wrist, phi, ok, singular, flagged)
    if status != REACHABLE:
        return status, dist
    for b in range(4):
        if ok[b]:
            _roll(M, P, phi[b], R04, Q, E)
            ori[b] = rotation_angle_of(E)
        else:
            ori[b] = np.nan
    return REACHABLE, dist


@kernel(cache=True, inline="always")
def _roll(M: FloatArray, P: FloatArray, phi: FloatArray, R04: FloatArray, Q: FloatArray,
          E: FloatArray) -> None:
    """The roll φ4 about z4 that maximises tr(RotZ(φ4)ᵀ·Q), Q = R04ᵀ·R·RotX(α4)ᵀ (the
    rest's angle the least) into phi[4]; E ← RotZ(φ4)ᵀ·Q."""
    chain_rotation(P, phi, 4, R04)
    s4, c4 = P[SIN_ALPHA, 4], P[COS_ALPHA, 4]
    for i in range(3):
        for j in range(3):
            E[i, j] = R04[0, i] * M[0, j] + R04[1, i] * M[1, j] + R04[2, i] * M[2, j]
    for i in range(3):
        Q[i, 0] = E[i, 0]
        Q[i, 1] = E[i, 1] * c4 - E[i, 2] * s4
        Q[i, 2] = E[i, 1] * s4 + E[i, 2] * c4
    phi[4] = math.atan2(Q[1, 0] - Q[0, 1], Q[0, 0] + Q[1, 1])
    rotz_t_times(phi[4], Q, E)


__all__ = [
    "BRANCHES",
    "POINT",
    "SOLVES",
    "arm_branches",
    "arm_geometry",
    "geometry",
    "plane_azimuth",
    "reach",
    "solve",
    "to_frame1",
]

"""Closed-form IK of the Stanford arm's family (RRP and a spherical wrist), compiled.

DH shape: joints 1 and 2 revolute, joint 2 perpendicular to joint 1 (α1 = ±90°), joint 3
prismatic along z2 perpendicular to joint 2 (α2 = ±90°), a spherical wrist (rows 4 and 5:
a = 0, d5 = 0, α = ±90°); the offsets a1, a2, d2, the slide's a3, θ3, α3 and d4, and d6,
a6, α6 are free (the Stanford arm's a3 = 20.3 mm included).

Kinematic decoupling: the wrist centre Pw (see :mod:`._ik_spherical`) fixes θ1 (two
shoulder branches; its offset along z1 is K = d2 + σ2·b_y, σ2 = sin α2). In frame 2,
Pw − O2 = (0, 0, d3) + b with b = Rz(θ3)·(a3, −d4·sin α3, d4·cos α3), so in the plane of
joint 2 the wrist centre is Rot(φ2)·(c, −σ2·e), c = a2 + b_x, e = d3 + b_z: its distance
r from joint 2's axis gives e = ±√(r² − c²) (two slide branches, "forward" e ≥ 0,
"reverse" e ≤ 0) and the angle gives φ2. The wrist's ZYZ triple of R03ᵀ·R06 gives the
two wrist branches. r < |c| is inside the inner limit; there is no outer one but the
slide's limits.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from armlab.kinematics._ik_common import (
    INSIDE_AXIS,
    INSIDE_INNER,
    INVALID_TARGET,
    REACH_TOL,
    REACHABLE,
    SINGULAR_TOL,
    ShapeError,
    drive,
)
from armlab.kinematics._ik_spherical import (
    A1,
    ARM,
    D1,
    KS,
    SA1,
    SNAP,
    axis_reach,
    check_right_angle,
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

FloatArray = NDArray[np.float64]

#: branch b = 4·shoulder + 2·slide + wrist
BRANCHES = tuple(f"{s}/{e}/{w}" for s in ("front", "back") for e in ("forward", "reverse")
                 for w in ("noflip", "flip"))
POINT = "wrist centre"
SOLVES = "position and orientation"

# the arm's entries of the geometry array: c, b_z, σ2, then Q = (Rz(θ3)·Rx(α3))ᵀ by rows
C0, BZ, S2 = range(ARM, ARM + 3)
Q = ARM + 3


def geometry(model: RobotModel) -> FloatArray:
    """The family's geometry for the kernel (indices above); raises ShapeError unless the
    DH table is of this family's shape (see the module doc)."""
    wrist = wrist_geometry(model)
    kinds = [j.prismatic for j in model.joints[:3]]
    for i, want in enumerate((False, False, True)):
        if kinds[i] != want:
            raise ShapeError(f"joints[{i}].type", model.joints[i].kind.value,
                             f"expected {'prismatic' if want else 'revolute'}")
    dh = [j.dh for j in model.joints]
    s2 = check_right_angle(model, 1)
    st, ct = math.sin(dh[2].theta), math.cos(dh[2].theta)
    sa, ca = math.sin(dh[2].alpha), math.cos(dh[2].alpha)
    bx0, by0, bz = dh[2].a, -dh[3].d * sa, dh[3].d * ca
    bx, by = ct * bx0 - st * by0, st * bx0 + ct * by0
    rz_rx = np.array([[ct, -st * ca, st * sa], [st, ct * ca, -ct * sa], [0.0, sa, ca]])
    K = dh[1].d + s2 * by
    arm = [dh[1].a + bx, bz, s2, *rz_rx.T.ravel()]
    return np.array(wrist + shoulder_geometry(model, K) + arm)


def reach(P: FloatArray, G: FloatArray) -> tuple[float, float]:
    """(inner, outer) distance of the wrist centre from joint 2's axis, m (no outer one)."""
    return abs(G[C0]), math.inf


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
    ori[:] = 0.0   # a 6-DOF arm honours the whole orientation
    R = W[0]
    wrist_rotation(M, G, R)
    y = G[SA1] * (wz - G[D1])
    c = G[C0]
    first_dist, reached = 0.0, False
    for s in range(2):
        phi1, c1, s1, u, shoulder_singular, around = shoulder(wx, wy, G[KS], phi1_near,
                                                               1.0 - 2.0 * s)
        if not around:      # inside the cylinder of radius |K| about the base axis
            return INSIDE_AXIS, math.hypot(wx, wy)
        x = (u if s == 0 else -u) - G[A1]
        r2 = x * x + y * y
        if s == 0:
            first_dist = math.sqrt(r2)
        inside = math.sqrt(r2) < abs(c) - REACH_TOL
        for b in range(4 * s, 4 * s + 4):
            ok[b] = not inside
        if inside:
            continue
        reached = True
        e2 = r2 - c * c
        e = 0.0 if e2 <= SNAP * r2 else math.sqrt(e2)
        shoulder_rotation(c1, s1, R, G, W[1])
        for k in range(2):
            _slide_branch(phi1, 4 * s + 2 * k, e if k == 0 else -e,
                          x, y, P, G, qn, W[1], W[2],
                          shoulder_singular or e < SINGULAR_TOL, phi, singular)
    return (REACHABLE if reached else INSIDE_INNER), first_dist


@kernel(cache=True, inline="always")
def _slide_branch(phi1: float, b: int, e: float, x: float, y: float, P: FloatArray,
                  G: FloatArray, qn: FloatArray, U: FloatArray, V: FloatArray,
                  arm_singular: bool, phi: FloatArray, singular: NDArray[np.bool_]) -> None:
    """Branches b (no flip) and b + 1 (flip) with the slide at e = d3 + b_z, the wrist
    centre at (x, y) in joint 2's plane; ``U`` = Rx(α1)ᵀ·Rz(φ1)ᵀ·R06·C, ``V`` scratch."""
    s2 = G[S2]
    if x * x + y * y < SINGULAR_TOL * SINGULAR_TOL:     # on joint 2's axis: φ2 is free
        phi2 = P[SIGN, 1] * qn[1] + P[OFFSET, 1]
        arm_singular = True
    else:
        phi2 = math.atan2(y, x) - math.atan2(-s2 * e, G[C0])
    sn, cs = sincos(phi2)
    for col in range(3):    # Rx(α2)ᵀ·Rz(φ2)ᵀ·U, cos α2 = 0
        u0 = U[0, col]
        u1 = U[1, col]
        V[0, col] = cs * u0 + sn * u1
        V[1, col] = s2 * U[2, col]
        V[2, col] = -s2 * (-sn * u0 + cs * u1)
    phi4_near = P[SIGN, 3] * qn[3] + P[OFFSET, 3]
    wrist_singular = wrist_pair(
        _entry(G, V, 0, 0), _entry(G, V, 0, 1), _entry(G, V, 0, 2), _entry(G, V, 1, 0),
        _entry(G, V, 1, 1), _entry(G, V, 1, 2), _entry(G, V, 2, 2), G, phi4_near, phi, b)
    for w in range(2):
        phi[b + w, 0] = phi1
        phi[b + w, 1] = phi2
        phi[b + w, 2] = e - G[BZ]
        singular[b + w] = arm_singular or wrist_singular



@kernel(cache=True, inline="always")
def _entry(G: FloatArray, V: FloatArray, r: int, col: int) -> float:
    """Entry (r, col) of Q·V, Q = (Rz(θ3)·Rx(α3))ᵀ from the geometry: R03ᵀ·R06·C."""
    value: float = (G[Q + 3 * r] * V[0, col] + G[Q + 3 * r + 1] * V[1, col]
                    + G[Q + 3 * r + 2] * V[2, col])
    return value


__all__ = ["BRANCHES", "POINT", "SOLVES", "axis_reach", "geometry", "reach", "solve"]

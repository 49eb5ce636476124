"""Closed-form IK of the SCARA family (three revolute rows and one prismatic), compiled.

DH shape: every α ∈ {0, π}, so every joint axis is vertical (±z0: a row with α = π,
like the Cobra 600's second, turns the later axes down), the prismatic row anywhere in
the chain, any signs, offsets and lengths. With ε_i = ±1 the direction of row i's axis
and ψ_i = Σ_{j≤i} ε_j·θ_j, the chain is planar: the flange sits at Σ a_i·(cos ψ_i, sin ψ_i)
horizontally and Σ ε_i·d_i vertically, turned RotZ(ψ_n)·RotX(π)^m (m rows with α = π).
The a's between two revolute rows add up to one link (a fixed vector in the frame of the
first; a prismatic row between them turns the later a's by its constant θ); the two
links of the first two revolute rows are the planar arm, the a's after the third
revolute row are known once the yaw is, the a's before the first are constant.

The closed form: the yaw ψ_n from the target's rotation (a rotation that is not
RotZ(ψ)·RotX(π)^m gets the ψ that minimises the rest, which is reported), the planar arm
by the law of cosines (two elbow branches), the third revolute row from the yaw, the
prismatic value from the height.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from armlab.kinematics._ik_common import (
    REACHABLE,
    ShapeError,
    drive,
    planar_2r,
    reach_status,
    rotation_angle_of,
    rotz_t_times,
)
from armlab.kinematics.kernels import kernel, sincos
from armlab.model import RobotModel
from armlab.units import angle_to_user

FloatArray = NDArray[np.float64]

#: seen from above (z0), with the elbow to the right (the second link turned
#: counter-clockwise from the first) or to the left of the line to the target
BRANCHES = ("right", "left")
#: what a target fixes (the rest of a requested orientation is reported)
SOLVES = "position and yaw"
POINT = "tool axis"

# the geometry array G: row indices, axis directions, links, constant angles
R1, R2, R3, PR = 0, 1, 2, 3                 # the revolute rows and the prismatic one
E1, E2, E3, EP = 4, 5, 6, 7                 # ε of those rows
L1, G1, L2, G2, L3, G3 = 8, 9, 10, 11, 12, 13   # link lengths and their angles
C0X, C0Y, PSI_PRE, C12, C23, TAIL = 14, 15, 16, 17, 18, 19
Z_FIXED, FLIP = 20, 21                      # Σ ε_i d_i of the fixed rows; m odd
SIZE = 22


def _shape(model: RobotModel) -> tuple[list[int], int, list[float]]:
    """(revolute rows, prismatic row, ε per row); ShapeError unless of this shape."""
    joints = model.joints
    if len(joints) != 4:
        raise ShapeError("joints", len(joints), f"{len(joints)} joints, expected 4 (three "
                         "revolute and one prismatic, every axis vertical)")
    eps, e = [], 1.0
    for i, joint in enumerate(joints):
        eps.append(e)
        alpha = joint.dh.alpha
        if abs(math.sin(alpha)) > 1e-12:
            raise ShapeError(f"joints[{i}].dh.alpha", float(angle_to_user(alpha)),
                             "must be 0° or 180° (every SCARA axis vertical)")
        e *= 1.0 if math.cos(alpha) > 0.0 else -1.0
    revolute = [i for i, j in enumerate(joints) if not j.prismatic]
    prismatic = [i for i, j in enumerate(joints) if j.prismatic]
    if len(prismatic) != 1:
        # name the first row after the two arm links: where the vertical axis belongs
        row = revolute[2] if not prismatic else prismatic[1]
        kind = joints[row].kind.value
        raise ShapeError(f"joints[{row}].type", kind, "expected prismatic (one vertical "
                         "axis among three revolute ones)" if not prismatic else
                         "expected revolute (one prismatic axis only)")
    return revolute, prismatic[0], eps


def geometry(model: RobotModel) -> FloatArray:
    """The family's geometry for the kernel (indexed by the constants above); raises
    ShapeError unless the DH table is of this family's shape (module doc)."""
    revolute, p, eps = _shape(model)
    joints = model.joints
    G = np.zeros(SIZE)
    G[[R1, R2, R3, PR]] = (*revolute, p)
    G[[E1, E2, E3, EP]] = [eps[i] for i in (*revolute, p)]
    theta = [0.0 if not j.prismatic else j.dh.theta for j in joints]

    def turn(lo: int, hi: int) -> float:   # Σ ε_j θ_j of the fixed angles in rows lo..hi-1
        return sum(eps[j] * theta[j] for j in range(lo, hi))

    def link(lo: int, hi: int) -> complex:   # Σ a_i e^{i(ψ_i − ψ_lo)} over rows lo..hi-1
        return sum((joints[i].dh.a * complex(math.cos(turn(lo + 1, i + 1)),
                                             math.sin(turn(lo + 1, i + 1)))
                    for i in range(lo, hi)), 0j)

    r1, r2, r3 = revolute
    for length, angle, (lo, hi) in ((L1, G1, (r1, r2)), (L2, G2, (r2, r3)), (L3, G3, (r3, 4))):
        w = link(lo, hi)
        if length != L3 and abs(w) < 1e-9:
            raise ShapeError(f"joints[{lo}].dh.a", joints[lo].dh.a, "the arm's "
                             f"{'first' if lo == r1 else 'second'} link (the a's from this "
                             "row to the next revolute one) must be nonzero")
        G[length], G[angle] = abs(w), math.atan2(w.imag, w.real)
    c0 = sum((joints[i].dh.a * complex(math.cos(turn(0, i + 1)), math.sin(turn(0, i + 1)))
              for i in range(r1)), 0j)
    G[C0X], G[C0Y] = c0.real, c0.imag
    G[PSI_PRE], G[C12], G[C23], G[TAIL] = (turn(0, r1), turn(r1 + 1, r2), turn(r2 + 1, r3),
                                           turn(r3 + 1, 4))
    G[Z_FIXED] = sum(eps[i] * joints[i].dh.d for i in range(4) if i != p)
    G[FLIP] = 1.0 if eps[3] * (1.0 if math.cos(joints[3].dh.alpha) > 0 else -1.0) < 0 else 0.0
    return G


def reach(P: FloatArray, G: FloatArray) -> tuple[float, float]:
    """(inner, outer) horizontal distance of the third revolute axis from the first, m."""
    return abs(G[L1] - G[L2]), G[L1] + G[L2]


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
    R = W[0]
    E = W[1]
    R[:] = M[:3, :3]
    if G[FLIP] != 0.0:   # R·RotX(π)^m = RotZ(ψ_n) when the target is reachable
        for r in range(3):
            R[r, 1] = -R[r, 1]
            R[r, 2] = -R[r, 2]
    yaw = math.atan2(R[1, 0] - R[0, 1], R[0, 0] + R[1, 1])
    rotz_t_times(yaw, R, E)
    residual = rotation_angle_of(E)
    psi3 = yaw - G[TAIL]
    s3, c3 = sincos(psi3 + G[G3])
    x = M[0, 3] - G[C0X] - G[L3] * c3
    y = M[1, 3] - G[C0Y] - G[L3] * s3
    dist = math.hypot(x, y)
    status = reach_status(finite, dist, G[L1], G[L2])
    if status != REACHABLE:
        return status, dist
    r1, r2, r3, p = int(G[R1]), int(G[R2]), int(G[R3]), int(G[PR])
    for e in range(2):
        t1, t2, elbow_singular = planar_2r(x, y, G[L1], G[L2], 1.0 if e == 0 else -1.0)
        psi1 = t1 - G[G1]
        psi2 = t1 + t2 - G[G2]
        phi[e, r1] = G[E1] * (psi1 - G[PSI_PRE])
        phi[e, r2] = G[E2] * (psi2 - psi1 - G[C12])
        phi[e, r3] = G[E3] * (psi3 - psi2 - G[C23])
        phi[e, p] = G[EP] * (M[2, 3] - G[Z_FIXED])
        ok[e] = True
        singular[e] = elbow_singular
        ori[e] = residual
    return REACHABLE, dist


__all__ = ["BRANCHES", "POINT", "SOLVES", "geometry", "reach", "solve"]

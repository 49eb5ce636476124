"""Closed-form IK of the "ur" family: 6R arms with three parallel axes (UR3/5/10 class).

DH shape (d, a, α), any signs: (d1, a1, ±90°), (d2, a2, 0 or 180°), (d3, a3, 0 or 180°),
(d4, 0, ±90°), (d5, 0, ±90°), (d6, a6, α6), a2 and a3 nonzero; joints 2, 3 and 4 then turn
about parallel axes, along n = z1 = ±z2 = ±z3. Row 6's a6 and α6 are a fixed transform
after the last joint, taken off the target first. With ε1, ε4, ε5 the signs of the
±90° twists, σ2 = cos α2, σ = cos α2·cos α3 and D = d2 + σ2·d3 + σ·d4:

- the wrist-2 point p5 = p6 − d6·z6 lies at D along n from the shoulder, whatever
  joints 2 to 5 do: ε1·r·sin(φ1 − ψ) = D with (r, ψ) p5's polar coordinates in the base
  plane, two shoulder branches ("front": x1 toward p5, cos(φ1 − ψ) ≥ 0);
- in frame 1, Q = R1ᵀ·R6 = RotZ(Φ)·C·RotZ(φ5)·RotX(α5)·RotZ(φ6) with Φ = φ2 + σ2·φ3
  + σ·φ4 and C = diag(1, σ, σ)·RotX(α4) fixed: the tool axis gives cos φ5 =
  −ε4·ε5·σ·Q22 and |sin φ5| = |(Q02, Q12)| (two wrist branches, "noflip": sin φ5 ≥ 0),
  Q's last row gives φ6 and the rest RotZ(Φ) (fitted by its rotation about z, which
  stays exact as sin φ5 → 0, where φ6 keeps its q_near value);
- the wrist-1 point p4 = p5 − d5·z4 (z4 = σ·ε4·R1·(sin Φ, −cos Φ, 0)) gives the planar
  2R of a2 and a3 (two elbow branches, "up": the elbow above the line from the shoulder
  to p4), and φ4 = σ·(Φ − φ2 − σ2·φ3).

Reach: p5 no nearer the first axis than |D| (else "inside the inner limit"), and p4
within |a2| + |a3| of the shoulder for some branch (else "beyond reach"; a branch whose
p4 falls outside its annulus does not exist).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from armlab.kinematics._ik_common import (
    BEYOND_REACH,
    INSIDE_INNER,
    INVALID_TARGET,
    REACH_TOL,
    REACHABLE,
    SINGULAR_TOL,
    ShapeError,
    drive,
    planar_2r,
)
from armlab.kinematics.kernels import OFFSET, SIGN, A, D, kernel, sincos
from armlab.model import Joint, RobotModel
from armlab.units import angle_to_user

FloatArray = NDArray[np.float64]
HALF_PI = 0.5 * math.pi

#: branch b = 4·shoulder + 2·elbow + wrist
BRANCHES = tuple(f"{s}/{e}/{w}" for s in ("front", "back") for e in ("up", "down")
                 for w in ("noflip", "flip"))
POINT = "wrist point"
SOLVES = "the whole pose"
#: the geometry array's entries
E1, E4, E5, SIGMA2, SIGMA, OFFSET_N, A6, COS6, SIN6, TOOL_ROW = range(10)
_ANGLE_TOL = 1e-12
# |sin φ5| below this flags the wrist singular: rounding in the target (~1e-16) moves θ4
# and θ6 by ~1e-16/|sin φ5|, so the generating configuration is found only to that; the
# solutions stay exact (below SINGULAR_TOL θ6 keeps q_near's value)
WRIST_FLAG_TOL = 1e-7


def geometry(model: RobotModel) -> FloatArray:
    """The family's geometry for the kernel (the entries named above); raises ShapeError
    unless the DH table is of this family's shape."""
    joints = model.joints
    if len(joints) != 6:
        raise ShapeError("joints", len(joints), f"{len(joints)} joints, expected 6")
    for i, joint in enumerate(joints):
        if joint.prismatic:
            raise ShapeError(f"joints[{i}].type", joint.kind.value, "expected revolute")
    eps = [_quarter_turn(joints, i) for i in (0, 3, 4)]
    sig = [_half_turn(joints, i) for i in (1, 2)]
    for i in (1, 2):
        if abs(joints[i].dh.a) < 1e-12:
            raise ShapeError(f"joints[{i}].dh.a", joints[i].dh.a, "must be nonzero")
    for i in (3, 4):
        if abs(joints[i].dh.a) > 1e-12:
            raise ShapeError(f"joints[{i}].dh.a", joints[i].dh.a, "must be 0")
    d = [j.dh.d for j in joints]
    sigma = sig[0] * sig[1]
    last = joints[5].dh
    tool_row = float(last.a != 0.0 or last.alpha != 0.0)
    return np.array([eps[0], eps[1], eps[2], sig[0], sigma,
                     d[1] + sig[0] * d[2] + sigma * d[3], last.a, math.cos(last.alpha),
                     math.sin(last.alpha), tool_row])


def _quarter_turn(joints: Sequence[Joint], i: int) -> float:
    """±1, the sign of row i's twist α = ±90°."""
    alpha = joints[i].dh.alpha
    if abs(abs(alpha) - HALF_PI) > _ANGLE_TOL:
        raise ShapeError(f"joints[{i}].dh.alpha", float(angle_to_user(alpha)),
                         "must be ±90°")
    return 1.0 if alpha > 0 else -1.0


def _half_turn(joints: Sequence[Joint], i: int) -> float:
    """cos α = ±1 of row i's twist α ∈ {0, ±180°} (its axis parallel to the previous)."""
    alpha = joints[i].dh.alpha
    if abs(alpha) <= _ANGLE_TOL:
        return 1.0
    if abs(abs(alpha) - math.pi) <= _ANGLE_TOL:
        return -1.0
    raise ShapeError(f"joints[{i}].dh.alpha", float(angle_to_user(alpha)),
                     "must be 0 or 180° (three parallel axes)")


def reach(P: FloatArray, G: FloatArray) -> tuple[float, float]:
    """(inner, outer): p5's least distance from the first axis |D|, and the planar arm's
    reach |a2| + |a3| from the shoulder, m."""
    return float(abs(G[OFFSET_N])), float(abs(P[A, 1]) + abs(P[A, 2]))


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
              phi: FloatArray, ok: NDArray[np.bool_], singular: NDArray[np.bool_],
              ori: FloatArray, W: FloatArray) -> tuple[int, float]:
    """Every branch of one target M (the flange in frame 0) into phi, ok, singular, ori;
    returns (reach status, distance of the reach point). ``W`` is scratch: W[0] the
    flange's rotation with row 6's fixed transform taken off (W[1, :, 0] its origin), W[2]
    the rotation Q in frame 1."""
    if not finite:
        return INVALID_TARGET, 0.0
    _strip_tool_row(M, G, W)
    d6 = P[D, 5]
    p5x = W[1, 0, 0] - d6 * W[0, 0, 2]
    p5y = W[1, 1, 0] - d6 * W[0, 1, 2]
    r = math.hypot(p5x, p5y)
    off = G[OFFSET_N]
    if r < abs(off) - REACH_TOL:
        return INSIDE_INNER, r
    ori[:] = 0.0   # a 6-DOF arm honours the whole orientation
    ok[:] = False
    nearest = np.inf   # the planar distance of the branch nearest its annulus
    for s in range(2):
        phi1, free = _shoulder(p5x, p5y, r, off * G[E1], s, P[SIGN, 0] * qn[0] + P[OFFSET, 0])
        for w in range(2):
            rho = _arm(P, G, W, p5x, p5y, phi1, w, qn, phi, ok, singular, 4 * s + w)
            if _outside(P, rho) < _outside(P, nearest):
                nearest = rho
            for b in (4 * s + w, 4 * s + 2 + w):
                singular[b] |= free
    if ok.any():
        return REACHABLE, r
    if nearest > abs(P[A, 1]) + abs(P[A, 2]):
        return BEYOND_REACH, nearest
    # the planar arm cannot fold that far: reported against |D| by the same shortfall
    return INSIDE_INNER, abs(off) - _outside(P, nearest)


@kernel(cache=True, inline="always")
def _outside(P: FloatArray, rho: float) -> float:
    """How far (m) the planar distance rho lies outside the annulus of a2 and a3 (≤ 0
    inside)."""
    la: float = abs(P[A, 1])
    lb: float = abs(P[A, 2])
    return max(rho - (la + lb), abs(la - lb) - rho)


@kernel(cache=True, inline="always")
def _strip_tool_row(M: FloatArray, G: FloatArray, W: FloatArray) -> None:
    """W[0] = rotation, W[1, :, 0] = origin of M·(TransX(a6)·RotX(α6))⁻¹."""
    for i in range(3):
        W[1, i, 0] = M[i, 3]
        for j in range(3):
            W[0, i, j] = M[i, j]
    if G[TOOL_ROW] == 0.0:
        return
    c, s, a6 = G[COS6], G[SIN6], G[A6]
    for i in range(3):
        W[1, i, 0] = M[i, 3] - a6 * M[i, 0]
        W[0, i, 1] = c * M[i, 1] - s * M[i, 2]
        W[0, i, 2] = s * M[i, 1] + c * M[i, 2]


@kernel(cache=True, inline="always")
def _shoulder(p5x: float, p5y: float, r: float, off: float, s: int, phi1_near: float
              ) -> tuple[float, bool]:
    """φ1 of shoulder branch s from r·sin(φ1 − ψ) = ε1·D (``off``), and whether it is
    singular (the two branches meet: p5 on the cylinder of radius |D| about the first
    axis; φ1 is free when p5 is on that axis with D = 0 and keeps q_near's value)."""
    if r < SINGULAR_TOL and abs(off) < SINGULAR_TOL:
        return phi1_near + s * math.pi, True
    c = math.sqrt(max(0.0, (r - off) * (r + off)))
    if s == 1:
        c = -c
    return math.atan2(p5y, p5x) + math.atan2(off, c), r - abs(off) < REACH_TOL


@kernel(cache=True, inline="always")
def _arm(P: FloatArray, G: FloatArray, W: FloatArray, p5x: float, p5y: float, phi1: float,
         w: int, qn: FloatArray, phi: FloatArray, ok: NDArray[np.bool_],
         singular: NDArray[np.bool_], b: int) -> float:
    """Wrist branch w and both elbows of shoulder angle φ1 into rows b (elbow up) and
    b + 2 (down), which exist when p4 is within the planar arm's reach; returns p4's
    planar distance from the shoulder (m)."""
    s1, c1 = sincos(phi1)
    e1 = G[E1]
    R, Q = W[0], W[2]
    for j in range(3):   # Q = RotX(α1)ᵀ·RotZ(φ1)ᵀ·R, α1 = ε1·90°
        y = -s1 * R[0, j] + c1 * R[1, j]
        Q[0, j] = c1 * R[0, j] + s1 * R[1, j]
        Q[1, j] = e1 * R[2, j]
        Q[2, j] = -e1 * y
    k = G[SIGMA] * G[E4] * P[D, 4]
    # p5 − o1 in frame 1; p4 − o1 is that less d5·z4 with z4 = σ·ε4·(sin Φ, −cos Φ, 0)
    h5x = c1 * p5x + s1 * p5y - P[A, 0]
    h5y = e1 * (W[1, 2, 0] - P[D, 5] * R[2, 2] - P[D, 0])
    phi5, phi6, free, wrist_singular = _wrist(Q, G, w, P[SIGN, 5] * qn[5] + P[OFFSET, 5])
    big_phi = _fit_phi(Q, G, phi5, phi6)
    if free:
        # axes 4 and 6 aligned: Φ + κ·φ6 is fixed (κ = Q22 = ±1); move φ6 from q_near's
        # just as far as the planar arm needs to reach p4
        reachable = _reachable_phi(P, h5x, h5y, k, big_phi)
        if reachable != big_phi:
            phi6 += (1.0 if Q[2, 2] > 0.0 else -1.0) * (big_phi - reachable)
            big_phi = _fit_phi(Q, G, phi5, phi6)
    sp, cp = sincos(big_phi)
    hx = h5x - k * sp
    hy = h5y + k * cp
    rho = math.hypot(hx, hy)
    edge = _outside(P, rho)
    if edge > REACH_TOL:
        return rho
    la, lb = P[A, 1], P[A, 2]
    # elbow up: above the line shoulder–p4 (toward +z0 = ε1·y1), by the sign of sin t2
    up = -e1 * (1.0 if la * lb > 0.0 else -1.0) * (1.0 if hx >= 0.0 else -1.0)
    for e in range(2):
        t1, t2, folded = planar_2r(hx, hy, la, lb, up if e == 0 else -up)
        row = b + 2 * e
        phi[row, 0] = phi1
        phi[row, 1] = t1
        phi[row, 2] = G[SIGMA2] * t2
        phi[row, 3] = G[SIGMA] * (big_phi - t1 - t2)
        phi[row, 4] = phi5
        phi[row, 5] = phi6
        ok[row] = True
        singular[row] = wrist_singular or folded or edge > -REACH_TOL
    return rho


@kernel(cache=True, inline="always")
def _wrist(Q: FloatArray, G: FloatArray, w: int, phi6_near: float
           ) -> tuple[float, float, bool, bool]:
    """(φ5, φ6, free, singular) of wrist branch w: Q's last column gives φ5, its last row φ6
    (ill-conditioned as sin φ5 → 0, which :func:`_fit_phi` absorbs; below SINGULAR_TOL
    φ6 is free and keeps q_near's value; below WRIST_FLAG_TOL the branch is flagged
    singular)."""
    g = G[SIGMA] * G[E4]
    h = math.hypot(Q[0, 2], Q[1, 2])
    s5 = h if w == 0 else -h
    phi5 = math.atan2(s5, -g * G[E5] * Q[2, 2])
    if h < SINGULAR_TOL:
        return phi5, phi6_near, True, True
    k = g if s5 > 0.0 else -g
    return phi5, math.atan2(-k * Q[2, 1], k * Q[2, 0]), False, h < WRIST_FLAG_TOL


@kernel(cache=True, inline="always")
def _fit_phi(Q: FloatArray, G: FloatArray, phi5: float, phi6: float) -> float:
    """Φ of Q = RotZ(Φ)·B, B = C·RotZ(φ5)·RotX(α5)·RotZ(φ6): the rotation about z of
    Q·Bᵀ. It absorbs an error of φ6 along the (near) aligned axes 4 and 6, so the
    rotation stays exact as sin φ5 → 0."""
    g = G[SIGMA] * G[E4]
    e5 = G[E5]
    sn5, cs5 = sincos(phi5)
    sn6, cs6 = sincos(phi6)
    # B's top two rows: (c5c6, −c5s6, ε5s5), (−gε5s6, −gε5c6, 0)
    b00, b01, b02 = cs5 * cs6, -cs5 * sn6, e5 * sn5
    b10, b11 = -g * e5 * sn6, -g * e5 * cs6
    e00 = Q[0, 0] * b00 + Q[0, 1] * b01 + Q[0, 2] * b02
    e01 = Q[0, 0] * b10 + Q[0, 1] * b11
    e10 = Q[1, 0] * b00 + Q[1, 1] * b01 + Q[1, 2] * b02
    e11 = Q[1, 0] * b10 + Q[1, 1] * b11
    return math.atan2(e10 - e01, e00 + e11)


@kernel(cache=True, inline="always")
def _reachable_phi(P: FloatArray, h5x: float, h5y: float, k: float, big_phi: float) -> float:
    """The Φ nearest ``big_phi`` whose p4 = h5 − k·(sin Φ, −cos Φ) the planar arm
    reaches: ρ² = m² + k² − 2·k·m·sin(Φ − β), (m, β) h5's polar coordinates, within
    the annulus of a2 and a3 (``big_phi`` itself when it does, or when none does)."""
    m = math.hypot(h5x, h5y)
    km = k * m
    if abs(km) < SINGULAR_TOL * SINGULAR_TOL:
        return big_phi
    la, lb = abs(P[A, 1]), abs(P[A, 2])
    u_out = (m * m + k * k - (la + lb) ** 2) / (2.0 * km)
    u_in = (m * m + k * k - (la - lb) ** 2) / (2.0 * km)
    lo = max(-1.0, min(u_out, u_in))
    hi = min(1.0, max(u_out, u_in))
    beta = math.atan2(h5y, h5x)
    u = math.sin(big_phi - beta)
    if lo > hi or lo <= u <= hi:
        return big_phi
    a = math.asin(lo if u < lo else hi)
    first, second = beta + a, beta + math.pi - a
    if abs(_wrap(first - big_phi)) <= abs(_wrap(second - big_phi)):
        return first
    return second


@kernel(cache=True, inline="always")
def _wrap(v: float) -> float:
    """v wrapped into [−π, π]."""
    return math.atan2(math.sin(v), math.cos(v))


__all__ = ["BRANCHES", "POINT", "SOLVES", "geometry", "reach", "solve"]

"""The closed-form IK kernels' driver and the pieces the families share.

:func:`drive` is the one loop over targets: it moves each target into frame 0, asks the
family's ``branches`` kernel for every branch's DH values, and picks the in-limits branch
nearest ``q_near``. A family module supplies ``branches`` and a ``solve`` kernel that
calls ``drive`` with it (numba inlines the driver into each family's ``solve``, so each
has its own machine code and cache entry).

The kernels solve in *DH angles* φ (the total θ of each revolute row, the total d of a
prismatic row) and convert to joint values at the end, q = (φ − offset)/sign, so a
family's solver depends only on the shape of its DH table (d, a, α), not on offsets.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from armlab.kinematics.kernels import (
    COS_ALPHA,
    OFFSET,
    PRISMATIC,
    SIGN,
    SIN_ALPHA,
    THETA,
    kernel,
    sincos,
)
from armlab.model import Joint
from armlab.units import angle_to_user, format_angle

FloatArray = NDArray[np.float64]

#: reach status per target
REACHABLE, BEYOND_REACH, INSIDE_INNER, INVALID_TARGET = 0, 1, 2, 3
#: the wrist point nearer the base axis than a shoulder offset along joint 2 allows
INSIDE_AXIS = 4

# a target this far (m) beyond the outer or inside the inner reach is clipped onto it
REACH_TOL = 1e-10
# |sin| below this marks a singular configuration (the free angle is taken from q_near)
SINGULAR_TOL = 1e-10
# 1 − |cos| below this marks a stretched or folded two-link arm (|sin| below ~4e-7)
ELBOW_TOL = 1e-13

__all__ = [
    "BEYOND_REACH",
    "ELBOW_TOL",
    "INSIDE_AXIS",
    "INSIDE_INNER",
    "INVALID_TARGET",
    "REACHABLE",
    "REACH_TOL",
    "SINGULAR_TOL",
    "ShapeError",
    "chain_rotation",
    "chain_target",
    "drive",
    "finish_target",
    "is_plain",
    "match_template",
    "planar_2r",
    "planar_2r_both",
    "reach_status",
    "rotation_angle_of",
    "rotz_t_times",
]


class ShapeError(Exception):
    """A model's DH table is not of a family's shape: ``field`` (e.g. ``joints[2].dh.alpha``)
    holds ``value`` and ``why`` says what the family needs."""

    def __init__(self, field: str, value: object, why: str):
        super().__init__(f"{field} = {value!r}: {why}")
        self.field, self.value, self.why = field, value, why


def match_template(joints: Sequence[Joint], template: Sequence[tuple[float | None, ...]],
                   prismatic: Sequence[bool] | None = None) -> None:
    """Raise :class:`ShapeError` unless the DH rows are exactly ``template``: per row
    ``(d, a, α)``, m and rad, None = any nonzero length; ``prismatic`` per row (default
    all revolute; a prismatic row's d is its variable and is not compared)."""
    pris = tuple(prismatic) if prismatic is not None else (False,) * len(template)
    if len(joints) != len(template):
        raise ShapeError("joints", len(joints), f"{len(joints)} joints, expected "
                       f"{len(template)}")
    for i, (joint, (d, a, alpha), p) in enumerate(zip(joints, template, pris, strict=True)):
        if joint.prismatic != p:
            raise ShapeError(f"joints[{i}].type", joint.kind.value,
                           f"expected {'prismatic' if p else 'revolute'}")
        for key, want, got in (("d", d, joint.dh.d), ("a", a, joint.dh.a)):
            if key == "d" and p:
                continue
            if want is None and abs(got) < 1e-12:
                raise ShapeError(f"joints[{i}].dh.{key}", got, "must be nonzero")
            if want is not None and abs(got - want) > 1e-12:
                raise ShapeError(f"joints[{i}].dh.{key}", got, f"must be {want}")
        if alpha is not None and abs(joint.dh.alpha - alpha) > 1e-12:
            raise ShapeError(f"joints[{i}].dh.alpha", float(angle_to_user(joint.dh.alpha)),
                           f"must be {format_angle(alpha, 1)}")


@kernel(cache=True, inline="always")
def drive(branches: Callable[..., tuple[int, float]], phi: FloatArray, T: FloatArray,
          P: FloatArray, G: FloatArray, Binv: FloatArray, Tinv: FloatArray, lower: FloatArray,
          upper: FloatArray, tol: float, q_near: FloatArray, q_out: FloatArray,
          ok: NDArray[np.bool_], within: NDArray[np.bool_], singular: NDArray[np.bool_],
          ori: FloatArray, status: NDArray[np.int64], dist: FloatArray,
          best: NDArray[np.int64]) -> None:
    """Solve every target ``T (N, 4, 4)`` into the outputs (shapes as
    ``ClosedFormSolver.run``; ``G`` the family's geometry, see :mod:`armlab.kinematics.ik`):
    ``branches(M, P, G, finite, qn, phi, ok, singular, ori, W)``
    fills one target's branches into the scratch ``phi (K, n)`` and returns (status,
    distance). The family allocates ``phi`` with its constant shape, which lets LLVM
    unroll the per-branch loops."""
    inv_range = 1.0 / (upper - lower)
    plain = is_plain(Binv, Tinv)
    M = np.empty((4, 4))
    tmp = np.empty((4, 4))
    W = np.empty((3, 3, 3))
    for k in range(T.shape[0]):
        qn = q_near[k if q_near.shape[0] > 1 else 0]
        finite = chain_target(T, k, Binv, Tinv, plain, M, tmp)
        st, dk = branches(M, P, G, finite, qn, phi, ok[k], singular[k], ori[k], W)
        status[k] = st
        dist[k] = dk
        if st != REACHABLE:
            ok[k, :] = False
            singular[k, :] = False
            ori[k, :] = np.nan
        best[k] = finish_target(phi, ok[k], P, lower, upper, tol, inv_range, qn, q_out[k],
                                within[k])


@kernel(cache=True, inline="always")
def chain_target(T: FloatArray, k: int, Binv: FloatArray, Tinv: FloatArray, plain: bool,
                 M: FloatArray, tmp: FloatArray) -> bool:
    """M = Binv · T[k] · Tinv: the flange pose in the frame of the first DH row (``tmp`` is
    4×4 scratch; ``plain``: both are the identity, see :func:`is_plain`). Returns False
    when T[k] holds a NaN or infinity."""
    finite = True
    for r in range(4):
        for c in range(4):
            finite &= math.isfinite(T[k, r, c])
    if plain:
        M[:] = T[k]
        return finite
    for r in range(4):
        for c in range(4):
            tmp[r, c] = (Binv[r, 0] * T[k, 0, c] + Binv[r, 1] * T[k, 1, c]
                         + Binv[r, 2] * T[k, 2, c] + Binv[r, 3] * T[k, 3, c])
    for r in range(4):
        for c in range(4):
            M[r, c] = (tmp[r, 0] * Tinv[0, c] + tmp[r, 1] * Tinv[1, c]
                       + tmp[r, 2] * Tinv[2, c] + tmp[r, 3] * Tinv[3, c])
    return finite


@kernel(cache=True, inline="always")
def is_plain(Binv: FloatArray, Tinv: FloatArray) -> bool:
    """True when base and tool are both the identity (the target needs no transform)."""
    for r in range(4):
        for c in range(4):
            one = 1.0 if r == c else 0.0
            if Binv[r, c] != one or Tinv[r, c] != one:
                return False
    return True


@kernel(cache=True, inline="always")
def chain_rotation(P: FloatArray, phi: FloatArray, upto: int, R: FloatArray) -> None:
    """R = Π_{i<upto} RotZ(φ_i)·RotX(α_i) (the rotation of frame ``upto``), revolute rows."""
    R[:] = 0.0
    R[0, 0] = 1.0
    R[1, 1] = 1.0
    R[2, 2] = 1.0
    for i in range(upto):
        st, ct = sincos(phi[i] if P[PRISMATIC, i] == 0.0 else P[THETA, i])
        ca = P[COS_ALPHA, i]
        sa = P[SIN_ALPHA, i]
        for r in range(3):
            m0 = R[r, 0]
            m1 = R[r, 1]
            m2 = R[r, 2]
            u = -m0 * st + m1 * ct
            R[r, 0] = m0 * ct + m1 * st
            R[r, 1] = u * ca + m2 * sa
            R[r, 2] = -u * sa + m2 * ca


@kernel(cache=True, inline="always")
def rotz_t_times(angle: float, Q: FloatArray, E: FloatArray) -> None:
    """E = RotZ(angle)ᵀ · Q (3×3)."""
    s, c = sincos(angle)
    for col in range(3):
        E[0, col] = c * Q[0, col] + s * Q[1, col]
        E[1, col] = -s * Q[0, col] + c * Q[1, col]
        E[2, col] = Q[2, col]


@kernel(cache=True, inline="always")
def rotation_angle_of(E: FloatArray) -> float:
    """Rotation angle of a 3×3 rotation matrix, atan2(|axial|, (tr − 1)/2): accurate at 0."""
    x = E[2, 1] - E[1, 2]
    y = E[0, 2] - E[2, 0]
    z = E[1, 0] - E[0, 1]
    s = 0.5 * math.sqrt(x * x + y * y + z * z)
    c = 0.5 * (E[0, 0] + E[1, 1] + E[2, 2] - 1.0)
    return math.atan2(s, c)


@kernel(cache=True, inline="always")
def reach_status(finite: bool, dist: float, la: float, lb: float) -> int:
    if not finite:
        return INVALID_TARGET
    if dist > la + lb + REACH_TOL:
        return BEYOND_REACH
    if dist < abs(la - lb) - REACH_TOL:
        return INSIDE_INNER
    return REACHABLE


@kernel(cache=True, inline="always")
def planar_2r(x: float, y: float, la: float, lb: float, elbow_sign: float
              ) -> tuple[float, float, bool]:
    """Two-link planar arm: angles (t1, t2) with
    x = la cos t1 + lb cos(t1 + t2), y = la sin t1 + lb sin(t1 + t2), t2's sign =
    ``elbow_sign``; the target must be within reach (clipped onto it if just outside).
    Third value: True at the stretched/folded singularity."""
    base, spread, t2, singular = planar_2r_both(x, y, la, lb)
    return base - elbow_sign * spread, elbow_sign * t2, singular


@kernel(cache=True, inline="always")
def planar_2r_both(x: float, y: float, la: float, lb: float
                   ) -> tuple[float, float, float, bool]:
    """Both elbows of :func:`planar_2r` at once: (base, spread, t2, singular) with
    t2 ≥ 0; the elbow t2 has t1 = base − spread, the elbow −t2 has t1 = base + spread."""
    D = (x * x + y * y - la * la - lb * lb) / (2.0 * la * lb)
    D = min(1.0, max(-1.0, D))
    # D carries the rounding of x² + y² (~1e-16), and acos turns it into ~1e-8 rad at
    # D = ±1: an elbow that close to stretched or folded is put exactly there and flagged
    # (the position moves by ~l·t2², far below a nanometre)
    singular = 1.0 - abs(D) < ELBOW_TOL
    if singular:
        D = 1.0 if D > 0.0 else -1.0
    t2 = math.acos(D)
    s2 = 0.0 if singular else math.sin(t2)
    spread = math.atan2(lb * s2, la + lb * math.cos(t2))
    return math.atan2(y, x), spread, t2, singular or abs(s2) < SINGULAR_TOL


@kernel(cache=True, inline="always")
def finish_target(phi: FloatArray, ok: NDArray[np.bool_], P: FloatArray, lower: FloatArray,
                  upper: FloatArray, tol: float, inv_range: FloatArray, qn: FloatArray,
                  q_out: FloatArray, within: NDArray[np.bool_]) -> int:
    """Convert every valid branch's DH values ``phi (K, n)`` to joint values, wrap revolute
    joints into their limits where an equivalent angle (±2π) fits (the one nearest ``qn``
    when several do), put a value within ``tol`` of a limit exactly on it (the rule of
    :class:`armlab.model.JointLimits`),
    flag the branches within limits and return the one nearest ``qn`` (distance
    normalised by each joint's range, ``inv_range`` = 1/(upper − lower)), or -1 when none
    is within limits."""
    K, n = phi.shape
    offset = P[OFFSET]
    sign = P[SIGN]
    prismatic = P[PRISMATIC]
    two_pi = 2.0 * math.pi
    best = -1
    best_dist = np.inf
    for b in range(K):
        if not ok[b]:
            within[b] = False
            for i in range(n):
                q_out[b, i] = np.nan
            continue
        inside = True
        dist = 0.0
        for i in range(n):
            v = (phi[b, i] - offset[i]) * sign[i]   # sign is ±1
            lo = lower[i]
            hi = upper[i]
            if prismatic[i] == 0.0:
                if v > math.pi:
                    v -= two_pi
                elif v <= -math.pi:
                    v += two_pi
                if v > math.pi or v <= -math.pi:
                    v = _wrap_pi(v)
                # within tol of the far limit counts (a limit at +225° is −135° + 2π)
                if v < lo and v + two_pi <= hi + tol:
                    v += two_pi
                elif v > hi and v - two_pi >= lo - tol:
                    v -= two_pi
                # a range of a turn or more holds v ± 2π too: take the one nearest q_near
                if v + two_pi <= hi + tol and abs(v + two_pi - qn[i]) < abs(v - qn[i]):
                    v += two_pi
                elif v - two_pi >= lo - tol and abs(v - two_pi - qn[i]) < abs(v - qn[i]):
                    v -= two_pi
            if abs(v - lo) <= tol:
                v = lo
            elif abs(v - hi) <= tol:
                v = hi
            q_out[b, i] = v
            inside &= (v >= lo) & (v <= hi)     # snapped: within tol is on the limit
            e = (v - qn[i]) * inv_range[i]
            dist += e * e
        within[b] = inside
        if inside and dist < best_dist:
            best = b
            best_dist = dist
    return best


@kernel(cache=True, inline="always")
def _wrap_pi(v: float) -> float:
    """v wrapped into (-π, π]."""
    w = v - 2.0 * math.pi * math.floor((v + math.pi) / (2.0 * math.pi))
    if w <= -math.pi:
        w += 2.0 * math.pi
    return w


"""Fast dynamics: recursive Newton-Euler (batched, compiled) and what follows from it.

Conventions (spec robots.md, "Conventions the document leaves open"):
``τ = D(q)·q̈ + H(q, q̇) + C(q)``, C the torque that holds the arm still against gravity
(C = ∂V/∂q), gravity ``g`` (default 9.81 m/s²) along −z of the world (base) frame.
Joint values enter the DH rows as ``sign·q + offset``, so every quantity here is per
unit of the joint variable q. The links alone, as the document, unless the caller asks
for the servos' armature; forward dynamics always includes it (the document's point-mass
models have a singular mass matrix).

The recursion works in the world frame: a forward pass carries the angular velocity
and acceleration and the linear acceleration of each frame origin (gravity enters as an
upward acceleration of the base), a backward pass accumulates each link's force and its
moment about the joint's axis point.
"""

from __future__ import annotations

import functools
import math
import weakref
from dataclasses import dataclass

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from armlab.dynamics.inertia import LinkInertia, armature, link_inertia
from armlab.errors import InputError
from armlab.kinematics._trig import sincos
from armlab.kinematics.fk import _OFFSET, _PRISMATIC, _SIGN, _apply_row, _joint_dh, packed
from armlab.model import RobotModel

__all__ = ["G", "coriolis_torques", "forward_dynamics", "gravity_torques",
           "inverse_dynamics", "mass_matrix"]

FloatArray = NDArray[np.float64]

#: the default gravitational acceleration, m/s²
G = 9.81
_SMALL_BATCH = 16


@dataclass(frozen=True, eq=False)
class _DynParams:
    mass: FloatArray       # (n,)
    com: FloatArray        # (n, 3)
    inertia: FloatArray    # (n, 3, 3)
    armature: FloatArray   # (n,)


_CACHE: weakref.WeakKeyDictionary[RobotModel, dict[float, _DynParams]] = (
    weakref.WeakKeyDictionary())


def dyn_params(model: RobotModel, payload: float = 0.0) -> _DynParams:
    """The kernels' inertial arrays for ``model`` with ``payload`` kg (cached)."""
    per_model = _CACHE.setdefault(model, {})
    found = per_model.get(payload)
    if found is None:
        links: LinkInertia = link_inertia(model, payload)
        found = _DynParams(np.ascontiguousarray(links.mass), np.ascontiguousarray(links.com),
                           np.ascontiguousarray(links.inertia), armature(model))
        per_model[payload] = found
    return found


def _states(model: RobotModel, names: tuple[str, ...], *arrays: ArrayLike
            ) -> tuple[tuple[int, ...], list[FloatArray]]:
    """Broadcast joint arrays ``(..., n)`` (called ``names``) to one leading shape,
    flattened ``(N, n)``; a wrong shape names the argument. The kernels report NaN and
    infinity (:func:`_not_finite` then names the argument)."""
    arrs = [np.asarray(a, dtype=np.float64) for a in arrays]
    n = model.n
    for name, a in zip(names, arrs, strict=True):
        if a.ndim == 0 or a.shape[-1] != n:
            raise InputError(f"{model.name}: {name} must have shape (n,) or (N, n) with "
                             f"n = {n}; got {a.shape}")
    if all(a.ndim == 1 for a in arrs):   # one state: the cheap path
        return (), [np.ascontiguousarray(a).reshape(1, n) for a in arrs]
    try:
        lead = np.broadcast_shapes(*(a.shape[:-1] for a in arrs))
    except ValueError:
        raise InputError(f"{model.name}: joint arrays of shapes "
                         f"{', '.join(str(a.shape) for a in arrs)} do not broadcast") from None
    flat = [np.ascontiguousarray(np.broadcast_to(a, (*lead, model.n)).reshape(-1, model.n))
            for a in arrs]
    return lead, flat


def _not_finite(model: RobotModel, names: tuple[str, ...], *arrays: FloatArray
                ) -> InputError:
    for name, a in zip(names, arrays, strict=True):
        if not np.isfinite(a).all():
            return InputError(f"{model.name}: {name} contains NaN or infinite values")
    return InputError(f"{model.name}: joint values contain NaN or infinite values")


@functools.lru_cache(maxsize=16)
def _gravity_vector(g: float) -> FloatArray:
    if not np.isfinite(g):
        raise InputError(f"gravity must be finite, got {g!r}")
    vector = np.array([0.0, 0.0, -g])
    vector.setflags(write=False)
    return vector


def inverse_dynamics(model: RobotModel, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike, *,
                     gravity: float = G, payload: float = 0.0) -> FloatArray:
    """``τ (..., n)`` (N·m; N for prismatic joints) that gives ``qdd`` at ``(q, qd)``."""
    lead, (fq, fqd, fqdd) = _states(model, ("q", "qd", "qdd"), q, qd, qdd)
    out = np.empty_like(fq)
    kin = packed(model)
    d = dyn_params(model, payload)
    kernel = _rnea if fq.shape[0] < _SMALL_BATCH else _rnea_blocked
    if not kernel(fq, fqd, fqdd, kin.params, kin.base, d.mass, d.com, d.inertia,
                  _gravity_vector(gravity), out):
        raise _not_finite(model, ("q", "qd", "qdd"), fq, fqd, fqdd)
    return out.reshape(*lead, model.n)


def gravity_torques(model: RobotModel, q: ArrayLike, *, gravity: float = G,
                    payload: float = 0.0) -> FloatArray:
    """C(q) ``(..., n)``: the torques that hold the arm still (= RNEA at rest)."""
    zeros = np.zeros(model.n)
    return inverse_dynamics(model, q, zeros, zeros, gravity=gravity, payload=payload)


def coriolis_torques(model: RobotModel, q: ArrayLike, qd: ArrayLike, *,
                     payload: float = 0.0) -> FloatArray:
    """H(q, q̇) ``(..., n)``: centrifugal and Coriolis torques (RNEA, q̈ = 0, no gravity)."""
    return inverse_dynamics(model, q, qd, np.zeros(model.n), gravity=0.0, payload=payload)


def mass_matrix(model: RobotModel, q: ArrayLike, *, payload: float = 0.0,
                armature: bool = False) -> FloatArray:
    """D(q) ``(..., n, n)``, the joint-space inertia matrix; with ``armature=True`` the
    servos' reflected rotor inertias are added on the diagonal."""
    lead, (fq,) = _states(model, ("q",), q)
    n = model.n
    out = np.empty((fq.shape[0], n, n))
    kin = packed(model)
    d = dyn_params(model, payload)
    if not _mass_matrix(fq, kin.params, kin.base, d.mass, d.com, d.inertia, out):
        raise _not_finite(model, ("q",), fq)
    if armature:
        out[:, np.arange(n), np.arange(n)] += d.armature
    return out.reshape(*lead, n, n)


def forward_dynamics(model: RobotModel, q: ArrayLike, qd: ArrayLike, tau: ArrayLike, *,
                     gravity: float = G, payload: float = 0.0) -> FloatArray:
    """``q̈ = (D + armature)⁻¹ (τ − H − C)``, shape ``(..., n)``."""
    lead, (fq, fqd, ftau) = _states(model, ("q", "qd", "tau"), q, qd, tau)
    if not np.isfinite(ftau).all():
        raise _not_finite(model, ("tau",), ftau)
    bias = inverse_dynamics(model, fq, fqd, np.zeros(model.n), gravity=gravity,
                            payload=payload)
    D = mass_matrix(model, fq, payload=payload, armature=True)
    qdd = np.linalg.solve(D, (ftau - bias)[..., None])[..., 0]
    return np.asarray(qdd.reshape(*lead, model.n), dtype=float)


@nb.njit(cache=True, inline="always")
def _cross(a0: float, a1: float, a2: float, b0: float, b1: float, b2: float
           ) -> tuple[float, float, float]:
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@nb.njit(cache=True)
def _rnea_one(q: FloatArray, qd: FloatArray, qdd: FloatArray, P: FloatArray,
              base: FloatArray, mass: FloatArray, com: FloatArray, inertia: FloatArray,
              g: FloatArray, M: FloatArray, work: FloatArray, out: FloatArray) -> None:
    """τ for one state. ``M`` 4×4 and ``work (n, 18)`` are scratch."""
    n = q.shape[0]
    M[:] = base
    w0 = w1 = w2 = 0.0          # angular velocity
    al0 = al1 = al2 = 0.0       # angular acceleration
    a0, a1, a2 = -g[0], -g[1], -g[2]   # linear acceleration of the frame origin
    for i in range(n):
        z0, z1, z2 = M[0, 2], M[1, 2], M[2, 2]
        p0, p1, p2 = M[0, 3], M[1, 3], M[2, 3]
        s = P[_SIGN, i]
        v = s * qd[i]
        acc = s * qdd[i]
        d, th = _joint_dh(P, i, q[i])
        st, ct = sincos(th)
        _apply_row(M, P, i, d, ct, st)
        r0, r1, r2 = M[0, 3] - p0, M[1, 3] - p1, M[2, 3] - p2
        if P[_PRISMATIC, i] == 0.0:
            c0, c1, c2 = _cross(w0, w1, w2, z0 * v, z1 * v, z2 * v)
            w0, w1, w2 = w0 + z0 * v, w1 + z1 * v, w2 + z2 * v
            al0, al1, al2 = al0 + z0 * acc + c0, al1 + z1 * acc + c1, al2 + z2 * acc + c2
            e0, e1, e2 = _cross(al0, al1, al2, r0, r1, r2)
            f0, f1, f2 = _cross(w0, w1, w2, r0, r1, r2)
            h0, h1, h2 = _cross(w0, w1, w2, f0, f1, f2)
            a0, a1, a2 = a0 + e0 + h0, a1 + e1 + h1, a2 + e2 + h2
        else:
            e0, e1, e2 = _cross(al0, al1, al2, r0, r1, r2)
            f0, f1, f2 = _cross(w0, w1, w2, r0, r1, r2)
            h0, h1, h2 = _cross(w0, w1, w2, f0, f1, f2)
            k0, k1, k2 = _cross(w0, w1, w2, z0 * v, z1 * v, z2 * v)
            a0 = a0 + e0 + h0 + 2.0 * k0 + z0 * acc
            a1 = a1 + e1 + h1 + 2.0 * k1 + z1 * acc
            a2 = a2 + e2 + h2 + 2.0 * k2 + z2 * acc
        # the COM, world axes, relative to the new origin
        cx = M[0, 0] * com[i, 0] + M[0, 1] * com[i, 1] + M[0, 2] * com[i, 2]
        cy = M[1, 0] * com[i, 0] + M[1, 1] * com[i, 1] + M[1, 2] * com[i, 2]
        cz = M[2, 0] * com[i, 0] + M[2, 1] * com[i, 1] + M[2, 2] * com[i, 2]
        e0, e1, e2 = _cross(al0, al1, al2, cx, cy, cz)
        f0, f1, f2 = _cross(w0, w1, w2, cx, cy, cz)
        h0, h1, h2 = _cross(w0, w1, w2, f0, f1, f2)
        m = mass[i]
        F0, F1, F2 = m * (a0 + e0 + h0), m * (a1 + e1 + h1), m * (a2 + e2 + h2)
        # N = I α + ω × (I ω), I = R I_link Rᵀ: in link axes, then rotated back
        lw0 = M[0, 0] * w0 + M[1, 0] * w1 + M[2, 0] * w2
        lw1 = M[0, 1] * w0 + M[1, 1] * w1 + M[2, 1] * w2
        lw2 = M[0, 2] * w0 + M[1, 2] * w1 + M[2, 2] * w2
        la0 = M[0, 0] * al0 + M[1, 0] * al1 + M[2, 0] * al2
        la1 = M[0, 1] * al0 + M[1, 1] * al1 + M[2, 1] * al2
        la2 = M[0, 2] * al0 + M[1, 2] * al1 + M[2, 2] * al2
        I = inertia[i]
        iw0 = I[0, 0] * lw0 + I[0, 1] * lw1 + I[0, 2] * lw2
        iw1 = I[1, 0] * lw0 + I[1, 1] * lw1 + I[1, 2] * lw2
        iw2 = I[2, 0] * lw0 + I[2, 1] * lw1 + I[2, 2] * lw2
        g0, g1, g2 = _cross(lw0, lw1, lw2, iw0, iw1, iw2)
        ln0 = I[0, 0] * la0 + I[0, 1] * la1 + I[0, 2] * la2 + g0
        ln1 = I[1, 0] * la0 + I[1, 1] * la1 + I[1, 2] * la2 + g1
        ln2 = I[2, 0] * la0 + I[2, 1] * la1 + I[2, 2] * la2 + g2
        wk = work[i]
        wk[0], wk[1], wk[2] = z0, z1, z2
        wk[3], wk[4], wk[5] = r0, r1, r2                         # origin i − origin i−1
        wk[6], wk[7], wk[8] = r0 + cx, r1 + cy, r2 + cz           # COM − origin i−1
        wk[9], wk[10], wk[11] = F0, F1, F2
        wk[12] = M[0, 0] * ln0 + M[0, 1] * ln1 + M[0, 2] * ln2
        wk[13] = M[1, 0] * ln0 + M[1, 1] * ln1 + M[1, 2] * ln2
        wk[14] = M[2, 0] * ln0 + M[2, 1] * ln1 + M[2, 2] * ln2
    fx = fy = fz = 0.0     # force from the outboard links
    nx = ny = nz = 0.0     # their moment about this link's distal origin
    for i in range(n - 1, -1, -1):
        wk = work[i]
        # shift the outboard moment to the joint's axis point, add this link's own
        s0, s1, s2 = _cross(wk[3], wk[4], wk[5], fx, fy, fz)
        c0, c1, c2 = _cross(wk[6], wk[7], wk[8], wk[9], wk[10], wk[11])
        nx, ny, nz = nx + s0 + c0 + wk[12], ny + s1 + c1 + wk[13], nz + s2 + c2 + wk[14]
        fx, fy, fz = fx + wk[9], fy + wk[10], fz + wk[11]
        if P[_PRISMATIC, i] == 0.0:
            out[i] = P[_SIGN, i] * (nx * wk[0] + ny * wk[1] + nz * wk[2])
        else:
            out[i] = P[_SIGN, i] * (fx * wk[0] + fy * wk[1] + fz * wk[2])


@nb.njit(cache=True)
def _rnea(q: FloatArray, qd: FloatArray, qdd: FloatArray, P: FloatArray, base: FloatArray,
          mass: FloatArray, com: FloatArray, inertia: FloatArray, g: FloatArray,
          out: FloatArray) -> bool:
    M = np.empty((4, 4))
    work = np.empty((q.shape[1], 18))
    finite = True
    for k in range(q.shape[0]):
        for i in range(q.shape[1]):
            finite &= math.isfinite(q[k, i]) & math.isfinite(qd[k, i]) & math.isfinite(
                qdd[k, i])
        _rnea_one(q[k], qd[k], qdd[k], P, base, mass, com, inertia, g, M, work, out[k])
    return finite


@nb.njit(cache=True)
def _mass_matrix(q: FloatArray, P: FloatArray, base: FloatArray, mass: FloatArray,
                 com: FloatArray, inertia: FloatArray, out: FloatArray) -> bool:
    """D(q) by composite rigid bodies in the world frame (a CRBA).

    The links j..n, moved rigidly by a unit acceleration of joint j about (along) its axis
    u through o (at rest), need the force F = u × (h − M·o) and the moment about the
    world origin N = I_O·u − h × (u × o) (revolute; F = M·u, N = h × u prismatic), with
    M, h = Σ m c, I_O = Σ (R I Rᵀ + m(|c|²1 − c cᵀ)) the composite's mass, first moment
    and inertia about the origin. D_ij (i ≤ j) is joint i's share: u_i·(N − o_i × F)
    (revolute) or u_i·F (prismatic), times the joints' signs.
    """
    n = q.shape[1]
    Mf = np.empty((4, 4))
    u = np.empty((n, 3))
    o = np.empty((n, 3))
    Mc = np.empty(n + 1)
    h = np.empty((n + 1, 3))
    IO = np.empty((n + 1, 3, 3))
    c = np.empty(3)
    Iw = np.empty((3, 3))
    links_c = np.empty((n, 3))
    links_I = np.empty((n, 3, 3))
    finite = True
    for k in range(q.shape[0]):
        Mf[:] = base
        Mc[n] = 0.0
        h[n, :] = 0.0
        IO[n, :, :] = 0.0
        # forward: each joint's axis and point; each link's COM and world inertia, summed
        # from the tip inwards below
        for i in range(n):
            finite &= math.isfinite(q[k, i])
            s = P[_SIGN, i]
            for r in range(3):
                u[i, r] = s * Mf[r, 2]
                o[i, r] = Mf[r, 3]
            d, th = _joint_dh(P, i, q[k, i])
            st, ct = sincos(th)
            _apply_row(Mf, P, i, d, ct, st)
            for r in range(3):
                c[r] = (Mf[r, 3] + Mf[r, 0] * com[i, 0] + Mf[r, 1] * com[i, 1]
                        + Mf[r, 2] * com[i, 2])
                links_c[i, r] = c[r]
            for r in range(3):
                for t in range(3):
                    acc = 0.0
                    for a_ in range(3):
                        for b_ in range(3):
                            acc += Mf[r, a_] * inertia[i, a_, b_] * Mf[t, b_]
                    Iw[r, t] = acc
            links_I[i] = Iw
        for i in range(n - 1, -1, -1):
            m = mass[i]
            c0, c1, c2 = links_c[i, 0], links_c[i, 1], links_c[i, 2]
            cc = c0 * c0 + c1 * c1 + c2 * c2
            Mc[i] = Mc[i + 1] + m
            h[i, 0] = h[i + 1, 0] + m * c0
            h[i, 1] = h[i + 1, 1] + m * c1
            h[i, 2] = h[i + 1, 2] + m * c2
            cv = (c0, c1, c2)
            for r in range(3):
                for t in range(3):
                    point = m * ((cc if r == t else 0.0) - cv[r] * cv[t])
                    IO[i, r, t] = IO[i + 1, r, t] + links_I[i, r, t] + point
        for j in range(n):
            u0, u1, u2 = u[j, 0], u[j, 1], u[j, 2]
            hx, hy, hz = h[j, 0], h[j, 1], h[j, 2]
            if P[_PRISMATIC, j] == 0.0:
                ox, oy, oz = o[j, 0], o[j, 1], o[j, 2]
                F0, F1, F2 = _cross(u0, u1, u2, hx - Mc[j] * ox, hy - Mc[j] * oy,
                                    hz - Mc[j] * oz)
                x0, x1, x2 = _cross(u0, u1, u2, ox, oy, oz)
                y0, y1, y2 = _cross(hx, hy, hz, x0, x1, x2)
                N0 = IO[j, 0, 0] * u0 + IO[j, 0, 1] * u1 + IO[j, 0, 2] * u2 - y0
                N1 = IO[j, 1, 0] * u0 + IO[j, 1, 1] * u1 + IO[j, 1, 2] * u2 - y1
                N2 = IO[j, 2, 0] * u0 + IO[j, 2, 1] * u1 + IO[j, 2, 2] * u2 - y2
            else:
                F0, F1, F2 = Mc[j] * u0, Mc[j] * u1, Mc[j] * u2
                N0, N1, N2 = _cross(hx, hy, hz, u0, u1, u2)
            for i in range(j + 1):
                if P[_PRISMATIC, i] == 0.0:
                    p0, p1, p2 = _cross(o[i, 0], o[i, 1], o[i, 2], F0, F1, F2)
                    v = u[i, 0] * (N0 - p0) + u[i, 1] * (N1 - p1) + u[i, 2] * (N2 - p2)
                else:
                    v = u[i, 0] * F0 + u[i, 1] * F1 + u[i, 2] * F2
                out[k, i, j] = v
                out[k, j, i] = v
    return finite


_BLOCK = 64
# rows of the blocked kernel's scratch array S (rows, _BLOCK): keeping all per-block state in
# one array with constant row offsets lets LLVM prove the rows disjoint and vectorise
_R, _W, _AL, _ACC, _FO, _NO, _QV, _V, _QA, _WORK = 0, 12, 15, 18, 21, 24, 27, 28, 29, 30
_WORK_ROWS = 15


@nb.njit(cache=True, fastmath={"contract"}, boundscheck=False)
def _rnea_blocked(q: FloatArray, qd: FloatArray, qdd: FloatArray, P: FloatArray,
                  base: FloatArray, mass: FloatArray, com: FloatArray, inertia: FloatArray,
                  g: FloatArray, out: FloatArray) -> bool:
    """The same recursion as :func:`_rnea_one` over blocks of states in structure-of-arrays
    form: every inner loop runs over the block with no branch (a revolute/prismatic flag
    blends the two cases exactly), so LLVM vectorises it. Returns False on NaN/inf input."""
    N, n = q.shape
    B = _BLOCK
    S = np.empty((_WORK + _WORK_ROWS * n, B))
    finite = True
    for k0 in range(0, N, B):
        m = min(B, N - k0)
        for j in range(12):
            v0 = base[j // 4, j % 4]
            for k in range(m):
                S[_R + j, k] = v0
        for j in range(3):
            for k in range(m):
                S[_W + j, k] = 0.0
                S[_AL + j, k] = 0.0
                S[_ACC + j, k] = -g[j]
                S[_FO + j, k] = 0.0
                S[_NO + j, k] = 0.0
        for i in range(n):
            finite &= _forward_link(S, q, qd, qdd, k0, m, i, P, mass[i], com[i], inertia[i])
        for i in range(n - 1, -1, -1):
            _backward_link(S, m, i, P, out[k0:k0 + m, i])
    return finite


@nb.njit(cache=True, fastmath={"contract"}, boundscheck=False, inline="always")
def _forward_link(S: FloatArray, q: FloatArray, qd: FloatArray, qdd: FloatArray, k0: int,
                  m: int, i: int, P: FloatArray, mi: float, com: FloatArray,
                  inertia: FloatArray) -> bool:
    rv = 1.0 - P[_PRISMATIC, i]
    pr = P[_PRISMATIC, i]
    s = P[_SIGN, i]
    off = P[_OFFSET, i]
    d0, th0, ai, ca, sa = P[0, i], P[1, i], P[2, i], P[3, i], P[4, i]
    cx0, cx1, cx2 = com[0], com[1], com[2]
    I00, I01, I02 = inertia[0, 0], inertia[0, 1], inertia[0, 2]
    I10, I11, I12 = inertia[1, 0], inertia[1, 1], inertia[1, 2]
    I20, I21, I22 = inertia[2, 0], inertia[2, 1], inertia[2, 2]
    W = _WORK + _WORK_ROWS * i
    finite = True
    for k in range(m):   # gather this joint's state into rows (q is (N, n), strided)
        S[_QV, k] = s * q[k0 + k, i] + off
        S[_V, k] = s * qd[k0 + k, i]
        S[_QA, k] = s * qdd[k0 + k, i]
        finite &= (abs(q[k0 + k, i]) < np.inf) & (abs(qd[k0 + k, i]) < np.inf) & (
            abs(qdd[k0 + k, i]) < np.inf)   # False for NaN too
    for k in range(m):
        z0, z1, z2 = S[_R + 2, k], S[_R + 6, k], S[_R + 10, k]
        p0, p1, p2 = S[_R + 3, k], S[_R + 7, k], S[_R + 11, k]
        qv = S[_QV, k]
        v = S[_V, k]
        acc = S[_QA, k]
        st, ct = sincos(rv * qv + pr * th0)
        dd = pr * qv + rv * d0
        for r in range(3):   # the DH row applied to the running frame (as fk._apply_row)
            m0 = S[_R + 4 * r, k]
            m1 = S[_R + 4 * r + 1, k]
            m2 = S[_R + 4 * r + 2, k]
            u = -m0 * st + m1 * ct
            n0 = m0 * ct + m1 * st
            S[_R + 4 * r, k] = n0
            S[_R + 4 * r + 1, k] = u * ca + m2 * sa
            S[_R + 4 * r + 2, k] = -u * sa + m2 * ca
            S[_R + 4 * r + 3, k] = ai * n0 + m2 * dd + S[_R + 4 * r + 3, k]
        r0 = S[_R + 3, k] - p0
        r1 = S[_R + 7, k] - p1
        r2 = S[_R + 11, k] - p2
        w0, w1, w2 = S[_W, k], S[_W + 1, k], S[_W + 2, k]
        zv0, zv1, zv2 = z0 * v, z1 * v, z2 * v
        k0_, k1_, k2_ = _cross(w0, w1, w2, zv0, zv1, zv2)
        nw0, nw1, nw2 = w0 + rv * zv0, w1 + rv * zv1, w2 + rv * zv2
        na0 = S[_AL, k] + rv * (z0 * acc + k0_)
        na1 = S[_AL + 1, k] + rv * (z1 * acc + k1_)
        na2 = S[_AL + 2, k] + rv * (z2 * acc + k2_)
        e0, e1, e2 = _cross(na0, na1, na2, r0, r1, r2)
        f0, f1, f2 = _cross(nw0, nw1, nw2, r0, r1, r2)
        h0, h1, h2 = _cross(nw0, nw1, nw2, f0, f1, f2)
        aa0 = S[_ACC, k] + e0 + h0 + pr * (2.0 * k0_ + z0 * acc)
        aa1 = S[_ACC + 1, k] + e1 + h1 + pr * (2.0 * k1_ + z1 * acc)
        aa2 = S[_ACC + 2, k] + e2 + h2 + pr * (2.0 * k2_ + z2 * acc)
        S[_W, k], S[_W + 1, k], S[_W + 2, k] = nw0, nw1, nw2
        S[_AL, k], S[_AL + 1, k], S[_AL + 2, k] = na0, na1, na2
        S[_ACC, k], S[_ACC + 1, k], S[_ACC + 2, k] = aa0, aa1, aa2
        R00, R01, R02 = S[_R, k], S[_R + 1, k], S[_R + 2, k]
        R10, R11, R12 = S[_R + 4, k], S[_R + 5, k], S[_R + 6, k]
        R20, R21, R22 = S[_R + 8, k], S[_R + 9, k], S[_R + 10, k]
        cx = R00 * cx0 + R01 * cx1 + R02 * cx2
        cy = R10 * cx0 + R11 * cx1 + R12 * cx2
        cz = R20 * cx0 + R21 * cx1 + R22 * cx2
        e0, e1, e2 = _cross(na0, na1, na2, cx, cy, cz)
        f0, f1, f2 = _cross(nw0, nw1, nw2, cx, cy, cz)
        h0, h1, h2 = _cross(nw0, nw1, nw2, f0, f1, f2)
        S[W, k], S[W + 1, k], S[W + 2, k] = z0, z1, z2
        S[W + 3, k], S[W + 4, k], S[W + 5, k] = r0, r1, r2
        S[W + 6, k], S[W + 7, k], S[W + 8, k] = r0 + cx, r1 + cy, r2 + cz
        S[W + 9, k] = mi * (aa0 + e0 + h0)
        S[W + 10, k] = mi * (aa1 + e1 + h1)
        S[W + 11, k] = mi * (aa2 + e2 + h2)
    if I00 == 0.0 and I11 == 0.0 and I22 == 0.0:   # a point mass (PSD: off-diagonals 0 too)
        for k in range(m):
            S[W + 12, k] = 0.0
            S[W + 13, k] = 0.0
            S[W + 14, k] = 0.0
        return finite
    for k in range(m):   # the link's own moment N = I α + ω × (I ω), in its axes
        R00, R01, R02 = S[_R, k], S[_R + 1, k], S[_R + 2, k]
        R10, R11, R12 = S[_R + 4, k], S[_R + 5, k], S[_R + 6, k]
        R20, R21, R22 = S[_R + 8, k], S[_R + 9, k], S[_R + 10, k]
        nw0, nw1, nw2 = S[_W, k], S[_W + 1, k], S[_W + 2, k]
        na0, na1, na2 = S[_AL, k], S[_AL + 1, k], S[_AL + 2, k]
        lw0 = R00 * nw0 + R10 * nw1 + R20 * nw2
        lw1 = R01 * nw0 + R11 * nw1 + R21 * nw2
        lw2 = R02 * nw0 + R12 * nw1 + R22 * nw2
        la0 = R00 * na0 + R10 * na1 + R20 * na2
        la1 = R01 * na0 + R11 * na1 + R21 * na2
        la2 = R02 * na0 + R12 * na1 + R22 * na2
        iw0 = I00 * lw0 + I01 * lw1 + I02 * lw2
        iw1 = I10 * lw0 + I11 * lw1 + I12 * lw2
        iw2 = I20 * lw0 + I21 * lw1 + I22 * lw2
        g0, g1, g2 = _cross(lw0, lw1, lw2, iw0, iw1, iw2)
        ln0 = I00 * la0 + I01 * la1 + I02 * la2 + g0
        ln1 = I10 * la0 + I11 * la1 + I12 * la2 + g1
        ln2 = I20 * la0 + I21 * la1 + I22 * la2 + g2
        S[W + 12, k] = R00 * ln0 + R01 * ln1 + R02 * ln2
        S[W + 13, k] = R10 * ln0 + R11 * ln1 + R12 * ln2
        S[W + 14, k] = R20 * ln0 + R21 * ln1 + R22 * ln2
    return finite


@nb.njit(cache=True, fastmath={"contract"}, boundscheck=False, inline="always")
def _backward_link(S: FloatArray, m: int, i: int, P: FloatArray, tau: FloatArray) -> None:
    rv = 1.0 - P[_PRISMATIC, i]
    pr = P[_PRISMATIC, i]
    s = P[_SIGN, i]
    W = _WORK + _WORK_ROWS * i
    for k in range(m):
        fx, fy, fz = S[_FO, k], S[_FO + 1, k], S[_FO + 2, k]
        s0, s1, s2 = _cross(S[W + 3, k], S[W + 4, k], S[W + 5, k], fx, fy, fz)
        c0, c1, c2 = _cross(S[W + 6, k], S[W + 7, k], S[W + 8, k], S[W + 9, k],
                            S[W + 10, k], S[W + 11, k])
        nx = S[_NO, k] + s0 + c0 + S[W + 12, k]
        ny = S[_NO + 1, k] + s1 + c1 + S[W + 13, k]
        nz = S[_NO + 2, k] + s2 + c2 + S[W + 14, k]
        fx += S[W + 9, k]
        fy += S[W + 10, k]
        fz += S[W + 11, k]
        S[_FO, k], S[_FO + 1, k], S[_FO + 2, k] = fx, fy, fz
        S[_NO, k], S[_NO + 1, k], S[_NO + 2, k] = nx, ny, nz
        tau[k] = s * (rv * (nx * S[W, k] + ny * S[W + 1, k] + nz * S[W + 2, k])
                      + pr * (fx * S[W, k] + fy * S[W + 1, k] + fz * S[W + 2, k]))

"""The joint-space inertia matrix by composite rigid bodies (a CRBA), compiled."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from armlab.dynamics._vector import cross as _cross
from armlab.kinematics.kernels import PRISMATIC, SIGN, apply_row, joint_dh, kernel, sincos

__all__ = ["mass_matrix_kernel"]

FloatArray = NDArray[np.float64]


@kernel(cache=True)
def mass_matrix_kernel(q: FloatArray, P: FloatArray, base: FloatArray, mass: FloatArray,
                       com: FloatArray, inertia: FloatArray, arm: FloatArray,
                       out: FloatArray) -> bool:
    """D(q) by composite rigid bodies in the world frame (a CRBA).

    The links j..n, moved rigidly by a unit acceleration of joint j about (along) its axis
    u through o (at rest), need the force F = u × (h − M·o) and the moment about the
    world origin N = I_O·u − h × (u × o) (revolute; F = M·u, N = h × u prismatic), with
    M, h = Σ m c, I_O = Σ (R I Rᵀ + m(|c|²1 − c cᵀ)) the composite's mass, first moment
    and inertia about the origin. D_ij (i ≤ j) is joint i's share: u_i·(N − o_i × F)
    (revolute) or u_i·F (prismatic), times the joints' signs; ``arm`` (the armature) is
    added on the diagonal.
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
            s = P[SIGN, i]
            for r in range(3):
                u[i, r] = s * Mf[r, 2]
                o[i, r] = Mf[r, 3]
            d, th = joint_dh(P, i, q[k, i])
            st, ct = sincos(th)
            apply_row(Mf, P, i, d, ct, st)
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
            if P[PRISMATIC, j] == 0.0:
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
                if P[PRISMATIC, i] == 0.0:
                    p0, p1, p2 = _cross(o[i, 0], o[i, 1], o[i, 2], F0, F1, F2)
                    v = u[i, 0] * (N0 - p0) + u[i, 1] * (N1 - p1) + u[i, 2] * (N2 - p2)
                else:
                    v = u[i, 0] * F0 + u[i, 1] * F1 + u[i, 2] * F2
                out[k, i, j] = v
                out[k, j, i] = v
            out[k, j, j] += arm[j]
    return finite

"""The compiled Levenberg-Marquardt descent behind :mod:`armlab.kinematics.numeric_ik`."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from armlab.kinematics.kernels import PRISMATIC, SIGN, apply_row, joint_dh, kernel, mul_into

FloatArray = NDArray[np.float64]


@kernel(cache=True)
def pose_and_jacobian(q: FloatArray, P: FloatArray, base: FloatArray, tool: FloatArray,
                      T: FloatArray, J: FloatArray) -> None:
    """T = T_world_tool(q) and J = the geometric Jacobian (6, n) in the world frame."""
    n = q.shape[0]
    M = np.empty((4, 4))
    M[:] = base
    axes = np.empty((n, 3))
    origins = np.empty((n, 3))
    for i in range(n):
        for r in range(3):
            axes[i, r] = M[r, 2]
            origins[i, r] = M[r, 3]
        d, th = joint_dh(P, i, q[i])
        apply_row(M, P, i, d, math.cos(th), math.sin(th))
    mul_into(M, tool, T)
    for i in range(n):
        z0, z1, z2 = axes[i, 0], axes[i, 1], axes[i, 2]
        s = P[SIGN, i]
        if P[PRISMATIC, i] != 0.0:
            J[0, i], J[1, i], J[2, i] = s * z0, s * z1, s * z2
            J[3, i] = 0.0
            J[4, i] = 0.0
            J[5, i] = 0.0
        else:
            dx = T[0, 3] - origins[i, 0]
            dy = T[1, 3] - origins[i, 1]
            dz = T[2, 3] - origins[i, 2]
            J[0, i] = s * (z1 * dz - z2 * dy)
            J[1, i] = s * (z2 * dx - z0 * dz)
            J[2, i] = s * (z0 * dy - z1 * dx)
            J[3, i], J[4, i], J[5, i] = s * z0, s * z1, s * z2


@kernel(cache=True)
def pose_error(T: FloatArray, T_target: FloatArray, orientation: bool, e: FloatArray
               ) -> tuple[float, float]:
    """e = (p_target − p, log(R_target·Rᵀ)) in the world frame; returns (|e_p|, angle)."""
    for r in range(3):
        e[r] = T_target[r, 3] - T[r, 3]
    pos = math.sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
    e[3] = 0.0
    e[4] = 0.0
    e[5] = 0.0
    if not orientation:
        return pos, 0.0
    E = np.empty((3, 3))
    for r in range(3):
        for c in range(3):
            E[r, c] = (T_target[r, 0] * T[c, 0] + T_target[r, 1] * T[c, 1]
                       + T_target[r, 2] * T[c, 2])
    vx = 0.5 * (E[2, 1] - E[1, 2])
    vy = 0.5 * (E[0, 2] - E[2, 0])
    vz = 0.5 * (E[1, 0] - E[0, 1])
    s = math.sqrt(vx * vx + vy * vy + vz * vz)
    c = 0.5 * (E[0, 0] + E[1, 1] + E[2, 2] - 1.0)
    angle = math.atan2(s, c)
    if s > 1e-6:
        k = angle / s
        e[3], e[4], e[5] = k * vx, k * vy, k * vz
    elif c > 0.0:
        e[3], e[4], e[5] = vx, vy, vz     # small angle: log ≈ vee of the skew part
    else:
        # near π: the axis is the dominant column of (E + I)/2
        best = 0
        for i in range(3):
            if E[i, i] > E[best, best]:
                best = i
        ax = np.empty(3)
        for i in range(3):
            ax[i] = 0.5 * (E[i, best] + E[best, i]) + (1.0 if i == best else 0.0)
        norm = math.sqrt(ax[0] * ax[0] + ax[1] * ax[1] + ax[2] * ax[2])
        for i in range(3):
            e[3 + i] = angle * ax[i] / norm
    return pos, angle


@kernel(cache=True)
def descend(q0: FloatArray, T_target: FloatArray, P: FloatArray, base: FloatArray,
            tool: FloatArray, lower: FloatArray, upper: FloatArray, w: FloatArray,
            orientation: bool, tol_p: float, tol_o: float, max_iterations: int,
            q_out: FloatArray) -> tuple[float, float, int]:
    """Projected LM from q0; writes the best q into q_out; returns (pos, angle, iterations)."""
    n = q0.shape[0]
    q = np.minimum(np.maximum(q0.copy(), lower), upper)
    T = np.empty((4, 4))
    J = np.empty((6, n))
    e = np.empty(6)
    T_new = np.empty((4, 4))
    J_new = np.empty((6, n))
    e_new = np.empty(6)
    pose_and_jacobian(q, P, base, tool, T, J)
    pos, ang = pose_error(T, T_target, orientation, e)
    cost = np.sum(w * e * e)
    lam = 1e-3
    it = 0
    while it < max_iterations and not (pos < tol_p and ang < tol_o):
        it += 1
        JtW = J.T * w
        A = JtW @ J
        g = JtW @ e
        improved = False
        for _ in range(10):
            H = A.copy()
            for i in range(n):
                H[i, i] += lam * (1.0 + A[i, i])
            dq = np.linalg.solve(H, g)
            q_new = np.minimum(np.maximum(q + dq, lower), upper)
            pose_and_jacobian(q_new, P, base, tool, T_new, J_new)
            pos_new, ang_new = pose_error(T_new, T_target, orientation, e_new)
            cost_new = np.sum(w * e_new * e_new)
            if cost_new < cost:
                q[:] = q_new
                T[:] = T_new
                J[:] = J_new
                e[:] = e_new
                pos, ang, cost = pos_new, ang_new, cost_new
                lam = max(lam * 0.1, 1e-12)
                improved = True
                break
            lam *= 10.0
        if not improved:
            break
    q_out[:] = q
    return pos, ang, it

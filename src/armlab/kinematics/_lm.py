"""The compiled Levenberg-Marquardt descent behind :mod:`armlab.kinematics.numeric_ik`.

:func:`solve_batch` runs every target of a batch and every start of each target in
compiled code: one :func:`descend` from the first start, then restarts from a
deterministic quasi-random sequence over the joint box (:func:`restart_point`) until one
converges. A joint whose range spans a whole turn is wrapped back into its range rather
than clipped (its every angle is in the range, so nothing is lost); other joints are
clipped, and a joint held at its limit by the step is fixed for that step (the rest are
re-solved without it), so a descent that runs along a limit keeps converging.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from armlab.kinematics.kernels import PRISMATIC, SIGN, apply_row, joint_dh, kernel

FloatArray = NDArray[np.float64]

#: a start that ends within NEAR (m, position + length_scale·angle) of its target while
#: still converging is continued up to CONTINUATIONS more times max_iterations
NEAR = 1e-4
CONTINUATIONS = 3


@kernel(cache=True)
def pose_and_jacobian(q: FloatArray, P: FloatArray, base: FloatArray, tool: FloatArray,
                      T: FloatArray, J: FloatArray) -> None:
    """T = T_world_tool(q) and J = the geometric Jacobian (6, n) in the world frame.

    No scratch: T is the running frame, and column i holds joint i's axis (rows 3..5)
    and origin (rows 0..2) until the tool point is known."""
    n = q.shape[0]
    T[:] = base
    for i in range(n):
        for r in range(3):
            J[3 + r, i] = T[r, 2]
            J[r, i] = T[r, 3]
        d, th = joint_dh(P, i, q[i])
        apply_row(T, P, i, d, math.cos(th), math.sin(th))
    for r in range(3):           # T ← T·tool, one row at a time
        t0, t1, t2, t3 = T[r, 0], T[r, 1], T[r, 2], T[r, 3]
        for c in range(4):
            T[r, c] = t0 * tool[0, c] + t1 * tool[1, c] + t2 * tool[2, c]
        T[r, 3] += t3
    for i in range(n):
        z0, z1, z2 = J[3, i], J[4, i], J[5, i]
        s = P[SIGN, i]
        if P[PRISMATIC, i] != 0.0:
            J[0, i], J[1, i], J[2, i] = s * z0, s * z1, s * z2
            J[3, i] = 0.0
            J[4, i] = 0.0
            J[5, i] = 0.0
        else:
            dx = T[0, 3] - J[0, i]
            dy = T[1, 3] - J[1, i]
            dz = T[2, 3] - J[2, i]
            J[0, i] = s * (z1 * dz - z2 * dy)
            J[1, i] = s * (z2 * dx - z0 * dz)
            J[2, i] = s * (z0 * dy - z1 * dx)
            J[3, i], J[4, i], J[5, i] = s * z0, s * z1, s * z2


@kernel(cache=True, inline="always")
def relative(T_target: FloatArray, T: FloatArray, r: int, c: int) -> float:
    """Entry (r, c) of E = R_target·Rᵀ."""
    s: float = T_target[r, 0] * T[c, 0] + T_target[r, 1] * T[c, 1] + T_target[r, 2] * T[c, 2]
    return s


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
    vx = 0.5 * (relative(T_target, T, 2, 1) - relative(T_target, T, 1, 2))
    vy = 0.5 * (relative(T_target, T, 0, 2) - relative(T_target, T, 2, 0))
    vz = 0.5 * (relative(T_target, T, 1, 0) - relative(T_target, T, 0, 1))
    s = math.sqrt(vx * vx + vy * vy + vz * vz)
    c = 0.5 * (relative(T_target, T, 0, 0) + relative(T_target, T, 1, 1)
               + relative(T_target, T, 2, 2) - 1.0)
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
            if relative(T_target, T, i, i) > relative(T_target, T, best, best):
                best = i
        norm = 0.0
        for i in range(3):
            a = 0.5 * (relative(T_target, T, i, best) + relative(T_target, T, best, i)) \
                + (1.0 if i == best else 0.0)
            e[3 + i] = a
            norm += a * a
        norm = math.sqrt(norm)
        for i in range(3):
            e[3 + i] *= angle / norm
    return pos, angle


@kernel(cache=True)
def cholesky_solve(H: FloatArray, g: FloatArray, L: FloatArray, x: FloatArray) -> bool:
    """x = H⁻¹·g for a symmetric positive-definite H (n, n), by Cholesky into L;
    False when H is not positive definite (x then undefined)."""
    n = g.shape[0]
    for i in range(n):
        for j in range(i + 1):
            s = H[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            if i == j:
                if not s > 0.0:
                    return False
                L[i, i] = math.sqrt(s)
            else:
                L[i, j] = s / L[j, j]
    for i in range(n):
        s = g[i]
        for k in range(i):
            s -= L[i, k] * x[k]
        x[i] = s / L[i, i]
    for i in range(n - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, n):
            s -= L[k, i] * x[k]
        x[i] = s / L[i, i]
    return True


@kernel(cache=True)
def project(q: FloatArray, lower: FloatArray, upper: FloatArray, turn: FloatArray) -> None:
    """q into the limits in place: wrapped by whole turns where ``turn[i]`` (2π for a
    revolute joint whose range spans a turn, else 0), clipped elsewhere."""
    for i in range(q.shape[0]):
        v = q[i]
        if turn[i] > 0.0 and (v < lower[i] or v > upper[i]):
            v = lower[i] + (v - lower[i]) % turn[i]
        q[i] = min(max(v, lower[i]), upper[i])


@kernel(cache=True)
def damped_solve(A: FloatArray, g: FloatArray, lam: float, fixed: NDArray[np.bool_],
                 H: FloatArray, L: FloatArray, rhs: FloatArray, dq: FloatArray) -> bool:
    """dq from ``(A + λ·(I + diag A)) dq = g`` over the joints not ``fixed`` (theirs 0)."""
    n = g.shape[0]
    for i in range(n):
        for j in range(n):
            H[i, j] = 0.0 if fixed[i] or fixed[j] else A[i, j]
        H[i, i] = 1.0 if fixed[i] else A[i, i] + lam * (1.0 + A[i, i])
        rhs[i] = 0.0 if fixed[i] else g[i]
    return cholesky_solve(H, rhs, L, dq)


@kernel(cache=True)
def step(q: FloatArray, A: FloatArray, g: FloatArray, lam: float, lower: FloatArray,
         upper: FloatArray, turn: FloatArray, H: FloatArray, L: FloatArray,
         rhs: FloatArray, fixed: NDArray[np.bool_], dq: FloatArray,
         q_new: FloatArray) -> bool:
    """The damped step into q_new, projected into the limits. Joints the step pushes
    past a limit they sit on (a clipping joint) are fixed and the rest re-solved: the
    clipped step would lose their share of the descent. False when it cannot be solved."""
    n = q.shape[0]
    fixed[:] = False
    if not damped_solve(A, g, lam, fixed, H, L, rhs, dq):
        return False
    blocked = False
    for i in range(n):
        fixed[i] = turn[i] == 0.0 and ((q[i] <= lower[i] and dq[i] < 0.0)
                                       or (q[i] >= upper[i] and dq[i] > 0.0))
        blocked = blocked or fixed[i]
    if blocked and not damped_solve(A, g, lam, fixed, H, L, rhs, dq):
        return False
    for i in range(n):
        q_new[i] = q[i] + dq[i]
    project(q_new, lower, upper, turn)
    return True


@kernel(cache=True)
def descend(q: FloatArray, T_target: FloatArray, P: FloatArray, base: FloatArray,
            tool: FloatArray, lower: FloatArray, upper: FloatArray, turn: FloatArray,
            w: FloatArray, orientation: bool, tol_p: float, tol_o: float,
            max_iterations: int) -> tuple[float, float, int]:
    """Projected LM from q (in place: the best q on return); returns (position error,
    rotation angle, iterations). A step is kept only if the weighted error falls."""
    n = q.shape[0]
    project(q, lower, upper, turn)
    T, T_new = np.empty((4, 4)), np.empty((4, 4))
    J, J_new = np.empty((6, n)), np.empty((6, n))
    e, e_new = np.empty(6), np.empty(6)
    A, H, L = np.empty((n, n)), np.empty((n, n)), np.zeros((n, n))
    g, dq, q_new, rhs = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    fixed = np.zeros(n, dtype=np.bool_)
    pose_and_jacobian(q, P, base, tool, T, J)
    pos, ang = pose_error(T, T_target, orientation, e)
    cost = 0.0
    for r in range(6):
        cost += w[r] * e[r] * e[r]
    lam = 1e-3
    it = 0
    while it < max_iterations and not (pos < tol_p and ang < tol_o):
        it += 1
        for i in range(n):
            s = 0.0
            for r in range(6):
                s += J[r, i] * w[r] * e[r]
            g[i] = s
            for j in range(i + 1):
                s = 0.0
                for r in range(6):
                    s += J[r, i] * w[r] * J[r, j]
                A[i, j] = s
                A[j, i] = s
        improved = False
        for _ in range(10):
            if step(q, A, g, lam, lower, upper, turn, H, L, rhs, fixed, dq, q_new):
                pose_and_jacobian(q_new, P, base, tool, T_new, J_new)
                pos_new, ang_new = pose_error(T_new, T_target, orientation, e_new)
                cost_new = 0.0
                for r in range(6):
                    cost_new += w[r] * e_new[r] * e_new[r]
                if cost_new < cost:
                    q[:] = q_new
                    J[:] = J_new
                    e[:] = e_new
                    pos, ang, cost = pos_new, ang_new, cost_new
                    lam = max(lam * 0.1, 1e-12)
                    improved = True
                    break
            lam *= 10.0
        if not improved:
            break
    return pos, ang, it


@kernel(cache=True)
def restart_point(r: int, shift: FloatArray, alpha: FloatArray, lower: FloatArray,
                  upper: FloatArray, q: FloatArray) -> None:
    """Restart r's start: point r of the additive quasi-random sequence
    ``frac(shift + r·alpha)`` scaled into the joint box (covers the box evenly, the same
    for every target)."""
    for i in range(q.shape[0]):
        u = (shift[i] + r * alpha[i]) % 1.0
        q[i] = lower[i] + u * (upper[i] - lower[i])


@kernel(cache=True)
def solve_batch(T: FloatArray, q0: FloatArray, P: FloatArray, base: FloatArray,
                tool: FloatArray, lower: FloatArray, upper: FloatArray, turn: FloatArray,
                w: FloatArray, orientation: bool, tol_p: float, tol_o: float,
                max_iterations: int, restarts: int, shift: FloatArray, alpha: FloatArray,
                length_scale: float, q_out: FloatArray, iterations: NDArray[np.int64],
                starts: NDArray[np.int64]) -> None:
    """Every target ``T (N, 4, 4)`` from its first start ``q0 (1 or N, n)`` and up to
    ``restarts`` more; the best q (least position + length_scale·angle) into
    ``q_out (N, n)``, total iterations and restarts used into ``iterations``, ``starts``."""
    N, n = T.shape[0], q0.shape[1]
    q = np.empty(n)
    for k in range(N):
        best = np.inf
        total = 0
        used = 0
        for r in range(restarts + 1):
            if r == 0:
                q[:] = q0[k if q0.shape[0] == N else 0]
            else:
                restart_point(r, shift, alpha, lower, upper, q)
            pos, ang, it = descend(q, T[k], P, base, tool, lower, upper, turn, w,
                                   orientation, tol_p, tol_o, max_iterations)
            total += it
            # a descent still falling at the cap, and near, is slow (a singular or
            # limit-bound approach), not lost: continue it before any restart
            for _ in range(CONTINUATIONS):
                if it < max_iterations or pos + length_scale * ang > NEAR:
                    break
                pos, ang, it = descend(q, T[k], P, base, tool, lower, upper, turn, w,
                                       orientation, tol_p, tol_o, max_iterations)
                total += it
            used = r
            score = pos + length_scale * ang
            if score < best:
                best = score
                q_out[k, :] = q
            if pos < tol_p and ang < tol_o:
                break
        iterations[k] = total
        starts[k] = used


@kernel(cache=True)
def reached_errors(F: FloatArray, T: FloatArray, orientation: bool, pos: FloatArray,
                   ori: FloatArray) -> None:
    """The success test's measure, from the poses ``F (N, 4, 4)`` a separate FK reached:
    the position distance and the rotation angle ``atan2(|vee(E − Eᵀ)|/2, (tr E − 1)/2)``
    of ``E = Fᵀ·T`` (accurate at 0 and π) to each target ``T``."""
    for k in range(F.shape[0]):
        dx = F[k, 0, 3] - T[k, 0, 3]
        dy = F[k, 1, 3] - T[k, 1, 3]
        dz = F[k, 2, 3] - T[k, 2, 3]
        pos[k] = math.sqrt(dx * dx + dy * dy + dz * dz)
        ori[k] = 0.0
        if orientation:
            E = np.empty((3, 3))
            for r in range(3):
                for c in range(3):
                    E[r, c] = F[k, 0, r] * T[k, 0, c] + F[k, 1, r] * T[k, 1, c] \
                        + F[k, 2, r] * T[k, 2, c]
            s = 0.5 * math.sqrt((E[2, 1] - E[1, 2]) ** 2 + (E[0, 2] - E[2, 0]) ** 2
                                + (E[1, 0] - E[0, 1]) ** 2)
            ori[k] = math.atan2(s, 0.5 * (E[0, 0] + E[1, 1] + E[2, 2] - 1.0))

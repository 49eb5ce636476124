"""Numeric inverse kinematics for any model: Levenberg-Marquardt with joint limits.

Each iteration solves ``(JᵀWJ + λ·I) Δq = JᵀW·e`` for the pose error
``e = (p_target − p, rotvec(R_target·Rᵀ))`` (world frame), clips ``q + Δq`` to the
limits (a projected step) and keeps the step only if the error falls, adapting λ. A
failed start is retried from seeded random configurations within the limits. Success
means the position error is below ``tol_position`` (m) and the orientation error below
``tol_orientation`` (rad), measured at the returned ``q``; anything else is reported as a
failure with the errors it reached, never as success.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from armlab.errors import InputError, NumericIKError
from armlab.kinematics.fk import joint_array, packed
from armlab.kinematics.jacobian import jacobian_from_frames
from armlab.model import RobotModel

__all__ = ["NumericIKResult", "solve_numeric", "solve_numeric_or_raise"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class NumericIKResult:
    q: FloatArray                 # (n,), the best configuration found (within limits)
    success: bool
    position_error: float         # m
    orientation_error: float      # rad (0 when orientation is ignored)
    iterations: int               # total over all starts
    restarts: int                 # starts after the first


def _pose_error(T: FloatArray, T_target: FloatArray, orientation: bool
                ) -> tuple[FloatArray, float, float]:
    e = np.zeros(6)
    e[:3] = T_target[:3, 3] - T[:3, 3]
    ori = 0.0
    if orientation:
        rotvec = Rotation.from_matrix(T_target[:3, :3] @ T[:3, :3].T).as_rotvec()
        e[3:] = rotvec
        ori = float(np.linalg.norm(rotvec))
    return e, float(np.linalg.norm(e[:3])), ori


def solve_numeric(model: RobotModel, T_world_tool: ArrayLike, q0: ArrayLike | None = None,
                  *, orientation: bool = True, tol_position: float = 1e-10,
                  tol_orientation: float = 1e-9, max_iterations: int = 100,
                  restarts: int = 20, seed: int = 0, length_scale: float = 0.2
                  ) -> NumericIKResult:
    """Solve one target ``(4, 4)``; see the module doc. ``orientation=False`` solves for
    the position alone. ``length_scale`` (m) weighs rotation against position in the
    step (not in the success test)."""
    T_target = np.asarray(T_world_tool, dtype=float)
    if T_target.shape != (4, 4) or not np.all(np.isfinite(T_target)):
        raise InputError(f"{model.name}: the numeric IK takes one finite 4×4 target, got "
                         f"shape {T_target.shape}")
    lower, upper = model.lower, model.upper
    start = model.home if q0 is None else joint_array(model, q0, "q0")
    rng = np.random.default_rng(seed)
    W = np.diag([1.0, 1.0, 1.0] + [length_scale**2 if orientation else 0.0] * 3)
    best: tuple[float, FloatArray, float, float] | None = None
    total = 0
    for attempt in range(restarts + 1):
        q = np.clip(start, lower, upper) if attempt == 0 else rng.uniform(lower, upper)
        q, pos, ori, iters = _descend(model, q, T_target, W, orientation,
                                      tol_position, tol_orientation, max_iterations)
        total += iters
        score = pos + length_scale * ori
        if best is None or score < best[0]:
            best = (score, q, pos, ori)
        if pos < tol_position and ori < tol_orientation:
            return NumericIKResult(q, True, pos, ori, total, attempt)
    assert best is not None
    return NumericIKResult(best[1], False, best[2], best[3], total, restarts)


def _descend(model: RobotModel, q: FloatArray, T_target: FloatArray,
             W: FloatArray, orientation: bool, tol_p: float, tol_o: float,
             max_iterations: int) -> tuple[FloatArray, float, float, int]:
    kin = packed(model)
    lower, upper = model.lower, model.upper
    frames = kin.fk(q, frames=True)
    e, pos, ori = _pose_error(frames[-1], T_target, orientation)
    cost = float(e @ W @ e)
    lam = 1e-3
    eye = np.eye(model.n)
    for it in range(1, max_iterations + 1):
        if pos < tol_p and ori < tol_o:
            return q, pos, ori, it - 1
        J = jacobian_from_frames(model, frames)
        JtW = J.T @ W
        A = JtW @ J
        g = JtW @ e
        improved = False
        for _ in range(8):
            dq = np.linalg.solve(A + lam * (eye + np.diag(np.diag(A))), g)
            q_new = np.clip(q + dq, lower, upper)
            frames_new = kin.fk(q_new, frames=True)
            e_new, pos_new, ori_new = _pose_error(frames_new[-1], T_target, orientation)
            cost_new = float(e_new @ W @ e_new)
            if cost_new < cost:
                q, frames, e, pos, ori, cost = q_new, frames_new, e_new, pos_new, ori_new, \
                    cost_new
                lam = max(lam / 10.0, 1e-12)
                improved = True
                break
            lam *= 10.0
        if not improved:
            return q, pos, ori, it
    return q, pos, ori, max_iterations


def solve_numeric_or_raise(model: RobotModel, T_world_tool: ArrayLike,
                           q0: ArrayLike | None = None, **options: object) -> FloatArray:
    """:func:`solve_numeric`, returning ``q (n,)`` or raising NumericIKError."""
    result = solve_numeric(model, T_world_tool, q0, **options)  # type: ignore[arg-type]
    if not result.success:
        raise NumericIKError(
            robot=model.name, position_error=result.position_error,
            orientation_error=result.orientation_error,
            tol_position=float(options.get("tol_position", 1e-10)),  # type: ignore[arg-type]
            tol_orientation=float(options.get("tol_orientation", 1e-9)),  # type: ignore[arg-type]
            iterations=result.iterations, restarts=result.restarts)
    return result.q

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

from armlab.errors import InputError, NumericIKError
from armlab.kinematics._lm import descend
from armlab.kinematics.fk import fk_packed, joint_array, packed
from armlab.model import RobotModel
from armlab.spatial import rotation_angle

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


def _measured_errors(model: RobotModel, q: FloatArray, T_target: FloatArray,
                     orientation: bool) -> tuple[float, float]:
    """Position and rotation error at ``q``, measured afresh (the rotation angle between
    the reached and the target orientation)."""
    T = fk_packed(packed(model), q)
    pos = float(np.linalg.norm(T[:3, 3] - T_target[:3, 3]))
    ori = float(rotation_angle(T[:3, :3], T_target[:3, :3])) if orientation else 0.0
    return pos, ori


def solve_numeric(model: RobotModel, T_world_tool: ArrayLike, q0: ArrayLike | None = None,
                  *, orientation: bool = True, tol_position: float = 1e-10,
                  tol_orientation: float = 1e-9, max_iterations: int = 30,
                  restarts: int = 20, seed: int = 0, length_scale: float = 0.2
                  ) -> NumericIKResult:
    """Solve one target ``(4, 4)``; see the module doc. ``orientation=False`` solves for
    the position alone. ``length_scale`` (m) weighs rotation against position in the
    step (not in the success test)."""
    T_target = np.ascontiguousarray(T_world_tool, dtype=float)
    if T_target.shape != (4, 4) or not np.all(np.isfinite(T_target)):
        raise InputError(f"{model.name}: the numeric IK takes one finite 4×4 target, got "
                         f"shape {T_target.shape}")
    kin = packed(model)
    lower = np.ascontiguousarray(model.lower)
    upper = np.ascontiguousarray(model.upper)
    start = model.home if q0 is None else joint_array(model, q0, "q0")
    rng = np.random.default_rng(seed)
    w = np.array([1.0, 1.0, 1.0] + [length_scale**2 if orientation else 0.0] * 3)
    best: tuple[float, FloatArray] | None = None
    total = 0
    q = np.empty(model.n)
    for attempt in range(restarts + 1):
        q_start = np.array(start, dtype=float) if attempt == 0 else rng.uniform(lower, upper)
        pos, ori, iters = descend(q_start, T_target, kin.params, kin.base, kin.tool, lower,
                                  upper, w, orientation, tol_position, tol_orientation,
                                  max_iterations, q)
        total += iters
        score = pos + length_scale * ori
        if best is None or score < best[0]:
            best = (score, q.copy())
        if pos < tol_position and ori < tol_orientation:
            break
    assert best is not None
    q_best = best[1]
    pos, ori = _measured_errors(model, q_best, T_target, orientation)
    success = pos < tol_position and ori < tol_orientation
    return NumericIKResult(q_best, success, pos, ori, total, attempt)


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

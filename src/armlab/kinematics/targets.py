"""Targets: poses from position + roll-pitch-yaw, and the automatic orientation.

The automatic orientation (CLI and GUI "automatic"): the tool's approach axis (z)
pointing down; for the SCARA, whose tool axis is vertical by construction, yaw 0 (the
base's axes, turned down by each row with α = 180°). The roll about the approach axis
is not part of the request: :func:`automatic_orientation` draws it with x pointing
radially towards the base axis, and :func:`solve_automatic` leaves it free, keeping the
last (roll) joint at its ``q_near`` value where that joint turns about the approach axis
(the 4-DOF arm has no roll: it takes the nearest orientation it can).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armlab.errors import InputError
from armlab.kinematics.ik import closed_form_solver, family_of, limit_error, solve_ik
from armlab.model import RobotModel
from armlab.spatial import transform_from_pose

__all__ = ["automatic_orientation", "solve_automatic", "target_pose"]

FloatArray = NDArray[np.float64]


def automatic_orientation(model: RobotModel, position: ArrayLike) -> FloatArray:
    """Rotation ``(..., 3, 3)`` (world frame) for target positions ``(..., 3)`` (m)."""
    p = np.asarray(position, dtype=float)
    if p.shape[-1:] != (3,):
        raise InputError(f"position must have shape (..., 3), got {p.shape}")
    R = np.zeros((*p.shape[:-1], 3, 3))
    if family_of(model) == "scara":
        R[...] = _scara_rotation(model)
        return R
    azimuth = np.arctan2(p[..., 1], p[..., 0])
    azimuth = np.where(np.hypot(p[..., 0], p[..., 1]) < 1e-12, 0.0, azimuth)
    x = -np.stack([np.cos(azimuth), np.sin(azimuth), np.zeros_like(azimuth)], axis=-1)
    z = np.broadcast_to(np.array([0.0, 0.0, -1.0]), x.shape)
    R[..., :, 0] = x
    R[..., :, 1] = np.cross(z, x)
    R[..., :, 2] = z
    return R


def _scara_rotation(model: RobotModel) -> FloatArray:
    """The SCARA's tool rotation at yaw 0: the base's, turned RotX(π) for every row with
    α = π (its later axes point down), then the tool's."""
    flip = np.prod([1.0 if np.cos(j.dh.alpha) > 0.0 else -1.0 for j in model.joints])
    turned: FloatArray = model.base[:3, :3] @ np.diag([1.0, flip, flip]) @ model.tool[:3, :3]
    return turned


def target_pose(model: RobotModel, xyz: ArrayLike, rpy: ArrayLike | None = None
                ) -> FloatArray:
    """``T_world_tool (..., 4, 4)`` from a position (m) and roll-pitch-yaw (rad), or the
    automatic orientation when ``rpy`` is None."""
    xyz = np.asarray(xyz, dtype=float)
    if rpy is None:
        return transform_from_pose(xyz, R=automatic_orientation(model, xyz))
    return transform_from_pose(xyz, rpy=rpy)


def roll_is_last_joint(model: RobotModel) -> bool:
    """True when the last joint is revolute and turns about the tool's approach axis (its
    z, on the joint's axis: the last row's a = 0 and α = 0° or 180°)."""
    last = model.joints[-1]
    return (not last.prismatic and abs(model.tool[2, 2] - 1.0) < 1e-12
            and abs(model.tool[0, 3]) < 1e-12 and abs(model.tool[1, 3]) < 1e-12
            and abs(last.dh.a) < 1e-12 and abs(math.sin(last.dh.alpha)) < 1e-12)


def solve_automatic(model: RobotModel, xyz: ArrayLike, q_near: ArrayLike | None = None
                    ) -> FloatArray:
    """IK for a position alone ``(3,)`` (m) with the automatic orientation; ``(n,)``.

    Raises the closed-form solver's typed errors, like :func:`~armlab.kinematics.solve_ik`.
    """
    T = target_pose(model, xyz)
    # the SCARA's yaw is part of the request; the 4-DOF arm's last joint is its pitch
    if family_of(model) in ("scara", "anthropomorphic4") or not roll_is_last_joint(model):
        return np.asarray(solve_ik(model, T, q_near=q_near))
    near = model.home if q_near is None else np.asarray(q_near, dtype=float)
    solutions = solve_ik(model, T, all=True)
    q = solutions.q.copy()
    q[:, -1] = np.clip(near[-1], model.lower[-1], model.upper[-1])
    within = model.within_limits(q)
    if not np.any(within):
        solver = closed_form_solver(model)
        full = np.full((len(solver.branches), model.n), np.nan)
        ok = np.zeros(len(solver.branches), dtype=bool)
        for row, label in zip(q, solutions.branches, strict=True):
            index = solver.branches.index(label)
            full[index] = row
            ok[index] = True
        raise limit_error(solver, full, ok, None)
    cost = np.sum(((q - near) / (model.upper - model.lower)) ** 2, axis=-1)
    cost[~within] = np.inf
    return np.asarray(q[int(np.argmin(cost))])

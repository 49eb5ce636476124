"""Geometric Jacobian, manipulability and the singularity report.

``jacobian(model, q, frame="world")`` is ``(..., 6, n)``: rows (v, ω), the tool origin's
linear velocity and the tool's angular velocity per unit joint velocity, expressed in the
world frame (the one ``fk`` returns poses in), with ``frame="base"`` in the arm's base
frame 0 (the world frame rotated by the model's base transform ``T_world_0``), with
``frame="tool"`` in the tool frame. Revolute column j:
``[z_j × (p_tool − p_j), z_j]``; prismatic: ``[z_j, 0]``; both times the joint's sign
(z_j, p_j: axis and origin of the frame before row j).
"""

from __future__ import annotations

from typing import Literal, get_args

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armlab.errors import InputError
from armlab.kinematics.fk import fk_packed, packed
from armlab.model import RobotModel

__all__ = ["Frame", "jacobian", "jacobian_from_frames", "manipulability"]

FloatArray = NDArray[np.float64]
Frame = Literal["world", "base", "tool"]


def jacobian(model: RobotModel, q: ArrayLike, frame: Frame = "world") -> FloatArray:
    """Geometric Jacobian ``(..., 6, n)`` at ``q (..., n)``; see the module doc."""
    frames = fk_packed(packed(model), q, frames=True)
    return jacobian_from_frames(model, frames, frame)


def jacobian_from_frames(model: RobotModel, frames: FloatArray,
                         frame: Frame = "world") -> FloatArray:
    """The Jacobian from ``frames (..., n + 2, 4, 4)`` as ``fk(q, frames=True)`` gives."""
    if frame not in get_args(Frame):
        raise InputError(f"frame must be one of {', '.join(map(repr, get_args(Frame)))}, "
                         f"got {frame!r}")
    n = model.n
    dh = model.dh_table
    z = frames[..., :n, :3, 2]
    p = frames[..., :n, :3, 3]
    p_tool = frames[..., n + 1, None, :3, 3]
    prismatic = dh.prismatic[:, None]
    linear = np.where(prismatic, z, np.cross(z, p_tool - p))
    angular = np.where(prismatic, 0.0, z)
    J = np.concatenate([linear, angular], axis=-1) * dh.sign[:, None]   # (..., n, 6)
    J = np.swapaxes(J, -1, -2)
    if frame != "world":
        Rt = np.swapaxes(frames[..., n + 1 if frame == "tool" else 0, :3, :3], -1, -2)
        J = np.concatenate([Rt @ J[..., :3, :], Rt @ J[..., 3:, :]], axis=-2)
    return np.ascontiguousarray(J)


def manipulability(model: RobotModel, q: ArrayLike,
                   part: Literal["full", "translation", "rotation"] = "translation"
                   ) -> FloatArray:
    """Yoshikawa's measure, the product of the singular values of the Jacobian's rows
    ``part`` (= sqrt(det(J·Jᵀ)) when J has no more rows than columns), shape ``(...,)``.
    ``translation`` (m per unit) is the one to compare across arms; ``full`` mixes m and
    rad."""
    rows = {"full": slice(0, 6), "translation": slice(0, 3), "rotation": slice(3, 6)}
    if part not in rows:
        raise InputError(f"part must be one of {', '.join(rows)}, got {part!r}")
    J = jacobian(model, q)[..., rows[part], :]
    sv = np.linalg.svd(J, compute_uv=False)
    return np.asarray(np.prod(sv, axis=-1), dtype=float)

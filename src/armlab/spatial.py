"""Homogeneous transforms and pose conversions (a foundation module, below the model).

Orientation at the CLI/GUI edge is roll-pitch-yaw with ``R = Rz(yaw)·Ry(pitch)·Rx(roll)``
(fixed axes X, then Y, then Z), converted in closed form here (scipy's ``Rotation``, which
costs most of a second to import, is the independent implementation the tests check
these against). All functions are batch-first: leading dimensions pass through.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "GIMBAL_LOCK",
    "dh_transform",
    "invert_transform",
    "matrix_from_rpy",
    "pose_from_transform",
    "quaternion_from_matrix",
    "rotation_angle",
    "rpy_from_matrix",
    "transform_from_pose",
]

FloatArray = NDArray[np.float64]

#: |cos(pitch)| below which roll-pitch-yaw is at gimbal lock (roll and yaw share an axis)
GIMBAL_LOCK = 1e-7


def matrix_from_rpy(rpy: ArrayLike) -> FloatArray:
    """Rotation matrices ``(..., 3, 3)`` from roll-pitch-yaw ``(..., 3)`` in radians:
    ``Rz(yaw)·Ry(pitch)·Rx(roll)``."""
    rpy = np.asarray(rpy, dtype=float)
    cr, cp, cy = np.cos(rpy[..., 0]), np.cos(rpy[..., 1]), np.cos(rpy[..., 2])
    sr, sp, sy = np.sin(rpy[..., 0]), np.sin(rpy[..., 1]), np.sin(rpy[..., 2])
    R = np.empty((*rpy.shape[:-1], 3, 3))
    R[..., 0, 0] = cy * cp
    R[..., 0, 1] = cy * sp * sr - sy * cr
    R[..., 0, 2] = cy * sp * cr + sy * sr
    R[..., 1, 0] = sy * cp
    R[..., 1, 1] = sy * sp * sr + cy * cr
    R[..., 1, 2] = sy * sp * cr - cy * sr
    R[..., 2, 0] = -sp
    R[..., 2, 1] = cp * sr
    R[..., 2, 2] = cp * cr
    return R


def rpy_from_matrix(R: ArrayLike) -> FloatArray:
    """Roll-pitch-yaw ``(..., 3)`` (rad) of rotation matrices ``(..., 3, 3)``.

    Roll and yaw lie in [-π, π], pitch in [-π/2, π/2]; at gimbal lock (pitch = ±π/2,
    where only roll ∓ yaw is defined) yaw is 0, as scipy's ``Rotation.as_euler`` sets it.
    """
    R = np.asarray(R, dtype=float)
    cos_pitch = np.hypot(R[..., 0, 0], R[..., 1, 0])
    pitch = np.arctan2(-R[..., 2, 0], cos_pitch)
    locked = cos_pitch < GIMBAL_LOCK
    # locked: R = Ry(±π/2)·Rx(roll), whose middle row is (0, cos roll, -sin roll)
    roll = np.where(locked, np.arctan2(-R[..., 1, 2], R[..., 1, 1]),
                    np.arctan2(R[..., 2, 1], R[..., 2, 2]))
    yaw = np.where(locked, 0.0, np.arctan2(R[..., 1, 0], R[..., 0, 0]))
    return np.stack([roll, pitch, yaw], axis=-1) + 0.0     # + 0.0: no signed zeros


def transform_from_pose(xyz: ArrayLike, rpy: ArrayLike | None = None,
                        R: ArrayLike | None = None) -> FloatArray:
    """``T (..., 4, 4)`` from a position ``(..., 3)`` and roll-pitch-yaw or a rotation."""
    xyz = np.asarray(xyz, dtype=float)
    T = np.zeros((*xyz.shape[:-1], 4, 4))
    if R is None:
        R = np.eye(3) if rpy is None else matrix_from_rpy(rpy)
    T[..., :3, :3] = R
    T[..., :3, 3] = xyz
    T[..., 3, 3] = 1.0
    return T


def pose_from_transform(T: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """``(xyz (..., 3), rpy (..., 3))`` of transforms ``(..., 4, 4)``."""
    T = np.asarray(T, dtype=float)
    return T[..., :3, 3].copy(), rpy_from_matrix(T[..., :3, :3])


def invert_transform(T: ArrayLike) -> FloatArray:
    """Inverse of rigid transforms ``(..., 4, 4)`` (transpose the rotation)."""
    T = np.asarray(T, dtype=float)
    out = np.zeros_like(T)
    Rt = np.swapaxes(T[..., :3, :3], -1, -2)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, T[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


def quaternion_from_matrix(R: ArrayLike) -> FloatArray:
    """Unit quaternions ``(..., 4)`` as ``(x, y, z, w)`` (ROS's order, scipy's
    ``as_quat``) of rotation matrices ``(..., 3, 3)``, with ``w ≥ 0``.

    Shepperd's method: of ``4w², 4x², 4y², 4z²`` (from the trace and the diagonal) take
    the largest, so the one division is by at least half the norm, and read the other
    three from the off-diagonal sums or differences."""
    R = np.asarray(R, dtype=float)
    m00, m11, m22 = R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]
    d21, d02, d10 = R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], \
        R[..., 1, 0] - R[..., 0, 1]
    s10, s02, s21 = R[..., 1, 0] + R[..., 0, 1], R[..., 0, 2] + R[..., 2, 0], \
        R[..., 2, 1] + R[..., 1, 2]
    squares = np.stack([1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22,
                        1 + m00 + m11 + m22], axis=-1)          # 4x², 4y², 4z², 4w²
    pick = np.argmax(squares, axis=-1)
    big = np.sqrt(np.maximum(np.take_along_axis(squares, pick[..., None], -1)[..., 0],
                             0.0))                               # 2·|that component|
    rows = np.stack([
        np.stack([big * big, s10, s02, d21], axis=-1),           # x largest: 4x·(x,y,z,w)
        np.stack([s10, big * big, s21, d02], axis=-1),
        np.stack([s02, s21, big * big, d10], axis=-1),
        np.stack([d21, d02, d10, big * big], axis=-1)], axis=-2)
    q = np.take_along_axis(rows, pick[..., None, None], -2)[..., 0, :] / (2.0 * big[..., None])
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    out: FloatArray = np.where(q[..., 3:4] < 0.0, -q, q)
    return out


def rotation_angle(R_a: ArrayLike, R_b: ArrayLike) -> FloatArray:
    """Angle (rad) of ``R_aᵀ·R_b``: the geodesic distance between rotations ``(..., 3, 3)``.

    From the axis-angle identities ``|sin θ| = ‖vee(E − Eᵀ)‖/2`` and ``cos θ = (tr E − 1)/2``,
    through atan2: accurate at 0 and at π alike."""
    R_a = np.asarray(R_a, dtype=float)
    R_b = np.asarray(R_b, dtype=float)
    E = np.swapaxes(R_a, -1, -2) @ R_b
    s = 0.5 * np.sqrt((E[..., 2, 1] - E[..., 1, 2]) ** 2 + (E[..., 0, 2] - E[..., 2, 0]) ** 2
                      + (E[..., 1, 0] - E[..., 0, 1]) ** 2)
    c = 0.5 * (E[..., 0, 0] + E[..., 1, 1] + E[..., 2, 2] - 1.0)
    return np.asarray(np.arctan2(s, c), dtype=float)


def dh_transform(d: ArrayLike, theta: ArrayLike, a: ArrayLike, alpha: ArrayLike) -> FloatArray:
    """The standard DH transform ``TransZ(d)·RotZ(θ)·TransX(a)·RotX(α)``, ``(..., 4, 4)``.

    The plain reference the fast kernels are tested against.
    """
    d, theta, a, alpha = np.broadcast_arrays(*(np.asarray(v, dtype=float)
                                               for v in (d, theta, a, alpha)))
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(alpha), np.sin(alpha)
    T = np.zeros((*d.shape, 4, 4))
    T[..., 0, 0] = ct
    T[..., 0, 1] = -st * ca
    T[..., 0, 2] = st * sa
    T[..., 0, 3] = a * ct
    T[..., 1, 0] = st
    T[..., 1, 1] = ct * ca
    T[..., 1, 2] = -ct * sa
    T[..., 1, 3] = a * st
    T[..., 2, 1] = sa
    T[..., 2, 2] = ca
    T[..., 2, 3] = d
    T[..., 3, 3] = 1.0
    return T

"""Closed-form IK of the anthropomorphic family (5 revolute joints), compiled.

DH shape (d, a, α): (l1, 0, 90°), (0, l2, 0), (0, l3, 0), (0, 0, 90°), (l4, 0, 0).
The approach axis z5 = (c1·sin φ234, s1·sin φ234, −cos φ234) lies in the vertical plane
of azimuth φ1, and so do the wrist and the tool point: a requested approach axis is
projected onto the vertical plane through the target point (position stays exact), the
wrist point is Pm = P − l4·a', θ1, θ2, θ3 follow by decoupling (two shoulder × two elbow
branches), θ4 from φ234, and the roll θ5 is the rotation about a' that minimises the
remaining orientation error; that error is reported, never dropped.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from armlab.kinematics._ik_common import (
    REACHABLE,
    SINGULAR_TOL,
    chain_rotation,
    drive,
    match_template,
    planar_2r,
    reach_status,
    rotation_angle_of,
    rotz_t_times,
)
from armlab.kinematics.kernels import OFFSET, SIGN, A, D, kernel, sincos
from armlab.model import RobotModel

FloatArray = NDArray[np.float64]
HALF_PI = 0.5 * math.pi

#: branch b = 2·shoulder + elbow; "front" is the document's θ1 = atan2(−Pm_y, −Pm_x)
BRANCHES = ("front/up", "front/down", "back/up", "back/down")
TEMPLATE = ((None, 0.0, HALF_PI), (0.0, None, 0.0), (0.0, None, 0.0), (0.0, 0.0, HALF_PI),
            (None, 0.0, 0.0))
POINT = "wrist point"


def geometry(model: RobotModel) -> FloatArray:
    """The family's geometry for the kernel; raises ShapeError unless the DH table is of
    this family's shape (here: exactly :data:`TEMPLATE`)."""
    match_template(model.joints, TEMPLATE)
    return np.zeros(1)


def reach(P: FloatArray, G: FloatArray) -> tuple[float, float]:
    l2, l3 = P[A, 1], P[A, 2]
    return abs(l2 - l3), l2 + l3


@kernel(cache=True)
def solve(T: FloatArray, P: FloatArray, G: FloatArray, Binv: FloatArray, Tinv: FloatArray,
          lower: FloatArray, upper: FloatArray, tol: float, q_near: FloatArray,
          q_out: FloatArray, ok: NDArray[np.bool_], within: NDArray[np.bool_],
          singular: NDArray[np.bool_], ori: FloatArray, status: NDArray[np.int64],
          dist: FloatArray, best: NDArray[np.int64]) -> None:
    """The closed-form IK of every target: :func:`~armlab.kinematics._ik_common.drive`
    with this family's branches."""
    drive(_branches, np.empty((4, 5)), T, P, G, Binv, Tinv, lower, upper, tol, q_near, q_out,
          ok, within, singular, ori, status, dist, best)


@kernel(cache=True, inline="always")
def _branches(M: FloatArray, P: FloatArray, G: FloatArray, finite: bool, qn: FloatArray,
              phi: FloatArray,
              ok: NDArray[np.bool_], singular: NDArray[np.bool_], ori: FloatArray,
              W: FloatArray) -> tuple[int, float]:
    """Every branch of one target M (the flange in frame 0) into phi, ok, singular, ori;
    returns (reach status, distance of the reach point). ``W`` is 3×3 scratch."""
    l1, l2, l3, l4 = P[D, 0], P[A, 1], P[A, 2], P[D, 4]
    R04 = W[0]
    Q = W[1]
    E = W[2]
    phi1_near = P[SIGN, 0] * qn[0] + P[OFFSET, 0]
    azimuth, ax, ay, az, plane_singular = _project_approach(M, phi1_near)
    wx = M[0, 3] - l4 * ax
    wy = M[1, 3] - l4 * ay
    wz = M[2, 3] - l4 * az
    rho = math.hypot(wx, wy)
    h = wz - l1
    dist = math.hypot(rho, h)
    status = reach_status(finite, dist, l2, l3)
    if status != REACHABLE:
        return status, dist
    shoulder_singular = rho < SINGULAR_TOL
    # The document's θ1 = atan2(−Pm_y, −Pm_x) ("front": the arm reaches towards −x1).
    # The wrist point lies in the vertical plane through the target, so θ1 is that
    # plane's azimuth, or its opposite when the wrist is on the target's side: taken
    # from the azimuth it stays exact when the wrist is near the base axis.
    sa, ca = sincos(azimuth)
    phi1 = azimuth + math.pi if wx * ca + wy * sa >= 0.0 else azimuth
    for s in range(2):
        p1 = phi1 + s * math.pi
        s1, c1 = sincos(p1)
        r = c1 * wx + s1 * wy
        phi234 = math.atan2(c1 * ax + s1 * ay, -az)
        for e in range(2):
            b = 2 * s + e
            # elbow up: φ3 > 0 on the front shoulder (it reaches towards −x1)
            phi2, phi3, elbow_singular = planar_2r(r, h, l2, l3, 1.0 if s == e else -1.0)
            phi[b, 0] = p1
            phi[b, 1] = phi2
            phi[b, 2] = phi3
            phi[b, 3] = phi234 - phi2 - phi3
            chain_rotation(P, phi[b], 4, R04)
            for i in range(3):   # Q = R04ᵀ · R
                for j in range(3):
                    Q[i, j] = R04[0, i] * M[0, j] + R04[1, i] * M[1, j] + R04[2, i] * M[
                        2, j]
            # the roll about z4 = a' that maximises tr(RotZ(φ5)ᵀ·Q), i.e. minimises
            # the angle of the rest
            phi[b, 4] = math.atan2(Q[1, 0] - Q[0, 1], Q[0, 0] + Q[1, 1])
            rotz_t_times(phi[b, 4], Q, E)
            ori[b] = rotation_angle_of(E)
            ok[b] = True
            singular[b] = shoulder_singular or elbow_singular or plane_singular
    return REACHABLE, dist


@kernel(cache=True, inline="always")
def _project_approach(M: FloatArray, phi1_near: float
                      ) -> tuple[float, float, float, float, bool]:
    """The requested approach axis projected onto the vertical plane through the target
    point (through the approach axis itself when the point is on the base axis). An axis
    normal to that plane has no projection: the automatic one (down) is used and flagged.
    Returns (plane azimuth, a'x, a'y, a'z, flagged)."""
    px, py = M[0, 3], M[1, 3]
    ax, ay, az = M[0, 2], M[1, 2], M[2, 2]
    if math.hypot(px, py) > SINGULAR_TOL:
        azimuth = math.atan2(py, px)
    elif math.hypot(ax, ay) > SINGULAR_TOL:
        azimuth = math.atan2(ay, ax)
    else:
        azimuth = phi1_near - math.pi   # keep θ1 at its q_near value
    nx = -math.sin(azimuth)
    ny = math.cos(azimuth)
    dot = ax * nx + ay * ny
    ax -= dot * nx
    ay -= dot * ny
    norm = math.sqrt(ax * ax + ay * ay + az * az)
    if norm < 1e-9:
        return azimuth, 0.0, 0.0, -1.0, True
    return azimuth, ax / norm, ay / norm, az / norm, False


__all__ = ["BRANCHES", "POINT", "TEMPLATE", "geometry", "reach", "solve"]

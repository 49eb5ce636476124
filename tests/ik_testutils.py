"""The one judge of a closed-form IK family on an arm: random configurations inside the
limits, their FK as targets, and every solution the family returns checked against the
target (1e-9 m, 1e-9 rad) and against the configuration that generated it (found again,
the free joint of a flagged singular one excepted).

Every family's tests call :func:`check_solution_sets`, so every family is judged by the
same rule; a test adds what only its family knows (how many branches, the Toolbox's
``ikine_a``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from armlab.kinematics import solve_ik
from armlab.kinematics.fk import forward_kinematics
from armlab.kinematics.ik import IKSolutions
from armlab.model import RobotModel

FloatArray = NDArray[np.float64]

#: every returned solution reproduces its target within these (m, rad)
POSITION_TOL = 1e-9
ROTATION_TOL = 1e-9
#: the generating configuration is among the solutions within this (rad or m per joint)
FOUND_TOL = 1e-6


def random_configurations(model: RobotModel, count: int, seed: int) -> FloatArray:
    """``(count, n)`` joint values uniform inside the limits (a revolute range wider than a
    turn is drawn within (−π, π] of its middle, where every angle is met once)."""
    rng = np.random.default_rng(seed)
    lo, hi = model.lower.copy(), model.upper.copy()
    for i, joint in enumerate(model.joints):
        if not joint.prismatic and hi[i] - lo[i] > 2 * np.pi:
            mid = 0.5 * (lo[i] + hi[i])
            lo[i], hi[i] = mid - np.pi + 1e-9, mid + np.pi
    return lo + rng.random((count, model.n)) * (hi - lo)


def pose_errors(model: RobotModel, q: FloatArray, T: FloatArray) -> tuple[FloatArray,
                                                                          FloatArray]:
    """Position (m) and rotation (rad) error of FK(q ``(..., n)``) from T ``(..., 4, 4)``."""
    F = forward_kinematics(model, q)
    position = np.linalg.norm(F[..., :3, 3] - T[..., :3, 3], axis=-1)
    R = np.swapaxes(F[..., :3, :3], -1, -2) @ T[..., :3, :3]
    axial = np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0],
                      R[..., 1, 0] - R[..., 0, 1]], axis=-1)
    rotation = np.arctan2(0.5 * np.linalg.norm(axial, axis=-1),
                          0.5 * (np.trace(R, axis1=-2, axis2=-1) - 1.0))
    return position, rotation


def joint_distance(model: RobotModel, a: FloatArray, b: FloatArray) -> FloatArray:
    """Per-joint distance ``(..., n)``: revolute joints modulo a turn."""
    d = a - b
    revolute = ~np.array(model.prismatic)
    d[..., revolute] = np.angle(np.exp(1j * d[..., revolute]))
    return np.abs(d)


@dataclass(frozen=True)
class Judgement:
    """What :func:`check_solution_sets` found, per target."""

    solutions: IKSolutions
    count: NDArray[np.int64]          # (N,) solutions returned
    worst_position: float             # m, over every returned solution
    worst_rotation: float             # rad
    found: NDArray[np.bool_]          # (N,) the generating configuration is among them
    singular: NDArray[np.bool_]       # (N,) some solution is flagged singular


def check_solution_sets(model: RobotModel, q: FloatArray, *,
                        position_tol: float = POSITION_TOL,
                        rotation_tol: float = ROTATION_TOL) -> Judgement:
    """Solve FK(q) for every row of ``q (N, n)`` with every branch and assert the family's
    contract: each target reachable, every returned solution reproducing it, the
    generating configuration found again unless the target is flagged singular (there the
    free joint is taken from ``q_near``; it must still reproduce the target)."""
    T = forward_kinematics(model, q)
    s = solve_ik(model, T, all=True)
    assert np.all(s.status == 0), f"{model.name}: unreachable: {np.flatnonzero(s.status)}"
    valid = s.valid
    assert valid.any(axis=1).all(), f"{model.name}: no solution for targets " \
        f"{np.flatnonzero(~valid.any(axis=1))[:10]}"
    position, rotation = pose_errors(model, np.where(valid[..., None], s.q, 0.0),
                                     np.broadcast_to(T[:, None], (*valid.shape, 4, 4)))
    position, rotation = np.where(valid, position, 0.0), np.where(valid, rotation, 0.0)
    worst_p, worst_r = float(position.max()), float(rotation.max())
    k = np.unravel_index(int(np.argmax(position)), position.shape)
    assert worst_p <= position_tol, (f"{model.name}: target {k[0]} branch "
                                     f"{s.branches[k[1]]} off by {worst_p:.3g} m; "
                                     f"q = {q[k[0]].tolist()}")
    k = np.unravel_index(int(np.argmax(rotation)), rotation.shape)
    assert worst_r <= rotation_tol, (f"{model.name}: target {k[0]} branch "
                                     f"{s.branches[k[1]]} off by {worst_r:.3g} rad; "
                                     f"q = {q[k[0]].tolist()}")
    distance = joint_distance(model, np.where(valid[..., None], s.q, 0.0),
                              np.broadcast_to(q[:, None], s.q.shape)).max(axis=-1)
    found = (np.where(valid, distance, np.inf) <= FOUND_TOL).any(axis=1)
    singular = (s.singular & valid).any(axis=1)
    missing = np.flatnonzero(~found & ~singular)
    assert missing.size == 0, (f"{model.name}: the generating configuration is not among "
                               f"the solutions of {missing.size} targets, e.g. q = "
                               f"{q[missing[0]].tolist()}")
    return Judgement(s, valid.sum(axis=1), worst_p, worst_r, found, singular)

"""Lagrange-Euler dynamics, numerically, as the founding document computes them.

The plain reference the fast Newton-Euler (:mod:`armlab.dynamics.rnea`) is checked
against: batched numpy, every quantity of the document's steps L-E 1..10 (the founding
document) formed explicitly, clarity over speed.

Conventions (the founding document): ``τ = D(q)·q̈ + H(q, q̇) + C(q)``, C the torque that holds
the arm still against gravity (C = ∂V/∂q), gravity ``g`` along −z of the world frame.
``0A_i`` is the world frame of link i, the model's base transform first
(``model.base · A_1 ⋯ A_i``); ``(j−1)A_i = A_j ⋯ A_i``. Joint values enter the DH rows as
``sign·q + offset``, so the derivative generator ``Q_j`` carries the factor ``sign_j``
and every quantity is per unit of the joint variable q.

Shapes, with ``n`` joints and any leading shape ``...`` (``q (n,)`` gives none):
``D (..., n, n)``, ``H (..., n)``, ``C (..., n)``, ``τ (..., n)``. Internally the
states are flattened to a batch ``N`` and processed in chunks, the largest array being
``U_ijk (N, n, n, n, 4, 4)``. It shares nothing with the Newton-Euler kernels but the
model, the inertial data (:mod:`armlab.dynamics.inertia`) and the default g.

The armature (``RobotModel.armature``) is part of the model here as everywhere: D gets
``diag(armature)`` and τ ``armature · q̈`` unless called with ``armature=False`` (the
document's links alone).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armlab.dynamics._inputs import joint_states, not_finite
from armlab.dynamics.inertia import link_inertia, pseudo_inertia
from armlab.dynamics.rnea import G
from armlab.errors import InputError
from armlab.model import RobotModel
from armlab.spatial import dh_transform

__all__ = ["lagrange_euler", "lagrange_terms"]

FloatArray = NDArray[np.float64]

# states per chunk: bounds the U_ijk array to a few MB for a 6-joint arm
_CHUNK = 128

# derivative generators of the DH row's variable: ∂A/∂θ = Q_R·A, ∂A/∂d = Q_P·A
_Q_REVOLUTE = np.array([[0.0, -1.0, 0.0, 0.0],
                        [1.0, 0.0, 0.0, 0.0],
                        [0.0, 0.0, 0.0, 0.0],
                        [0.0, 0.0, 0.0, 0.0]])
_Q_PRISMATIC = np.zeros((4, 4))
_Q_PRISMATIC[2, 3] = 1.0


def lagrange_euler(model: RobotModel, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike, *,
                   gravity: float = G, payload: float = 0.0, armature: bool = True
                   ) -> FloatArray:
    """Joint torques ``τ = D q̈ + H + C`` (L-E step 10), shape ``(..., n)``.

    ``q (..., n)`` rad (m for a prismatic joint), ``qd`` rad/s (m/s), ``qdd`` rad/s²
    (m/s²), broadcast against each other; ``gravity`` m/s² along −z of the world frame;
    ``payload`` kg, a point mass at the tool origin lumped into the last link.
    Returns N·m (N for a prismatic joint); with the armature unless ``armature=False``.
    """
    names = ("q", "qd", "qdd")
    lead, (fq, fqd, fqdd) = joint_states(model, names, q, qd, qdd)
    _check_finite(model, names, fq, fqd, fqdd)
    D, H, C = _terms(model, fq, fqd, gravity, payload, armature)
    tau = np.einsum("kij,kj->ki", D, fqdd) + H + C          # L-E 10
    return np.asarray(tau.reshape(*lead, model.n), dtype=float)


def lagrange_terms(model: RobotModel, q: ArrayLike, qd: ArrayLike, *, gravity: float = G,
                   payload: float = 0.0, armature: bool = True
                   ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The document's ``(D, H, C)`` at ``(q, q̇)``: shapes ``(..., n, n)``, ``(..., n)``,
    ``(..., n)``.

    ``D`` (L-E 6) the inertia matrix, kg·m² (kg in a prismatic row and column, kg·m
    where a revolute and a prismatic joint meet), the armature on its diagonal unless
    ``armature=False``; ``H`` (L-E 7, 8) the centrifugal and
    Coriolis torques and ``C`` (L-E 9) the torques that hold the arm against gravity, both
    N·m (N for a prismatic joint). Units of the inputs as :func:`lagrange_euler`.
    """
    lead, (fq, fqd) = joint_states(model, ("q", "qd"), q, qd)
    _check_finite(model, ("q", "qd"), fq, fqd)
    D, H, C = _terms(model, fq, fqd, gravity, payload, armature)
    n = model.n
    return D.reshape(*lead, n, n), H.reshape(*lead, n), C.reshape(*lead, n)


def _check_finite(model: RobotModel, names: tuple[str, ...], *arrays: FloatArray) -> None:
    if not all(np.isfinite(a).all() for a in arrays):
        raise not_finite(model, names, *arrays)


def _terms(model: RobotModel, q: FloatArray, qd: FloatArray, gravity: float,
           payload: float, armature: bool) -> tuple[FloatArray, FloatArray, FloatArray]:
    """D ``(N, n, n)``, H ``(N, n)``, C ``(N, n)`` for flat ``q``, ``qd`` ``(N, n)``."""
    if not np.isfinite(gravity):
        raise InputError(f"gravity must be a finite acceleration in m/s², got {gravity!r}")
    links = link_inertia(model, payload)      # InputError for a bad payload
    J = pseudo_inertia(links)                 # L-E 5: (n, 4, 4), link frames
    # m_j · r̄_j, the homogeneous first moment of link j in its own frame (L-E 9)
    m_r = links.mass[:, None] * np.concatenate([links.com, np.ones((model.n, 1))], axis=1)
    g = np.array([0.0, 0.0, -gravity, 0.0])   # L-E 9: g in the world (base) frame
    N, n = q.shape
    D, H, C = np.empty((N, n, n)), np.empty((N, n)), np.empty((N, n))
    for s in range(0, N, _CHUNK):
        part = slice(s, s + _CHUNK)
        U, U3 = _derivatives(model, q[part])
        D[part] = np.einsum("xkjab,kbc,xkiac->xij", U, J, U, optimize=True)     # L-E 6
        h = np.einsum("xjkmab,jbc,xjiac->xikm", U3, J, U, optimize=True)        # L-E 7
        H[part] = np.einsum("xikm,xk,xm->xi", h, qd[part], qd[part])            # L-E 8
        C[part] = -np.einsum("a,xjiab,jb->xi", g, U, m_r)                       # L-E 9
    if armature:
        D += np.diag(model.armature)
    return D, H, C


def _derivatives(model: RobotModel, q: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``U (N, n, n, 4, 4)`` and ``U3 (N, n, n, n, 4, 4)`` at ``q (N, n)`` (L-E 3, 4).

    Indices are 0-based joint/link numbers: ``U[:, i, j] = ∂(0A_i)/∂q_j`` and
    ``U3[:, i, j, k] = ∂U_ij/∂q_k``, zero where a derivative index exceeds i. Since
    ``U_ij = 0 for j > i``, the sums of L-E 6, 7 and 9 may run over every link: the
    document's lower limit ``max(i, j, …)`` is where the nonzero terms start.
    """
    A = _dh_matrices(model, q)                       # L-E 1
    rel = _chains(A)                                 # (j−1)A_i
    world = model.base @ rel[:, 0]                   # L-E 2: 0A_i, world frame
    Q = _generators(model)
    N, n = q.shape
    U = np.zeros((N, n, n, 4, 4))
    U3 = np.zeros((N, n, n, n, 4, 4))
    # frame indices: joint j moves frame j (its row's input) into link j's frame j + 1
    for i in range(n):
        for j in range(i + 1):
            # L-E 3: U_ij = 0A_{j−1} Q_j (j−1)A_i
            U[:, i, j] = world[:, j] @ Q[j] @ rel[:, j, i + 1]
            for k in range(j + 1):
                # L-E 4, k ≤ j ≤ i: U_ijk = 0A_{k−1} Q_k (k−1)A_{j−1} Q_j (j−1)A_i
                U3[:, i, j, k] = (world[:, k] @ Q[k] @ rel[:, k, j] @ Q[j]
                                  @ rel[:, j, i + 1])
                U3[:, i, k, j] = U3[:, i, j, k]      # ∂²/∂q_j∂q_k commute
    return U, U3


def _dh_matrices(model: RobotModel, q: FloatArray) -> FloatArray:
    """``A (N, n, 4, 4)``: row i's DH transform at ``q (N, n)`` (L-E 1)."""
    dh = model.dh_table
    value = dh.sign * q + dh.offset
    d = np.where(dh.prismatic, value, dh.d)
    theta = np.where(dh.prismatic, dh.theta, value)
    return dh_transform(d, theta, dh.a, dh.alpha)


def _chains(A: FloatArray) -> FloatArray:
    """``T (N, n + 1, n + 1, 4, 4)`` with ``T[:, j, i] = jA_i = A_{j+1} ⋯ A_i`` for
    ``j ≤ i`` (identity for i = j), the transform from frame j to frame i of the chain
    alone (no base transform). Entries with ``j > i`` are unused (zero)."""
    N, n = A.shape[:2]
    T = np.zeros((N, n + 1, n + 1, 4, 4))
    for j in range(n + 1):
        T[:, j, j] = np.eye(4)
        for i in range(j + 1, n + 1):
            T[:, j, i] = T[:, j, i - 1] @ A[:, i - 1]
    return T


def _generators(model: RobotModel) -> FloatArray:
    """``Q (n, 4, 4)``: ``∂A_j/∂q_j = Q_j A_j``, the joint's generator times its sign
    (the chain-rule factor of ``sign·q + offset``)."""
    dh = model.dh_table
    Q = np.where(dh.prismatic[:, None, None], _Q_PRISMATIC, _Q_REVOLUTE)
    return np.asarray(Q * dh.sign[:, None, None], dtype=float)

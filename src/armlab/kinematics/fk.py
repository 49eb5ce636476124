"""Forward kinematics: batched, compiled, and a plain numpy reference to test it against.

``forward_kinematics(model, q)`` takes ``q (n,)`` or ``(..., n)`` in SI and returns
``T_world_tool (..., 4, 4)`` in metres. With ``frames=True`` it returns every frame,
``(..., n + 2, 4, 4)``: index 0 the base frame (``T_world_0``), 1..n the link frames
``T_world_i``, n + 1 the tool.

Kernels (:mod:`armlab.kinematics.kernels`): a scalar one for small batches (lowest call
overhead) and a blocked structure-of-arrays one for large batches, whose inner loops
LLVM vectorises (with the branch-free :func:`~armlab.kinematics.kernels.sincos`). Both
apply the same DH row.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armlab.errors import InputError
from armlab.kinematics.kernels import (
    COS_ALPHA,
    OFFSET,
    PRISMATIC,
    SIGN,
    SIN_ALPHA,
    SINCOS_MAX_ARG,
    THETA,
    Packed,
    apply_row,
    apply_row_soa,
    interpreting,
    joint_dh,
    kernel,
    mul_into,
    packed,
    sincos,
)
from armlab.kinematics.kernels import A as _A_ROW
from armlab.kinematics.kernels import D as _D_ROW
from armlab.model import RobotModel
from armlab.spatial import dh_transform

__all__ = ["fk_packed", "forward_kinematics", "forward_kinematics_reference", "joint_array",
           "packed"]

FloatArray = NDArray[np.float64]

_SMALL_BATCH = 16
_BLOCK = 256


def fk_packed(p: Packed, q: ArrayLike, frames: bool = False, out: FloatArray | None = None
              ) -> FloatArray:
    """:func:`forward_kinematics` of a packed model."""
    arr = np.asarray(q, dtype=np.float64)
    n = p.n
    if arr.ndim == 0 or arr.shape[-1] != n:
        raise InputError(f"{p.name}: q must have shape (n,) or (N, n) with n = {n}; "
                         f"got shape {arr.shape}")
    lead = arr.shape[:-1]
    flat = arr.reshape(-1, n)
    if not flat.flags.c_contiguous:
        flat = np.ascontiguousarray(flat)
    count = flat.shape[0]
    shape = (count, n + 2, 4, 4) if frames else (count, 4, 4)
    if out is None:
        out = np.empty(shape)
    else:
        want = (*lead, *shape[1:])
        if out.dtype != np.float64 or not out.flags.c_contiguous or out.shape != want:
            raise InputError(f"out must be a C-contiguous float64 array of shape {want}; "
                             f"got {out.dtype} {out.shape}")
        out = out.reshape(shape)   # a view: the kernel writes into the caller's array
    # the interpreter's math.cos raises on infinity where compiled code gives NaN
    finite = not interpreting() or bool(np.isfinite(flat).all())
    if not finite:
        pass
    elif frames:
        finite = _fk_frames(flat, p.params, p.base, p.tool, out)
    elif count < _SMALL_BATCH:
        finite = _fk_scalar(flat, p.params, p.base, p.tool, p.has_tool, out)
    else:
        finite = _fk_blocked(flat, p.params, p.base, p.tool, p.has_tool, out)
    if not finite:
        raise InputError(f"{p.name}: q contains NaN or infinite values")
    return out.reshape(*lead, *out.shape[1:])


def joint_array(model: RobotModel, q: ArrayLike, name: str = "q") -> FloatArray:
    """``q`` as a float array ``(..., n)``; a wrong last dimension or NaN is an InputError."""
    arr = np.asarray(q, dtype=np.float64)
    if arr.ndim == 0 or arr.shape[-1] != model.n:
        raise InputError(f"{model.name}: {name} must have shape (n,) or (N, n) with "
                         f"n = {model.n} ({', '.join(model.joint_names)}); got shape "
                         f"{arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{model.name}: {name} contains NaN or infinite values")
    return arr


def forward_kinematics(model: RobotModel, q: ArrayLike, frames: bool = False,
                       out: FloatArray | None = None) -> FloatArray:
    """``T_world_tool (..., 4, 4)`` for joints ``q (..., n)`` (rad, m); see module doc.

    ``out``: optional C-contiguous float64 array of the result's shape to write into
    (saves the allocation and page faults of a fresh result on large batches).
    """
    return fk_packed(packed(model), q, frames, out)


def forward_kinematics_reference(model: RobotModel, q: ArrayLike) -> FloatArray:
    """Plain numpy FK (one DH product per row, numpy's sin/cos), ``(..., 4, 4)``."""
    arr = joint_array(model, q)
    dh = model.dh_table
    value = dh.sign * arr + dh.offset
    d = np.where(dh.prismatic, value, dh.d)
    theta = np.where(dh.prismatic, dh.theta, value)
    T = np.broadcast_to(model.base, (*arr.shape[:-1], 4, 4)).copy()
    for i in range(model.n):
        T = T @ dh_transform(d[..., i], theta[..., i], dh.a[i], dh.alpha[i])
    return np.asarray(T @ model.tool, dtype=float)


@kernel(cache=True)
def _fk_scalar(q: FloatArray, P: FloatArray, base: FloatArray, tool: FloatArray,
               has_tool: bool, out: FloatArray) -> bool:
    M = np.empty((4, 4))
    finite = True
    for k in range(q.shape[0]):
        M[:] = base
        for i in range(q.shape[1]):
            finite &= math.isfinite(q[k, i])
            d, th = joint_dh(P, i, q[k, i])
            apply_row(M, P, i, d, math.cos(th), math.sin(th))
        if has_tool:
            mul_into(M, tool, out[k])
        else:
            out[k, :3, :] = M[:3, :]
            out[k, 3, 0] = 0.0
            out[k, 3, 1] = 0.0
            out[k, 3, 2] = 0.0
            out[k, 3, 3] = 1.0
    return finite


@kernel(cache=True)
def _fk_frames(q: FloatArray, P: FloatArray, base: FloatArray, tool: FloatArray,
               out: FloatArray) -> bool:
    M = np.empty((4, 4))
    n = q.shape[1]
    finite = True
    for k in range(q.shape[0]):
        M[:] = base
        out[k, 0] = base
        for i in range(n):
            finite &= math.isfinite(q[k, i])
            d, th = joint_dh(P, i, q[k, i])
            apply_row(M, P, i, d, math.cos(th), math.sin(th))
            out[k, i + 1] = M
            out[k, i + 1, 3, :3] = 0.0
            out[k, i + 1, 3, 3] = 1.0
        mul_into(M, tool, out[k, n + 1])
    return finite


@kernel(cache=True, fastmath={"contract"}, boundscheck=False)
def _fk_blocked(q: FloatArray, P: FloatArray, base: FloatArray, tool: FloatArray,
                has_tool: bool, out: FloatArray) -> bool:
    # Structure of arrays over a block of configurations: R[4*r + c, k] is entry (r, c)
    # of configuration k's running product; each inner loop runs over k and vectorises.
    # A block holding an argument the fast sincos does not cover (huge or not finite)
    # goes through the scalar kernel instead.
    N, n = q.shape
    finite = True
    R = np.empty((12, _BLOCK))
    ct = np.empty(_BLOCK)
    st = np.empty(_BLOCK)
    dv = np.empty(_BLOCK)
    for k0 in range(0, N, _BLOCK):
        m = min(_BLOCK, N - k0)
        covered = True
        for k in range(m):
            for i in range(n):
                covered &= abs(q[k0 + k, i]) <= SINCOS_MAX_ARG   # False for NaN too
        if not covered:
            finite &= _fk_scalar(q[k0:k0 + m], P, base, tool, has_tool, out[k0:k0 + m])
            continue
        for j in range(12):
            v = base[j // 4, j % 4]
            for k in range(m):
                R[j, k] = v
        for i in range(n):
            ca = P[COS_ALPHA, i]
            sa = P[SIN_ALPHA, i]
            a = P[_A_ROW, i]
            sg = P[SIGN, i]
            off = P[OFFSET, i]
            if P[PRISMATIC, i] != 0.0:
                c0 = math.cos(P[THETA, i])
                s0 = math.sin(P[THETA, i])
                for k in range(m):
                    ct[k] = c0
                    st[k] = s0
                    dv[k] = sg * q[k0 + k, i] + off
            else:
                d0 = P[_D_ROW, i]
                for k in range(m):
                    s, c = sincos(sg * q[k0 + k, i] + off)
                    st[k] = s
                    ct[k] = c
                    dv[k] = d0
            for k in range(m):
                apply_row_soa(R, 0, k, dv[k], ct[k], st[k], a, ca, sa)
        if has_tool:
            _apply_tool_soa(R, tool, m)
        for k in range(m):
            o = out[k0 + k]
            for j in range(12):
                o[j // 4, j % 4] = R[j, k]
            o[3, 0] = 0.0
            o[3, 1] = 0.0
            o[3, 2] = 0.0
            o[3, 3] = 1.0
    return finite


@kernel(cache=True, fastmath={"contract"}, boundscheck=False, inline="always")
def _apply_tool_soa(R: FloatArray, tool: FloatArray, m: int) -> None:
    for r in range(3):
        x0 = R[4 * r]
        x1 = R[4 * r + 1]
        x2 = R[4 * r + 2]
        x3 = R[4 * r + 3]
        for k in range(m):
            r0 = x0[k]
            r1 = x1[k]
            r2 = x2[k]
            r3 = x3[k]
            x0[k] = r0 * tool[0, 0] + r1 * tool[1, 0] + r2 * tool[2, 0]
            x1[k] = r0 * tool[0, 1] + r1 * tool[1, 1] + r2 * tool[2, 1]
            x2[k] = r0 * tool[0, 2] + r1 * tool[1, 2] + r2 * tool[2, 2]
            x3[k] = r0 * tool[0, 3] + r1 * tool[1, 3] + r2 * tool[2, 3] + r3

"""Forward kinematics: batched, compiled, and a plain numpy reference to test it against.

``forward_kinematics(model, q)`` takes ``q (n,)`` or ``(..., n)`` in SI and returns
``T_world_tool (..., 4, 4)`` in metres. With ``frames=True`` it returns every frame,
``(..., n + 2, 4, 4)``: index 0 the base frame (``T_world_0``), 1..n the link frames
``T_world_i``, n + 1 the tool.

Kernels: a scalar one for small batches (lowest call overhead) and a blocked
structure-of-arrays one for large batches, whose inner loops LLVM vectorises (with the
branch-free :func:`~armlab.kinematics._trig.sincos`). Both compute the same products.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from armlab.errors import InputError
from armlab.kinematics._trig import SINCOS_MAX_ARG, sincos
from armlab.model import RobotModel
from armlab.spatial import dh_transform, invert_transform

__all__ = ["forward_kinematics", "forward_kinematics_reference", "joint_array", "packed"]

FloatArray = NDArray[np.float64]

# rows of the packed parameter array
_D, _THETA, _A, _CA, _SA, _SIGN, _OFFSET, _PRISMATIC = range(8)
_SMALL_BATCH = 16
_BLOCK = 256


@dataclass(frozen=True, eq=False)
class Packed:
    """A model's kinematic data in the layout the kernels take (built once per model)."""

    params: FloatArray        # (8, n)
    base: FloatArray          # (4, 4)
    tool: FloatArray          # (4, 4)
    base_inv: FloatArray      # (4, 4)
    tool_inv: FloatArray      # (4, 4)
    has_tool: bool
    n: int
    name: str

    def fk(self, q: ArrayLike, frames: bool = False, out: FloatArray | None = None
           ) -> FloatArray:
        """See :func:`forward_kinematics`."""
        arr = np.asarray(q, dtype=np.float64)
        n = self.n
        if arr.ndim == 0 or arr.shape[-1] != n:
            raise InputError(f"{self.name}: q must have shape (n,) or (N, n) with n = {n}; "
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
        if frames:
            finite = _fk_frames(flat, self.params, self.base, self.tool, out)
        else:
            kernel = _fk_scalar if count < _SMALL_BATCH else _fk_blocked
            finite = kernel(flat, self.params, self.base, self.tool, self.has_tool, out)
        if not finite:
            raise InputError(f"{self.name}: q contains NaN or infinite values")
        return out.reshape(*lead, *out.shape[1:])


_PACKED: weakref.WeakKeyDictionary[RobotModel, Packed] = weakref.WeakKeyDictionary()


def packed(model: RobotModel) -> Packed:
    """The kernels' view of ``model`` (cached per model object)."""
    found = _PACKED.get(model)
    if found is None:
        dh = model.dh_table
        params = np.ascontiguousarray(np.stack([
            dh.d, dh.theta, dh.a, dh.cos_alpha, dh.sin_alpha, dh.sign, dh.offset,
            dh.prismatic.astype(float)]))
        base = np.ascontiguousarray(model.base)
        tool = np.ascontiguousarray(model.tool)
        found = Packed(params, base, tool, invert_transform(base), invert_transform(tool),
                       not np.array_equal(tool, np.eye(4)), model.n, model.name)
        _PACKED[model] = found
    return found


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
    return packed(model).fk(q, frames, out)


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


@nb.njit(cache=True, inline="always")
def _joint_dh(P: FloatArray, i: int, qi: float) -> tuple[float, float]:
    """(d, θ) of row i for joint value qi."""
    v = P[_SIGN, i] * qi + P[_OFFSET, i]
    if P[_PRISMATIC, i] != 0.0:
        return v, P[_THETA, i]
    return P[_D, i], v


@nb.njit(cache=True, inline="always")
def _apply_row(M: FloatArray, P: FloatArray, i: int, d: float, ct: float, st: float) -> None:
    """M[:3, :] ← M[:3, :] · A_i in place (A_i the DH transform of row i)."""
    ca = P[_CA, i]
    sa = P[_SA, i]
    a = P[_A, i]
    for r in range(3):
        m0 = M[r, 0]
        m1 = M[r, 1]
        m2 = M[r, 2]
        u = -m0 * st + m1 * ct
        n0 = m0 * ct + m1 * st
        M[r, 0] = n0
        M[r, 1] = u * ca + m2 * sa
        M[r, 2] = -u * sa + m2 * ca
        M[r, 3] = a * n0 + m2 * d + M[r, 3]


@nb.njit(cache=True, inline="always")
def _mul_into(A: FloatArray, B: FloatArray, out: FloatArray) -> None:
    """out[:3] = (A · B)[:3] for homogeneous A, B (last row of out set to 0 0 0 1)."""
    for r in range(3):
        for c in range(4):
            s = A[r, 0] * B[0, c] + A[r, 1] * B[1, c] + A[r, 2] * B[2, c]
            if c == 3:
                s += A[r, 3]
            out[r, c] = s
    out[3, 0] = 0.0
    out[3, 1] = 0.0
    out[3, 2] = 0.0
    out[3, 3] = 1.0


@nb.njit(cache=True)
def _fk_scalar(q: FloatArray, P: FloatArray, base: FloatArray, tool: FloatArray,
               has_tool: bool, out: FloatArray) -> bool:
    M = np.empty((4, 4))
    finite = True
    for k in range(q.shape[0]):
        M[:] = base
        for i in range(q.shape[1]):
            finite &= math.isfinite(q[k, i])
            d, th = _joint_dh(P, i, q[k, i])
            _apply_row(M, P, i, d, math.cos(th), math.sin(th))
        if has_tool:
            _mul_into(M, tool, out[k])
        else:
            out[k, :3, :] = M[:3, :]
            out[k, 3, 0] = 0.0
            out[k, 3, 1] = 0.0
            out[k, 3, 2] = 0.0
            out[k, 3, 3] = 1.0
    return finite


@nb.njit(cache=True)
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
            d, th = _joint_dh(P, i, q[k, i])
            _apply_row(M, P, i, d, math.cos(th), math.sin(th))
            out[k, i + 1] = M
            out[k, i + 1, 3, :3] = 0.0
            out[k, i + 1, 3, 3] = 1.0
        _mul_into(M, tool, out[k, n + 1])
    return finite


@nb.njit(cache=True, fastmath={"contract"}, boundscheck=False)
def _fk_blocked(q: FloatArray, P: FloatArray, base: FloatArray, tool: FloatArray,
                has_tool: bool, out: FloatArray) -> bool:
    # Structure of arrays over a block of configurations: R[4*r + c, k] is entry (r, c)
    # of configuration k's running product; each inner loop runs over k and vectorises.
    # A block holding an argument the fast sincos does not cover (huge or not finite) goes
    # through the scalar kernel instead.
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
            ca = P[_CA, i]
            sa = P[_SA, i]
            a = P[_A, i]
            sg = P[_SIGN, i]
            off = P[_OFFSET, i]
            if P[_PRISMATIC, i] != 0.0:
                c0 = math.cos(P[_THETA, i])
                s0 = math.sin(P[_THETA, i])
                for k in range(m):
                    ct[k] = c0
                    st[k] = s0
                    dv[k] = sg * q[k0 + k, i] + off
            else:
                d0 = P[_D, i]
                for k in range(m):
                    s, c = sincos(sg * q[k0 + k, i] + off)
                    st[k] = s
                    ct[k] = c
                    dv[k] = d0
            for r in range(3):
                x0 = R[4 * r]
                x1 = R[4 * r + 1]
                x2 = R[4 * r + 2]
                x3 = R[4 * r + 3]
                for k in range(m):
                    r0 = x0[k]
                    r1 = x1[k]
                    r2 = x2[k]
                    u = -r0 * st[k] + r1 * ct[k]
                    n0 = r0 * ct[k] + r1 * st[k]
                    x0[k] = n0
                    x1[k] = u * ca + r2 * sa
                    x2[k] = -u * sa + r2 * ca
                    x3[k] = a * n0 + r2 * dv[k] + x3[k]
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


@nb.njit(cache=True, fastmath={"contract"}, boundscheck=False)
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

"""Numeric inverse kinematics for any model: Levenberg-Marquardt with joint limits.

Each iteration solves ``(JᵀWJ + λ·(I + diag JᵀWJ)) Δq = JᵀW·e`` for the pose error
``e = (p_target − p, rotvec(R_target·Rᵀ))`` (world frame), projects ``q + Δq`` into the
limits (a joint whose range spans a turn wraps, others clip; a joint the step pushes
past the limit it sits on is held and the others re-solved) and keeps the step only if
the error falls, adapting λ. The first start is ``q0`` (default ``home``); a start that
does not converge is followed by up to ``restarts`` more from a deterministic
quasi-random sequence that covers the joint box evenly (the same for every target, so a
target's answer does not depend on the batch it is in). Every target of a batch
``(N, 4, 4)`` is solved in one compiled call.

Success means the position error is below ``tol_position`` (m), the orientation error
below ``tol_orientation`` (rad) and ``q`` within the limits, all measured afresh at the
returned ``q``; anything else is a failure that reports the errors it reached, never a
success.
"""

from __future__ import annotations

import functools
import math
import weakref
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armlab.errors import InputError, NumericIKError
from armlab.kinematics._lm import reached_errors, solve_batch
from armlab.kinematics.fk import fk_packed, joint_array, packed
from armlab.model import RobotModel

__all__ = ["NumericIKBatch", "NumericIKResult", "solve_numeric", "solve_numeric_batch",
           "solve_numeric_or_raise"]

FloatArray = NDArray[np.float64]

#: the defaults (tolerances in m and rad; restarts after the first start)
TOL_POSITION = 1e-10
TOL_ORIENTATION = 1e-9
MAX_ITERATIONS = 30
RESTARTS = 100


@dataclass(frozen=True)
class NumericIKResult:
    q: FloatArray                 # (n,), the best configuration found (within limits)
    success: bool
    position_error: float         # m
    orientation_error: float      # rad (0 when orientation is ignored)
    iterations: int               # total over all starts
    restarts: int                 # starts after the first


@dataclass(frozen=True, eq=False)
class NumericIKBatch:
    """The numeric solver's results for N targets; ``batch[k]`` is target k's
    :class:`NumericIKResult`."""

    q: FloatArray                         # (N, n), each target's best (within limits)
    success: NDArray[np.bool_]            # (N,)
    position_error: FloatArray            # (N,) m
    orientation_error: FloatArray         # (N,) rad (0 when orientation is ignored)
    iterations: NDArray[np.int64]         # (N,) total over all starts
    restarts: NDArray[np.int64]           # (N,) starts after the first

    def __len__(self) -> int:
        return int(self.q.shape[0])

    def __getitem__(self, k: int) -> NumericIKResult:
        return NumericIKResult(self.q[k], bool(self.success[k]),
                               float(self.position_error[k]),
                               float(self.orientation_error[k]), int(self.iterations[k]),
                               int(self.restarts[k]))


def _targets(model: RobotModel, T_world_tool: ArrayLike, batch: bool) -> FloatArray:
    """The targets as a C-contiguous ``(N, 4, 4)``: one ``(4, 4)`` unless ``batch``."""
    T = np.asarray(T_world_tool, dtype=np.float64)
    shaped = T.ndim == 3 and T.shape[1:] == (4, 4) if batch else T.shape == (4, 4)
    if not shaped or not np.all(np.isfinite(T)):
        what = "a batch of finite 4×4 targets (N, 4, 4)" if batch else "one finite 4×4 target"
        bad = "" if np.all(np.isfinite(T)) else " with NaN or infinity"
        raise InputError(f"{model.name}: the numeric IK takes {what}, got shape "
                         f"{T.shape}{bad}")
    return np.ascontiguousarray(T.reshape(-1, 4, 4))


def _starts(model: RobotModel, q0: ArrayLike | None, N: int) -> FloatArray:
    if q0 is None:
        return _setup(model).home
    arr = joint_array(model, q0, "q0").reshape(-1, model.n)
    if arr.shape[0] not in (1, N):
        raise InputError(f"{model.name}: q0 must be (n,) or (N, n) with N = {N} targets; "
                         f"got {arr.shape}")
    return np.ascontiguousarray(arr)


@dataclass(frozen=True, eq=False)
class _Setup:
    """What every call on one model reuses (built once per model)."""

    lower: FloatArray
    upper: FloatArray
    turn: FloatArray      # 2π for a revolute joint whose range spans a turn (wrapped), else 0
    home: FloatArray      # (1, n), the default first start


_SETUPS: weakref.WeakKeyDictionary[RobotModel, _Setup] = weakref.WeakKeyDictionary()


def _setup(model: RobotModel) -> _Setup:
    found = _SETUPS.get(model)
    if found is None:
        whole = (~np.array(model.dh_table.prismatic)) & (model.upper - model.lower
                                                        >= 2 * math.pi * (1 - 1e-12))
        found = _Setup(np.ascontiguousarray(model.lower), np.ascontiguousarray(model.upper),
                       np.where(whole, 2 * math.pi, 0.0),
                       np.ascontiguousarray(model.home.reshape(1, -1), dtype=float))
        _SETUPS[model] = found
    return found


@functools.lru_cache(maxsize=64)
def _sequence(n: int, seed: int) -> tuple[FloatArray, FloatArray]:
    """(shift, alpha) of the restarts' additive sequence ``frac(shift + r·alpha)``: alpha
    the powers of 1/φₙ, φₙ the root of xⁿ⁺¹ = x + 1 (successive points spread most
    evenly in n dimensions, Roberts' R-sequence); the shift from ``seed``."""
    phi = 2.0
    for _ in range(60):
        phi = (1.0 + phi) ** (1.0 / (n + 1))
    alpha = (phi ** -np.arange(1.0, n + 1)) % 1.0
    shift = np.random.default_rng(seed).random(n)
    shift.setflags(write=False)
    alpha.setflags(write=False)
    return shift, alpha


def _measured(model: RobotModel, q: FloatArray, T: FloatArray, orientation: bool
              ) -> tuple[FloatArray, FloatArray]:
    """Position and rotation error at ``q (N, n)``, measured afresh by the FK."""
    pos, ori = np.empty(len(q)), np.empty(len(q))
    reached_errors(fk_packed(packed(model), q), T, orientation, pos, ori)
    return pos, ori


def solve_numeric(model: RobotModel, T_world_tool: ArrayLike, q0: ArrayLike | None = None,
                  *, orientation: bool = True, tol_position: float = TOL_POSITION,
                  tol_orientation: float = TOL_ORIENTATION,
                  max_iterations: int = MAX_ITERATIONS, restarts: int = RESTARTS,
                  seed: int = 0, length_scale: float = 0.2) -> NumericIKResult:
    """Solve one target ``(4, 4)`` from ``q0 (n,)`` (default ``home``); see the module
    doc. ``orientation=False`` solves for the position alone. ``length_scale`` (m) weighs
    rotation against position in the step (not in the success test)."""
    T = _targets(model, T_world_tool, batch=False)
    return solve_numeric_batch(model, T, q0, orientation=orientation,
                               tol_position=tol_position, tol_orientation=tol_orientation,
                               max_iterations=max_iterations, restarts=restarts,
                               seed=seed, length_scale=length_scale)[0]


def solve_numeric_batch(model: RobotModel, T_world_tool: ArrayLike,
                        q0: ArrayLike | None = None, *, orientation: bool = True,
                        tol_position: float = TOL_POSITION,
                        tol_orientation: float = TOL_ORIENTATION,
                        max_iterations: int = MAX_ITERATIONS, restarts: int = RESTARTS,
                        seed: int = 0, length_scale: float = 0.2) -> NumericIKBatch:
    """:func:`solve_numeric` for every target of ``T (N, 4, 4)`` in one compiled call,
    from ``q0 (n,)`` or ``(N, n)``; each target's answer is the one it gets alone."""
    T = _targets(model, T_world_tool, batch=True)
    N = T.shape[0]
    kin = packed(model)
    w = np.array([1.0, 1.0, 1.0] + [length_scale**2 if orientation else 0.0] * 3)
    shift, alpha = _sequence(model.n, seed)
    q = np.empty((N, model.n))
    iterations = np.empty(N, dtype=np.int64)
    used = np.empty(N, dtype=np.int64)
    setup = _setup(model)
    solve_batch(T, _starts(model, q0, N), kin.params, kin.base, kin.tool, setup.lower,
                setup.upper, setup.turn, w, orientation, tol_position, tol_orientation,
                int(max_iterations), int(restarts), shift, alpha, length_scale, q,
                iterations, used)
    pos, ori = _measured(model, q, T, orientation)
    success = (pos < tol_position) & (ori < tol_orientation) & model.within_limits(q)
    return NumericIKBatch(q, success, pos, ori, iterations, used)


def solve_numeric_or_raise(model: RobotModel, T_world_tool: ArrayLike,
                           q0: ArrayLike | None = None, **options: object) -> FloatArray:
    """The numeric IK of a target ``(4, 4)`` or a batch ``(N, 4, 4)``: ``q (n,)`` or
    ``(N, n)``, or NumericIKError with the errors reached (for a batch, at the first
    target that failed, naming it and how many failed)."""
    single = np.shape(T_world_tool) == (4, 4)
    result = solve_numeric_batch(model, np.reshape(T_world_tool, (-1, 4, 4))
                                 if single else T_world_tool, q0,
                                 **options)  # type: ignore[arg-type]
    failed = np.flatnonzero(~result.success)
    if failed.size:
        k = int(failed[0])
        raise NumericIKError(
            robot=model.name, position_error=float(result.position_error[k]),
            orientation_error=float(result.orientation_error[k]),
            tol_position=float(options.get("tol_position", TOL_POSITION)),  # type: ignore[arg-type]
            tol_orientation=float(options.get("tol_orientation", TOL_ORIENTATION)),  # type: ignore[arg-type]
            iterations=int(result.iterations[k]), restarts=int(result.restarts[k]),
            target_index=None if single else k, failed=int(failed.size))
    return result.q[0] if single else result.q

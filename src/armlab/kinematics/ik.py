"""Closed-form inverse kinematics: every branch, limits, and the nearest choice.

``solve_ik(model, T_world_tool, all=True)`` returns :class:`IKSolutions`;
``solve_ik(model, T, q_near=q)`` returns the in-limits solution nearest ``q`` (default
the ``home`` pose), distance normalised by each joint's range, or raises a typed
:class:`~armlab.errors.IKError` that says why there is none.

Families: a module per family (:data:`FAMILIES`) that knows a DH table of its shape.
The model file's ``[robot] ik`` is ``"auto"`` (the default: the first family, in the order
of :data:`FAMILIES`, whose shape the table has, else none), a family's name (forced: a
table not of its shape is a :class:`~armlab.errors.ModelError` naming the row), or
``"numeric"`` (none). :func:`family_of` says which one a model gets.

A family module provides ``BRANCHES`` (the labels of its solutions), ``POINT`` (what
its reach is measured at), ``geometry(model)`` (the float64 array its kernel reads,
or :class:`~armlab.kinematics._ik_common.ShapeError` naming the row that does not fit),
``reach(P, G)`` (inner, outer distance; a family whose kernel reports status 4 also
``axis_reach(G)``, the least distance from the base axis) and the compiled ``solve`` kernel
(:func:`~armlab.kinematics._ik_common.drive` with its branches).
"""

from __future__ import annotations

import warnings
import weakref
from dataclasses import dataclass
from types import ModuleType
from typing import Literal, NamedTuple, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armlab.errors import (
    IKError,
    InputError,
    InsideInnerLimitError,
    JointLimitError,
    ModelError,
    OutOfReachError,
)
from armlab.kinematics import (
    _ik_anthropomorphic,
    _ik_anthropomorphic4,
    _ik_parallel,
    _ik_puma,
    _ik_scara,
    _ik_stanford,
)
from armlab.kinematics._ik_common import (
    BEYOND_REACH,
    INSIDE_AXIS,
    INSIDE_INNER,
    INVALID_TARGET,
    ShapeError,
)
from armlab.kinematics.fk import joint_array
from armlab.kinematics.kernels import Packed, packed
from armlab.model import RobotModel
from armlab.units import format_angle

__all__ = ["FAMILIES", "ClosedFormSolver", "IKSolutions", "OrientationWarning",
           "closed_form_solver", "describe_family", "family_of",
           "limit_error", "solve_ik"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: every family, in the order ``ik = "auto"`` tries them
FAMILIES: dict[str, ModuleType] = {
    "scara": _ik_scara,
    "anthropomorphic": _ik_anthropomorphic,
    "anthropomorphic4": _ik_anthropomorphic4,
    "puma": _ik_puma,
    "ur": _ik_parallel,
    "stanford": _ik_stanford,
}
#: the model file's ``ik`` values beside the families' names
AUTO, NUMERIC = "auto", "numeric"

#: orientation errors above this (rad) are reported as not honoured
ORIENTATION_TOL = 1e-9


class OrientationWarning(UserWarning):
    """The chosen IK solution could not honour the whole requested orientation."""


@dataclass(frozen=True, eq=False)
class IKSolutions:
    """All closed-form branches for one target or a batch.

    One target: ``q (k, n)`` with one row per existing solution and ``branches`` its k
    labels. A batch of N targets: ``q (N, k_max, n)`` with NaN rows where a branch does
    not exist (``valid`` False) and ``branches`` the k_max labels of the columns.
    ``within_limits``, ``orientation_error`` (rad the arm could not honour; 0 when exact)
    and ``singular`` have the leading shape of ``q`` without ``n``. ``status`` (batch:
    ``(N,)``) is 0 (reachable), 1 (beyond reach), 2 (inside the inner limit) or 4 (the wrist
    point nearer the base axis than a shoulder offset allows).
    """

    robot: str
    q: FloatArray
    valid: BoolArray
    within_limits: BoolArray
    orientation_error: FloatArray
    singular: BoolArray
    branches: tuple[str, ...]
    status: NDArray[np.int64]
    distance: FloatArray

    @property
    def batched(self) -> bool:
        return self.q.ndim == 3

    def __len__(self) -> int:
        return int(self.q.shape[0])


class KernelOutput(NamedTuple):
    q: FloatArray                   # (N, K, n)
    ok: BoolArray                   # (N, K) the branch exists
    within: BoolArray               # (N, K)
    singular: BoolArray             # (N, K)
    ori: FloatArray                 # (N, K) orientation not honoured, rad
    status: NDArray[np.int64]       # (N,) reach status
    dist: FloatArray                # (N,) wrist point distance from the shoulder, m
    best: NDArray[np.int64]         # (N,) nearest in-limits branch, -1 if none


@dataclass(frozen=True, eq=False)
class ClosedFormSolver:
    """A family's compiled solver bound to one model."""

    model: RobotModel
    family: str
    kernel: ModuleType
    packed: Packed
    geometry: FloatArray    # the family's parameters for its kernel
    lower: FloatArray
    upper: FloatArray
    inner_reach: float
    outer_reach: float
    home_row: FloatArray    # (1, n), the default q_near

    @property
    def branches(self) -> tuple[str, ...]:
        return tuple(self.kernel.BRANCHES)

    def run(self, T: FloatArray, q_near: FloatArray) -> KernelOutput:
        """Raw kernel call: T ``(N, 4, 4)`` C-contiguous, q_near ``(1 or N, n)``."""
        N, K, n = T.shape[0], len(self.kernel.BRANCHES), self.model.n
        q = np.empty((N, K, n))
        ok = np.empty((N, K), dtype=np.bool_)
        within = np.empty((N, K), dtype=np.bool_)
        singular = np.empty((N, K), dtype=np.bool_)
        ori = np.empty((N, K))
        status = np.empty(N, dtype=np.int64)
        dist = np.empty(N)
        best = np.empty(N, dtype=np.int64)
        p = self.packed
        self.kernel.solve(T, p.params, self.geometry, p.base_inv, p.tool_inv, self.lower,
                          self.upper, self.model.limits.tolerance, q_near, q, ok, within,
                          singular, ori, status, dist, best)
        return KernelOutput(q, ok, within, singular, ori, status, dist, best)


_SOLVERS: weakref.WeakKeyDictionary[RobotModel, ClosedFormSolver | None] = (
    weakref.WeakKeyDictionary())


def _solver(model: RobotModel) -> ClosedFormSolver | None:
    """The model's closed-form solver, None when it has none (cached)."""
    if model in _SOLVERS:
        return _SOLVERS[model]
    found = None
    wanted = model.ik_family
    if wanted == AUTO:
        for family in FAMILIES:
            try:
                found = _build(model, family)
            except ShapeError:
                continue
            break
    elif wanted is not None and wanted != NUMERIC:
        try:
            found = _build(model, wanted)
        except ShapeError as exc:
            raise ModelError(model.source, exc.field, exc.value,
                             f"{exc.why}; the DH table is not of the closed-form "
                             f"{wanted!r} family's shape (set [robot] ik = \"auto\" to "
                             "find one, or \"numeric\")") from None
    _SOLVERS[model] = found
    return found


def _build(model: RobotModel, family: str) -> ClosedFormSolver:
    if family not in FAMILIES:
        raise ModelError(model.source, "robot.ik", family,
                         f"no such closed-form family ({', '.join(FAMILIES)})")
    module = FAMILIES[family]
    geometry = np.ascontiguousarray(module.geometry(model), dtype=np.float64)
    p = packed(model)
    inner, outer = module.reach(p.params, geometry)
    return ClosedFormSolver(model, family, module, p, geometry,
                            np.ascontiguousarray(model.lower),
                            np.ascontiguousarray(model.upper), inner, outer,
                            np.ascontiguousarray(model.home.reshape(1, -1)))


def family_of(model: RobotModel) -> str | None:
    """The closed-form family the model gets (see the module doc), or None (numeric IK
    only). A family the file forces on a table not of its shape raises ModelError."""
    solver = _solver(model)
    return None if solver is None else solver.family


def describe_family(model: RobotModel) -> str:
    """One line: the closed-form family the model gets and what it solves ("closed
    form: scara (up to 2 solutions; position and yaw)"), or why it has none (the file
    says numeric, or the family whose shape the table comes closest to and the first
    row of the table it refuses)."""
    solver = _solver(model)
    if solver is not None:
        solves = getattr(solver.kernel, "SOLVES", None)
        return (f"closed form: {solver.family} (up to {len(solver.branches)} solutions"
                f"{'; ' + solves if solves else ''})")
    if model.ik_family in (None, NUMERIC):
        return 'numeric (the file says ik = "numeric")'
    refusals: list[tuple[tuple[int, int], str, ShapeError]] = []
    for name, module in FAMILIES.items():
        try:
            module.geometry(model)
        except ShapeError as refusal:
            refusals.append((_nearness(refusal.field), name, refusal))
    nearness, family, why = max(refusals, key=lambda r: r[0])
    if nearness[1] < 0:
        return f"numeric (no closed-form family takes {model.n} joints)"
    return (f"numeric (no closed-form family fits; the nearest, {family!r}, refuses "
            f"{why.field} = {why.value!r}: {why.why})")


def _nearness(field: str) -> tuple[int, int]:
    """How near a table a family's refusal of ``field`` says it came: a wrong number of
    joints least, then a wrong joint type, then a wrong value; later rows nearer."""
    head, _, rest = field.partition("[")
    if head != "joints" or not rest:
        return 0, -1
    row = int(rest.split("]")[0])
    return (1 if field.endswith(".type") else 2), row


def closed_form_solver(model: RobotModel) -> ClosedFormSolver:
    """The model's closed-form solver (found from its DH table, cached); InputError when
    it has none."""
    found = _solver(model)
    if found is None:
        why = ("its file says ik = \"numeric\"" if model.ik_family in (None, NUMERIC)
               else "its DH table is of no closed-form family's shape")
        raise InputError(f"{model.name} has no closed-form IK ({why}); use the numeric "
                         "solver")
    return found


def _targets(model: RobotModel, T: ArrayLike) -> tuple[FloatArray, bool]:
    arr = np.asarray(T, dtype=np.float64)
    single = arr.shape == (4, 4)
    if not single and (arr.ndim != 3 or arr.shape[1:] != (4, 4)):
        raise InputError(f"{model.name}: target must be a 4×4 transform or a batch "
                         f"(N, 4, 4); got shape {arr.shape}")
    flat = arr.reshape(-1, 4, 4)
    if not flat.flags.c_contiguous:
        flat = np.ascontiguousarray(flat)
    return flat, single


def _near(model: RobotModel, q_near: ArrayLike | None, N: int) -> FloatArray:
    if q_near is None:
        return _home_row(model)
    arr = joint_array(model, q_near, "q_near")
    arr = arr.reshape(-1, model.n)
    if arr.shape[0] not in (1, N):
        raise InputError(f"{model.name}: q_near must be (n,) or (N, n) with N = {N} "
                         f"targets; got {arr.shape}")
    return arr if arr.flags.c_contiguous else np.ascontiguousarray(arr)


def _home_row(model: RobotModel) -> FloatArray:
    return closed_form_solver(model).home_row


@overload
def solve_ik(model: RobotModel, T_world_tool: ArrayLike, *, all: Literal[True],
             q_near: ArrayLike | None = None) -> IKSolutions: ...


@overload
def solve_ik(model: RobotModel, T_world_tool: ArrayLike, *, all: Literal[False] = False,
             q_near: ArrayLike | None = None) -> FloatArray: ...


@overload
def solve_ik(model: RobotModel, T_world_tool: ArrayLike, *, all: bool,
             q_near: ArrayLike | None = None) -> IKSolutions | FloatArray: ...


def solve_ik(model: RobotModel, T_world_tool: ArrayLike, *, all: bool = False,
             q_near: ArrayLike | None = None) -> IKSolutions | FloatArray:
    """Closed-form IK of ``T_world_tool`` ``(4, 4)`` or ``(N, 4, 4)`` (m).

    ``all=True``: every branch as :class:`IKSolutions` (one unreachable target raises).
    Otherwise the in-limits solution nearest ``q_near`` ``(n,)`` (or ``(N, n)``), shape
    ``(n,)`` (or ``(N, n)``); raises :class:`~armlab.errors.IKError` subclasses when there
    is none, naming the target index for a batch. When the arm cannot honour the whole
    orientation, the solution takes the nearest pose it can and an
    :class:`OrientationWarning` says how much was not honoured.
    """
    solver = closed_form_solver(model)
    T, single = _targets(model, T_world_tool)
    qn = _near(model, q_near, T.shape[0])
    q, ok, within, singular, ori, status, dist, best = solver.run(T, qn)
    if all:
        bad = np.flatnonzero(status == INVALID_TARGET)
        if bad.size:
            raise _no_solution(solver, q[0], ok[0], INVALID_TARGET, 0.0,
                               None if single else int(bad[0]))
        if single:
            if status[0] != 0:
                raise _no_solution(solver, q[0], ok[0], int(status[0]), float(dist[0]), None)
            rows = ok[0]
            return IKSolutions(model.name, q[0, rows], rows[rows], within[0, rows],
                               ori[0, rows], singular[0, rows],
                               tuple(b for b, r in zip(solver.branches, rows, strict=True)
                                     if r),
                               status[:1], dist[:1])
        return IKSolutions(model.name, q, ok, within, ori, singular, solver.branches,
                           status, dist)
    if single:
        b = int(best[0])
        if b < 0:
            raise _no_solution(solver, q[0], ok[0], int(status[0]), float(dist[0]), None)
        _warn_orientation(model, float(ori[0, b]))
        chosen: FloatArray = q[0, b]
        return chosen
    failed = np.flatnonzero(best < 0)
    if failed.size:
        k = int(failed[0])
        raise _no_solution(solver, q[k], ok[k], int(status[k]), float(dist[k]), k)
    rows = np.arange(len(best))
    _warn_orientation(model, float(ori[rows, best].max()))
    chosen_rows: FloatArray = q[rows, best]
    return chosen_rows


def _warn_orientation(model: RobotModel, worst: float) -> None:
    if worst > ORIENTATION_TOL:
        warnings.warn(f"{model.name}: the arm cannot take the requested orientation; the "
                      f"nearest pose it can take leaves {format_angle(worst)} of "
                      f"rotation not honoured (position exact)", OrientationWarning,
                      stacklevel=3)


def _no_solution(solver: ClosedFormSolver, q: FloatArray, ok: BoolArray, status: int,
                 distance: float, index: int | None) -> IKError | InputError:
    if status == INVALID_TARGET:
        where = "" if index is None else f"target {index}: "
        return InputError(f"{solver.model.name}: {where}target contains NaN or infinite "
                          f"values")
    if status != 0:
        return _reach_error(solver, status, distance, index)
    return limit_error(solver, q, ok, index)


def _reach_error(solver: ClosedFormSolver, status: int, distance: float,
                 index: int | None) -> OutOfReachError | InsideInnerLimitError:
    name = solver.model.name
    point = solver.kernel.POINT
    if status == BEYOND_REACH:
        return OutOfReachError(robot=name, distance=distance, reach=solver.outer_reach,
                               point=point, target_index=index)
    if status == INSIDE_AXIS:
        return InsideInnerLimitError(robot=name, distance=distance,
                                     reach=solver.kernel.axis_reach(solver.geometry),
                                     point=point, target_index=index, origin="base axis")
    assert status == INSIDE_INNER
    return InsideInnerLimitError(robot=name, distance=distance, reach=solver.inner_reach,
                                 point=point, target_index=index)


def limit_error(solver: ClosedFormSolver, q: FloatArray, ok: BoolArray,
                index: int | None) -> JointLimitError:
    """For every existing branch, its joint farthest outside its limits."""
    model = solver.model
    violations = []
    for b, label in enumerate(solver.branches):
        violation = model.limits.worst_violation(q[b]) if ok[b] else None
        if violation is not None:
            violations.append(violation.at(branch=label))
    return JointLimitError(robot=model.name, violations=violations, target_index=index)

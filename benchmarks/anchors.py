"""Independent reference ("anchor") kinematics for the armlab benchmarks.

Two third-party implementations of a standard-DH serial arm are built from one plain
description, so that armlab's own kinematics can be checked and timed against them:

* Pinocchio (``pinocchio_model`` / ``pinocchio_fk`` / ``pinocchio_ik``), and
* the Robotics Toolbox for Python (``rtb_robot`` / ``rtb_fk`` / ``rtb_fk_batch`` / ``rtb_ik``).

This module deliberately does not import armlab.

Description
-----------
An arm is ``(rows, base, tool)``. Each row is ``(kind, d, theta, a, alpha, sign, offset)``
in SI units (metres, radians), see :class:`DHRow`. Row ``i`` is the standard (distal) DH
transform ``TransZ(d) RotZ(theta) TransX(a) RotX(alpha)`` with the joint variable entering

* revolute:  ``theta = sign * q + offset`` (the row's ``d`` is used as given),
* prismatic: ``d = sign * q + offset`` (the row's ``theta`` is used as given).

The stored value of the variable field (``theta`` of a revolute row, ``d`` of a prismatic
row) is ignored: only ``offset`` matters. ``sign`` must be +1 or -1. The end-effector pose is

    T(q) = base @ A_1(q_1) @ ... @ A_n(q_n) @ tool.
"""

from __future__ import annotations

import math
import statistics
import time
import weakref
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin
import roboticstoolbox as rtb
from numpy.typing import ArrayLike, NDArray
from spatialmath import SE3

__all__ = [
    "PUMA_BASE",
    "PUMA_QLIM",
    "PUMA_ROWS",
    "PUMA_TOOL",
    "SCARA_BASE",
    "SCARA_QLIM",
    "SCARA_ROWS",
    "SCARA_TOOL",
    "DHRow",
    "IKResult",
    "median_time",
    "pinocchio_fk",
    "pinocchio_fk_many",
    "pinocchio_ik",
    "pinocchio_model",
    "pose_error",
    "rtb_ets",
    "rtb_fk",
    "rtb_fk_batch",
    "rtb_ik",
    "rtb_robot",
    "time_per_call",
]

Matrix = NDArray[np.float64]

REVOLUTE = "revolute"
PRISMATIC = "prismatic"


# --------------------------------------------------------------------------------------
# Plain description
# --------------------------------------------------------------------------------------


class DHRow(NamedTuple):
    """One standard-DH row; a plain 7-tuple in this order is accepted everywhere too."""

    kind: str  # "revolute" or "prismatic"
    d: float  # [m]; ignored (replaced by sign*q + offset) for a prismatic row
    theta: float  # [rad]; ignored (replaced by sign*q + offset) for a revolute row
    a: float  # [m]
    alpha: float  # [rad]
    sign: float = 1.0  # +1 or -1
    offset: float = 0.0  # [rad] for revolute, [m] for prismatic


RowsLike = Iterable[DHRow | Sequence[Any]]


def _rows(rows: RowsLike) -> list[DHRow]:
    out: list[DHRow] = []
    for i, raw in enumerate(rows, start=1):
        if len(raw) != 7:
            raise ValueError(f"row {i}: expected 7 fields, got {len(raw)}")
        kind, d, theta, a, alpha, sign, offset = raw
        if kind not in (REVOLUTE, PRISMATIC):
            raise ValueError(f"row {i}: kind must be 'revolute' or 'prismatic', got {kind!r}")
        if sign not in (1, -1):
            raise ValueError(f"row {i}: sign must be +1 or -1, got {sign!r}")
        out.append(
            DHRow(
                str(kind),
                float(d),
                float(theta),
                float(a),
                float(alpha),
                float(sign),
                float(offset),
            )
        )
    if not out:
        raise ValueError("an arm needs at least one row")
    return out


def _transform(T: ArrayLike | None, name: str) -> Matrix:
    """Validate a 4x4 homogeneous rigid transform (``None`` means identity)."""
    if T is None:
        return np.eye(4)
    M = np.array(T, dtype=np.float64)
    if M.shape != (4, 4):
        raise ValueError(f"{name}: expected a 4x4 matrix, got shape {M.shape}")
    R = M[:3, :3]
    if (
        not np.array_equal(M[3], [0.0, 0.0, 0.0, 1.0])
        or not np.allclose(R.T @ R, np.eye(3), atol=1e-9)
        or np.linalg.det(R) <= 0.0
    ):
        raise ValueError(f"{name}: not a rigid homogeneous transform")
    return M


# Elementary 4x4 transforms (plain cos/sin; fixed placements are composed once, at build
# time, so they add at most a rounding or two).


def _trans_z(d: float) -> Matrix:
    T = np.eye(4)
    T[2, 3] = d
    return T


def _trans_x(a: float) -> Matrix:
    T = np.eye(4)
    T[0, 3] = a
    return T


def _rot_z(theta: float) -> Matrix:
    c, s = math.cos(theta), math.sin(theta)
    T = np.eye(4)
    T[0, 0], T[0, 1], T[1, 0], T[1, 1] = c, -s, s, c
    return T


def _rot_x(alpha: float) -> Matrix:
    c, s = math.cos(alpha), math.sin(alpha)
    T = np.eye(4)
    T[1, 1], T[1, 2], T[2, 1], T[2, 2] = c, -s, s, c
    return T


# RotX(pi), written exactly (diag(1, -1, -1)): conjugating a Z joint by it reverses the
# joint axis, FLIP @ RotZ(q) @ FLIP == RotZ(-q) and FLIP @ TransZ(q) @ FLIP == TransZ(-q),
# bit for bit, since FLIP only changes signs. FLIP is its own inverse.
_FLIP = np.diag([1.0, -1.0, -1.0, 1.0])


def _split_row(row: DHRow) -> tuple[Matrix, Matrix]:
    """Split ``A(q)`` as ``pre @ J(q) @ post`` with ``J`` a unit +Z joint motion.

    revolute:  A = Tz(d) Rz(offset) [F] Rz(q)  [F] Tx(a) Rx(alpha)
    prismatic: A = Rz(theta) Tz(offset) [F] Tz(q) [F] Tx(a) Rx(alpha)
    where ``[F]`` (``_FLIP``) is present only for ``sign == -1``. The prismatic form uses
    that Tz and Rz commute, so Tz(d) Rz(theta) == Rz(theta) Tz(d).
    """
    if row.kind == REVOLUTE:
        pre = _trans_z(row.d) @ _rot_z(row.offset)
    else:
        pre = _rot_z(row.theta) @ _trans_z(row.offset)
    post = _trans_x(row.a) @ _rot_x(row.alpha)
    if row.sign < 0:
        pre = pre @ _FLIP
        post = _FLIP @ post
    return pre, post


# --------------------------------------------------------------------------------------
# Pinocchio
# --------------------------------------------------------------------------------------


def pinocchio_model(
    rows: RowsLike,
    base: ArrayLike | None = None,
    tool: ArrayLike | None = None,
    *,
    inertias: Sequence[pin.Inertia] | None = None,
    armature: ArrayLike | None = None,
) -> tuple[pin.Model, pin.Data, int]:
    """Build a Pinocchio chain whose ``"tool"`` OP frame follows the DH product.

    Joint ``i`` is ``JointModelRZ`` (revolute) or ``JointModelPZ`` (prismatic). With
    ``A_i = pre_i @ J(q_i) @ post_i`` (see :func:`_split_row`), joint ``i`` is placed in
    its parent joint frame at ``post_{i-1} @ pre_i`` (``base @ pre_1`` for the first
    joint), and the tool frame sits on the last joint at ``post_n @ tool``. Hence the
    Pinocchio joint frame ``i`` is the DH frame ``i-1`` turned by RotZ(offset_i) (and
    moved along z), not DH frame ``i`` itself.

    Offsets are constant RotZ/TransZ factors inside the placement, so Pinocchio's
    ``q`` is exactly the DH joint variable. A ``sign == -1`` joint is conjugated by an
    exact RotX(pi) = diag(1, -1, -1): ``F @ RotZ(q) @ F == RotZ(-q)`` and
    ``F @ TransZ(q) @ F == TransZ(-q)`` (F before the joint goes into its placement, F
    after it into the next placement), so the axis is flipped without a special joint.

    Every joint also gets a frame ``"dh_i"`` equal to DH frame ``i`` (after row ``i``)
    and a body inertia, expressed in that DH frame: ``inertias[i]`` if given, otherwise
    a 10 g sphere of radius 1 cm centred at the DH frame origin, so the model is valid
    for dynamics (rnea/aba/crba). ``armature`` (one value per joint, kg·m² or kg) goes
    into Pinocchio's ``model.armature``, which its rnea, crba and aba add as armlab
    does (``armature · q̈``, the diagonal of M); default none.

    Returns ``(model, data, frame_id)`` where ``frame_id`` is the tool frame.
    """
    drows = _rows(rows)
    B = _transform(base, "base")
    E = _transform(tool, "tool")
    if inertias is not None and len(inertias) != len(drows):
        raise ValueError("need exactly one inertia per joint")

    model = pin.Model()
    model.name = "dh_arm"
    parent = 0  # universe
    carry = B  # fixed transform from the parent joint frame to the next row's DH frame
    post = np.eye(4)
    for i, row in enumerate(drows, start=1):
        pre, post = _split_row(row)
        joint = pin.JointModelRZ() if row.kind == REVOLUTE else pin.JointModelPZ()
        jid = model.addJoint(parent, joint, pin.SE3(carry @ pre), f"joint_{i}")
        dh_frame = pin.SE3(post)  # DH frame i relative to Pinocchio joint i
        inertia = inertias[i - 1] if inertias is not None else pin.Inertia.FromSphere(0.01, 0.01)
        model.appendBodyToJoint(jid, inertia, dh_frame)
        model.addFrame(pin.Frame(f"dh_{i}", jid, dh_frame, pin.FrameType.OP_FRAME), False)
        parent, carry = jid, post
    frame_id = model.addFrame(
        pin.Frame("tool", parent, pin.SE3(post @ E), pin.FrameType.OP_FRAME), False
    )
    if armature is not None:
        model.armature = np.array(armature, dtype=float).reshape(len(drows))
    return model, model.createData(), frame_id


def pinocchio_fk(model: pin.Model, data: pin.Data, frame_id: int, q: ArrayLike) -> Matrix:
    """Tool pose (4x4) at one configuration: forwardKinematics + updateFramePlacement."""
    pin.forwardKinematics(model, data, np.asarray(q, dtype=np.float64))
    return pin.updateFramePlacement(model, data, frame_id).homogeneous


def pinocchio_fk_many(
    model: pin.Model, data: pin.Data, frame_id: int, Q: ArrayLike
) -> NDArray[np.float64]:
    """Tool poses (N, 4, 4) for configurations ``Q`` (N, n); a plain Python loop.

    Pinocchio has no batched FK in its Python API, so this is what a user would write.
    """
    Qa = np.asarray(Q, dtype=np.float64)
    out = np.empty((Qa.shape[0], 4, 4))
    fk, upd = pin.forwardKinematics, pin.updateFramePlacement
    for k, q in enumerate(Qa):
        fk(model, data, q)
        out[k] = upd(model, data, frame_id).homogeneous
    return out


@dataclass(frozen=True)
class IKResult:
    """Outcome of one numerical IK solve."""

    q: Matrix
    success: bool
    iterations: int
    searches: int
    pos_err: float  # [m], final tool position error
    rot_err: float  # [rad], final tool orientation error angle


def pose_error(T: ArrayLike, T_target: ArrayLike) -> tuple[float, float]:
    """Position error [m] and rotation error angle [rad] between two 4x4 poses."""
    A = np.asarray(T, dtype=np.float64)
    B = np.asarray(T_target, dtype=np.float64)
    dp = float(np.linalg.norm(A[:3, 3] - B[:3, 3]))
    R = A[:3, :3].T @ B[:3, :3]
    # atan2(|sin|, cos) of the relative rotation: accurate for small and large angles
    s = 0.5 * math.hypot(R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1])
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    return dp, math.atan2(s, c)


def pinocchio_ik(
    model: pin.Model,
    data: pin.Data,
    frame_id: int,
    T_target: ArrayLike,
    q0: ArrayLike | None = None,
    *,
    tol: float = 1e-12,
    max_iter: int = 30,
    max_searches: int = 100,
    damping: float = 0.05,
    qlim: ArrayLike | None = None,
    rng: np.random.Generator | None = None,
) -> IKResult:
    """Closed-loop IK: Levenberg-Marquardt on the SE(3) log error, with random restarts.

    The residual is ``e = log6(M(q)^-1 T_target)`` (6-vector, tool frame). Since
    ``M(q + dq) = M(q) exp(J dq)`` with ``J`` the LOCAL frame Jacobian,
    ``de/dq = -Jlog6(T_target^-1 M(q)) J =: -Je``; each step is the Levenberg-Marquardt
    step ``dq = Je^T (Je Je^T + lam I)^-1 e`` with ``lam = damping ||e||^2 + 1e-12``, so
    the damping fades as the error does (quadratic convergence). Converged when
    ``||e|| < tol`` (metres and radians mixed). A search that does not converge in
    ``max_iter`` steps restarts from a uniform random ``q`` within ``qlim``
    ((n, 2); default +-pi on every joint, which only suits revolute joints). The first
    search starts at ``q0`` (default: the neutral configuration). Joint limits are not
    enforced on the result.
    """
    target = pin.SE3(_pose4(T_target))
    n = model.nq
    lim = np.tile([-math.pi, math.pi], (n, 1)) if qlim is None else np.asarray(qlim, float)
    gen = rng if rng is not None else np.random.default_rng()
    q = pin.neutral(model) if q0 is None else np.array(q0, dtype=np.float64)
    eye6 = np.eye(6)
    tol2 = tol * tol
    iters = 0
    converged = False
    search = 0
    while not converged and search < max_searches:
        search += 1
        if search > 1:
            q = gen.uniform(lim[:, 0], lim[:, 1])
        for step in range(max_iter + 1):
            pin.forwardKinematics(model, data, q)
            x = pin.updateFramePlacement(model, data, frame_id).actInv(target)
            e = pin.log6(x).vector
            e2 = float(e @ e)
            if e2 < tol2:
                converged = True
                break
            if step == max_iter:
                break
            J = pin.Jlog6(x.inverse()) @ pin.computeFrameJacobian(
                model, data, q, frame_id, pin.LOCAL
            )
            dq = J.T @ np.linalg.solve(J @ J.T + (damping * e2 + 1e-12) * eye6, e)
            q = pin.integrate(model, q, dq)
            iters += 1
    dp, dr = pose_error(pinocchio_fk(model, data, frame_id, q), target.homogeneous)
    return IKResult(q, converged, iters, search, dp, dr)


# --------------------------------------------------------------------------------------
# Robotics Toolbox for Python
# --------------------------------------------------------------------------------------


def rtb_robot(
    rows: RowsLike,
    base: ArrayLike | None = None,
    tool: ArrayLike | None = None,
    *,
    qlim: ArrayLike | None = None,
    name: str = "dh_arm",
) -> rtb.DHRobot:
    """Build an RTB ``DHRobot`` of ``RevoluteDH``/``PrismaticDH`` links for the arm.

    RTB expresses both ``offset`` and ``sign`` natively: a link's ``offset`` is added to
    the joint variable, and ``flip=True`` makes the joint move the other way, giving
    ``theta`` (or ``d``) ``= -q + offset`` both in ``DHLink.A`` (used by
    ``DHRobot.fkine``) and in the ETS that the C++ paths use (``Rz(offset) Rz(-q)``,
    ``Tz(offset) Tz(-q)``). So RTB's ``q`` is exactly the DH joint variable; no wrapper
    is needed. For a prismatic row the ETS is ``Rz(theta) Tz(offset) Tz(+-q)``, equal to
    the DH ``Tz(d) Rz(theta)`` since the two commute.

    ``qlim`` ((n, 2), optional) sets the joint limits; RTB needs them for prismatic
    joints before it can sample random restarts in IK (revolute joints default to +-pi).
    """
    drows = _rows(rows)
    lims = None if qlim is None else np.asarray(qlim, dtype=np.float64)
    if lims is not None and lims.shape != (len(drows), 2):
        raise ValueError(f"qlim: expected shape ({len(drows)}, 2), got {lims.shape}")
    links: list[rtb.DHLink] = []
    for i, row in enumerate(drows):
        lim = None if lims is None else lims[i]
        flip = row.sign < 0
        if row.kind == REVOLUTE:
            link = rtb.RevoluteDH(
                d=row.d, a=row.a, alpha=row.alpha, offset=row.offset, qlim=lim, flip=flip
            )
        else:
            link = rtb.PrismaticDH(
                theta=row.theta, a=row.a, alpha=row.alpha, offset=row.offset, qlim=lim, flip=flip
            )
        links.append(link)
    return rtb.DHRobot(
        links,
        name=name,
        base=SE3(_transform(base, "base"), check=False),
        tool=SE3(_transform(tool, "tool"), check=False),
    )


_ETS_CACHE: weakref.WeakKeyDictionary[rtb.DHRobot, rtb.ETS] = weakref.WeakKeyDictionary()


def rtb_ets(robot: rtb.DHRobot | rtb.ETS, *, refresh: bool = False) -> rtb.ETS:
    """The robot's ETS (base and tool included), cached per robot object.

    ``DHRobot.ets()`` rebuilds the sequence on every call (~0.3-0.5 ms, far more than an
    FK evaluation), so the fast paths below build it once per robot and reuse it. Pass
    ``refresh=True`` after mutating the robot. An ETS is returned unchanged.
    """
    if isinstance(robot, rtb.ETS):
        return robot
    ets = None if refresh else _ETS_CACHE.get(robot)
    if ets is None:
        ets = robot.ets()
        _ETS_CACHE[robot] = ets
    return ets


def _pose4(T: ArrayLike) -> Matrix:
    M = np.asarray(T, dtype=np.float64)
    if M.shape != (4, 4):
        raise ValueError(f"expected a 4x4 pose, got shape {M.shape}")
    return M


def rtb_fk(robot: rtb.DHRobot | rtb.ETS, q: ArrayLike) -> Matrix:
    """Tool pose (4x4) at one configuration via RTB's compiled ``ETS.eval``.

    This is RTB's fastest public single-configuration FK (~7-10 us, most of it Python
    argument handling around a ~1.5 us C++ call). ``DHRobot.fkine(q).A`` is RTB's
    pure-Python DH path and ~10x slower; ``ETS.fkine(q).A`` adds an SE3 wrapper.
    """
    return np.asarray(rtb_ets(robot).eval(np.asarray(q, dtype=np.float64)))


def rtb_fk_batch(robot: rtb.DHRobot | rtb.ETS, Q: ArrayLike) -> NDArray[np.float64]:
    """Tool poses (N, 4, 4) for ``Q`` (N, n) in one ``ETS.eval`` call (loop in C++).

    RTB's fastest batched FK. ``ETS.fkine(Q)`` evaluates the same but then wraps every
    pose in an SE3 (about 3-5x slower), and ``DHRobot.fkine(Q)`` loops in Python over
    ``DHLink.A`` (about 50-100x slower).
    """
    Qa = np.atleast_2d(np.asarray(Q, dtype=np.float64))
    return np.asarray(rtb_ets(robot).eval(Qa)).reshape(Qa.shape[0], 4, 4)


def rtb_ik(
    robot: rtb.DHRobot | rtb.ETS,
    T_target: ArrayLike,
    q0: ArrayLike | None = None,
    *,
    tol: float = 1e-24,
    **kwargs: Any,
) -> IKResult:
    """Numerical IK with RTB's C++ Levenberg-Marquardt solver ``ETS.ik_LM``.

    Of RTB's numerical IK entry points this is the fastest accurate one:
    ``DHRobot.ik_LM`` calls the same solver but rebuilds the ETS per call, and
    ``ikine_LM`` is the pure-Python implementation (~15x slower); the Sugihara damping
    variant was slower and less reliable on these arms.

    ``kwargs`` go to ``ik_LM`` (``ilimit``, ``slimit``, ``joint_limits``, ``k``,
    ``method``, ``mask``). ``tol`` bounds ``E = 0.5 e^T e`` (``e``: position and
    angle-axis error). RTB's own default ``tol=1e-6`` stops at ~1e-4..1e-3 m / rad, so
    it is lowered here to 1e-24 (||e|| < 1.5e-12), which costs only one or two more LM
    iterations. ``success`` is RTB's flag (converged with ``q`` inside the joint
    limits, which default to +-pi for revolute joints); the returned errors are
    measured with ``rtb_fk``, which adds ~10-20 us per call: time ``ets.ik_LM``
    itself for bare solver numbers.
    """
    ets = rtb_ets(robot)
    Tt = _pose4(T_target)
    q0a = None if q0 is None else np.asarray(q0, dtype=np.float64)
    sol = ets.ik_LM(Tt, q0=q0a, tol=tol, **kwargs)
    q = np.asarray(sol.q, dtype=np.float64)
    dp, dr = pose_error(ets.eval(q), Tt)
    return IKResult(q, bool(sol.success), int(sol.iterations), int(sol.searches), dp, dr)


# --------------------------------------------------------------------------------------
# The benchmark arms
# --------------------------------------------------------------------------------------

_HALF_PI = math.pi / 2
_Q150 = math.radians(150.0)

#: PUMA-type 6R arm, l1=219.55, l2=251.6, l3=196.55, l4=162.21 mm; theta2 = q2 - 90 deg,
#: theta3 = q3 + 90 deg.
PUMA_ROWS: tuple[DHRow, ...] = (
    DHRow(REVOLUTE, 0.21955, 0.0, 0.0, -_HALF_PI, 1.0, 0.0),
    DHRow(REVOLUTE, 0.0, 0.0, 0.2516, 0.0, 1.0, -_HALF_PI),
    DHRow(REVOLUTE, 0.0, 0.0, 0.0, _HALF_PI, 1.0, _HALF_PI),
    DHRow(REVOLUTE, 0.19655, 0.0, 0.0, -_HALF_PI, 1.0, 0.0),
    DHRow(REVOLUTE, 0.0, 0.0, 0.0, _HALF_PI, 1.0, 0.0),
    DHRow(REVOLUTE, 0.16221, 0.0, 0.0, 0.0, 1.0, 0.0),
)
PUMA_BASE: Matrix = np.eye(4)
PUMA_TOOL: Matrix = np.eye(4)
#: Joint ranges used for sampling targets: +-150 deg.
PUMA_QLIM: Matrix = np.array([[-_Q150, _Q150]] * 6)

#: SCARA (RRPR) on a TransZ(375 mm) base; l2=40, l3=250, l4=247.5, l6=192.5 mm. The
#: prismatic axis points down: d3 = -q3 (sign -1), q3 in 0.02..0.2 m.
SCARA_ROWS: tuple[DHRow, ...] = (
    DHRow(REVOLUTE, 0.04, 0.0, 0.25, 0.0, 1.0, 0.0),
    DHRow(REVOLUTE, 0.0, 0.0, 0.2475, 0.0, 1.0, 0.0),
    DHRow(PRISMATIC, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0),
    DHRow(REVOLUTE, -0.1925, 0.0, 0.0, 0.0, 1.0, 0.0),
)
SCARA_BASE: Matrix = _trans_z(0.375)
SCARA_TOOL: Matrix = np.eye(4)
#: Joint ranges used for sampling (and as RTB limits): revolute +-150 deg, prismatic
#: 0.02..0.2 m.
SCARA_QLIM: Matrix = np.array([[-_Q150, _Q150], [-_Q150, _Q150], [0.02, 0.2], [-_Q150, _Q150]])


# --------------------------------------------------------------------------------------
# Timing
# --------------------------------------------------------------------------------------


def median_time(
    fn: Callable[[], object], repeat: int = 7, number: int = 1000, warmup: int | None = None
) -> float:
    """Median over ``repeat`` runs of the mean seconds per call of ``fn()``.

    Each run calls ``fn`` ``number`` times between two ``time.perf_counter()`` reads.
    ``warmup`` calls (default ``min(number, 100)``, at least 1) are made first, so JIT
    compilation, caches and lazy imports are not timed.
    """
    if repeat < 1 or number < 1:
        raise ValueError("repeat and number must be >= 1")
    for _ in range(max(1, min(number, 100)) if warmup is None else warmup):
        fn()
    per_call: list[float] = []
    clock = time.perf_counter
    for _ in range(repeat):
        t0 = clock()
        for _ in range(number):
            fn()
        per_call.append((clock() - t0) / number)
    return statistics.median(per_call)


def time_per_call(fn: Callable[[], object], target_seconds: float = 0.2, repeat: int = 5) -> float:
    """Like :func:`median_time`, choosing ``number`` so one run lasts ~``target_seconds``."""
    fn()
    t0 = time.perf_counter()
    fn()
    once = max(time.perf_counter() - t0, 1e-7)
    number = max(1, int(target_seconds / once))
    return median_time(fn, repeat=repeat, number=number, warmup=min(number, 100))


# --------------------------------------------------------------------------------------
# Reproduce the anchor numbers: python benchmarks/anchors.py [n_fk] [n_ik]
# --------------------------------------------------------------------------------------


def _report(
    name: str,
    rows: Sequence[DHRow],
    base: Matrix,
    tool: Matrix,
    qlim: Matrix,
    n_fk: int,
    n_ik: int,
    seed: int = 0,
) -> None:
    rng = np.random.default_rng(seed)
    model, data, fid = pinocchio_model(rows, base, tool)
    robot = rtb_robot(rows, base, tool, qlim=qlim)
    ets = rtb_ets(robot)
    Q = rng.uniform(qlim[:, 0], qlim[:, 1], (n_fk, len(rows)))
    q = Q[0]
    us = 1e6
    print(f"== {name} (n={len(rows)})")
    t = median_time(lambda: pinocchio_fk(model, data, fid, q), 9, 20000)
    print(f"{'pinocchio_fk single':29s} {t * us:8.2f} us")
    t = median_time(lambda: pinocchio_fk_many(model, data, fid, Q), 3, 1)
    print(f"{'pinocchio_fk Python loop':29s} {n_fk / t:10.0f} configs/s ({n_fk} configs)")
    t = median_time(lambda: rtb_fk(ets, q), 9, 5000)
    print(f"{'rtb_fk (ETS.eval) single':29s} {t * us:8.2f} us")
    t = median_time(lambda: robot.fkine(q).A, 5, 1000)
    print(f"{'DHRobot.fkine(q).A single':29s} {t * us:8.2f} us")
    t = median_time(lambda: rtb_fk_batch(ets, Q), 5, 1)
    print(f"{'rtb_fk_batch (ETS.eval(Q))':29s} {n_fk / t:10.0f} configs/s")
    Qs = Q[: max(1, n_fk // 50)]
    t = median_time(lambda: ets.fkine(Qs), 3, 1)
    print(f"{'ETS.fkine(Q) (SE3 wrapped)':29s} {len(Qs) / t:10.0f} configs/s")
    t = median_time(lambda: robot.fkine(Qs), 3, 1)
    print(f"{'DHRobot.fkine(Q) (Python)':29s} {len(Qs) / t:10.0f} configs/s")
    Qt = rng.uniform(qlim[:, 0], qlim[:, 1], (n_ik, len(rows)))
    targets = rtb_fk_batch(ets, Qt)
    # time the bare solver calls; accuracy is checked afterwards with rtb_fk / pinocchio_fk
    solvers: tuple[tuple[str, Callable[[Matrix], Any], Callable[[Any], Matrix]], ...] = (
        ("ETS.ik_LM (tol=1e-24)", lambda T: ets.ik_LM(T, tol=1e-24), lambda r: ets.eval(r.q)),
        (
            "pinocchio_ik (CLIK)",
            lambda T: pinocchio_ik(model, data, fid, T, qlim=qlim, rng=rng),
            lambda r: pinocchio_fk(model, data, fid, r.q),
        ),
    )
    for label, solve, fk in solvers:
        t0 = time.perf_counter()
        res = [solve(T) for T in targets]
        dt = (time.perf_counter() - t0) / n_ik
        flag = np.mean([r.success for r in res])
        errs = np.array([pose_error(fk(r), T) for r, T in zip(res, targets, strict=True)])
        acc = np.mean(np.all(errs < 1e-9, axis=1))
        print(
            f"{label:29s} {dt * us:8.1f} us/target  success {flag:.3f}  err<1e-9 {acc:.3f}  "
            f"max pos {errs[:, 0].max():.1e} m  max rot {errs[:, 1].max():.1e} rad"
        )


def main(argv: Sequence[str] | None = None) -> None:
    import sys

    args = list(sys.argv[1:] if argv is None else argv)
    n_fk = int(args[0]) if args else 100_000
    n_ik = int(args[1]) if len(args) > 1 else 1000
    _report("PUMA", PUMA_ROWS, PUMA_BASE, PUMA_TOOL, PUMA_QLIM, n_fk, n_ik)
    _report("SCARA", SCARA_ROWS, SCARA_BASE, SCARA_TOOL, SCARA_QLIM, n_fk, n_ik)


if __name__ == "__main__":
    main()

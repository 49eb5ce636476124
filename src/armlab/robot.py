"""The :class:`Robot` facade: a model with the algorithm layers bound as methods.

``armlab.load_robot("puma")`` returns one. It holds the immutable model
(``robot.model``) and calls the kinematics and dynamics functions; it computes nothing
itself. It sits above dynamics and below everything that
moves an arm (trajectory, bus, app), which take a Robot.

Dynamics include each joint's armature (``model.armature``, the drive's inertia
reflected onto the joint) unless called with ``armature=False``, the links alone: D has
it on its diagonal, τ gets ``armature · q̈``, so forward and inverse dynamics invert each
other; gravity and Coriolis torques do not involve it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armlab.dynamics import rnea as _dyn
from armlab.dynamics.urdf import to_urdf
from armlab.errors import InputError
from armlab.kinematics import fk as _fk
from armlab.kinematics import ik as _ik
from armlab.kinematics import numeric_ik as _num
from armlab.kinematics import singularity as _sing
from armlab.kinematics import targets as _targets
from armlab.kinematics.jacobian import Frame, jacobian, manipulability
from armlab.model import Joint, RobotModel, load_model

__all__ = ["Robot", "load_robot"]

FloatArray = NDArray[np.float64]


def load_robot(name_or_path: str | Path) -> Robot:
    """A shipped arm by name (``"scara"``, ``"anthropomorphic"``, ``"puma"``) or a user's
    model file by path; see :mod:`armlab.model.loader` for the file format."""
    return Robot(load_model(name_or_path))


class Robot:
    """One arm: its model and the operations on it (SI units, batch-first)."""

    def __init__(self, model: RobotModel):
        self.model = model
        self._kin = _fk.packed(model)
        # finds the closed-form family; a forced one checks the DH shape (ModelError)
        self.ik_family = _ik.family_of(model)

    def __repr__(self) -> str:
        return f"Robot({self.model.name!r}, n={self.n})"

    # -- description -------------------------------------------------------------------
    @property
    def name(self) -> str:
        return self.model.name

    @property
    def ik_description(self) -> str:
        """One line: the closed-form family and what it solves, or why there is none."""
        return _ik.describe_family(self.model)

    @property
    def n(self) -> int:
        return self.model.n

    @property
    def joints(self) -> tuple[Joint, ...]:
        return self.model.joints

    @property
    def lower(self) -> FloatArray:
        return self.model.lower

    @property
    def upper(self) -> FloatArray:
        return self.model.upper

    @property
    def home(self) -> FloatArray:
        return self.model.home

    def pose(self, name: str) -> FloatArray:
        """A named configuration (``"home"``, ``"rest"``), ``(n,)``."""
        return self.model.pose(name)

    # -- kinematics --------------------------------------------------------------------
    def fk(self, q: ArrayLike, frames: bool = False, out: FloatArray | None = None
           ) -> FloatArray:
        """``T_world_tool (..., 4, 4)``; ``frames=True``: ``(..., n + 2, 4, 4)`` = base
        frame, link frames 1..n, tool. See :func:`armlab.kinematics.forward_kinematics`."""
        return _fk.fk_packed(self._kin, q, frames, out)

    def jacobian(self, q: ArrayLike, frame: Frame = "world") -> FloatArray:
        """Geometric Jacobian ``(..., 6, n)``, rows (v, ω), in the ``"world"`` frame (the
        frame of ``fk``), the arm's ``"base"`` frame 0 or the ``"tool"`` frame."""
        return jacobian(self.model, q, frame)

    def manipulability(self, q: ArrayLike,
                       part: Literal["full", "translation", "rotation"] = "translation"
                       ) -> FloatArray:
        return manipulability(self.model, q, part)

    def singularities(self, q: ArrayLike) -> _sing.SingularityReport:
        return _sing.singularity_report(self.model, q)

    def target(self, xyz: ArrayLike, rpy: ArrayLike | None = None) -> FloatArray:
        """``T_world_tool`` from a position (m) and roll-pitch-yaw (rad); without rpy, the
        arm's automatic orientation."""
        return _targets.target_pose(self.model, xyz, rpy)

    @overload
    def ik(self, T_world_tool: ArrayLike, *, all: Literal[True],
           q_near: ArrayLike | None = None, method: str = "closed-form") -> _ik.IKSolutions:
        ...

    @overload
    def ik(self, T_world_tool: ArrayLike, *, all: Literal[False] = False,
           q_near: ArrayLike | None = None, method: str = "closed-form") -> FloatArray:
        ...

    @overload
    def ik(self, T_world_tool: ArrayLike, *, all: bool,
           q_near: ArrayLike | None = None, method: str = "closed-form"
           ) -> _ik.IKSolutions | FloatArray:
        ...

    def ik(self, T_world_tool: ArrayLike, *, all: bool = False,
           q_near: ArrayLike | None = None, method: str = "closed-form"
           ) -> _ik.IKSolutions | FloatArray:
        """Inverse kinematics. ``method="closed-form"`` (default where the model has a
        family): see :func:`armlab.kinematics.solve_ik`. ``method="numeric"``: a target or a
        batch, ``q_near`` as the first start; returns ``(n,)`` (or ``(N, n)``) or raises
        NumericIKError with the errors reached."""
        if method == "numeric" or (method == "closed-form" and self.ik_family is None
                                   and not all):
            return _num.solve_numeric_or_raise(self.model, T_world_tool, q_near)
        if method != "closed-form":
            raise InputError(f"method must be 'closed-form' or 'numeric', got {method!r}")
        return _ik.solve_ik(self.model, T_world_tool, all=all, q_near=q_near)

    def ik_numeric(self, T_world_tool: ArrayLike, q0: ArrayLike | None = None,
                   **options: object) -> _num.NumericIKResult:
        """The numeric solver's full result for one target (success flag and the errors
        it reached)."""
        return _num.solve_numeric(self.model, T_world_tool, q0, **options)  # type: ignore[arg-type]

    def ik_numeric_batch(self, T_world_tool: ArrayLike, q0: ArrayLike | None = None,
                         **options: object) -> _num.NumericIKBatch:
        """:meth:`ik_numeric` for every target of ``(N, 4, 4)`` in one compiled call."""
        return _num.solve_numeric_batch(self.model, T_world_tool, q0, **options)  # type: ignore[arg-type]

    def within_limits(self, q: ArrayLike) -> NDArray[np.bool_]:
        return self.model.within_limits(np.asarray(q, dtype=float))

    # -- dynamics (τ = D q̈ + H + C; SI; g along −z of the world frame) ---------------------
    def inverse_dynamics(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike, *,
                         gravity: float = _dyn.G, payload: float = 0.0,
                         armature: bool = True) -> FloatArray:
        """Joint torques ``(..., n)`` (N·m; N for prismatic joints), Newton-Euler, with
        the armature's ``armature · q̈`` unless ``armature=False``."""
        return _dyn.inverse_dynamics(self.model, q, qd, qdd, gravity=gravity,
                                     payload=payload, armature=armature)

    def mass_matrix(self, q: ArrayLike, *, payload: float = 0.0, armature: bool = True
                    ) -> FloatArray:
        """D(q) ``(..., n, n)``, the armature on the diagonal unless ``armature=False``."""
        return _dyn.mass_matrix(self.model, q, payload=payload, armature=armature)

    def gravity_torques(self, q: ArrayLike, *, gravity: float = _dyn.G,
                        payload: float = 0.0) -> FloatArray:
        """C(q) ``(..., n)``: the torques that hold the arm still (the document's C)."""
        return _dyn.gravity_torques(self.model, q, gravity=gravity, payload=payload)

    def coriolis_torques(self, q: ArrayLike, qd: ArrayLike, *, payload: float = 0.0
                         ) -> FloatArray:
        """H(q, q̇) ``(..., n)``: centrifugal and Coriolis torques (the document's H)."""
        return _dyn.coriolis_torques(self.model, q, qd, payload=payload)

    def to_urdf(self, payload: float = 0.0, *, visuals: bool = False) -> str:
        """The arm as URDF text (SI), for Pinocchio, ROS and friends; ``visuals``: with the
        link shapes as ``<visual>`` geometry, for viewers (Foxglove, RViz)."""
        return to_urdf(self.model, payload=payload, visuals=visuals)

    def forward_dynamics(self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike, *,
                         gravity: float = _dyn.G, payload: float = 0.0,
                         armature: bool = True) -> FloatArray:
        """q̈ ``(..., n)`` under torques ``tau``, with the armature unless
        ``armature=False`` (then a point-mass model's D is singular)."""
        return _dyn.forward_dynamics(self.model, q, qd, tau, gravity=gravity,
                                     payload=payload, armature=armature)

"""Joint friction: the torque each drive spends against it, beside the rigid-body one.

``friction_torques(model, q̇)`` is ``viscous·q̇ + coulomb⁺`` when a joint moves
positively, ``viscous·q̇ − coulomb⁻`` when it moves negatively and 0 at rest (no
stiction), from the model's per-joint friction (:attr:`RobotModel.friction
<armlab.model.RobotModel.friction>`: a generic actuator's, a servo's catalog estimate).
The torque a drive exerts to follow ``(q, q̇, q̈)`` is then
``inverse_dynamics(q, q̇, q̈) + friction_torques(q̇)``: the Robotics Toolbox's ``rne``
with its friction, whose motor-side ``B`` and ``Tc`` are ``viscous/G²`` and
``coulomb/|G|`` here.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armlab.dynamics._inputs import joint_states, not_finite
from armlab.model import RobotModel

__all__ = ["friction_torques"]

FloatArray = NDArray[np.float64]


def friction_torques(model: RobotModel, qd: ArrayLike) -> FloatArray:
    """``(..., n)`` N·m (N for a prismatic joint): the friction each joint's drive
    overcomes at joint velocities ``qd (..., n)`` (rad/s, m/s) (module doc)."""
    lead, (fqd,) = joint_states(model, ("qd",), qd)
    if not np.all(np.isfinite(fqd)):
        raise not_finite(model, ("qd",), fqd)
    f = model.friction
    coulomb = np.where(fqd > 0, f[:, 1], np.where(fqd < 0, -f[:, 2], 0.0))
    return np.asarray(f[:, 0] * fqd + coulomb).reshape(*lead, model.n)

"""What :func:`~armlab.control.track` needs of a plant, and its checks of one."""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armlab.errors import InputError
from armlab.model import RobotModel
from armlab.sim.servo_laws import ACT_NONE, P_STALL, R_TORQUE_LIMIT
from armlab.sim.servos import ServoBank
from armlab.trajectory import Trajectory

__all__ = ["Plantlike", "check_plant", "torque_limits"]

FloatArray = NDArray[np.float64]


class Plantlike(Protocol):
    """The members :class:`armlab.sim.Plant` and :class:`armlab.sim.MujocoPlant` share."""

    model: RobotModel
    dt: float
    payload: float
    gravity: float
    servos: ServoBank
    t: float

    @property
    def q(self) -> FloatArray: ...
    @property
    def qd(self) -> FloatArray: ...
    @property
    def tau(self) -> FloatArray: ...
    def step(self, steps: int = 1, tau: ArrayLike | None = None) -> None: ...
    def set_state(self, q: ArrayLike, qd: ArrayLike | None = None) -> None: ...


def check_plant(plant: Plantlike, trajectory: object, control: object,
                controls: tuple[str, ...], torque_controls: tuple[str, ...]) -> RobotModel:
    """The plant's model, once ``control`` is known, ``trajectory`` is one of that model
    and the plant's joints suit the control: torque inputs for the torque modes, servos
    for the position modes."""
    if not isinstance(control, str) or control not in controls:
        raise InputError(f"control must be one of {', '.join(controls)}; got {control!r}")
    if not isinstance(trajectory, Trajectory):
        raise InputError(f"trajectory must be an armlab Trajectory; got "
                         f"{type(trajectory).__name__}")
    model = plant.model
    if trajectory.model.joint_names != model.joint_names or \
            trajectory.model.name != model.name:
        raise InputError(f"the trajectory is of {trajectory.model.name}, the plant "
                         f"simulates {model.name}")
    kind = plant.servos.kind
    if control in torque_controls:
        driven = np.flatnonzero(kind != ACT_NONE)
        if driven.size:
            raise InputError(
                f"{model.name}: control {control!r} drives joint torques, but joint "
                f"{model.joint_names[driven[0]]} is driven by its servo's position "
                f"controller; build the plant with servos=ServoBank.torque_only(model)")
    else:
        free = np.flatnonzero(kind == ACT_NONE)
        if free.size:
            raise InputError(
                f"{model.name}: control {control!r} streams goals to position servos, "
                f"but joint {model.joint_names[free[0]]} has none (a torque-only joint); "
                f"build the plant with a ServoBank of the model")
    return model


def torque_limits(plant: Plantlike) -> FloatArray:
    """Each joint's torque limit ``(n,)`` (N·m; N): a servo's stall torque at its torque
    limit register; for a torque-input joint, its servo's stall torque at the model's
    supply voltage, a generic actuator's effort (inf for a joint with neither)."""
    bank, model = plant.servos, plant.model
    out = np.full(model.n, math.inf)
    for i, joint in enumerate(model.joints):
        if bank.kind[i] != ACT_NONE:
            out[i] = bank.params[i, P_STALL] * bank.regs[i, R_TORQUE_LIMIT]
        elif joint.servo is not None:
            out[i] = joint.servo.model.rating_at(model.servo_supply).stall_torque
        elif joint.drive is not None and joint.drive.effort is not None:
            out[i] = joint.drive.effort
    return out

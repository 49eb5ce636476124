"""Jogging in user units, for the GUI's jog tab and ``armlab jog`` alike.

A :class:`Jog` names what a step moves (a joint, or a Cartesian axis of a frame), and
the step and speed as the user types them: degrees (and °/s) for a revolute joint or a
turn of the tool, millimetres (and mm/s) for a prismatic joint or a move of the tool.
:func:`plan_step` converts them once and plans the step with
:func:`armlab.trajectory.jog.joint_step` or :func:`~armlab.trajectory.jog.cartesian_step`
(every sample checked against the limits and the safety envelope; a refused step raises
their errors). :func:`pose_text` is the one line a jog prints after a step.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from armlab import units
from armlab.app import operations
from armlab.errors import InputError
from armlab.model import Motion
from armlab.robot import Robot
from armlab.trajectory.jog import AXES, FRAMES, cartesian_step, joint_step

__all__ = ["AXES", "FRAMES", "SPEED_RANGE", "STEP_RANGE", "Jog", "plan_step", "pose_text"]

FloatArray = NDArray[np.float64]

#: what a step (° or mm) and a speed (°/s or mm/s) may be at the GUI and the CLI
STEP_RANGE = (0.01, 90.0)
SPEED_RANGE = (0.1, 360.0)


@dataclass(frozen=True)
class Jog:
    """What a step moves: ``joint`` (0-based) when ``axis`` is None, else the tool along
    or about ``axis`` (one of :data:`AXES`) of ``frame`` (``"base"`` or ``"tool"``);
    ``step`` ° or mm, ``speed`` °/s or mm/s (user units, positive)."""

    joint: int = 0
    axis: str | None = None
    frame: str = "base"
    step: float = 5.0
    speed: float = 20.0

    def with_joint(self, joint: int) -> Jog:
        return replace(self, joint=joint, axis=None)

    def with_axis(self, axis: str) -> Jog:
        return replace(self, axis=axis)

    def other_frame(self) -> Jog:
        return replace(self, frame=FRAMES[1 - FRAMES.index(self.frame)])

    def label(self, robot: Robot) -> str:
        """``joint theta2`` or ``tool x (base frame)``, with the step and speed."""
        if self.axis is None:
            joint = robot.joints[self.joint]
            unit = "mm" if joint.prismatic else "°"
            what = f"joint {joint.name}"
        else:
            unit = "mm" if self.axis in AXES[:3] else "°"
            what = f"tool {self.axis} ({self.frame} frame)"
        return f"{what}, step {self.step:g} {unit} at {self.speed:g} {unit}/s"


def _si(value: float, length: bool) -> float:
    return float(units.length_from_user(value) if length else units.angle_from_user(value))


def plan_step(robot: Robot, q: FloatArray, jog: Jog, direction: int) -> Motion:
    """The step of ``jog`` from ``q (n,)`` (SI) in ``direction`` (+1 or −1), checked."""
    if direction not in (1, -1):
        raise InputError(f"a jog's direction is +1 or -1; got {direction!r}")
    for name, value, (lo, hi) in (("step", jog.step, STEP_RANGE),
                                  ("speed", jog.speed, SPEED_RANGE)):
        if not lo <= value <= hi:
            raise InputError(f"the jog {name} takes {lo:g}..{hi:g}; got {value:g}")
    if jog.axis is None:
        if not 0 <= jog.joint < robot.n:
            raise InputError(f"{robot.name} has joints 1..{robot.n}; got {jog.joint + 1}")
        length = robot.joints[jog.joint].prismatic
        return joint_step(robot, q, jog.joint, direction * _si(jog.step, length),
                          _si(jog.speed, length))
    length = jog.axis in AXES[:3]
    return cartesian_step(robot, q, jog.axis, direction * _si(jog.step, length),
                          _si(jog.speed, length), jog.frame)


def pose_text(robot: Robot, q: FloatArray) -> str:
    """``theta1 10.0°, … | tool 300.0, 100.0, 200.0 mm, rpy 180.0, 0.0, 0.0°``."""
    joints = ", ".join(f"{j.name} {units.format_joint(float(v), j.prismatic, 1)}"
                       for j, v in zip(robot.joints, q, strict=True))
    pose = operations.pose(robot.fk(q))
    xyz = ", ".join(f"{v:.1f}" for v in pose.xyz)
    rpy = ", ".join(f"{v:.1f}" for v in pose.rpy)
    return f"{joints} | tool {xyz} mm, rpy {rpy}°"

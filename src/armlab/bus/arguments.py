"""Checking the arguments of the driver's public calls, before anything reaches the bus:
what :meth:`armlab.bus.Arm.connect` and :meth:`~armlab.bus.Arm.move_to` take, on top of
the value checks every caller shares (:mod:`armlab.checks`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from armlab.checks import flag, quote, real, text
from armlab.errors import InputError
from armlab.model import RobotModel
from armlab.robot import Robot
from armlab.trajectory.trajectory import sample_count

__all__ = ["MAX_SETTLE", "connect_arguments", "move_arguments"]

MAX_SETTLE = 3600.0          # s: a settle longer than an hour is a mistake in units
_SIM_OPTIONS = ("clock", "pace", "faults", "seed", "echo", "retries")
_FOLLOW_OPTIONS = ("settle", "tolerance", "on_measure", "measure_period")


def connect_arguments(robot: object, url: object, baud: object, check: object,
                   sim_options: Mapping[str, object]) -> None:
    """:meth:`armlab.bus.Arm.connect`'s arguments checked."""
    if not isinstance(robot, str | Robot | RobotModel):
        raise InputError(f"robot must be a robot's name, a model file's path, a Robot or "
                         f"a RobotModel; got {quote(robot)}")
    if url is not None:
        text("url", url)
    if baud is not None and (isinstance(baud, bool) or not isinstance(baud, int)
                             or baud <= 0):
        raise InputError(f"baud must be a positive integer (bit/s); got {quote(baud)}")
    flag("check", check)
    unknown = sorted(set(sim_options) - set(_SIM_OPTIONS))
    if unknown:
        raise InputError(f"unknown option {', '.join(unknown)}; Arm.connect takes "
                         f"{', '.join(_SIM_OPTIONS)}")


def move_arguments(profile: object, duration: object, dt: object,
                options: dict[str, Any]) -> tuple[float | None, float, bool]:
    """:meth:`armlab.bus.Arm.move_to`'s own arguments checked (``fit`` taken out of ``options``):
    ``(duration, dt, fit)``."""
    text("profile", profile)
    unknown = sorted(set(options) - {"fit", *_FOLLOW_OPTIONS})
    if unknown:
        raise InputError(f"unknown option {', '.join(unknown)}; move_to takes fit, "
                         f"{', '.join(_FOLLOW_OPTIONS)}")
    fit = flag("fit", options.pop("fit", False))
    step = real("dt", dt, positive=True, hi=1.0, unit="s")
    if duration is None:
        return None, step, fit
    period = real("duration", duration, positive=True, unit="s")
    try:
        sample_count(0.0, period, step)        # the most samples a motion may hold
    except InputError as exc:
        raise InputError(f"duration = {period:g} s at dt = {step:g} s: {exc}") from None
    return period, step, fit

"""Checking the arguments of the driver's public calls, before anything reaches the bus.

Each function takes the argument's name (as the caller wrote it) and its value, and
returns the value in the type the driver computes with, or raises
:class:`~armlab.errors.InputError` naming the argument and quoting the value (short: a
long value is cut). ``bool`` is no number here (``gripper(True)`` is a mistake, not
1 m), and a number must be finite unless said otherwise.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from armlab.errors import InputError
from armlab.model import RobotModel
from armlab.robot import Robot

__all__ = ["MAX_SAMPLES", "MAX_SETTLE", "callback", "connect_arguments", "flag",
           "joint_array", "move_arguments", "quote", "real", "sample_index", "text"]

_QUOTE = 40        # characters of a bad value a message shows
MAX_SETTLE = 3600.0          # s: a settle longer than an hour is a mistake in units
MAX_SAMPLES = 1_000_000      # a planned move's samples: memory, and hours of streaming
_SIM_OPTIONS = ("clock", "pace", "faults", "seed", "echo", "retries")
_FOLLOW_OPTIONS = ("settle", "tolerance", "on_measure", "measure_period")


def quote(value: object) -> str:
    """``value`` as a message shows it: its repr, cut to a few dozen characters."""
    try:
        text = repr(value)
    except Exception:
        text = f"<{type(value).__name__}>"
    return text if len(text) <= _QUOTE else text[:_QUOTE - 3] + "..."


def real(name: str, value: object, *, lo: float | None = None, hi: float | None = None,
         positive: bool = False, unit: str = "") -> float:
    """A finite real number (an int or float, numpy's included; not a bool), inside
    ``[lo, hi]`` and ``> 0`` when ``positive``."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise InputError(f"{name} must be a number; got {quote(value)} "
                         f"({type(value).__name__})")
    try:
        x = float(value)
    except OverflowError:
        raise InputError(f"{name} = {quote(value)} is too large") from None
    if not math.isfinite(x):
        raise InputError(f"{name} must be finite; got {x}")
    u = f" {unit}" if unit else ""
    if positive and x <= 0:
        raise InputError(f"{name} must be positive; got {x:g}{u}")
    if lo is not None and x < lo:
        raise InputError(f"{name} = {x:g}{u} is below its minimum {lo:g}{u}")
    if hi is not None and x > hi:
        raise InputError(f"{name} = {x:g}{u} is above its maximum {hi:g}{u}")
    return x


def flag(name: str, value: object) -> bool:
    """A bool (numpy's too); 0 and 1 are not one."""
    if not isinstance(value, bool | np.bool_):
        raise InputError(f"{name} must be True or False; got {quote(value)}")
    return bool(value)


def text(name: str, value: object) -> str:
    if not isinstance(value, str):
        raise InputError(f"{name} must be a string; got {quote(value)}")
    return value


def sample_index(name: str, value: object) -> int:
    """A non-negative int (not a bool)."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Integral) \
            or int(value) < 0:
        raise InputError(f"{name} must be a non-negative integer; got {quote(value)}")
    return int(value)


def callback(name: str, value: object) -> Callable[..., Any]:
    if not callable(value):
        raise InputError(f"{name} must be a function; got {quote(value)}")
    return value


def joint_array(name: str, value: object) -> NDArray[np.float64]:
    """An array of real numbers as float64 (any shape; the caller checks it): no strings,
    no objects, no booleans, no complex numbers. NaN and infinity pass: the limit check
    names the joint they are in."""
    try:
        a = np.asarray(value)
    except (ValueError, TypeError, OverflowError) as exc:    # ragged nesting and the like
        raise InputError(f"{name} is not an array of numbers: {quote(value)} ({exc})"
                         ) from None
    if a.dtype.kind not in "iuf":
        what = {"b": "booleans", "c": "complex numbers", "O": "Python objects",
                "U": "strings", "S": "bytes"}.get(a.dtype.kind, f"dtype {a.dtype}")
        raise InputError(f"{name} must hold real numbers, not {what}: {quote(value)}")
    return a.astype(np.float64)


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
    if period / step > MAX_SAMPLES:
        raise InputError(f"duration {period:g} s at dt {step:g} s is {period / step:.3g} "
                         f"samples; a move streams at most {MAX_SAMPLES} (hold them in "
                         f"memory, send each): a longer dt or a shorter move")
    return period, step, fit

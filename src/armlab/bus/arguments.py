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
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from armlab.errors import InputError

__all__ = ["callback", "flag", "joint_array", "quote", "real", "sample_index", "text"]

_QUOTE = 40        # characters of a bad value a message shows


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

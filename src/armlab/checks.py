"""Checking a caller's values on the way in: the one place for "a finite number in a
range", "a bool", "a text", "an array of real numbers", whoever the caller is (the
driver's public calls, the GUI's controls, the CLI's options).

Each function takes the value's name (as the caller knows it: an argument, a control's
label, an option) and the value, and returns it in the type armlab computes with, or
raises :class:`~armlab.errors.InputError` naming it and quoting the value short
(:func:`~armlab.errors.short_repr`: a megabyte of text or a 300-digit integer is never
echoed). ``bool`` is no number here (``gripper(True)`` is a mistake, not 1 m), and a
number must be finite. numpy is imported only by the array check (the CLI quotes
with this module before it needs numpy). What a value means for a robot (a joint's limits, a servo's
range) is checked where that lives, not here.
"""

from __future__ import annotations

import math
import numbers
import sys
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from armlab.errors import InputError, short_repr

if TYPE_CHECKING:
    from numpy.typing import NDArray

__all__ = ["QUOTE", "callback", "count", "flag", "quote", "real", "real_array", "text"]

QUOTE = 40                 # characters of a bad value a message shows


def quote(value: object) -> str:
    """``value`` as a message quotes it: its repr, cut to :data:`QUOTE` characters."""
    return short_repr(value, QUOTE)


def real(name: str, value: object, *, lo: float | None = None, hi: float | None = None,
         positive: bool = False, unit: str = "") -> float:
    """A finite real number (an int or float, numpy's included; not a bool), inside
    ``[lo, hi]`` and ``> 0`` when ``positive``."""
    # numbers.Real holds numpy's floats and ints, not its bool_; Python's bool is an int
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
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


def count(name: str, value: object, *, minimum: int = 0) -> int:
    """A whole number ``>= minimum`` (an int, numpy's included; not a bool)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) \
            or int(value) < minimum:
        raise InputError(f"{name} must be a whole number >= {minimum}; got {quote(value)}")
    return int(value)


def flag(name: str, value: object) -> bool:
    """A bool (numpy's too); 0 and 1 are not one."""
    if not _is_bool(value):
        raise InputError(f"{name} must be True or False; got {quote(value)}")
    return bool(value)


def _is_bool(value: object) -> bool:
    """A bool, Python's or numpy's (a numpy bool exists only once numpy is imported)."""
    np = sys.modules.get("numpy")
    return isinstance(value, bool) or (np is not None and isinstance(value, np.bool_))


def text(name: str, value: object, *, limit: int | None = None) -> str:
    """A ``str``, of at most ``limit`` characters when given."""
    if not isinstance(value, str):
        raise InputError(f"{name} must be a string; got {quote(value)}")
    if limit is not None and len(value) > limit:
        raise InputError(f"{name} takes at most {limit} characters; got {len(value)}: "
                         f"{quote(value)}")
    return value


def callback(name: str, value: object) -> Callable[..., Any]:
    if not callable(value):
        raise InputError(f"{name} must be a function; got {quote(value)}")
    return value


def real_array(name: str, value: object) -> NDArray[Any]:
    """An array of real numbers as float64 (any shape; the caller checks it): no strings,
    no objects, no booleans, no complex numbers. NaN and infinity pass: the caller's
    check (a joint's limits) names the element they are in."""
    import numpy as np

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

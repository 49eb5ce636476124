"""What a tab's controls may send, checked before a value reaches the session.

A browser tab can send any value for any control (viser casts it to the control's type:
``float("nan")``, ``float("1e308")``), and can change a control's own ``min``, ``max`` or
``options`` as well. So the checks here are the view's, fixed when the control is made,
never read back from the control: a :data:`Check` takes the value a tab sent and returns
it, or raises :class:`~armlab.errors.InputError` with a one-line message naming the
control, the value (shortened) and what it accepts.

Typed numbers (a target's mm and degrees, a joint, the period) are text fields checked by
:func:`typed`: viser's number inputs send nothing for an empty or non-numeric entry (the
old value silently stays), parse ``12abc`` as 12 and clamp an out-of-range value without
a word, so the view parses the text itself and says what is wrong beside the field.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Sequence

import numpy as np

from armlab import checks
from armlab.checks import quote
from armlab.errors import InputError

__all__ = ["ANGLE_LIMIT_DEG", "TARGET_LIMIT_MM", "Check", "choice", "field_text", "flag",
           "number", "position", "text", "typed"]

TARGET_LIMIT_MM = 5000.0     # |x|, |y|, |z| of a target (mm): ten times the arms' reach
ANGLE_LIMIT_DEG = 360.0      # |roll|, |pitch|, |yaw| (degrees)
TEXT_LIMIT = 200             # characters of a typed URL

Check = Callable[[object], object]


def number(label: str, lo: float, hi: float) -> Check:
    """A finite number in ``lo..hi``."""
    return lambda value: checks.real(label, value, lo=lo, hi=hi)


def typed(name: str, unit: str, lo: float, hi: float, bounds: str = "range") -> Check:
    """A number typed as text (a number assigned by the program passes too), finite and
    in ``lo..hi`` (user units: ``unit`` is "mm", "°", "s" or "kg"); the one-line error
    names ``name``, the value and the ``bounds`` ("limits" for a joint's)."""
    u = unit if unit == "°" else f" {unit}"

    def check(value: object) -> object:
        if isinstance(value, numbers.Real) and not isinstance(value, bool):
            value = str(value)
        if not isinstance(value, str):
            raise InputError(f"{name} takes a number typed as text; got {quote(value)}")
        entry = value.strip()
        if not entry:
            raise InputError(f"{name} is empty: type a number ({unit})")
        try:
            x = float(entry)
        except ValueError:
            raise InputError(f"{name} = {quote(entry)} is not a number ({unit})") from None
        if not math.isfinite(x):
            raise InputError(f"{name} = {entry} is not a finite number ({unit})")
        if not lo <= x <= hi:
            raise InputError(f"{name} = {x:g}{u} is outside its {bounds} "
                             f"[{lo:g}, {hi:g}]{u}")
        return x
    return check


def field_text(value: float) -> str:
    """How a typed field shows a number: at most 3 decimals, no trailing zeros."""
    entry = f"{value:.3f}".rstrip("0").rstrip(".")
    return "0" if entry in ("-0", "") else entry


def choice(label: str, options: Callable[[], Sequence[str]]) -> Check:
    """One of ``options()`` (read when the value comes: a solution list changes)."""
    def check(value: object) -> object:
        offered = options()
        if value not in offered:
            raise InputError(f"{label} takes one of {', '.join(offered)}; got "
                             f"{quote(value)}")
        return value
    return check


def text(label: str, limit: int = TEXT_LIMIT) -> Check:
    return lambda value: checks.text(label, value, limit=limit)


def flag(label: str) -> Check:
    return lambda value: checks.flag(label, value)


def position(label: str, limit_m: float) -> Check:
    """A point ``(3,)`` in metres, every coordinate finite and within ``±limit_m``."""
    def check(value: object) -> object:
        try:
            p = np.asarray(value, dtype=float).reshape(3)
        except (TypeError, ValueError):
            p = np.full(3, np.nan)
        if not (np.all(np.isfinite(p)) and np.all(np.abs(p) <= limit_m)):
            raise InputError(f"{label} must lie within ±{limit_m:g} m on each axis; got "
                             f"{quote(value)}")
        return p
    return check

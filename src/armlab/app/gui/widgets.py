"""What a tab's controls may send, checked before a value reaches the session.

A browser tab can send any value for any control (viser casts it to the control's type:
``float("nan")``, ``float("1e308")``), and can change a control's own ``min``, ``max`` or
``options`` as well. So the checks here are the view's, fixed when the control is made,
never read back from the control: a :data:`Check` takes the value a tab sent and returns
it, or raises :class:`~armlab.errors.InputError` with a one-line message naming the
control, the value (shortened) and what it accepts.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from armlab import checks
from armlab.checks import quote
from armlab.errors import InputError

__all__ = ["ANGLE_LIMIT_DEG", "TARGET_LIMIT_MM", "Check", "choice", "flag", "number",
           "position", "text"]

TARGET_LIMIT_MM = 5000.0     # |x|, |y|, |z| of a target (mm): ten times the arms' reach
ANGLE_LIMIT_DEG = 360.0      # |roll|, |pitch|, |yaw| (degrees)
TEXT_LIMIT = 200             # characters of a typed URL

Check = Callable[[object], object]


def number(label: str, lo: float, hi: float) -> Check:
    """A finite number in ``lo..hi``."""
    return lambda value: checks.real(label, value, lo=lo, hi=hi)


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

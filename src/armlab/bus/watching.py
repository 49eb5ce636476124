"""Watching an arm that something else moves: read, never write.

:func:`watch` reads every joint of a connected :class:`~armlab.bus.Arm` every ``period``
s on the arm's clock (and, every ``diagnostics_period`` s, every device's condition into
the arm's recording, where one is attached) until ``duration`` has passed or ``stop`` is
set. It sends no goal and switches no torque: only READs (or one group read a reading on
a Protocol 2.0 bus), so it can watch a simulated arm served on a socket
(``armlab sim-bus``) while another program moves it. A read that fails is counted and the
watch goes on (:attr:`Watched.missed`); a servo error is reported the same way, since
what the other program does about it is not the watcher's business.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from armlab import checks
from armlab.bus import recorder
from armlab.bus.errors import BusTimeoutError, PacketError, ServoError

if TYPE_CHECKING:
    from armlab.bus.arm import Arm

__all__ = ["MAX_RATE", "Watched", "check_rate", "watch"]

FloatArray = NDArray[np.float64]

_SLACK = 1e-9      # s: a grid time that rounding puts a hair past the end still counts

#: readings a second at most (Hz): a Protocol 1.0 arm's six READs take a few ms each
MAX_RATE = 100.0


def check_rate(rate: object, option: str = "rate") -> float:
    """A reading rate (Hz) for :func:`watch`'s callers: a real number in
    (0, :data:`MAX_RATE`]; else an InputError naming ``option``."""
    return checks.real(option, rate, positive=True, hi=MAX_RATE, unit="Hz")


@dataclass(frozen=True)
class Watched:
    """What :func:`watch` did: ``readings`` taken, reads ``missed``, the clock time it
    ran (s) and the ``last`` joints read ``(n,)`` (None before any)."""

    readings: int
    missed: int
    duration: float
    last: FloatArray | None


def watch(arm: Arm, period: float = 0.04, *, duration: float | None = None,
          stop: threading.Event | None = None,
          on_reading: Callable[[float, FloatArray], None] | None = None,
          diagnostics_period: float = 1.0) -> Watched:
    """Read ``arm``'s joints every ``period`` s (module docstring); ``on_reading(t, q)``
    gets each reading (clock time s, joints SI). Returns a :class:`Watched`."""
    period = checks.real("period", period, positive=True, hi=60.0, unit="s")
    if duration is not None:
        duration = checks.real("duration", duration, lo=0.0, unit="s")
    diagnostics_period = checks.real("diagnostics_period", diagnostics_period,
                                     positive=True, unit="s")
    stop = threading.Event() if stop is None else stop
    clock = arm.clock
    start = clock.now()
    end = math.inf if duration is None else start + duration + _SLACK
    next_status = start
    k = readings = missed = 0
    last: FloatArray | None = None
    while not stop.is_set() and start + k * period <= end:
        if clock.now() >= next_status:
            recorder.record_diagnostics(arm)
            next_status = clock.now() + diagnostics_period - _SLACK
        try:
            last = arm.joints()
            readings += 1
            if on_reading is not None:
                on_reading(clock.now(), last)
        except (BusTimeoutError, PacketError, ServoError):
            missed += 1
        # the next reading on the period's grid, never two to catch up on a slow bus
        k = max(k + 1, math.ceil((clock.now() - start) / period - _SLACK))
        clock.sleep_until(start + k * period)
    return Watched(readings, missed, clock.now() - start, last)

"""Time for the bus layer: the :class:`Clock` protocol and the real clock.

The driver, the streaming scheduler and the simulator never read the time themselves;
they ask a clock. :class:`RealClock` is the wall clock; the simulator adds a virtual one
(:class:`armlab.bus.sim.VirtualClock`) whose sleeps cost no time.
"""

from __future__ import annotations

import time
from typing import Protocol

__all__ = ["Clock", "RealClock"]

# time.sleep overshoots by up to a scheduler tick; sleep coarsely until this close to
# the target, then spin the rest so a deadline is met to within microseconds
_SPIN = 0.5e-3    # s


class Clock(Protocol):
    """Seconds as a float, and a way to wait for a time."""

    def now(self) -> float: ...

    def sleep_until(self, t: float) -> None: ...


class RealClock:
    """``time.perf_counter`` (s); ``sleep_until`` sleeps, then spins the last 0.5 ms."""

    def now(self) -> float:
        return time.perf_counter()

    def sleep_until(self, t: float) -> None:
        left = t - time.perf_counter()
        if left > _SPIN:
            time.sleep(left - _SPIN)
        while time.perf_counter() < t:
            pass

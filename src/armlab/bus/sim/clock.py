"""The simulator's virtual clock: time that jumps.

The simulator never reads the time itself; it asks its clock (an
:class:`armlab.bus.clock.Clock`, by default the real one). With a :class:`VirtualClock` a
test (or the benchmark's "simulated clock") decides how time passes: ``sleep_until`` jumps
there at once, so a 2 s move takes no wall time.
"""

from __future__ import annotations

import time

__all__ = ["VirtualClock"]


class VirtualClock:
    """Time that passes only when someone sleeps (s).

    ``now()`` is an offset that ``sleep_until`` advances instantly (never backwards). With
    ``real_time=True`` the real time elapsed since construction is added, so the host's
    own CPU time counts while sleeps still cost nothing.
    """

    def __init__(self, real_time: bool = False, start: float = 0.0):
        self.real_time = real_time
        self._offset = start
        self._t0 = time.perf_counter()

    def now(self) -> float:
        return self._time()

    def _time(self) -> float:
        # sleep_until reads the time here, not through now(), so a subclass may override
        # now() in terms of sleep_until (a clock whose every reading costs time)
        if self.real_time:
            return self._offset + (time.perf_counter() - self._t0)
        return self._offset

    def sleep_until(self, t: float) -> None:
        now = self._time()
        if t > now:
            self._offset += t - now

    def advance(self, dt: float) -> None:
        """Let ``dt`` seconds pass (negative values are ignored)."""
        self.sleep_until(self._time() + dt)

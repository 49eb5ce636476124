"""Streaming: a deadline scheduler, and what a stream reads between its samples.

:class:`Deadlines`: tick k is due at ``start + offsets[k]``. Deadlines are absolute, so a
late tick never pushes the next ones back (no drift). A tick that starts after its
deadline plus ``tolerance`` counts as late; when the loop has fallen behind by more than a
whole step, the samples already in the past are skipped (sending them would only make the
arm lag) and counted.

:class:`FollowReport`: what a streamed move did.

:class:`Watch`: one device read a tick, so a servo's error bits stop the stream, while a
read that fails on a noisy line does not (up to :data:`MAX_MISSED` in a row).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from armlab.bus.clock import Clock
from armlab.bus.errors import BusTimeoutError, PacketError, ServoError

__all__ = ["MAX_MISSED", "Deadlines", "FollowReport", "TickStats", "Watch"]

MAX_MISSED = 3            # status reads in a row that may fail during a streamed move


@dataclass
class TickStats:
    """``ticks`` run, ``late`` ticks (started past deadline + tolerance), ``skipped``
    samples (already in the past), worst lateness (s)."""

    ticks: int = 0
    late: int = 0
    skipped: int = 0
    max_lateness: float = 0.0


class Deadlines:
    """Iterate over the indices of ``offsets`` (s from the start, increasing), each one
    yielded at (or just after) its deadline on ``clock``."""

    def __init__(self, offsets: Sequence[float], clock: Clock, *, start: float | None = None,
                 tolerance: float = 0.002):
        self.offsets = offsets
        self.clock = clock
        self.start = clock.now() if start is None else start
        self.tolerance = tolerance
        self.stats = TickStats()

    def __iter__(self) -> Iterator[int]:
        clock, offsets, stats = self.clock, self.offsets, self.stats
        k, n = 0, len(offsets)
        while k < n:
            deadline = self.start + offsets[k]
            now = clock.now()
            if now < deadline:
                clock.sleep_until(deadline)
                now = clock.now()
            # skip samples whose successor is already due, but never the last one
            while k + 1 < n and now >= self.start + offsets[k + 1]:
                k += 1
                stats.skipped += 1
            lateness = now - (self.start + offsets[k])
            stats.max_lateness = max(stats.max_lateness, lateness)
            if lateness > self.tolerance:
                stats.late += 1
            stats.ticks += 1
            yield k
            k += 1


class Watch:
    """What a stream reads between samples: ``read(id)`` of one of ``ids`` a tick, in turn
    (its status carries any error bits), or, every ``period`` s, ``measure()`` instead (all
    joints, for a GUI's measured arm). A read that fails even after the link's retries is
    tolerated (the next sample goes out anyway) unless :data:`MAX_MISSED` fail in a row;
    a servo error is never tolerated."""

    def __init__(self, clock: Clock, ids: Sequence[int], read: Callable[[int], object],
                 measure: Callable[[], None] | None = None, period: float = 0.04):
        self.clock = clock
        self.ids = ids
        self.read = read
        self.measure = measure
        self.period = period
        self.next_measure = clock.now()
        self.missed = 0
        self._in_a_row = 0

    def tick(self, k: int) -> None:
        try:
            now = self.clock.now()
            if self.measure is not None and now >= self.next_measure:
                # never behind by more than one period: a slow bus must not read every tick
                self.next_measure = max(self.next_measure + self.period, now)
                self.measure()
            elif self.ids:
                self.read(self.ids[k % len(self.ids)])
        except ServoError:
            raise
        except (BusTimeoutError, PacketError):
            self.missed += 1
            self._in_a_row += 1
            if self._in_a_row >= MAX_MISSED:
                raise
        else:
            self._in_a_row = 0


@dataclass
class FollowReport:
    """What a streamed move did. Times in s, joint values SI."""

    samples: int
    sent: int
    ticks: TickStats
    duration: float
    final: NDArray[np.float64]
    goal: NDArray[np.float64]
    arrived: bool
    retries: int = 0
    timeouts: int = 0
    missed_reads: int = 0     # status reads that failed even after retries (tolerated)

    @property
    def error(self) -> float:
        """Largest |final − goal| over the joints (rad or m)."""
        return float(np.nanmax(np.abs(self.final - self.goal)))

    def summary(self) -> str:
        t = self.ticks
        state = "arrived" if self.arrived else "did not arrive"
        return (f"{self.sent} of {self.samples} samples sent in {self.duration:.3f} s, "
                f"{t.late} late ticks (worst {t.max_lateness * 1e3:.2f} ms), {t.skipped} "
                f"skipped; {state}; {self.retries} retries, {self.timeouts} timeouts")

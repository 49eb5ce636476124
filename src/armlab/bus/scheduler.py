"""A deadline scheduler for streaming: tick k is due at ``start + offsets[k]``.

Deadlines are absolute, so a late tick never pushes the next ones back (no drift). A tick
that starts after its deadline plus ``tolerance`` counts as late; when the loop has fallen
behind by more than a whole step, the samples already in the past are skipped (sending
them would only make the arm lag) and counted.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass

from armlab.bus.clock import Clock

__all__ = ["Deadlines", "TickStats"]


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

"""What the pty and the TCP server of the simulated bus share: the bus they serve, their
counters, and how a reply waits for its time on the bus's clock.

On a :class:`~armlab.bus.clock.RealClock` a reply waits in :func:`precise_sleep_until`:
a sleep until 0.2 ms before its time, then a spin, so it leaves within a few µs; any other
clock is asked to ``sleep_until`` (a virtual clock jumps there at once).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

from armlab.bus.clock import Clock, RealClock

__all__ = ["HOT", "POLL", "WRITE_TIMEOUT", "BaseServer", "ReplyLike", "ServerStats",
           "Transactor", "precise_sleep_until"]

POLL = 0.05            # s, how often an idle loop looks at its stop event
WRITE_TIMEOUT = 0.5    # s, a reply the client does not take in this time is dropped
HOT = 0.2e-3           # s, how long a loop polls for the next request after a transaction
# On a real clock: time.sleep overshoots by ~0.1 ms (up to ~0.2 ms at the 95th
# percentile), so sleep until this close to a reply's time, then spin
_SPIN = 0.2e-3         # s


class ReplyLike(Protocol):
    """What ``transact`` returns: bytes due on the wire at clock time ``at``."""

    @property
    def at(self) -> float: ...
    @property
    def data(self) -> bytes: ...


class Transactor(Protocol):
    """A simulated bus: ``SimBus`` or ``FaultyBus`` (armlab.bus.sim)."""

    def transact(self, data: bytes) -> Sequence[ReplyLike]: ...


@dataclass
class ServerStats:
    """Counters of one server: bytes in and out, replies written, bytes dropped because the
    client did not read them (or had gone), the worst lateness of a reply against its
    ``at`` (s, measured on the bus's clock just before the write); on TCP, clients
    accepted, refused (past the limit) and disconnected for idling, and half packets
    discarded after the packet timeout."""

    received: int = 0
    sent: int = 0
    replies: int = 0
    dropped: int = 0
    clients: int = 0
    max_late: float = 0.0
    refused: int = 0
    idle_closed: int = 0
    partials_discarded: int = 0


def precise_sleep_until(t: float) -> None:
    """Wait for ``perf_counter() >= t`` (the RealClock's time) to within a few µs."""
    left = t - time.perf_counter()
    if left > 1.5 * _SPIN:
        time.sleep(left - _SPIN)
    while time.perf_counter() < t:
        pass                     # not sched_yield: that can hand the CPU away for ms


class BaseServer:
    """A server of ``bus``: its clock (the bus's own unless given), counters and reply
    wait; :meth:`serve` runs until ``stop`` is set, :meth:`close` frees what it holds."""

    url: str

    def __init__(self, bus: Transactor, clock: Clock | None):
        if clock is None:
            clock = getattr(bus, "clock", None)
            if clock is None:
                raise TypeError("serve a bus that has a .clock, or pass clock=")
        self.bus = bus
        self.clock: Clock = clock
        self._wait_until = precise_sleep_until if isinstance(clock, RealClock) \
            else clock.sleep_until
        self.stats = ServerStats()
        self.hot = HOT
        self._keep_up = getattr(bus, "keep_up", None)

    def idle(self) -> None:
        """Nothing to do for now: let the bus catch its physics up to the present (a
        packet after a quiet spell then replies at once)."""
        if self._keep_up is not None:
            self._keep_up()

    def serve(self, stop: threading.Event) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def close(self) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

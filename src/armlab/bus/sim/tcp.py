"""The simulated bus on TCP: many clients at once in front of one logical bus.

Each connection frames its own bytes (:mod:`.connection`), so the bus gets whole units
only and one client's half packet can never be completed by another's bytes. One thread
does everything (a selector over the listener and the connections), so the bus, which is
not thread-safe, is only ever used from it, and one transaction (a unit and its replies,
each written at its time) runs at a time, as on a half-duplex wire. The connections with
a complete unit waiting take turns, one unit each, in the order they became ready; the
one that just ran goes behind those that became ready meanwhile. A client that is idle,
stalled mid-packet, not reading (its replies wait in its own buffer, and nothing more is
read from it until they are taken or dropped after :data:`WRITE_TIMEOUT`) or gone delays
no one, and a busy one delays another by one transaction at most.

Deadlines, per connection, on ``time.monotonic()`` (real time whatever the bus's clock):
a half packet not complete ``packet_timeout`` s after its first byte is discarded and the
connection kept, as a servo drops a stalled packet and listens on; a client that sends
nothing for ``idle_timeout`` s is disconnected. Past ``max_clients`` a new client is
accepted and closed at once, before any byte is sent (it reads end of stream), and the
refusal is logged, one line, at most one a second.
"""

from __future__ import annotations

import logging
import selectors
import socket
import threading
import time
from collections import deque
from collections.abc import Callable

from armlab.bus.clock import Clock
from armlab.bus.sim.bus import STALL_TIMEOUT
from armlab.bus.sim.connection import Connection, Framer, PacketFramer
from armlab.bus.sim.serving import POLL, WRITE_TIMEOUT, BaseServer, Transactor
from armlab.errors import InputError

__all__ = ["DEFAULT_HOST", "IDLE_TIMEOUT", "MAX_CLIENTS", "MAX_CLIENTS_CAP", "MAX_TIMEOUT",
           "PACKET_TIMEOUT", "TcpServer"]

DEFAULT_HOST = "127.0.0.1"
MAX_CLIENTS = 16       # clients served at once
MAX_CLIENTS_CAP = 1000  # the most one may ask for (each costs a file descriptor)
IDLE_TIMEOUT = 600.0   # s, a client silent this long is disconnected
PACKET_TIMEOUT = STALL_TIMEOUT  # s, a half packet this old is discarded (a servo's rule)
MAX_TIMEOUT = 1e6      # s, the longest timeout one may ask for (11 days)
_BACKLOG = 64          # pending connections the kernel holds for accept
_SWEEP_MIN = 1e-3      # s, the deadlines are looked at no more often than this
_NOTE_EVERY = 1.0      # s, refusals are logged at most this often

_log = logging.getLogger(__name__)


class TcpServer(BaseServer):
    """A bus on a TCP port (``port=0``: any free one) for up to ``max_clients`` clients at
    once (module docstring). ``idle_timeout``: a client that sends nothing for this long
    (s) is disconnected; ``packet_timeout``: a half packet that is not complete this long
    (s) after its first byte is discarded and the connection kept; ``framing`` makes each
    connection's :class:`~.connection.Framer` (default: Protocol 1.0 packets)."""

    def __init__(self, bus: Transactor, *, host: str = DEFAULT_HOST, port: int = 0,
                 clock: Clock | None = None, max_clients: int = MAX_CLIENTS,
                 idle_timeout: float = IDLE_TIMEOUT, packet_timeout: float = PACKET_TIMEOUT,
                 framing: Callable[[], Framer] = PacketFramer):
        super().__init__(bus, clock)
        _check_limits(max_clients, idle_timeout, packet_timeout)
        self.max_clients = max_clients
        self.idle_timeout = float(idle_timeout)
        self.packet_timeout = float(packet_timeout)
        self._framing = framing
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        self._listener = socket.socket(family, socket.SOCK_STREAM)
        try:
            self._listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            self._listener.bind((host, port))
            # room for a burst of connections, so that those past the limit are accepted
            # and refused at once rather than left retrying their SYN
            self._listener.listen(max(_BACKLOG, max_clients))
            self._listener.setblocking(False)
        except BaseException:
            self._listener.close()
            raise
        self.host = host
        self.port: int = self._listener.getsockname()[1]
        self.url = f"socket://[{host}]:{self.port}" if ":" in host else \
            f"socket://{host}:{self.port}"
        self._sel = selectors.DefaultSelector()
        self._live: list[Connection] = []        # open connections, in accept order
        self._ready: deque[Connection] = deque()  # connections with a unit waiting
        self._last: Connection | None = None     # the one whose unit ran last
        self._noted_at = float("-inf")
        self._unnoted = 0

    def serve(self, stop: threading.Event) -> None:
        sel = self._sel
        sel.register(self._listener, selectors.EVENT_READ, None)
        hot_until = next_sweep = 0.0
        try:
            while not stop.is_set():
                if self._ready or self._last is not None or time.perf_counter() < hot_until:
                    timeout = 0.0
                else:
                    timeout = max(0.0, min(POLL, next_sweep - time.monotonic()))
                events = sel.select(timeout)
                if not events and timeout > 0.0:
                    self.idle()
                now = time.monotonic()
                for key, mask in events:
                    if key.data is None:
                        self._accept(now)
                    else:
                        self._io(key.data, mask, now)
                self._requeue_last()
                if self._ready:
                    self._transact(self._ready.popleft())
                    hot_until = time.perf_counter() + self.hot
                now = time.monotonic()
                if now >= next_sweep:
                    next_sweep = self._sweep(now)
        finally:
            self._close_all()

    def _accept(self, now: float) -> None:
        try:
            sock, address = self._listener.accept()
        except OSError:          # gone between select and accept, or out of descriptors
            return
        peer = _peer(address)
        if len(self._live) >= self.max_clients:
            sock.close()         # before a byte is sent: the client reads end of stream
            self.stats.refused += 1
            self._note_refusal(peer, now)
            return
        conn = Connection(sock, peer, self._framing(), now)
        self._live.append(conn)
        self._sel.register(sock, selectors.EVENT_READ, conn)
        self.stats.clients += 1

    def _note_refusal(self, peer: str, now: float) -> None:
        """One log line per refused client, at most one every :data:`_NOTE_EVERY` s (a
        flood of connections must not flood the log)."""
        self._unnoted += 1
        if now - self._noted_at < _NOTE_EVERY:
            return
        more = (f" ({self._unnoted - 1} more refused since the last note)"
                if self._unnoted > 1 else "")
        _log.warning("armlab sim-bus: refused a client from %s: %d clients are connected, "
                     "the most this server takes%s", peer, self.max_clients, more)
        self._noted_at, self._unnoted = now, 0

    def _io(self, conn: Connection, mask: int, now: float) -> None:
        if mask & selectors.EVENT_WRITE and conn.out:
            self.stats.sent += conn.flush(now)
        if mask & selectors.EVENT_READ:
            self.stats.received += conn.receive(now)
            if conn.packets and not conn.waiting and conn is not self._last:
                self._ready.append(conn)
                conn.waiting = True
        self._settle(conn)

    def _requeue_last(self) -> None:
        """The connection whose unit just ran goes to the back of the line, behind those
        that became ready meanwhile: one unit per turn, round-robin."""
        last, self._last = self._last, None
        if last is not None and last.packets and not last.waiting:
            self._ready.append(last)
            last.waiting = True

    def _transact(self, conn: Connection) -> None:
        """Run one unit of ``conn`` on the bus and write its replies, each at its time."""
        conn.waiting = False
        self._last = conn
        unit = conn.packets.popleft()
        clock = self.clock
        for reply in self.bus.transact(unit):
            if clock.now() < reply.at:
                self._wait_until(reply.at)
            late = clock.now() - reply.at
            if late > self.stats.max_late:
                self.stats.max_late = late
            if conn.open:
                self.stats.sent += conn.send(reply.data, time.monotonic())
                self.stats.replies += 1
            else:                # the client has gone; its packet still ran
                self.stats.dropped += len(reply.data)
        self._settle(conn)

    def _settle(self, conn: Connection) -> None:
        """Close a connection whose client went; else wait for room to write while replies
        are pending (and read nothing from it meanwhile), for bytes otherwise."""
        if conn not in self._live:
            return
        if not conn.open:
            self._drop(conn)
            return
        want = selectors.EVENT_WRITE if conn.out else selectors.EVENT_READ
        if self._sel.get_key(conn.sock).events != want:
            self._sel.modify(conn.sock, want, conn)

    def _drop(self, conn: Connection) -> None:
        self._live.remove(conn)
        self._sel.unregister(conn.sock)
        self.stats.dropped += conn.drop_output()
        conn.close()

    def _sweep(self, now: float) -> float:
        """Apply the deadlines: replies not taken, half packets, idle clients. Returns
        when to look again."""
        soonest = now + POLL
        for conn in list(self._live):
            if conn.stuck_since is not None and now - conn.stuck_since >= WRITE_TIMEOUT:
                self.stats.dropped += conn.drop_output()
                self._settle(conn)
            if conn.partial_since is not None and \
                    now - conn.partial_since >= self.packet_timeout:
                self.stats.partials_discarded += 1
                conn.discard_partial()
            if now - conn.last_rx >= self.idle_timeout and not conn.packets and not conn.out:
                self.stats.idle_closed += 1
                self._drop(conn)
                continue
            soonest = min(soonest, conn.last_rx + self.idle_timeout)
            if conn.partial_since is not None:
                soonest = min(soonest, conn.partial_since + self.packet_timeout)
            if conn.stuck_since is not None:
                soonest = min(soonest, conn.stuck_since + WRITE_TIMEOUT)
        return max(soonest, now + _SWEEP_MIN)

    def _close_all(self) -> None:
        for conn in list(self._live):
            self._drop(conn)
        self._ready.clear()
        self._last = None
        self._sel.unregister(self._listener)

    def close(self) -> None:
        self._listener.close()
        self._sel.close()


def _peer(address: object) -> str:
    if isinstance(address, tuple) and len(address) >= 2:
        host, port = address[0], address[1]
        return f"[{host}]:{port}" if ":" in str(host) else f"{host}:{port}"
    return str(address)


def _check_limits(max_clients: int, idle_timeout: float, packet_timeout: float) -> None:
    if isinstance(max_clients, bool) or not isinstance(max_clients, int) \
            or not 1 <= max_clients <= MAX_CLIENTS_CAP:
        raise InputError(f"max_clients must be a whole number in 1..{MAX_CLIENTS_CAP}; "
                         f"got {max_clients!r}")
    for name, value in (("idle_timeout", idle_timeout), ("packet_timeout", packet_timeout)):
        if isinstance(value, bool) or not isinstance(value, int | float) \
                or not 0 < value <= MAX_TIMEOUT:
            raise InputError(f"{name} must be a number of seconds in (0, {MAX_TIMEOUT:g}]; "
                             f"got {value!r}")

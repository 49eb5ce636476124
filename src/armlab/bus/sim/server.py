"""Serve a simulated bus to other programs, over a pseudo-terminal or TCP.

Anything that opens a serial port (the official dynamixel-sdk, a terminal, armlab's own
transports) can then talk to the simulated arm byte for byte:

- **pty**: ``os.openpty()``; clients open the slave's path (``/dev/pts/N``). The slave is
  put in raw mode without echo (a client that hears its own instruction takes it for the
  reply) and the server keeps its own slave descriptor open, so the master never reads
  EIO when a client closes the port and the next client finds the same path.
- **TCP** on ``socket://HOST:PORT`` (pyserial's URL form): up to ``max_clients`` clients
  at once (default 16) share one logical bus, as the host programs on one half-duplex
  wire would. Each connection frames its own bytes (:mod:`.connection`), so the bus gets
  whole packets only and one client's half packet can never be completed by another's
  bytes. The bus runs one transaction at a time (a packet and its replies), and the
  connections with a complete packet waiting take turns, one packet each, in the order
  they became ready: a client that is idle, stalled mid-packet, not reading, or gone
  delays no one, and a busy one delays another by at most one transaction. A half packet
  not complete ``packet_timeout`` s after its first byte (default 0.1 s, a servo's own
  rule) is discarded and the connection kept, as a servo drops it and listens on; a
  client that sends nothing for ``idle_timeout`` s (default 600) is disconnected. A
  client past the limit is accepted and closed at once, before any byte is sent (it
  reads end of stream), and the refusal is logged, one line (at most one a second).

The pty loop reads what arrives (``select`` with a short timeout so a stop request is
seen) and hands it to ``bus.transact``; both servers write each reply once the bus's
clock reaches its ``at`` (with wire-time pacing, when the reply's last byte would leave
the servo). On a :class:`~armlab.bus.clock.RealClock` the server sleeps until 0.2 ms
before and spins the rest, so replies leave within a few µs of their time; any other clock
is asked to ``sleep_until`` (a virtual clock jumps there at once). For :data:`HOT` s
after each transaction the loop polls for the next request instead of sleeping in
``select``, which saves ~20 µs of wake-up per transaction while a client streams. A reply
the client does not take within :data:`WRITE_TIMEOUT` is dropped, as a real wire would
lose it, so a stalled client can never hang the server.

``serve(bus, stop, ...)`` runs in the calling thread until ``stop`` is set; ``start_pty``
and ``start_tcp`` run it in a thread and return a :class:`RunningServer`. The bus is not
thread-safe and is used from the serving thread only.
"""

from __future__ import annotations

import logging
import os
import select
import selectors
import socket
import termios
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

from armlab.bus.clock import Clock, RealClock
from armlab.bus.sim.bus import STALL_TIMEOUT
from armlab.bus.sim.connection import CHUNK, Connection, Framer, PacketFramer
from armlab.errors import InputError

__all__ = [
    "DEFAULT_HOST",
    "IDLE_TIMEOUT",
    "MAX_CLIENTS",
    "MAX_CLIENTS_CAP",
    "MAX_TIMEOUT",
    "PACKET_TIMEOUT",
    "WRITE_TIMEOUT",
    "PtyServer",
    "RunningServer",
    "ServerStats",
    "TcpServer",
    "serve",
    "start_pty",
    "start_tcp",
]

DEFAULT_HOST = "127.0.0.1"
POLL = 0.05            # s, how often an idle loop looks at its stop event
WRITE_TIMEOUT = 0.5    # s, a reply the client does not take in this time is dropped
MAX_CLIENTS = 16       # TCP clients served at once
MAX_CLIENTS_CAP = 1000  # the most one may ask for (each costs a file descriptor)
IDLE_TIMEOUT = 600.0   # s, a TCP client silent this long is disconnected
PACKET_TIMEOUT = STALL_TIMEOUT  # s, a half packet this old is discarded
MAX_TIMEOUT = 1e6      # s, the longest timeout one may ask for (11 days)
_BACKLOG = 64          # pending connections the kernel holds for accept
_SWEEP_MIN = 1e-3      # s, the deadlines are looked at no more often than this
_NOTE_EVERY = 1.0      # s, refusals are logged at most this often
HOT = 0.2e-3           # s, how long the loop polls for the next request after a chunk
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


_log = logging.getLogger(__name__)


class _DisconnectedError(Exception):
    """The TCP client went away while we were writing to it."""


def _precise_sleep_until(t: float) -> None:
    """Wait for ``perf_counter() >= t`` (the RealClock's time) to within a few µs."""
    left = t - time.perf_counter()
    if left > 1.5 * _SPIN:
        time.sleep(left - _SPIN)
    while time.perf_counter() < t:
        pass                     # not sched_yield: that can hand the CPU away for ms


class _Server:
    """The serving loop shared by the pty and the TCP server."""

    url: str

    def __init__(self, bus: Transactor, clock: Clock | None):
        if clock is None:
            clock = getattr(bus, "clock", None)
            if clock is None:
                raise TypeError("serve a bus that has a .clock, or pass clock=")
        self.bus = bus
        self.clock: Clock = clock
        self._wait_until = _precise_sleep_until if isinstance(clock, RealClock) \
            else clock.sleep_until
        self.stats = ServerStats()
        self.hot = HOT

    def _pump(self, data: bytes, fd: int, send: Callable[[memoryview], int],
              stop: threading.Event) -> None:
        """Feed ``data`` to the bus and write its replies, each at its time."""
        self.stats.received += len(data)
        clock = self.clock
        for reply in self.bus.transact(data):
            if clock.now() < reply.at:
                self._wait_until(reply.at)
            late = clock.now() - reply.at
            if late > self.stats.max_late:
                self.stats.max_late = late
            self._write(reply.data, fd, send, stop)
            self.stats.replies += 1

    def _receive(self, read: Callable[[], bytes], fd: int, stop: threading.Event
                 ) -> bytes | None:
        """The next chunk from a non-blocking ``fd`` (``b""``: end of file), or None once
        ``stop`` is set. Right after a reply the client's next request is due within
        microseconds, so for :data:`HOT` seconds it polls instead of sleeping in select
        (whose wake-up costs ~40 µs a transaction)."""
        hot_until = time.perf_counter() + self.hot
        while True:
            try:
                return read()
            except BlockingIOError:
                pass
            if time.perf_counter() >= hot_until:
                break
        while not stop.is_set():
            if select.select([fd], [], [], POLL)[0]:
                try:
                    return read()
                except BlockingIOError:
                    continue
        return None

    def _write(self, data: bytes, fd: int, send: Callable[[memoryview], int],
               stop: threading.Event) -> None:
        """Write all of ``data`` to a non-blocking ``fd``, waiting for room as needed."""
        view = memoryview(data)
        deadline: float | None = None
        while view:
            try:
                n = send(view)
            except BlockingIOError:
                n = 0
            except (BrokenPipeError, ConnectionError) as exc:
                raise _DisconnectedError from exc
            self.stats.sent += n
            view = view[n:]
            if not view:
                return
            now = time.monotonic()
            if deadline is None:
                deadline = now + WRITE_TIMEOUT
            if now >= deadline or stop.is_set():
                self.stats.dropped += len(view)
                return
            select.select([], [fd], [], min(deadline - now, POLL))

    def serve(self, stop: threading.Event) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def close(self) -> None:  # pragma: no cover - abstract
        raise NotImplementedError


def _make_raw(fd: int) -> None:
    """cfmakeraw: 8 bits, no echo, no line editing, no signals, no byte translation."""
    attrs = termios.tcgetattr(fd)
    attrs[0] &= ~(termios.IGNBRK | termios.BRKINT | termios.PARMRK | termios.ISTRIP
                  | termios.INLCR | termios.IGNCR | termios.ICRNL | termios.IXON
                  | termios.IXOFF | termios.IXANY | termios.INPCK)
    attrs[1] &= ~termios.OPOST
    attrs[2] &= ~(termios.CSIZE | termios.PARENB)
    attrs[2] |= termios.CS8 | termios.CREAD | termios.CLOCAL
    attrs[3] &= ~(termios.ECHO | termios.ECHONL | termios.ICANON | termios.ISIG
                  | termios.IEXTEN)
    attrs[6][termios.VMIN] = 1
    attrs[6][termios.VTIME] = 0
    termios.tcsetattr(fd, termios.TCSANOW, attrs)


class PtyServer(_Server):
    """A bus on a fresh pseudo-terminal; clients open :attr:`path`."""

    def __init__(self, bus: Transactor, *, clock: Clock | None = None):
        super().__init__(bus, clock)
        self._master, self._slave = os.openpty()
        try:
            _make_raw(self._slave)
            os.set_blocking(self._master, False)
            self.path = os.ttyname(self._slave)
        except BaseException:
            self.close()
            raise
        self.url = self.path

    def serve(self, stop: threading.Event) -> None:
        master = self._master

        def send(view: memoryview) -> int:
            return os.write(master, view)

        def read() -> bytes:
            return os.read(master, CHUNK)

        while (data := self._receive(read, master, stop)) is not None:
            if data:
                self._pump(data, master, send, stop)

    def close(self) -> None:
        for fd in (self._master, self._slave):
            if fd >= 0:
                os.close(fd)
        self._master = self._slave = -1


class TcpServer(_Server):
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


def serve(bus: Transactor, stop: threading.Event, *, tcp: int | None = None,
          host: str = DEFAULT_HOST, clock: Clock | None = None,
          ready: Callable[[str], None] | None = None, max_clients: int = MAX_CLIENTS,
          idle_timeout: float = IDLE_TIMEOUT, packet_timeout: float = PACKET_TIMEOUT,
          framing: Callable[[], Framer] = PacketFramer) -> ServerStats:
    """Serve ``bus`` on a new pty (``tcp=None``) or on TCP port ``tcp`` until ``stop`` is
    set; ``ready(url)`` is called once clients can connect (a pty's path, or
    ``socket://HOST:PORT``). The client limit, the timeouts and the framing are
    :class:`TcpServer`'s (a pty has one stream: it uses none of them). Returns the
    server's counters."""
    server: _Server = (PtyServer(bus, clock=clock) if tcp is None
                       else TcpServer(bus, host=host, port=tcp, clock=clock,
                                      max_clients=max_clients, idle_timeout=idle_timeout,
                                      packet_timeout=packet_timeout, framing=framing))
    try:
        if ready is not None:
            ready(server.url)
        server.serve(stop)
    finally:
        server.close()
    return server.stats


class RunningServer:
    """A server running in a daemon thread: :attr:`url` (and :attr:`path` for a pty,
    :attr:`port` for TCP), :attr:`stats`; :meth:`close` stops it and re-raises what
    the serving thread raised, if anything. Usable as a context manager."""

    def __init__(self, server: PtyServer | TcpServer):
        self.server = server
        self.url = server.url
        self.path: str | None = server.path if isinstance(server, PtyServer) else None
        self.port: int | None = server.port if isinstance(server, TcpServer) else None
        self._stop = threading.Event()
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name=f"sim-bus {self.url}",
                                        daemon=True)
        self._thread.start()

    @property
    def stats(self) -> ServerStats:
        return self.server.stats

    def _run(self) -> None:
        try:
            self.server.serve(self._stop)
        except BaseException as exc:   # handed to close(), which re-raises it
            self._error = exc

    def close(self) -> None:
        self._stop.set()
        self._thread.join()
        self.server.close()
        if self._error is not None:
            error, self._error = self._error, None
            raise error

    def __enter__(self) -> RunningServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def start_pty(bus: Transactor, *, clock: Clock | None = None) -> RunningServer:
    """Serve ``bus`` on a new pty in a thread; the client opens ``.path``."""
    return RunningServer(PtyServer(bus, clock=clock))


def start_tcp(bus: Transactor, *, host: str = DEFAULT_HOST, port: int = 0,
              clock: Clock | None = None, max_clients: int = MAX_CLIENTS,
              idle_timeout: float = IDLE_TIMEOUT, packet_timeout: float = PACKET_TIMEOUT,
              framing: Callable[[], Framer] = PacketFramer) -> RunningServer:
    """Serve ``bus`` on TCP in a thread (the options are :class:`TcpServer`'s); clients
    open ``.url`` (``socket://HOST:PORT``)."""
    return RunningServer(TcpServer(bus, host=host, port=port, clock=clock,
                                   max_clients=max_clients, idle_timeout=idle_timeout,
                                   packet_timeout=packet_timeout, framing=framing))

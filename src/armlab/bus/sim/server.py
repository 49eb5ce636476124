"""Serve a simulated bus to other programs, over a pseudo-terminal or TCP.

Anything that opens a serial port (the official dynamixel-sdk, a terminal, armlab's own
transports) can then talk to the simulated arm byte for byte:

- **pty**: ``os.openpty()``; clients open the slave's path (``/dev/pts/N``). The slave is
  put in raw mode without echo (a client that hears its own instruction takes it for the
  reply) and the server keeps its own slave descriptor open, so the master never reads
  EIO when a client closes the port and the next client finds the same path.
- **TCP** on ``socket://HOST:PORT`` (pyserial's URL form): up to ``max_clients`` clients
  at once (default 16) share one logical bus, each with its own packet decoder, one
  transaction at a time, the clients taking turns; a half packet is discarded
  ``packet_timeout`` s after its first byte (default 0.1) and the connection kept, a
  client silent for ``idle_timeout`` s (default 600) is disconnected, and a client past
  the limit is closed before any byte is sent (:mod:`.tcp`).

The pty loop reads what arrives (``select`` with a short timeout so a stop request is
seen) and hands it to ``bus.transact``; both servers write each reply once the bus's
clock reaches its ``at`` (with wire-time pacing, when the reply's last byte would leave
the servo), to within a few µs on a real clock (:mod:`.serving`). For :data:`HOT` s
after each transaction the loop polls for the next request instead of sleeping in
``select``, which saves ~20 µs of wake-up per transaction while a client streams. A reply
the client does not take within :data:`WRITE_TIMEOUT` is dropped, as a real wire would
lose it, so a stalled client can never hang the server.

``serve(bus, stop, ...)`` runs in the calling thread until ``stop`` is set; ``start_pty``
and ``start_tcp`` run it in a thread and return a :class:`RunningServer`. The bus is not
thread-safe and is used from the serving thread only.
"""

from __future__ import annotations

import os
import select
import termios
import threading
import time
from collections.abc import Callable

from armlab.bus.clock import Clock
from armlab.bus.sim.connection import CHUNK, Framer, PacketFramer
from armlab.bus.sim.serving import (
    HOT,
    POLL,
    WRITE_TIMEOUT,
    BaseServer,
    ServerStats,
    Transactor,
)
from armlab.bus.sim.tcp import (
    DEFAULT_HOST,
    IDLE_TIMEOUT,
    MAX_CLIENTS,
    MAX_CLIENTS_CAP,
    MAX_TIMEOUT,
    PACKET_TIMEOUT,
    TcpServer,
)

__all__ = [
    "DEFAULT_HOST",
    "HOT",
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
    "Transactor",
    "serve",
    "start_pty",
    "start_tcp",
]


class _DisconnectedError(Exception):
    """The client went away while we were writing to it."""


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


class PtyServer(BaseServer):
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
            self.idle()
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
    server: BaseServer = (PtyServer(bus, clock=clock) if tcp is None
                       else TcpServer(bus, host=host, port=tcp, clock=clock,
                                      max_clients=max_clients, idle_timeout=idle_timeout,
                                      packet_timeout=packet_timeout, framing=framing))
    try:
        server.idle()      # the plant caught up with what making the bus took: the first
        if ready is not None:    # packet finds it there, not seconds behind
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

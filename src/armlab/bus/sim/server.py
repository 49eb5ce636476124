"""Serve a simulated bus to other programs, over a pseudo-terminal or TCP.

Anything that opens a serial port (the official dynamixel-sdk, a terminal, armlab's own
transports) can then talk to the simulated arm byte for byte:

- **pty**: ``os.openpty()``; clients open the slave's path (``/dev/pts/N``). The slave is
  put in raw mode without echo (a client that hears its own instruction takes it for the
  reply) and the server keeps its own slave descriptor open, so the master never reads
  EIO when a client closes the port and the next client finds the same path.
- **TCP**: one client at a time on ``socket://HOST:PORT`` (pyserial's URL form); further
  clients wait in the listen queue and are served after a disconnect.

The loop reads what arrives (``select`` with a short timeout so a stop request is seen),
hands it to ``bus.transact`` and writes each reply once the bus's clock reaches its ``at``
(with wire-time pacing, when the reply's last byte would leave the servo). On a
:class:`~armlab.bus.clock.RealClock` the server sleeps until 0.2 ms before and spins
the rest, so replies leave within a few µs of their time; any other clock is asked to
``sleep_until`` (a virtual clock jumps there at once). For :data:`HOT` s after each chunk
the loop polls for the next one instead of sleeping in ``select``, which saves ~20 µs of
wake-up per transaction while a client streams. A reply the client does not
take within :data:`WRITE_TIMEOUT` is dropped, as a real wire would lose it, so a stalled
client can never hang the server.

``serve(bus, stop, ...)`` runs in the calling thread until ``stop`` is set; ``start_pty``
and ``start_tcp`` run it in a thread and return a :class:`RunningServer`. The bus is used
from the serving thread only.
"""

from __future__ import annotations

import os
import select
import socket
import termios
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

from armlab.bus.clock import Clock, RealClock

__all__ = [
    "DEFAULT_HOST",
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
CHUNK = 4096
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
    client did not read them, clients accepted (TCP), and the worst lateness of a reply
    against its ``at`` (s, measured on the bus's clock just before the write)."""

    received: int = 0
    sent: int = 0
    replies: int = 0
    dropped: int = 0
    clients: int = 0
    max_late: float = 0.0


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
    """A bus on a TCP port (``port=0``: any free one), one client at a time."""

    def __init__(self, bus: Transactor, *, host: str = DEFAULT_HOST, port: int = 0,
                 clock: Clock | None = None):
        super().__init__(bus, clock)
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        self._listener = socket.socket(family, socket.SOCK_STREAM)
        try:
            self._listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            self._listener.bind((host, port))
            self._listener.listen(1)
            self._listener.setblocking(False)
        except BaseException:
            self._listener.close()
            raise
        self.host = host
        self.port: int = self._listener.getsockname()[1]
        self.url = f"socket://[{host}]:{self.port}" if ":" in host else \
            f"socket://{host}:{self.port}"

    def serve(self, stop: threading.Event) -> None:
        while not stop.is_set():
            ready, _, _ = select.select([self._listener], [], [], POLL)
            if not ready:
                continue
            try:
                conn, _ = self._listener.accept()
            except BlockingIOError:      # the client gave up between select and accept
                continue
            with conn:
                self.stats.clients += 1
                self._serve_client(conn, stop)

    def _serve_client(self, conn: socket.socket, stop: threading.Event) -> None:
        conn.setblocking(False)
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        fd = conn.fileno()

        def read() -> bytes:
            return conn.recv(CHUNK)

        try:
            while data := self._receive(read, fd, stop):
                self._pump(data, fd, conn.send, stop)
        except (ConnectionError, _DisconnectedError):
            return

    def close(self) -> None:
        self._listener.close()


def serve(bus: Transactor, stop: threading.Event, *, tcp: int | None = None,
          host: str = DEFAULT_HOST, clock: Clock | None = None,
          ready: Callable[[str], None] | None = None) -> ServerStats:
    """Serve ``bus`` on a new pty (``tcp=None``) or on TCP port ``tcp`` until ``stop`` is
    set; ``ready(url)`` is called once clients can connect (a pty's path, or
    ``socket://HOST:PORT``). Returns the server's counters."""
    server: _Server = (PtyServer(bus, clock=clock) if tcp is None
                       else TcpServer(bus, host=host, port=tcp, clock=clock))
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
              clock: Clock | None = None) -> RunningServer:
    """Serve ``bus`` on TCP in a thread; the client opens ``.url``
    (``socket://HOST:PORT``)."""
    return RunningServer(TcpServer(bus, host=host, port=port, clock=clock))

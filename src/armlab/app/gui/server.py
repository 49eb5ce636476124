"""The GUI's web server: viser's, on a socket armlab binds, and guarded.

- **Bound here.** :func:`open_server` binds ``host:port`` itself: a host that is not an
  IP address (or ``localhost``) or a port that cannot be bound is an
  :class:`~armlab.errors.InputError` in one line, at once. viser serves on that socket
  (it would otherwise move on to the next port, or wait for ever when none binds).
- **Same-origin websockets only.** A web page the user visits can open a websocket to
  ``127.0.0.1`` too; only the page's own origin (``http://127.0.0.1:PORT``,
  ``http://localhost:PORT``, ``http://[::1]:PORT`` and ``http://HOST:PORT`` for the bound
  host and port) and the ``allow_origins`` may connect. Any other ``Origin`` is answered
  ``403`` during the handshake, before viser sees the connection: no GUI state is sent.
  A client without an ``Origin`` header is not a browser's page, and is let in.
- **No share tunnel.** viser can open a public tunnel (``share.viser.studio``) when a tab
  asks; :class:`GuiServer` refuses every such request.
- **One line, not a traceback**, for what a tab sends that viser or websockets cannot take
  (a malformed message, a value of the wrong type): logged on ``armlab.gui``.

The hook: viser starts its server with ``websockets.asyncio.server.serve(handler, host,
port, process_request=…)``, on its own thread, while :class:`viser.ViserServer` is being
built. For that build (under a lock) ``serve`` is replaced by :func:`_Guard.serve`, which
serves our socket and checks the origin before viser's ``process_request``. If viser
starts without calling it, :func:`open_server` stops and raises: it never serves
unguarded (``tests/test_gui_security.py`` pins this).
"""

from __future__ import annotations

import asyncio
import contextlib
import http
import ipaddress
import logging
import socket
import sys
import threading
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import viser
import websockets.asyncio.server
from websockets.asyncio.server import ServerConnection
from websockets.http11 import Request, Response

from armlab.checks import quote
from armlab.errors import InputError

__all__ = ["LOG", "GuiServer", "check_origin", "check_port", "open_server", "parse_host"]

LOG = logging.getLogger("armlab.gui")
_HOOK_LOCK = threading.Lock()       # one viser build at a time holds the serve hook
_LOGGED_ORIGINS = 20                # refused origins named in the log; the rest counted

ProcessRequest = Callable[[ServerConnection, Request], Any]


def parse_host(host: str) -> str:
    """The address to bind for ``--host``: an IP literal, or ``localhost`` (127.0.0.1).
    A name is never resolved: InputError."""
    if host == "localhost":
        return "127.0.0.1"
    try:
        return str(ipaddress.ip_address(host.strip("[]")))
    except ValueError:
        raise InputError(f"--host takes an IP address (127.0.0.1, 0.0.0.0, ::1) or "
                         f"localhost; got {quote(host)}") from None


def check_origin(origin: str) -> str:
    """An ``--allow-origin`` value, normalised: ``scheme://host[:port]``, lower case."""
    value = origin.strip().rstrip("/").lower()
    scheme, sep, rest = value.partition("://")
    if scheme not in ("http", "https") or not sep or not rest or any(
            c in rest for c in "/?#@ \t"):
        raise InputError(f"--allow-origin takes an origin such as "
                         f"http://192.168.1.5:8080; got {quote(origin)}")
    return value


def check_port(port: int) -> int:
    """An ``--http-port`` value: 0..65535 (0: any free port)."""
    if not 0 <= port <= 65535:
        raise InputError(f"--http-port takes 0..65535 (0: any free port); got {port}")
    return port


def _bind(address: str, port: int) -> socket.socket:
    check_port(port)
    family = socket.AF_INET6 if ":" in address else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind((address, port))
    except OSError as exc:
        sock.close()
        raise InputError(f"cannot serve on {address}:{port}: "
                         f"{exc.strerror or exc}") from None
    return sock


def _same_origins(address: str, port: int) -> frozenset[str]:
    """The page's own origins for a server bound to ``address:port``."""
    hosts = {"127.0.0.1", "localhost", "[::1]"}
    if not ipaddress.ip_address(address).is_unspecified:
        hosts.add(f"[{address}]" if ":" in address else address)
    return frozenset(f"http://{h}:{port}" for h in hosts)


class _Guard:
    """The origin check and the socket for one viser server."""

    def __init__(self, sock: socket.socket, allow_origins: Sequence[str]):
        address, port = sock.getsockname()[:2]
        self.sock = sock
        self.origins = _same_origins(address, port) | frozenset(allow_origins)
        self.used = False
        self.refused = 0
        self._logged: set[str] = set()

    def serve(self, handler: Any, host: object = None, port: object = None, *,
              process_request: ProcessRequest | None = None,
              **options: Any) -> websockets.asyncio.server.serve:
        """What viser calls in place of ``websockets.asyncio.server.serve``."""
        if self.used:
            raise OSError("armlab gui: the server's socket is served already")
        self.used = True
        asyncio.get_running_loop().set_exception_handler(_one_line)
        return _SERVE(handler, sock=self.sock, process_request=self._checked(process_request),
                      **options)

    def _checked(self, inner: ProcessRequest | None) -> ProcessRequest:
        def process_request(connection: ServerConnection, request: Request) -> Any:
            response = None if inner is None else inner(connection, request)
            if response is not None:
                return response                 # viser's page, not a websocket
            origins = request.headers.get_all("Origin")
            if not origins or (len(origins) == 1 and origins[0].lower() in self.origins):
                return None
            return self._refuse(connection, ", ".join(origins))
        return process_request

    def _refuse(self, connection: ServerConnection, origin: str) -> Response:
        self.refused += 1
        if origin not in self._logged and len(self._logged) < _LOGGED_ORIGINS:
            self._logged.add(origin)
            LOG.warning("armlab gui: refused a websocket from origin %s (only this "
                        "page's own origin may connect; see --allow-origin)", quote(origin))
        return connection.respond(http.HTTPStatus.FORBIDDEN,
                                  "armlab gui: websockets from another origin are refused\n")


_SERVE = websockets.asyncio.server.serve


def _one_line(loop: asyncio.AbstractEventLoop, context: dict[str, Any]) -> None:
    """The event loop's errors (a tab's message viser could not handle): one line."""
    exc = context.get("exception")
    what = context.get("message", "error")
    if exc is not None:
        what = type(exc).__name__ + (f": {exc}" if str(exc) else "")
    LOG.warning("armlab gui: a tab's message was not handled: %s", _line(what))


def _line(text: str, limit: int = 160) -> str:
    text = " ".join(str(text).split())
    return text if len(text) <= limit else text[:limit - 1] + "…"


class _OneLine(logging.Filter):
    """websockets' errors (a tab's malformed frame) as one line, without the traceback."""

    def filter(self, record: logging.LogRecord) -> bool:
        if record.exc_info and record.exc_info[1] is not None:
            exc = record.exc_info[1]
            record.msg = f"armlab gui: {record.getMessage()}: " + _line(
                f"{type(exc).__name__}: {exc}")
            record.args, record.exc_info, record.exc_text = (), None, None
        return True


class GuiServer(viser.ViserServer):
    """viser's server with the share tunnel refused. ``refused_origins``: websockets
    refused so far; ``shares_refused``: share requests refused so far."""

    shares_refused = 0
    _guard: _Guard | None = None

    @property
    def origins(self) -> frozenset[str]:
        """The origins whose websockets are accepted."""
        return frozenset() if self._guard is None else self._guard.origins

    @property
    def refused_origins(self) -> int:
        return 0 if self._guard is None else self._guard.refused

    def request_share_url(self, verbose: bool = True) -> str | None:
        """Never: a public link would put the arm on the internet."""
        self.shares_refused += 1
        LOG.warning("armlab gui: refused a request for a public share link (viser's "
                    "share tunnel is disabled in armlab)")
        return None


@contextlib.contextmanager
def _hooked(guard: _Guard) -> Iterator[None]:
    module: Any = websockets.asyncio.server
    with _HOOK_LOCK:
        module.serve = guard.serve
        try:
            yield
        finally:
            module.serve = _SERVE


def open_server(host: str = "127.0.0.1", port: int = 8080,
                allow_origins: Sequence[str] = ()) -> GuiServer:
    """viser's server on ``host:port`` (0: any free port), guarded (module docstring)."""
    sock = _bind(parse_host(host), port)
    guard = _Guard(sock, [check_origin(o) for o in allow_origins])
    for name in ("websockets.server", "websockets"):
        logger = logging.getLogger(name)
        if not any(isinstance(f, _OneLine) for f in logger.filters):
            logger.addFilter(_OneLine())
    try:
        with _hooked(guard), contextlib.redirect_stdout(sys.stderr):   # viser's banner
            server = GuiServer(host=sock.getsockname()[0], port=sock.getsockname()[1],
                               verbose=False)
    except BaseException:
        sock.close()
        raise
    server._guard = guard
    if not guard.used:
        with contextlib.redirect_stdout(sys.stderr):
            server.stop()
        sock.close()
        raise RuntimeError("viser started its web server without "
                           "websockets.asyncio.server.serve: armlab cannot check the "
                           "websockets' origin there, so it does not serve")
    return server

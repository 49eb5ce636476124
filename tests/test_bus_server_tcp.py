"""The TCP sim-bus server under abuse: clients that idle, stall mid-packet, never read,
vanish mid-packet, splice, or come fifty at once, and the limits that bound them.

Nothing here measures time. "A stalled client delays no one" is checked by events: the
stalled client stays connected while another one's 200 transactions all complete, each
wait bounded only by a hang guard that scales with the machine (bus_testutils). The
server's own timeouts are set short where a test waits for one to pass.
"""

from __future__ import annotations

import logging
import socket
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass

import pytest

from armlab.app.cli import main
from armlab.bus.clock import RealClock
from armlab.bus.legacy import emulated_board
from armlab.bus.legacy.commands import CommandFramer, encode_goal, encode_read_position
from armlab.bus.protocol import Decoder, encode_ping, encode_status, encode_write
from armlab.bus.sim import SimBus, VirtualClock
from armlab.bus.sim.server import MAX_CLIENTS, RunningServer, start_tcp
from armlab.model import load_model
from bus_testutils import DEADLINE, scaled

LED = 25                                   # the AX/RX control table's LED register


@dataclass(frozen=True)
class Reply:
    at: float
    data: bytes


class IdBus:
    """Answers each instruction packet with an OK status from the packet's ID (200 kB of
    zeros for the IDs in ``big``), and keeps the order of the IDs it was asked. ``gate``,
    when set, holds the next transaction until released."""

    def __init__(self, big: frozenset[int] = frozenset()) -> None:
        self.clock = RealClock()
        self.order: list[int] = []
        self.big = big
        self.gate: threading.Event | None = None
        self.held = threading.Event()
        self._decoder = Decoder()

    def transact(self, data: bytes) -> list[Reply]:
        if self.gate is not None:
            gate, self.gate = self.gate, None
            self.held.set()
            assert gate.wait(DEADLINE), "the test never released the gate"
        now = self.clock.now()
        packets = self._decoder.feed(data)
        self.order += [p.id for p in packets]
        return [Reply(now, bytes(200_000) if p.id in self.big else encode_status(p.id))
                for p in packets]


def connect(server: RunningServer) -> socket.socket:
    assert server.port is not None
    return socket.create_connection(("127.0.0.1", server.port), timeout=DEADLINE)


def recv_exact(sock: socket.socket, n: int) -> bytes:
    out = b""
    while len(out) < n:
        chunk = sock.recv(n - len(out))        # a hang ends at the socket's DEADLINE
        assert chunk, f"connection closed after {out!r}"
        out += chunk
    return out


def closed_by_server(sock: socket.socket) -> bool:
    """True once the server has closed ``sock`` (end of stream or a reset)."""
    try:
        return sock.recv(1) == b""
    except ConnectionResetError:
        return True


def ping(sock: socket.socket, servo_id: int = 1) -> None:
    sock.sendall(encode_ping(servo_id))
    assert recv_exact(sock, 6) == encode_status(servo_id)


def reset_close(sock: socket.socket) -> None:
    """Close with a reset, as a crashed client's host does."""
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, b"\x01\0\0\0\0\0\0\0")
    sock.close()


def wait_for(condition: object, what: str) -> None:
    deadline = time.monotonic() + DEADLINE
    while not condition():  # type: ignore[operator]
        assert time.monotonic() < deadline, f"never happened: {what}"
        time.sleep(0.001)   # polling with a deadline, not waiting on time


@pytest.fixture
def ids() -> Iterator[tuple[RunningServer, IdBus]]:
    bus = IdBus(big=frozenset({9}))
    with start_tcp(bus) as server:
        yield server, bus


@pytest.fixture
def puma() -> Iterator[tuple[RunningServer, SimBus]]:
    sim = SimBus(load_model("puma"), clock=VirtualClock())
    with start_tcp(sim) as server:
        yield server, sim


# -- one client never blocks another --------------------------------------------------

def test_a_client_that_sends_nothing_does_not_block_another(
        ids: tuple[RunningServer, IdBus]) -> None:
    server, _ = ids
    with connect(server) as idle, connect(server) as other:
        for _ in range(200):
            ping(other, 2)
        assert idle.fileno() >= 0


def test_a_client_stalled_mid_packet_does_not_block_another(
        ids: tuple[RunningServer, IdBus]) -> None:
    server, bus = ids
    with connect(server) as stalled, connect(server) as other:
        stalled.sendall(encode_ping(1)[:3])
        for _ in range(200):
            ping(other, 2)
    assert 1 not in bus.order


def test_a_client_that_does_not_read_its_replies_does_not_block_another(
        ids: tuple[RunningServer, IdBus]) -> None:
    server, _ = ids
    with connect(server) as deaf, connect(server) as other:
        deaf.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        deaf.sendall(encode_ping(9))           # 200 kB back, which it never reads
        for _ in range(200):
            ping(other, 2)


def test_clients_take_turns_one_packet_each(ids: tuple[RunningServer, IdBus]) -> None:
    # the bus is held on A's first packet while B's packet arrives; B's runs next,
    # ahead of A's 49 others, though they came first: B waits one transaction
    server, bus = ids
    with connect(server) as a, connect(server) as b:
        ping(b, 2)                             # B is connected and served
        gate = threading.Event()
        bus.gate, bus.held = gate, threading.Event()
        start = len(bus.order)
        a.sendall(b"".join(encode_ping(3) for _ in range(50)))
        assert bus.held.wait(DEADLINE)
        b.sendall(encode_ping(4))
        gate.set()
        assert recv_exact(b, 6) == encode_status(4)
        assert recv_exact(a, 6 * 50) == encode_status(3) * 50
    assert bus.order[start:start + 2] == [3, 4]      # A's held one, then B's


# -- splicing and abrupt disconnects ----------------------------------------------------

WRITE_LED = encode_write(1, LED, b"\x01")


def test_a_half_packet_is_never_completed_by_another_clients_bytes(
        puma: tuple[RunningServer, SimBus]) -> None:
    server, sim = puma
    with connect(server) as a, connect(server) as b:
        a.sendall(WRITE_LED[:6])
        b.sendall(WRITE_LED[6:] + encode_ping(2))
        assert recv_exact(b, 6) == encode_status(2)      # B's bytes have been served
        assert sim.devices[1].value("led") == 0
        a.sendall(WRITE_LED[6:])                         # A completes its own packet
        assert recv_exact(a, 6) == encode_status(1)
        assert sim.devices[1].value("led") == 1


def test_a_gone_clients_half_packet_is_not_completed_by_the_next_client(
        puma: tuple[RunningServer, SimBus]) -> None:
    # the case: A's half WRITE, A leaves, B's first bytes would complete it
    server, sim = puma
    with connect(server) as a:
        a.sendall(WRITE_LED[:6])
    with connect(server) as b:
        b.sendall(WRITE_LED[6:] + encode_ping(2))
        assert recv_exact(b, 6) == encode_status(2)
    assert sim.devices[1].value("led") == 0


def test_after_abrupt_disconnects_mid_packet_the_next_client_is_answered_at_once(
        ids: tuple[RunningServer, IdBus]) -> None:
    # each client leaves a packet announcing 32 more bytes and resets the connection;
    # the next client's one PING (no retry) must be answered
    server, _ = ids
    for _ in range(50):
        gone = connect(server)
        gone.sendall(bytes.fromhex("FF FF 01 20 03"))
        reset_close(gone)
        with connect(server) as sock:
            ping(sock, 2)


# -- fifty clients, the limit ---------------------------------------------------------

def test_fifty_clients_at_once_each_get_their_own_replies() -> None:
    bus = IdBus()
    with start_tcp(bus, max_clients=50) as server:
        together = threading.Barrier(50, timeout=DEADLINE)
        failures: list[BaseException] = []

        def client(servo_id: int) -> None:
            try:
                with connect(server) as sock:
                    ping(sock, servo_id)
                    together.wait()            # all fifty connected and answered
                    for _ in range(20):
                        ping(sock, servo_id)
            except BaseException as exc:       # handed to the test thread
                failures.append(exc)
                together.abort()

        threads = [threading.Thread(target=client, args=(i,)) for i in range(1, 51)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    assert not failures, failures[0]
    assert sorted(bus.order) == sorted(list(range(1, 51)) * 21)


def test_fifty_clients_against_the_default_limit(caplog: pytest.LogCaptureFixture,
                                                ids: tuple[RunningServer, IdBus]) -> None:
    server, _ = ids
    caplog.set_level(logging.WARNING, logger="armlab.bus.sim.tcp")
    socks = [connect(server) for _ in range(50)]
    try:
        served = []
        for i, sock in enumerate(socks, start=100):
            try:
                sock.sendall(encode_ping(i))
                reply = sock.recv(6)
            except ConnectionResetError:
                reply = b""
            assert reply in (b"", encode_status(i)[:len(reply)])
            served.append(bool(reply))
        assert served == [True] * MAX_CLIENTS + [False] * (50 - MAX_CLIENTS)
        assert server.stats.refused == 50 - MAX_CLIENTS
        lines = [r.getMessage() for r in caplog.records]
        assert 1 <= len(lines) <= 50 - MAX_CLIENTS
        assert lines[0].startswith("armlab sim-bus: refused a client from 127.0.0.1:")
        assert lines[0].endswith(f"{MAX_CLIENTS} clients are connected, the most this "
                                 f"server takes")
        socks[0].close()                       # a place frees up: a new client is served
        wait_for(lambda: _served(server), "a client served after one left")
    finally:
        for sock in socks:
            sock.close()


def _served(server: RunningServer) -> bool:
    with connect(server) as sock:
        try:
            sock.sendall(encode_ping(1))
            return sock.recv(6) == encode_status(1)
        except ConnectionResetError:
            return False


# -- the timeouts ---------------------------------------------------------------------

def test_an_idle_client_is_disconnected_after_the_idle_timeout() -> None:
    with start_tcp(IdBus(), idle_timeout=scaled(0.05)) as server, connect(server) as sock:
        assert closed_by_server(sock)          # within the socket's hang guard
    assert server.stats.idle_closed == 1


def test_a_stalled_half_packet_is_discarded_and_the_connection_kept() -> None:
    with start_tcp(IdBus(), packet_timeout=scaled(0.02)) as server, connect(server) as sock:
        sock.sendall(encode_ping(1)[:3])
        wait_for(lambda: server.stats.partials_discarded == 1, "the half packet discarded")
        # were the 3 stale bytes kept, FF FF 01 FF would announce 255 bytes: no reply
        ping(sock, 1)


@pytest.mark.parametrize(("options", "message"), [
    ({"max_clients": 0}, "max_clients must be a whole number in 1..1000; got 0"),
    ({"idle_timeout": float("nan")}, "idle_timeout must be a number of seconds in "
                                     "(0, 1e+06]; got nan"),
    ({"packet_timeout": -1}, "packet_timeout must be a number of seconds in (0, 1e+06]; "
                             "got -1"),
])
def test_bad_limits_are_refused(options: dict[str, float], message: str) -> None:
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")
                       .replace("+", r"\+").replace("[", r"\[").replace("]", r"\]")):
        start_tcp(IdBus(), **options)  # type: ignore[arg-type]


@pytest.mark.parametrize(("argv", "message"), [
    (["--max-clients", "4"], "armlab: error: --max-clients needs --tcp PORT"),
    (["--tcp", "0", "--max-clients", "1001"],
     "armlab: error: --max-clients must be in 1..1000; got 1001"),
    (["--tcp", "0", "--idle-timeout", "2e6"],
     "armlab: error: --idle-timeout must be a number of seconds in (0, 1e+06]; got 2e+06"),
    # what no count or time can be is refused as the options are read, as for every command
    (["--tcp", "0", "--max-clients", "0"], "armlab sim-bus: error: argument --max-clients: "
     "expected a whole number ≥ 1, got '0' (usage: armlab sim-bus --help)"),
    (["--tcp", "0", "--idle-timeout", "nan"], "armlab sim-bus: error: argument "
     "--idle-timeout: expected a finite positive number (s), got 'nan' (usage: armlab "
     "sim-bus --help)"),
    (["--tcp", "0", "--packet-timeout", "0"], "armlab sim-bus: error: argument "
     "--packet-timeout: expected a positive number (s), got '0' (usage: armlab sim-bus "
     "--help)"),
])
def test_cli_rejects_bad_limits(capsys: pytest.CaptureFixture[str], argv: list[str],
                               message: str) -> None:
    assert main(["sim-bus", "puma", *argv]) == 2
    assert capsys.readouterr().err == f"{message}\n"


# -- the legacy board's commands, framed per client -----------------------------------

def test_legacy_commands_are_framed_per_client() -> None:
    board = emulated_board(load_model("puma"), clock=VirtualClock())
    with start_tcp(board, framing=CommandFramer) as server, \
            connect(server) as a, connect(server) as b:
        goal = encode_goal(1, bytes.fromhex("00 02 40 00"))
        a.sendall(goal[:3])                    # half a goal write
        b.sendall(encode_read_position(2))     # one byte, which A's write would swallow
        status = recv_exact(b, 8)
        (packet,) = Decoder().feed(status)
        assert (packet.id, packet.code) == (2, 0)
        a.sendall(goal[3:])                    # A completes its own write
        wait_for(lambda: board.packets[-1:] == [encode_write(1, 0x1E, goal[1:])],
                 "A's goal write sent to the servos")

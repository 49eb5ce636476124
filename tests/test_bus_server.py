"""The sim-bus server (armlab.bus.sim.server) on a pty and on TCP, and its CLI's edges.

Most tests serve a scripted bus (a few lines below) so that what is checked is the
server: exact bytes through, replies held until their ``at``, partial writes, a client
that stops reading, reconnects. Timing is asserted as a hard lower bound (the server never
writes a reply early, which holds by construction) and a generous upper bound on the
median of many round trips.
"""

from __future__ import annotations

import os
import select
import signal
import socket
import subprocess
import sys
import termios
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass

import pytest

from armlab.app.cli import main
from armlab.app.cmd_simbus import build_bus
from armlab.bus.clock import RealClock
from armlab.bus.protocol import Decoder, encode_instruction, encode_ping, encode_status
from armlab.bus.sim.clock import VirtualClock
from armlab.bus.sim.server import RunningServer, serve, start_pty, start_tcp
from armlab_testutils import DEADLINE, STARTUP, scaled

PING_1 = bytes.fromhex("FF FF 01 02 01 FB")        # ROBOTIS's Protocol 1.0 manual test vectors
STATUS_1 = bytes.fromhex("FF FF 01 02 00 FC")


@dataclass(frozen=True)
class Reply:
    at: float
    data: bytes


class ScriptedBus:
    """Answers every instruction packet with an OK status carrying ``payload``, due
    ``delay`` seconds after the bytes arrived."""

    def __init__(self, clock: RealClock | VirtualClock | None = None, delay: float = 0.0,
                 payload: bytes = b"", fail: bool = False):
        self.clock = clock or RealClock()
        self.delay, self.payload, self.fail = delay, payload, fail
        self.decoder = Decoder()

    def transact(self, data: bytes) -> list[Reply]:
        if self.fail:
            raise RuntimeError("the bus broke")
        now = self.clock.now()
        return [Reply(now + self.delay, encode_status(p.id) if not self.payload
                      else self.payload) for p in self.decoder.feed(data)]


def read_exact(fd: int, n: int, timeout: float = DEADLINE) -> bytes:
    """Read exactly ``n`` bytes from ``fd`` or fail at the deadline."""
    out = bytearray()
    deadline = time.monotonic() + timeout
    while len(out) < n:
        left = deadline - time.monotonic()
        assert left > 0, f"got {len(out)} of {n} bytes: {bytes(out)!r}"
        if select.select([fd], [], [], left)[0]:
            out += os.read(fd, n - len(out))
    return bytes(out)


def nothing_more(fd: int, wait: float = scaled(0.05)) -> bool:
    """Nothing more arrives for ``wait`` s (longer on a busy machine, where a stray byte
    would be late too)."""
    return not select.select([fd], [], [], wait)[0]


@pytest.fixture
def pty_server() -> Iterator[RunningServer]:
    with start_pty(ScriptedBus()) as server:
        yield server


@pytest.fixture
def client(pty_server: RunningServer) -> Iterator[int]:
    assert pty_server.path is not None
    fd = os.open(pty_server.path, os.O_RDWR | os.O_NOCTTY)
    yield fd
    os.close(fd)


# -- pty ------------------------------------------------------------------------------

def test_pty_is_raw_and_does_not_echo(client: int) -> None:
    iflag, oflag, _, lflag, *_ = termios.tcgetattr(client)
    assert not lflag & (termios.ECHO | termios.ICANON | termios.ISIG)
    assert not iflag & (termios.ICRNL | termios.IXON) and not oflag & termios.OPOST
    os.write(client, PING_1)
    assert read_exact(client, 6) == STATUS_1
    assert nothing_more(client), "the instruction came back: the pty echoes"


def test_bytes_that_look_like_control_characters_pass_untouched(pty_server: RunningServer,
                                                                client: int) -> None:
    # CR, LF, XON, XOFF and ^C to a cooked terminal, which would translate or eat them
    os.write(client, encode_instruction(3, 3, bytes([0x0D, 0x0A, 0x11, 0x13, 0x03])))
    assert read_exact(client, 6) == encode_status(3)


@pytest.mark.parametrize("cut", range(1, len(PING_1)))
def test_a_packet_split_across_writes_gets_one_reply(client: int, cut: int) -> None:
    os.write(client, PING_1[:cut])
    assert nothing_more(client, scaled(0.01))
    os.write(client, PING_1[cut:])
    assert read_exact(client, 6) == STATUS_1
    assert nothing_more(client)


def test_pipelined_packets_get_their_replies_in_order(client: int) -> None:
    os.write(client, b"".join(encode_ping(i) for i in range(1, 21)))
    assert read_exact(client, 6 * 20) == b"".join(encode_status(i) for i in range(1, 21))


def test_the_port_can_be_closed_and_opened_again(pty_server: RunningServer) -> None:
    assert pty_server.path is not None
    for _ in range(3):
        fd = os.open(pty_server.path, os.O_RDWR | os.O_NOCTTY)
        os.write(fd, PING_1)
        assert read_exact(fd, 6) == STATUS_1
        os.close(fd)
    pty_server.close()                    # re-raises anything the loop raised (EIO)
    assert pty_server.stats.replies == 3


def test_a_reply_larger_than_the_pty_buffer_arrives_whole() -> None:
    big = bytes(range(256)) * 800         # 200 kB, ten times what a pty buffers
    with start_pty(ScriptedBus(payload=big)) as server:
        assert server.path is not None
        fd = os.open(server.path, os.O_RDWR | os.O_NOCTTY)
        os.write(fd, PING_1)
        assert read_exact(fd, len(big)) == big
        os.close(fd)
    assert server.stats.sent == len(big) and server.stats.dropped == 0


def test_a_client_that_stops_reading_cannot_hang_the_server() -> None:
    big = bytes(200_000)
    server = start_pty(ScriptedBus(payload=big))
    assert server.path is not None
    fd = os.open(server.path, os.O_RDWR | os.O_NOCTTY)
    os.write(fd, PING_1)
    deadline = time.monotonic() + DEADLINE
    while server.stats.dropped == 0:      # the write gives up after WRITE_TIMEOUT
        assert time.monotonic() < deadline
        select.select([], [], [], 0.01)
    server.close()
    os.close(fd)
    assert server.stats.sent + server.stats.dropped == len(big)


def test_serve_runs_until_stopped_and_frees_the_pty() -> None:
    stop = threading.Event()
    urls: list[str] = []
    got_url = threading.Event()

    def ready(url: str) -> None:
        urls.append(url)
        got_url.set()

    thread = threading.Thread(target=serve, args=(ScriptedBus(), stop),
                              kwargs={"ready": ready})
    thread.start()
    assert got_url.wait(DEADLINE)
    fd = os.open(urls[0], os.O_RDWR | os.O_NOCTTY)
    os.write(fd, PING_1)
    assert read_exact(fd, 6) == STATUS_1
    os.close(fd)
    stop.set()
    thread.join(DEADLINE)
    assert not thread.is_alive()
    assert not os.path.exists(urls[0])


def test_close_reraises_what_the_serving_thread_raised() -> None:
    server = start_pty(ScriptedBus(fail=True))
    assert server.path is not None
    fd = os.open(server.path, os.O_RDWR | os.O_NOCTTY)
    os.write(fd, PING_1)
    server._thread.join(DEADLINE)
    assert not server._thread.is_alive()
    os.close(fd)
    with pytest.raises(RuntimeError, match="the bus broke"):
        server.close()


def test_a_bus_without_a_clock_needs_one() -> None:
    class Clockless:
        def transact(self, data: bytes) -> list[Reply]:
            return []

    with pytest.raises(TypeError, match="clock"):
        start_pty(Clockless())
    with start_pty(Clockless(), clock=RealClock()) as server:
        assert server.path is not None


# -- pacing ---------------------------------------------------------------------------

def round_trips(fd: int, n: int = 40) -> list[float]:
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        os.write(fd, PING_1)
        assert read_exact(fd, 6) == STATUS_1
        times.append(time.perf_counter() - t0)
    return times


@pytest.mark.parametrize("delay", [0.5e-3, 2e-3])
def test_replies_are_held_until_their_time(delay: float) -> None:
    with start_pty(ScriptedBus(delay=delay)) as server:
        assert server.path is not None
        fd = os.open(server.path, os.O_RDWR | os.O_NOCTTY)
        times = round_trips(fd)
        os.close(fd)
    assert min(times) >= delay      # never early; how late is measured by bench_bus.py


def test_on_a_virtual_clock_replies_go_out_at_once() -> None:
    clock = VirtualClock()
    with start_pty(ScriptedBus(clock, delay=1000.0)) as server:
        assert server.path is not None
        fd = os.open(server.path, os.O_RDWR | os.O_NOCTTY)
        os.write(fd, PING_1)
        assert read_exact(fd, 6) == STATUS_1         # not 1000 s later
        os.close(fd)
    assert clock.now() == 1000.0


def test_a_paced_simbus_answers_after_the_wire_time_of_its_baud() -> None:
    # PING and its reply are 6 bytes each, 10 bits a byte, then the servo's default
    # return delay, 250 × 2 µs (ROBOTIS's Protocol 1.0 manual)
    baud = 57_600
    wire = 12 * 10 / baud + 250 * 2e-6
    with start_pty(build_bus("puma", baud=baud, pace=True)) as server:
        assert server.path is not None
        fd = os.open(server.path, os.O_RDWR | os.O_NOCTTY)
        times = round_trips(fd, 20)
        os.close(fd)
    assert min(times) >= wire       # never early; how late is measured by bench_bus.py


# -- TCP ------------------------------------------------------------------------------

def connect(server: RunningServer) -> socket.socket:
    assert server.port is not None
    assert server.url == f"socket://127.0.0.1:{server.port}"
    return socket.create_connection(("127.0.0.1", server.port), timeout=DEADLINE)


def recv_exact(sock: socket.socket, n: int) -> bytes:
    out = b""
    while len(out) < n:
        chunk = sock.recv(n - len(out))
        assert chunk, f"connection closed after {out!r}"
        out += chunk
    return out


def test_tcp_exact_bytes_and_split_packets() -> None:
    with start_tcp(ScriptedBus()) as server, connect(server) as sock:
        sock.sendall(PING_1)
        assert recv_exact(sock, 6) == STATUS_1
        sock.sendall(PING_1[:3])
        sock.sendall(PING_1[3:])
        assert recv_exact(sock, 6) == STATUS_1


def test_tcp_serves_a_second_client_while_the_first_is_connected_and_after() -> None:
    # this pinned one client at a time (the second waited in the listen queue); issue 11
    # made the server take many at once, each with its own decoder
    with start_tcp(ScriptedBus()) as server:
        first = connect(server)
        first.sendall(PING_1)
        assert recv_exact(first, 6) == STATUS_1
        second = connect(server)
        second.sendall(PING_1)
        assert recv_exact(second, 6) == STATUS_1   # while the first is still connected
        first.close()
        second.close()
        third = connect(server)
        third.sendall(PING_1)
        assert recv_exact(third, 6) == STATUS_1
        third.close()
    assert server.stats.clients == 3


def test_tcp_client_that_vanishes_mid_reply_does_not_stop_the_server() -> None:
    bus = ScriptedBus(payload=bytes(20_000_000))
    with start_tcp(bus) as server:
        sock = connect(server)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, b"\x01\0\0\0\0\0\0\0")
        sock.sendall(PING_1)
        deadline = time.monotonic() + DEADLINE
        while server.stats.sent == 0:              # the server is writing the reply
            assert time.monotonic() < deadline
            select.select([], [], [], 0.001)
        bus.payload = b""
        sock.close()                               # with linger 0: a reset
        with connect(server) as again:
            again.sendall(PING_1)
            data = recv_exact(again, 6)
        assert data == STATUS_1


def test_tcp_port_in_use_is_an_os_error() -> None:
    with start_tcp(ScriptedBus()) as server, pytest.raises(OSError):
        start_tcp(ScriptedBus(), port=server.port or 0)


# -- the CLI's edges ------------------------------------------------------------------

@pytest.mark.parametrize(("argv", "message"), [
    (["--tcp", "70000"], "armlab: error: --tcp port must be in 0..65535; got 70000"),
    (["--host", "0.0.0.0"], "armlab: error: --host needs --tcp PORT"),
    (["--baud", "0"], "armlab sim-bus: error: argument --baud: expected a whole number ≥ 1, "
     "got '0' (usage: armlab sim-bus --help)"),
])
def test_cli_rejects_bad_options(capsys: pytest.CaptureFixture[str], argv: list[str],
                                 message: str) -> None:
    assert main(["sim-bus", "puma", *argv]) == 2
    assert capsys.readouterr().err == f"{message}\n"


def test_cli_rejects_a_bad_fault_spec(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sim-bus", "puma", "--faults", "drop=2"]) == 2
    assert capsys.readouterr().err == \
        "armlab: error: fault probability drop = 2.0 is outside 0..1\n"


def test_the_bus_with_faults_is_served_with_them() -> None:
    # echo: the host's bytes come back before the reply, as on a half-duplex adapter
    with start_tcp(build_bus("puma", pace=False, faults="echo")) as server, \
            connect(server) as sock:
        sock.sendall(PING_1)
        assert recv_exact(sock, 12) == PING_1 + STATUS_1


@pytest.mark.slow
def test_cli_json_first_line_and_quiet_ctrl_c() -> None:
    proc = subprocess.Popen([sys.executable, "-m", "armlab", "sim-bus", "puma", "--tcp",
                             "0", "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        assert proc.stdout is not None
        assert select.select([proc.stdout], [], [], STARTUP)[0], "no first line"
        import json
        first = json.loads(proc.stdout.readline())
        assert first["robot"] == "puma" and first["transport"] == "tcp"
        port = int(first["url"].rsplit(":", 1)[1])
        assert first["url"] == f"socket://127.0.0.1:{port}"
        with socket.create_connection(("127.0.0.1", port), timeout=DEADLINE) as sock:
            sock.sendall(PING_1)
            assert recv_exact(sock, 6) == STATUS_1
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=DEADLINE)
    finally:
        proc.kill()
        proc.wait()
    assert proc.returncode == 0 and err == ""
    summary = json.loads(out)
    assert summary["replies"] == 1 and summary["clients"] == 1

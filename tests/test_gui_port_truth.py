"""The GUI tells the truth about its ports: a bus that cannot be opened is said once, in
one line naming the URL and the OS's reason, and the session (and the panel) shows it as
not connected; ``--http-port 0`` serves on a free port and prints that one (a port in
use is a one-line error naming it: tests/test_cli_matrix.py).

Traffic goes to 127.0.0.1 only; no host name is resolved.
"""

from __future__ import annotations

import queue
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path
from typing import IO

import pytest

from armlab.app.gui.session import Session
from armlab.app.gui.view import serve_gui
from armlab.bus.errors import TransportError
from armlab.bus.transport import open_transport
from armlab_testutils import DEADLINE, STARTUP, stop_process


def _reason(path: Path) -> str:
    return f"{path}: cannot open: No such file or directory"


def test_a_port_that_cannot_open_names_the_url_and_the_reason_once(tmp_path: Path) -> None:
    missing = tmp_path / "nosuchport"
    with pytest.raises(TransportError) as caught:
        open_transport(str(missing))
    assert str(caught.value) == _reason(missing)


def test_a_session_whose_port_cannot_open_is_not_connected(tmp_path: Path) -> None:
    missing = tmp_path / "nosuchport"
    session = Session("puma", str(missing))
    try:
        assert session.settled.wait(DEADLINE), "the opening never ended"
        assert not session.connected and session.connected_url is None
        assert session.port_error == _reason(missing)
        assert session.message.text == _reason(missing) and session.message.kind == "error"
        assert not session.can_move
    finally:
        session.close()


def test_the_panel_shows_a_port_that_cannot_open_as_not_connected(tmp_path: Path) -> None:
    missing = tmp_path / "nosuchport"
    session = Session("puma", str(missing))
    app = serve_gui(session, port=0, open_browser=False)
    try:
        assert session.settled.wait(DEADLINE), "the opening never ended"
        panels, deadline = app.panels, time.monotonic() + DEADLINE
        while "not connected" not in panels.status.content and time.monotonic() < deadline:
            threading.Event().wait(0.02)        # the view draws on the worker's thread
        assert panels.port_state.content == f"**not connected**: {_reason(missing)}"
        assert "not connected" in panels.status.content and panels.move.disabled
    finally:
        app.stop()
        session.close()


def test_a_session_that_opens_its_port_has_no_error() -> None:
    session = Session("puma", "sim://puma?servo=ideal")
    try:
        assert session.settled.wait(STARTUP), "the opening never ended"
        assert session.connected and session.port_error is None
    finally:
        session.close()


#: ``python -m armlab`` started with SIGINT ignored, as a script's background job is
IGNORING_SIGINT = ("-c", "import runpy, signal; signal.signal(signal.SIGINT, signal.SIG_IGN); "
                   "runpy.run_module('armlab', run_name='__main__', alter_sys=True)")


def _gui(*argv: str, sigint_ignored: bool = False) -> subprocess.Popen[str]:
    start = IGNORING_SIGINT if sigint_ignored else ("-m", "armlab")
    return subprocess.Popen([sys.executable, *start, "gui", "--no-browser", *argv],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _lines(stream: IO[str]) -> queue.Queue[str]:
    """``stream``'s lines as they come ("" at its end), read on a thread of their own."""
    lines: queue.Queue[str] = queue.Queue()

    def read() -> None:
        for line in stream:
            lines.put(line)
        lines.put("")
    threading.Thread(target=read, daemon=True).start()
    return lines


def _next(lines: queue.Queue[str], what: str) -> str:
    try:
        return lines.get(timeout=STARTUP)
    except queue.Empty:
        pytest.fail(f"armlab gui printed no {what} in {STARTUP:.0f} s")


@pytest.mark.slow
def test_the_cli_says_once_that_the_bus_is_not_connected(tmp_path: Path) -> None:
    missing = tmp_path / "nosuchport"
    proc = _gui("--http-port", "0", "--bus", str(missing))
    assert proc.stdout is not None and proc.stderr is not None
    out, err = _lines(proc.stdout), _lines(proc.stderr)
    try:
        url = _next(out, "URL").strip()
        host, _, port = url.removeprefix("http://").partition(":")
        assert host == "127.0.0.1" and int(port) > 0, url      # the port really bound
        with urllib.request.urlopen(url, timeout=DEADLINE) as page:   # it serves there
            assert page.status == 200
        said: list[str] = []
        while not said or "Ctrl-C" not in said[-1]:
            said.append(_next(err, "status line"))
            if said[-1] == "":
                pytest.fail(f"armlab gui ended: {said}")
    finally:
        stop_process(proc)
    status = said[-1].strip()
    assert status == f"armlab gui: puma, not connected: {_reason(missing)}; Ctrl-C stops"
    assert sum(str(missing) in line for line in said) == 1, said


@pytest.mark.slow
@pytest.mark.parametrize("sigint_ignored", [False, True], ids=["default", "sigint-ignored"])
def test_ctrl_c_while_the_port_is_still_opening_stops_the_gui(sigint_ignored: bool) -> None:
    """A bus that answers nothing (a loopback listener that never replies) keeps the
    port opening while the GUI already serves: Ctrl-C then stops it all, the servers and
    the opening, with the result line and exit 0; also when the program started with
    SIGINT ignored (a background job of a script), where Python raises no
    KeyboardInterrupt."""
    with socket.socket() as silent:
        silent.bind(("127.0.0.1", 0))
        silent.listen()
        bus = f"socket://127.0.0.1:{silent.getsockname()[1]}"
        proc = _gui("--http-port", "0", "--bus", bus, sigint_ignored=sigint_ignored)
        assert proc.stdout is not None and proc.stderr is not None
        out, err = _lines(proc.stdout), _lines(proc.stderr)
        try:
            assert _next(out, "URL").startswith("http://127.0.0.1:")
            accepted, _ = silent.accept()           # the port is opening, unanswered
            with accepted:
                proc.send_signal(signal.SIGINT)
                try:
                    proc.wait(timeout=DEADLINE)
                except subprocess.TimeoutExpired:
                    pytest.fail(f"armlab gui did not stop on Ctrl-C in {DEADLINE:.0f} s")
            said = []
            while not said or said[-1] != "":
                said.append(_next(err, "line"))
        finally:
            stop_process(proc)
    assert proc.returncode == 0, said
    assert _next(out, "result line").strip() == "armlab gui: stopped"
    assert not any("Traceback" in line for line in said), said

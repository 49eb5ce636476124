"""``armlab gui`` as a running process, attacked over its websocket and started with
addresses it cannot serve: a page of another origin is refused, the robot selector takes
no file by path and echoes none of it, and a port in use or a host that is not an address
is one line on stderr and an exit status that is not 0, at once.

Traffic goes to 127.0.0.1 only; no host name is resolved (the bad ``--host`` is refused
by its text).
"""

from __future__ import annotations

import select
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import msgspec
import pytest
import viser
import websockets.exceptions
import websockets.sync.client
import zstandard
from viser import _messages as viser_messages
from websockets.typing import Subprotocol

from armlab_testutils import stop_process
from bus_testutils import DEADLINE, STARTUP

pytestmark = pytest.mark.slow     # starts armlab gui

PROTOCOL = Subprotocol(f"viser-v{viser.__version__}")
SECRET = "SECRET-LINE-2718"


def _gui(*argv: str) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-m", "armlab", "gui", "--no-browser", *argv],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


@pytest.fixture(scope="module")
def gui_url() -> Iterator[str]:
    proc = _gui("puma", "--http-port", "0", "--allow-origin", "http://lab.example:8080")
    assert proc.stdout is not None
    try:
        if not select.select([proc.stdout], [], [], STARTUP)[0]:
            pytest.fail(f"armlab gui printed nothing in {STARTUP:.0f} s")
        url = proc.stdout.readline().strip()
        assert url.startswith("http://127.0.0.1:"), (url, proc.poll())
        yield url
    finally:
        stop_process(proc)


def _connect(url: str, origin: str) -> Any:
    return websockets.sync.client.connect(
        url.replace("http://", "ws://"), subprotocols=[PROTOCOL],
        additional_headers={"Origin": origin}, max_queue=None, open_timeout=DEADLINE)


def _send(ws: Any, message: Any) -> None:
    ws.send(msgspec.msgpack.encode(message.as_serializable_dict()))


def _messages(frame: bytes) -> list[dict[str, Any]]:
    """The messages in one of viser's frames: two little-endian sizes, then the
    zstd-compressed msgpack (then raw arrays, not read here)."""
    size, compressed = (int.from_bytes(frame[i:i + 8], "little") for i in (0, 8))
    inner = zstandard.ZstdDecompressor().decompress(frame[16:16 + compressed],
                                                    max_output_size=size)
    return list(msgspec.msgpack.decode(inner)["messages"])


def _frames_until(ws: Any, found: str, timeout: float = STARTUP) -> list[dict[str, Any]]:
    """Every message the GUI sends, up to the frame whose text holds ``found``."""
    messages: list[dict[str, Any]] = []
    deadline = time.monotonic() + timeout
    while True:
        try:
            frame = ws.recv(timeout=max(0.0, deadline - time.monotonic()))
        except TimeoutError:
            pytest.fail(f"no frame with {found!r} in {timeout:.0f} s")
        messages += (new := _messages(frame))
        if found in repr(new):
            return messages


def _uuid_of(messages: list[dict[str, Any]], label: str) -> str:
    """The uuid of the control labelled ``label``, from the GUI's creation messages."""
    for m in messages:
        props = m.get("props")
        if isinstance(props, dict) and props.get("label") == label:
            return str(m["uuid"])
    pytest.fail(f"no control labelled {label!r}")


@pytest.mark.parametrize("origin", ["http://evil.example", "http://127.0.0.1:9"])
def test_a_page_of_another_origin_cannot_connect(gui_url: str, origin: str) -> None:
    with pytest.raises(websockets.exceptions.InvalidStatus) as refused:
        _connect(gui_url, origin)
    assert refused.value.response.status_code == 403


def test_the_pages_own_origin_and_an_allowed_one_connect(gui_url: str) -> None:
    for origin in (gui_url, "http://lab.example:8080"):
        ws = _connect(gui_url, origin)
        assert _frames_until(ws, "Calculate")           # the GUI's state arrives
        ws.close()


def test_the_robot_selector_takes_no_file_by_path(gui_url: str, tmp_path: Path) -> None:
    path = tmp_path / "notes.toml"
    path.write_text(f'{SECRET} = "{SECRET}"\n')
    ws = _connect(gui_url, gui_url)
    _send(ws, viser_messages.ViewerCameraMessage(
        wxyz=(1.0, 0.0, 0.0, 0.0), position=(1.0, -1.0, 1.0), fov=1.0, near=0.01, far=100.0,
        image_height=600, image_width=800, look_at=(0.0, 0.0, 0.0),
        up_direction=(0.0, 0.0, 1.0)))
    frames = _frames_until(ws, "Calculate")
    _send(ws, viser_messages.GuiUpdateMessage(_uuid_of(frames, "Robot"),
                                              {"value": str(path)}))
    answer = _frames_until(ws, "Robot takes one of")
    assert SECRET not in repr(frames + answer)
    ws.close()


def _fails_at_once(*argv: str) -> str:
    """``armlab gui ARGV`` exits non-zero (within a hang guard); its one stderr line."""
    proc = _gui(*argv)
    try:
        out, err = proc.communicate(timeout=STARTUP)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        pytest.fail(f"armlab gui {' '.join(argv)} did not exit in {STARTUP:.0f} s")
    assert proc.returncode not in (0, None) and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def test_a_port_in_use_is_one_line_and_a_failure() -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        line = _fails_at_once("--http-port", str(port))
    assert line.startswith(f"armlab: error: cannot serve on 127.0.0.1:{port}: "), line


@pytest.mark.parametrize(("argv", "says"), [
    (("--http-port", "70000"), "--http-port takes 0..65535"),
    (("--host", "not an address"), "--host takes an IP address"),
    (("--allow-origin", "evil"), "--allow-origin takes an origin"),
])
def test_an_unusable_address_is_one_line_and_a_failure(argv: tuple[str, ...],
                                                       says: str) -> None:
    assert says in _fails_at_once(*argv)

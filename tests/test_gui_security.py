"""The GUI as an attacker (a web page on another origin) and a careless tab would use it,
in this process: a real viser server and real websocket clients speaking viser's protocol
to 127.0.0.1, with a forged ``Origin`` where the case needs one.

Nothing here leaves the machine: pyserial's ``serial_for_url`` and viser's share tunnel
are replaced by recorders, and no host name is resolved (``socket.getaddrinfo`` fails the
test if called for anything but an IP literal).
"""

from __future__ import annotations

import ipaddress
import socket
import threading
import time
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import msgspec
import pytest
import serial
import viser
import viser._viser
import websockets.exceptions
import websockets.sync.client
from viser import _messages as viser_messages
from websockets.typing import Subprotocol

from armlab.app.gui.session import Session
from armlab.app.gui.view import GuiApp, serve_gui
from armlab.bus.sim import VirtualClock
from armlab.errors import ArmlabError
from armlab.model import model_path
from bus_testutils import DEADLINE

PROTOCOL = Subprotocol(f"viser-v{viser.__version__}")
SECRET = "SECRET-LINE-3141"           # a line of a file that is not a model


def wait_for(cond: Callable[[], object], what: str, timeout: float = 2 * DEADLINE) -> None:
    deadline = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.01)


class Tab:
    """A browser tab: a websocket with an ``Origin`` (None: no header) that reports its
    camera, which makes it a client of the GUI."""

    def __init__(self, url: str, origin: str | None):
        headers = {} if origin is None else {"Origin": origin}
        self.ws = websockets.sync.client.connect(
            url.replace("http://", "ws://"), subprotocols=[PROTOCOL],
            additional_headers=headers, max_queue=None, open_timeout=DEADLINE)
        self.send(viser_messages.ViewerCameraMessage(
            wxyz=(1.0, 0.0, 0.0, 0.0), position=(1.0, -1.0, 1.0), fov=1.0, near=0.01,
            far=100.0, image_height=600, image_width=800, look_at=(0.0, 0.0, 0.0),
            up_direction=(0.0, 0.0, 1.0)))

    def send(self, message: Any) -> None:
        self.ws.send(msgspec.msgpack.encode(message.as_serializable_dict()))

    def set(self, handle: Any, value: object) -> None:
        self.send(viser_messages.GuiUpdateMessage(handle._impl.uuid, {"value": value}))

    def close(self) -> None:
        self.ws.close()


@pytest.fixture(autouse=True)
def no_name_lookups(monkeypatch: pytest.MonkeyPatch) -> None:
    real = socket.getaddrinfo

    def literal_only(host: Any, *args: Any, **kwargs: Any) -> Any:
        if host is not None:
            try:
                ipaddress.ip_address(host.decode() if isinstance(host, bytes) else host)
            except ValueError:
                pytest.fail(f"the GUI resolved the host name {host!r}")
        return real(host, *args, **kwargs)
    monkeypatch.setattr(socket, "getaddrinfo", literal_only)


@pytest.fixture
def opened(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """Every URL pyserial was asked to open (none is: each raises)."""
    urls: list[str] = []

    def record(url: str, *args: Any, **kwargs: Any) -> Any:
        urls.append(url)
        raise serial.SerialException("recorded, not opened")
    monkeypatch.setattr(serial, "serial_for_url", record)
    return urls


@pytest.fixture
def make_app() -> Iterator[Callable[..., GuiApp]]:
    made: list[GuiApp] = []

    def make() -> GuiApp:
        session = Session("puma", connect_options={"clock": VirtualClock()})
        app = serve_gui(session, port=0, open_browser=False)
        made.append(app)
        wait_for(lambda: session.connected, "the simulated arm")
        return app

    yield make
    for app in made:
        app.stop()
        app.session.close()


def controlling_tab(app: GuiApp) -> Tab:
    tab = Tab(app.url, app.url)
    wait_for(lambda: app.controller is not None, "the tab to connect")
    return tab


# --- origins ------------------------------------------------------------------------------
@pytest.mark.parametrize("origin", ["http://evil.example", "http://127.0.0.1:1",
                                    "null", "https://127.0.0.1"])
def test_a_websocket_from_another_origin_is_refused_before_any_state(
        make_app: Callable[..., GuiApp], origin: str) -> None:
    app = make_app()
    with pytest.raises(websockets.exceptions.InvalidStatus) as refused:
        Tab(app.url, origin)
    assert refused.value.response.status_code == 403
    assert app.tabs == [] and app.controller is None
    assert app.server.refused_origins == 1
    tab = controlling_tab(app)          # the page's own origin still gets in
    assert app.tabs and app.controller == app.tabs[0]
    tab.close()


def test_the_pages_own_origins_and_allowed_ones_are_accepted() -> None:
    session = Session("puma", connect=False)
    app = serve_gui(session, port=0, open_browser=False,
                    allow_origins=["http://Lab.Example:8080/"])
    try:
        port = app.server.get_port()
        for origin in (f"http://127.0.0.1:{port}", f"http://localhost:{port}",
                       f"http://[::1]:{port}", "http://lab.example:8080", None):
            Tab(app.url, origin).close()
        assert app.server.refused_origins == 0
    finally:
        app.stop()
        session.close()


def test_viser_starts_its_server_where_the_origin_check_is_hooked() -> None:
    """Pins the viser internal the check relies on: viser starts its websocket server
    with websockets.asyncio.server.serve(..., process_request=...), while ViserServer is
    built. If that changes, open_server refuses to serve (and this test fails)."""
    from armlab.app.gui.server import open_server
    server = open_server("127.0.0.1", 0)
    try:
        port = server.get_port()
        assert server._guard is not None and server._guard.used
        assert f"http://127.0.0.1:{port}" in server.origins
    finally:
        server.stop()


# --- the share tunnel ---------------------------------------------------------------------
def test_a_share_request_never_opens_the_tunnel(
        make_app: Callable[..., GuiApp], monkeypatch: pytest.MonkeyPatch) -> None:
    tunnels: list[tuple[object, ...]] = []

    class RecordedTunnel:
        def __init__(self, *args: object) -> None:
            tunnels.append(args)

        def get_status(self) -> str:
            return "failed"

        def __getattr__(self, name: str) -> Any:
            return lambda *args, **kwargs: None
    monkeypatch.setattr(viser._viser, "ViserTunnel", RecordedTunnel)
    app = make_app()
    tab = controlling_tab(app)
    tab.send(viser_messages.ShareUrlRequest())
    wait_for(lambda: tunnels or getattr(app.server, "shares_refused", 0),
             "the share request handled")
    assert tunnels == [] and app.server.shares_refused == 1
    assert app.server.request_share_url() is None and tunnels == []
    tab.close()


# --- files by path ------------------------------------------------------------------------
@pytest.fixture
def not_a_model(tmp_path: Path) -> Path:
    path = tmp_path / "notes.toml"
    path.write_text(f'name = "{SECRET}"\n{SECRET} = 1\n')
    return path


@pytest.fixture
def other_model(tmp_path: Path) -> Path:
    """A valid model file of an arm the GUI was not given."""
    path = tmp_path / "secret_arm.toml"
    text = model_path("scara").read_text().replace('name = "scara"', 'name = "secret_arm"')
    assert 'name = "secret_arm"' in text
    path.write_text(text)
    return path


def test_the_robot_selector_loads_no_file_by_path(
        make_app: Callable[..., GuiApp], not_a_model: Path, other_model: Path) -> None:
    app = make_app()
    tab = controlling_tab(app)
    for path in (other_model, not_a_model):
        tab.set(app.panels.robot, str(path))
        shown = str(path)[:12]          # a long value is quoted by its two ends
        wait_for(lambda: shown in app.panels.message.content, "the refusal")  # noqa: B023
        assert app.session.robot.name == "puma"
        assert "not offered" in app.panels.message.content or \
            "takes one of" in app.panels.message.content
        assert SECRET not in app.panels.message.content
    tab.close()


def test_the_port_url_opens_no_simulated_file_by_path(
        make_app: Callable[..., GuiApp], not_a_model: Path, other_model: Path) -> None:
    app = make_app()
    s = app.session
    for path in (other_model, not_a_model):
        refused = s.open_port(f"sim://{path}")
        assert s.worker.wait_idle(DEADLINE)
        assert s.connected_url == "sim://puma" and SECRET not in s.message.text
        assert refused is False
        assert s.message.kind == "error" and "offered arm" in s.message.text


def test_model_files_given_at_start_are_offered(other_model: Path) -> None:
    from armlab.app.gui.offer import Offer
    offer = Offer([str(other_model)])
    assert offer.names == ("puma", "anthropomorphic", "scara", "secret_arm")
    assert offer.robot("secret_arm").name == "secret_arm"
    assert offer.bus_url("sim://secret_arm") == f"sim://{other_model}"
    with pytest.raises(ArmlabError, match="not offered"):
        offer.robot(str(other_model))


# --- the port URL -------------------------------------------------------------------------
REFUSED_URLS = ["socket://10.255.255.1:9", "socket://example.com:80",
                "socket://127.0.0.1.example.com:80", "socket://127.0.0.1@10.0.0.1:80",
                "SOCKET://10.0.0.1:80", "legacy+socket://10.0.0.1:80",
                "rfc2217://10.0.0.1:80", "spy://socket://10.0.0.1:80",
                "hwgrep://.*", "/etc/passwd", "/dev/../etc/passwd", "x" * 5000]


@pytest.mark.parametrize("url", REFUSED_URLS)
def test_a_tabs_port_url_reaches_no_other_host(url: str, opened: list[str]) -> None:
    session = Session("puma", connect=False)
    try:
        refused = session.open_port(url)
        assert session.worker.wait_idle(DEADLINE)
        assert opened == []                     # nothing was opened, nor tried
        assert refused is False
        assert session.message.kind == "error" and len(session.message.text) < 300
    finally:
        session.close()


@pytest.mark.parametrize("url", ["socket://127.0.0.1:9", "socket://[::1]:9",
                                 "socket://localhost:9", "/dev/ttyUSB7", "COM3",
                                 "legacy+/dev/ttyUSB7", "loop://"])
def test_loopback_tcp_and_serial_devices_are_accepted(url: str, opened: list[str]) -> None:
    session = Session("puma", connect=False)
    try:
        assert session.open_port(url) is True
        assert session.worker.wait_idle(DEADLINE)
        assert opened == [url.removeprefix("legacy+")]
    finally:
        session.close()


def test_allow_remote_bus_lets_socket_reach_another_host(opened: list[str]) -> None:
    from armlab.app.gui.offer import Offer
    session = Session("puma", offer=Offer(allow_remote_bus=True), connect=False)
    try:
        assert session.open_port("socket://10.255.255.1:9") is True
        assert session.worker.wait_idle(DEADLINE)
        assert opened == ["socket://10.255.255.1:9"]
        assert Offer(bus="socket://10.1.1.1:9").bus_url("socket://10.1.1.1:9") == \
            "socket://10.1.1.1:9"                  # the --bus URL of the command line
    finally:
        session.close()


# --- widget values ------------------------------------------------------------------------
def test_nan_inf_and_huge_values_are_refused_with_one_line(
        make_app: Callable[..., GuiApp]) -> None:
    app = make_app()
    s, p = app.session, app.panels
    tab = controlling_tab(app)
    target, period, gripper = list(s.inputs.target_mm), s.inputs.period, p.gripper.value
    # typed fields (text: viser casts what a tab sends to a string): the note under the
    # field says why, in one line; the session keeps its values
    typed = [(p.x, float("nan"), "X = nan"), (p.z, float("inf"), "Z = inf"),
             (p.y, -1e308, "Y = -1e+308 mm"), (p.period, float("inf"), "Period T = inf"),
             (p.joints[0], 1e308, f"{s.robot.joints[0].name} = 1e+308°")]
    cases = [(p.gripper, 1e308, "Gripper"), (p.orientation, "sideways", "Orientation"),
             (p.url, "u" * 300, "URL")]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for handle, value, label in typed:
            note = p.notes[id(handle)]
            tab.set(handle, value)
            wait_for(lambda: note.visible and label in note.content,  # noqa: B023
                     f"{label}'s refusal")
            line = note.content.split("<details>")[0]
            assert "\n" not in line and len(note.content) < 600
        for handle, value, label in cases:
            before = handle.value
            tab.set(handle, value)
            wait_for(lambda: label in p.message.content,  # noqa: B023 (used at once)
                     f"{label}'s refusal")
            text = s.message.text if label in s.message.text else p.message.content
            assert "\n" not in text and len(p.message.content) < 600
            assert handle.value == before, label           # set back
        tab.send(viser_messages.TransformControlsUpdateMessage(
            app.scene.gizmo.name, (1.0, 0.0, 0.0, 0.0), (float("nan"), 0.0, 1e308)))
        wait_for(lambda: "the target" in p.message.content, "the gizmo's refusal")
    assert s.inputs.target_mm == target and s.inputs.period == period
    assert p.gripper.value == gripper
    assert [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)] == []
    tab.close()


def test_a_tabs_bad_message_logs_one_line_and_no_traceback(
        make_app: Callable[..., GuiApp], capfd: pytest.CaptureFixture[str],
        caplog: pytest.LogCaptureFixture) -> None:
    app = make_app()
    p = app.panels
    tab = controlling_tab(app)
    capfd.readouterr()
    tab.set(p.gripper, "abc")                            # viser cannot cast it
    tab.send(viser_messages.GuiUpdateMessage(p.gripper._impl.uuid, {"no_such_prop": 1}))
    wait_for(lambda: len([r for r in caplog.records if "not handled" in r.getMessage()])
             >= 2, "both messages logged")
    tab.ws.send(b"\x01 not msgpack")                     # ends this tab's connection
    wait_for(lambda: any("connection handler failed" in r.getMessage()
                         for r in caplog.records), "the broken connection logged")
    err = capfd.readouterr().err
    assert "Traceback" not in err, err
    assert all("\n" not in r.getMessage() and r.exc_info is None
               for r in caplog.records if r.name.startswith(("armlab", "websockets")))
    assert app.session.inputs.target_mm[0] == 300.0


def test_an_internal_error_is_one_line(make_app: Callable[..., GuiApp],
                                       monkeypatch: pytest.MonkeyPatch,
                                       capfd: pytest.CaptureFixture[str],
                                       caplog: pytest.LogCaptureFixture) -> None:
    app = make_app()
    tab = controlling_tab(app)
    done = threading.Event()

    def broken() -> bool:
        done.set()
        raise RuntimeError("a bug\nof ours")
    monkeypatch.setattr(app.session, "calculate", broken)
    capfd.readouterr()
    tab.set(app.panels.calculate, True)
    assert done.wait(DEADLINE)
    wait_for(lambda: "internal error" in app.panels.message.content, "the message")
    assert "Traceback" not in capfd.readouterr().err
    lines = [r.getMessage() for r in caplog.records if "internal error" in r.getMessage()]
    assert len(lines) == 1 and "\n" not in lines[0] and "RuntimeError" in lines[0]
    tab.close()


# --- the web server's address -------------------------------------------------------------
def test_a_port_in_use_is_an_error_not_another_port() -> None:
    taken = socket.socket()
    taken.bind(("127.0.0.1", 0))
    taken.listen()
    session = Session("puma", connect=False)
    try:
        port = taken.getsockname()[1]
        with pytest.raises(ArmlabError, match=f"cannot serve on 127.0.0.1:{port}"):
            app = serve_gui(session, port=port, open_browser=False)
            app.stop()                                 # main moved on to the next port
    finally:
        taken.close()
        session.close()


@pytest.mark.parametrize("host", ["not-an-address", "gui.example", "127.0.0.1:80", ""])
def test_a_host_that_is_not_an_address_is_refused_unresolved(host: str) -> None:
    from armlab.app.gui.server import open_server
    with pytest.raises(ArmlabError, match="--host takes an IP address"):
        open_server(host, 0)

"""The Diagnostics tab without a browser (the GUI served in this process, its controls
driven from Python): the readings reach the table through the bus thread, no reading is
asked for while a move runs or while the last one is awaited, the tab's thread ends with
the app, and Reboot says that a Protocol 1.0 servo needs a power cycle."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator

import pytest

from armlab.app.gui.diagnostics import DiagnosticsTab
from armlab.app.gui.panels import assign
from armlab.app.gui.session import Session
from armlab.app.gui.view import BENCH, GuiApp, serve_gui
from armlab.bus.sim import VirtualClock
from armlab_testutils import DEADLINE, STARTUP


def _until(done: Callable[[], bool], what: str, limit: float = DEADLINE) -> None:
    deadline = time.monotonic() + limit
    while not done():
        assert time.monotonic() < deadline, f"never: {what}"
        time.sleep(0.01)       # a poll's pause (the bus thread needs the GIL), not a wait


@pytest.fixture
def gui() -> Iterator[tuple[GuiApp, Session, DiagnosticsTab]]:
    session = Session("puma", connect_options={"clock": VirtualClock()})
    app = serve_gui(session, port=0, open_browser=False)
    try:
        _until(lambda: session.connected, "the port opens", STARTUP)
        (tab,) = [t for t in app.bench if isinstance(t, DiagnosticsTab)]
        yield app, session, tab
    finally:
        app.stop()
        session.close()


def test_the_tab_is_on_the_bench() -> None:
    assert DiagnosticsTab in BENCH


def test_the_table_shows_every_device_read_on_the_bus_thread(
        gui: tuple[GuiApp, Session, DiagnosticsTab]) -> None:
    _, _, tab = gui
    _until(lambda: len(tab.rows) == 7, "a reading of six servos and the board")
    assert [r.id for r in tab.rows] == [1, 2, 3, 4, 5, 6, 100]
    assert all(r.errors == [] and r.missing is None for r in tab.rows)
    assert "RX-64" in tab.table.content and "voltage" in tab.table.content
    assert "Read every 0.5 s" in tab.note.content


def test_no_reading_is_asked_while_a_move_runs_or_one_is_awaited(
        gui: tuple[GuiApp, Session, DiagnosticsTab]) -> None:
    app, session, tab = gui
    with session._lock:                      # as Session.move marks it, under its lock
        session.moving = True
        assert not tab.refresh()
        session.moving = False
    gate = threading.Event()                 # the bus thread busy with a job of its own
    assert session.on_arm("test: hold the bus", lambda arm: gate.wait(DEADLINE))
    try:
        asked = [tab.refresh() for _ in range(5)]
        # one reading at most waits its turn (the tab's own thread may have asked it)
        assert sum(asked) <= 1 and not any(asked[1:])
    finally:
        gate.set()
    _until(lambda: len(tab.rows) == 7, "the awaited reading")
    app.stop()
    _until(lambda: not any(t.name == "armlab-diagnostics" and t.is_alive()
                           for t in threading.enumerate()),
           "the tab's thread ends with the app")


def test_reboot_says_a_power_cycle_is_needed(
        gui: tuple[GuiApp, Session, DiagnosticsTab]) -> None:
    _, session, tab = gui
    assign(tab.servo, "3 (RX-28)")
    tab.reboot_chosen()
    assert session.message.kind == "warning"
    assert session.message.text.startswith("ID 3 (RX-28) speaks Protocol 1.0")
    assert "power off and on" in session.message.text

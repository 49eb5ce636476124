"""In a browser: the GUI says "starting" until it can answer and loses no click, and a
typed field says what is wrong with it beside itself.

The GUI runs in this process (a :class:`Session` and :func:`serve_gui`) so that its arm's
warm-up can be held: the warm-up's first step waits for the test, as a fresh checkout's
numba compilation would keep it. Debian chromium and Playwright as tests/test_gui_browser.py
has them (skipped without them, failed under CI=true). Screenshots are kept in
tests/screenshots.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from armlab.app.gui.session import Session
from armlab.app.gui.view import GuiApp, serve_gui
from armlab.bus.sim import VirtualClock
from armlab_testutils import STARTUP
from test_gui_browser import COMPILE_TIMEOUT, PAGE_TIMEOUT, field, new_page, screenshot
from test_gui_browser import browser as browser  # the fixture: Chromium, or a skip
from test_gui_ready import held as held  # the fixture: the warm-up held at its first step

pytestmark = pytest.mark.slow   # starts Chromium


@pytest.fixture
def app() -> Iterator[GuiApp]:
    session = Session("puma", connect_options={"clock": VirtualClock()})
    app = serve_gui(session, port=0, open_browser=False)
    yield app
    app.stop()
    session.close()


def _open(browser: Any, app: GuiApp) -> Any:
    from playwright.sync_api import expect
    page = new_page(browser)
    page.goto(app.url)
    expect(field(page, "X (mm)")).to_be_visible(timeout=PAGE_TIMEOUT)
    expect(page.get_by_text("this tab controls the arm")).to_be_visible()
    return page


def test_a_click_before_ready_is_not_lost(browser: Any, app: GuiApp, held: threading.Event,
                                          tmp_path: Path) -> None:
    from playwright.sync_api import expect
    s = app.session
    held.set()
    assert s.wait_ready(STARTUP)
    page = _open(browser, app)
    calculate = page.get_by_role("button", name="Calculate")
    expect(calculate).to_be_enabled()
    held.clear()
    # the page still shows the PUMA ready while the session switches arms: what it sends
    # meanwhile reaches a session that cannot answer yet
    with app.server.atomic():
        s.set_robot("scara")
        assert not s.ready
        calculate.click()
        _until(lambda: "Calculate runs once the arm is ready" in s.message.text)
    status = page.get_by_text("starting (compiling the arm's kernels)…", exact=True)
    expect(status).to_be_visible(timeout=PAGE_TIMEOUT)
    expect(page.locator(".armlab-message")).to_contain_text(
        "Calculate runs once the arm is ready")
    expect(page.get_by_role("button", name="Calculate")).to_be_disabled()
    expect(field(page, "X (mm)")).to_be_disabled()
    screenshot(page, tmp_path, "gui-starting.png")
    held.set()
    message = page.locator(".armlab-message")
    expect(message).to_contain_text("solutions respect the limits", timeout=COMPILE_TIMEOUT)
    expect(page.get_by_role("button", name="Calculate")).to_be_enabled()
    assert s.robot.name == "scara" and s.solutions
    page.close()


def _until(predicate: Any) -> None:
    """Poll ``predicate`` (the click's callback runs on viser's thread pool)."""
    deadline = time.monotonic() + STARTUP
    while not predicate():
        assert time.monotonic() < deadline, "the click never reached the session"
        time.sleep(0.01)


def test_an_empty_field_shows_its_message(browser: Any, app: GuiApp, held: threading.Event,
                                          tmp_path: Path) -> None:
    from playwright.sync_api import expect
    held.set()
    assert app.session.wait_ready(STARTUP)
    page = _open(browser, app)
    x = field(page, "X (mm)")
    x.fill("")
    x.press("Enter")
    note = page.locator(".armlab-field-error")
    expect(note).to_contain_text("X is empty: type a number (mm)")
    page.get_by_role("button", name="Calculate").click()
    expect(page.locator(".armlab-message")).to_contain_text(
        "Calculate not done: X is empty")
    theta2 = field(page, "theta2 (°)")
    theta2.fill("200")
    theta2.press("Enter")
    expect(note.filter(has_text="theta2 = 200°")).to_contain_text(
        "is outside its limits")
    screenshot(page, tmp_path, "gui-field-message.png")
    x.fill("300")
    x.press("Enter")
    expect(note.filter(has_text="X is empty")).to_have_count(0)
    assert app.session.inputs.target_mm[0] == 300.0
    page.close()

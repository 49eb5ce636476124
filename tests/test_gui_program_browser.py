"""In the browser: a program of the project file runs on the simulated arm, pauses (the
arm holds short of the step's goal), resumes from where it holds, and stops.

The GUI runs in-process (a :class:`Session` on ``sim://puma``, the physical simulated arm
in real time, its project file in tmp_path, and ``serve_gui``), so the test reads the arm
through the session; Playwright drives headless Debian Chromium as in
tests/test_gui_browser.py (skipped without it, failed under CI). Screenshots are kept.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from armlab.app.gui.session import Session
from armlab.app.gui.view import GuiApp, serve_gui
from armlab.bus import Arm
from armlab_testutils import DEADLINE, STARTUP
from test_gui_browser import (
    COMPILE_TIMEOUT,
    browser,
    keep_screenshot,
    new_page,
    open_gui,
)

__all__ = ["browser"]           # the module-scoped fixture, shared

pytestmark = pytest.mark.slow   # starts Chromium

FAR_DEG = [60.0, 30.0, 60.0, 0.0, 30.0, 0.0]
PROJECT = f"""\
[project]
robot = "puma"

[poses]
far = {FAR_DEG}

[[programs.demo]]
move = "far"
period = 60.0
[[programs.demo]]
wait = 0.5
[[programs.demo]]
move = "home"
period = 2.0
"""


@pytest.fixture
def gui(tmp_path: Path) -> Iterator[GuiApp]:
    path = tmp_path / "puma.project.toml"
    path.write_text(PROJECT)
    session = Session("puma", project=path)
    app = serve_gui(session, port=0, open_browser=False)
    try:
        assert session.settled.wait(STARTUP) and session.connected, session.message.text
        yield app
    finally:
        app.stop()
        session.close()


def _on_arm(session: Session, fn: Callable[[Arm], Any]) -> Any:
    """``fn(arm)`` on the bus thread, in turn with the program's jobs; its result."""
    box: list[Any] = []
    ready = threading.Event()
    assert session.on_arm("test", fn, lambda result: (box.append(result), ready.set()))
    assert ready.wait(DEADLINE), "the bus thread never ran the test's call"
    return box[0]


def _poll(what: Callable[[], Any], done: Callable[[Any], bool], message: str) -> Any:
    deadline = time.monotonic() + 3 * DEADLINE
    while True:
        value = what()
        if done(value):
            return value
        assert time.monotonic() < deadline, f"{message}: {value!r}"
        threading.Event().wait(0.02)


def test_a_program_runs_and_pauses(browser: Any, gui: GuiApp, tmp_path: Path) -> None:
    from playwright.sync_api import expect
    session = gui.session
    page = new_page(browser)
    open_gui(page, gui.url)
    page.get_by_role("tab", name="Programs").click()
    expect(page.get_by_text("1 · move to far")).to_be_visible()
    expect(page.get_by_text("3 · move to home")).to_be_visible()

    page.get_by_role("button", name="Run", exact=True).click()
    message = page.locator(".armlab-message")
    expect(message).to_contain_text("step 1/3 move to far: running", timeout=COMPILE_TIMEOUT)
    expect(page.locator("li", has_text="▶")).to_have_text("▶ 1 · move to far")
    far = np.radians(FAR_DEG)
    _poll(lambda: session.measured, lambda q: q is not None and q[0] > far[0] / 10,
          "the arm never set off")
    page.get_by_role("button", name="Pause", exact=True).click()
    expect(message).to_contain_text("program 'demo': paused at step 1")
    hold = _on_arm(session, lambda arm: arm.last_goal)
    sag = session.worker.sag_tolerance
    assert sag is not None and not np.allclose(hold, far, atol=np.radians(5.0))
    # the arm holds: it comes to rest where the driver holds it, short of step 1's goal
    _poll(lambda: _on_arm(session, lambda arm: arm.link.simulator.joint_positions()),
          lambda q: bool(np.all(np.abs(q - hold) <= sag)), "the arm does not hold")
    assert "paused" in message.inner_text()
    keep_screenshot(page, tmp_path / "program-paused.png")

    # resumed, the rest of step 1 planned again from where the arm holds: it moves on
    page.get_by_role("button", name="Resume", exact=True).click()
    expect(message).to_contain_text("step 1/3 move to far: running")
    _poll(lambda: session.measured, lambda q: q is not None and q[0] > hold[0] + 0.05,
          "the arm did not move on")
    keep_screenshot(page, tmp_path / "program-resumed.png")
    page.get_by_role("button", name="Stop program", exact=True).click()
    expect(message).to_contain_text("program 'demo': stopped")
    expect(page.get_by_role("button", name="Resume", exact=True)).to_be_disabled()
    page.close()

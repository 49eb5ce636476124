"""Teach, end to end in a browser: the GUI served in this process (so the test can move
the simulated arm as a hand would: its positions written on the bus thread), driven by
Playwright in headless Debian Chromium. Limp the waist and the tool roll, move them by
writing positions, see the live pose, save it, hold, go home, "Go to pose", and see the
arm return. A screenshot of the tab is kept.

Needs the ``chromium`` package; without it the test skips, except under CI (fails).
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from armlab.app.gui.session import Session
from armlab.app.gui.view import GuiApp, serve_gui
from armlab.bus.sim import VirtualClock
from armlab.model.project import load_project
from armlab_testutils import STARTUP, scaled
from test_gui_browser import (
    COMPILE_TIMEOUT,
    MOVE_TIMEOUT,
    PAGE_TIMEOUT,
    browser,  # noqa: F401  (the module's Chromium, a fixture)
    dismiss_notifications,
    field,
    new_page,
    screenshot,
)

pytestmark = pytest.mark.slow   # starts Chromium

TAUGHT = {0: 0.6, 5: -0.8}      # rad: the waist and the tool roll bear no gravity torque
NEAR = 0.01                     # rad: a few servo units
ARRIVE = scaled(20.0)           # s: the measured pose catching up with the arm


@pytest.fixture
def served(tmp_path: Path) -> Iterator[GuiApp]:
    session = Session("puma", project=tmp_path / "lab.project.toml",
                      connect_options={"clock": VirtualClock()})
    app = serve_gui(session, port=0, open_browser=False)
    try:
        yield app
    finally:
        app.stop()
        session.close()


def until(predicate: Any, what: str, timeout: float = ARRIVE) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.02)


def near(session: Session, q: dict[int, float]) -> bool:
    m = session.measured
    return m is not None and all(abs(m[j] - v) <= NEAR for j, v in q.items())


def move_by_hand(session: Session, joints: dict[int, float]) -> None:
    def hand(arm: Any) -> None:
        for j, value in joints.items():
            arm.link.simulator.move_by_hand(j, value)
    assert session.on_arm("hand", hand)


def test_teach_limp_move_by_hand_save_and_replay(
        browser: Any, served: GuiApp, tmp_path: Path) -> None:  # noqa: F811
    from playwright.sync_api import expect
    s = served.session
    until(lambda: s.connected and s.measured is not None, "the simulated arm", STARTUP)
    page = new_page(browser)
    try:
        page.goto(served.url)
        expect(field(page, "X (mm)")).to_be_visible(timeout=PAGE_TIMEOUT)
        dismiss_notifications(page)
        message = page.locator(".armlab-message")
        page.get_by_role("tab", name="Teach").click()
        for name in ("theta1", "theta6"):
            page.get_by_label(name, exact=True).check()
        page.get_by_role("button", name="Limp", exact=True).click()
        expect(message).to_contain_text("limp: theta1, theta6")
        move_by_hand(s, TAUGHT)
        until(lambda: near(s, TAUGHT), "the measured pose where the hand left it")
        shown = f"theta1 {np.degrees(s.measured[0]):.1f}°"   # type: ignore[index]
        expect(page.locator("p", has_text="Live pose:")).to_contain_text(shown)
        # viser's text input is not tied to its label: the input in the label's row
        page.get_by_text("Pose name", exact=True).locator(
            "xpath=ancestor::div[2]//input").fill("pick")
        page.get_by_role("button", name="Save pose").click()
        expect(message).to_contain_text("pose 'pick' saved")
        saved = load_project(s.robot.model, s.project.path).poses["pick"]
        assert all(abs(saved[j] - v) <= NEAR for j, v in TAUGHT.items())
        expect(page.locator("li", has_text="pick")).to_contain_text(shown)
        page.get_by_role("button", name="Hold here").click()
        expect(message).to_contain_text("holding here")
        page.get_by_role("button", name="Initial position").click()
        expect(message).to_contain_text("arrived: ", timeout=COMPILE_TIMEOUT)
        until(lambda: near(s, {0: 0.0, 5: 0.0}), "the arm at home")
        screenshot(page, tmp_path, "gui_teach.png")
        page.get_by_role("button", name="Go to pose").click()
        expect(message).to_contain_text("arrived: ", timeout=MOVE_TIMEOUT)
        until(lambda: near(s, TAUGHT), "the arm back at the taught pose")
        done: list[np.ndarray] = []
        assert s.on_arm("look", lambda arm: arm.link.simulator.joint_positions(),
                        done.append)
        until(lambda: bool(done), "the simulator's joints")
        assert all(abs(done[0][j] - v) <= NEAR for j, v in TAUGHT.items()), done[0]
        screenshot(page, tmp_path, "gui_teach_replayed.png")
    finally:
        page.close()

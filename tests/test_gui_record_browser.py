"""The Record toggle in a browser (headless Debian Chromium, as tests/test_gui_browser.py
has it: skipped without it, failed under CI=true): the GUI runs in this process on the
simulated PUMA, so the test can read the recording it made. Ticking Record in the page
starts a recording the server names; unticking it closes it and the page shows its
summary. Screenshots are kept in tests/screenshots."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from armlab.app.gui.view import GuiApp
from recording_testutils import read_back
from test_gui_browser import (
    COMPILE_TIMEOUT,
    MOVE_TIMEOUT,
    PAGE_TIMEOUT,
    new_page,
    open_gui,
    screenshot,
)
from test_gui_browser import browser as browser  # the fixture: Chromium, or a skip
from test_gui_record import served
from test_gui_session import wait_for

pytestmark = pytest.mark.slow   # starts Chromium


@pytest.fixture
def app(tmp_path: Path) -> Iterator[GuiApp]:
    with served(tmp_path) as app:
        yield app


def test_the_record_toggle_starts_and_closes_a_recording(browser: Any, app: GuiApp,
                                                         tmp_path: Path) -> None:
    from playwright.sync_api import expect
    s = app.session
    page = new_page(browser)
    try:
        open_gui(page, app.url)
        record = page.get_by_role("checkbox", name="Record")
        expect(record).to_be_enabled(timeout=PAGE_TIMEOUT)
        expect(record).not_to_be_checked()
        record.check()
        expect(page.get_by_text("recording to")).to_have_count(2, timeout=COMPILE_TIMEOUT)
        assert s.recording_started and s.recording is not None
        path = s.recording
        assert path.parent == tmp_path / "recordings"
        s.set_target([300, -100, 200])
        assert s.calculate() and s.move()
        message = page.locator(".armlab-message")
        expect(message).to_contain_text("arrived: ", timeout=MOVE_TIMEOUT)
        page.mouse.move(650, 600)                    # the toggle's hint out of the way
        screenshot(page, tmp_path, "gui_recording.png")
        record.uncheck()
        expect(message).to_contain_text(f"recorded {path}: ", timeout=COMPILE_TIMEOUT)
        expect(record).not_to_be_checked()
        expect(page.get_by_text("recording to")).to_have_count(0)
        page.mouse.move(650, 600)
        screenshot(page, tmp_path, "gui_recorded.png")
        wait_for(lambda: len(s.recorded) == 1)
        rec = read_back(path)
        assert len(rec.trajectories) == 1 and len(rec.commanded) > 0 and len(rec.measured) > 0
    finally:
        page.close()


def test_the_replay_tab_lists_a_recording_and_replays_it(browser: Any, app: GuiApp,
                                                        tmp_path: Path) -> None:
    """A recording made with the toggle (through the session here) is listed in the
    Replay tab; choosing it and pressing Replay at half speed drives the arm again."""
    from playwright.sync_api import expect
    s = app.session
    assert s.set_recording(True)
    wait_for(lambda: s.recording_started)
    path = s.recording
    assert path is not None
    s.set_target([300, -100, 200])
    assert s.calculate() and s.move()
    wait_for(lambda: not s.moving)
    assert s.set_recording(False)
    wait_for(lambda: len(s.recorded) == 1)
    page = new_page(browser)
    try:
        open_gui(page, app.url)
        page.get_by_role("tab", name="Replay").click()
        recording = page.get_by_label("Recording", exact=True)
        expect(recording).to_have_value(path.name, timeout=PAGE_TIMEOUT)
        speed = page.get_by_label("Speed (×)", exact=True)
        speed.fill("0.5")
        speed.press("Enter")
        wait_for(lambda: app.bench[-1].speed.value == 0.5)   # type: ignore[attr-defined]
        page.get_by_role("button", name="Replay", exact=True).click()
        message = page.locator(".armlab-message")
        expect(message).to_contain_text(f"replayed {path.name}: ", timeout=MOVE_TIMEOUT)
        expect(page.get_by_text("at 0.5× the recorded pace")).to_be_visible()
        page.mouse.move(650, 600)
        screenshot(page, tmp_path, "gui_replayed.png")
    finally:
        page.close()

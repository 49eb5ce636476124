"""The Diagnostics tab in a browser (headless Debian Chromium, as tests/test_gui_browser.py):
the GUI runs in this process on the simulated PUMA, so the test can reach the simulator.

The overload is the physical simulator's own: the shoulder's torque limit written far
below what holding the arm needs (on the bus thread, through the session, as any bench
tool writes), so its servo model trips and the shutdown drops the torque limit to 0. The
page must then show the overload bit by name in servo 2's row, and Clear error must
restore it."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from armlab.app.gui.session import Session
from armlab.app.gui.view import GuiApp, serve_gui
from armlab.bus import Arm
from armlab_testutils import STARTUP
from test_gui_browser import (
    COMPILE_TIMEOUT,
    PAGE_TIMEOUT,
    browser,
    new_page,
    open_gui,
    screenshot,
)

pytestmark = pytest.mark.slow   # starts Chromium

__all__ = ["browser"]           # the module-scoped fixture, shared

SHOULDER_ID = 2                 # puma.toml: theta2 on the RX-64 at ID 2
TORQUE_LIMIT = 34               # ROBOTIS's AX/RX control table


@pytest.fixture(scope="module")
def gui() -> Iterator[tuple[Session, GuiApp]]:
    session = Session("puma")
    app = serve_gui(session, port=0, open_browser=False)
    try:
        assert session.settled.wait(STARTUP), "the port never opened"
        yield session, app
    finally:
        app.stop()
        session.close()


def _cells(page: Any) -> dict[int, list[str]]:
    """The Diagnostics table in the page: each row's cells, by servo ID."""
    out = {}
    for row in page.locator("table.armlab-diagnostics tbody tr").all():
        cells = [c.strip() for c in row.locator("td").all_inner_texts()]
        out[int(cells[0])] = cells
    return out


def test_the_diagnostics_panel_shows_an_overloads_error_bit_after_one_is_injected(
        gui: tuple[Session, GuiApp], browser: Any, tmp_path: Path) -> None:
    from playwright.sync_api import expect
    session, app = gui
    page = new_page(browser)
    try:
        open_gui(page, app.url)
        page.get_by_role("tab", name="Diagnostics").click()
        table = page.locator("table.armlab-diagnostics")
        expect(table).to_be_visible(timeout=PAGE_TIMEOUT)
        expect(table.locator("tbody tr")).to_have_count(7)     # six servos and the board
        assert all(cells[-1] == "—" for cells in _cells(page).values()), _cells(page)

        def overload(arm: Arm) -> None:
            arm.link.write(SHOULDER_ID, TORQUE_LIMIT, (5).to_bytes(2, "little"))

        assert session.on_arm("test: overload", overload)
        expect(table).to_contain_text("overload (shut down: torque limit 0)",
                                      timeout=COMPILE_TIMEOUT)
        cells = _cells(page)
        assert cells[SHOULDER_ID][-1] == "overload (shut down: torque limit 0)"
        assert cells[SHOULDER_ID][6] == "0"                          # the torque limit
        assert all(c[-1] == "—" for sid, c in cells.items() if sid != SHOULDER_ID)
        screenshot(page, tmp_path, "gui_diagnostics_overload.png")

        page.get_by_label("Servo", exact=True).click()
        page.get_by_role("option", name=f"{SHOULDER_ID} (RX-64)", exact=True).click()
        page.get_by_role("button", name="Clear error").click()
        message = page.locator(".armlab-message")
        expect(message).to_contain_text(f"ID {SHOULDER_ID}: cleared (overload)")
        expect(table).not_to_contain_text("overload", timeout=COMPILE_TIMEOUT)
        assert _cells(page)[SHOULDER_ID][6] == "1023"
        page.get_by_role("button", name="Reboot").click()
        expect(message).to_contain_text("power off and on")
        screenshot(page, tmp_path, "gui_diagnostics_cleared.png")
    finally:
        page.close()

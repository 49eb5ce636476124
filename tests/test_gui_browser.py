"""End to end in a browser: ``armlab gui`` in a subprocess, driven by Playwright in
headless Debian Chromium, as a new user would: type a target, Calculate, Move, and see the
simulated servos reach it; for the PUMA, then the SCARA and the anthropomorphic arm through
the robot selector. Screenshots of each are kept.

The servos are observed from outside, through the page: the message "arrived: …" and the
joints table, whose measured column the GUI fills from the bus at 25 Hz.

Needs the ``chromium`` package (``apt-get install chromium``; never ``playwright install``,
which downloads a browser of its own). Without it the tests skip, except under CI
(``CI=true``), where they fail.
"""

from __future__ import annotations

import os
import queue
import re
import shutil
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from armlab import units
from armlab.app.gui.session import Session
from armlab.app.gui.view import WATCHING
from armlab.bus.sim import VirtualClock
from armlab_testutils import STARTUP, scaled, scaled_ms, stop_process

pytestmark = pytest.mark.slow   # starts Chromium

CHROMIUM = shutil.which("chromium")
UNDER_CI = os.environ.get("CI", "").lower() in ("1", "true", "yes")
SCREENSHOTS = Path(__file__).resolve().parent / "screenshots"
VIEWPORT = {"width": 1600, "height": 1000}
TARGETS = {"puma": (300, 100, 200), "scara": (300, 200, 150),
           "anthropomorphic": (200, 100, 50)}
TITLES = {"puma": "PUMA", "scara": "SCARA", "anthropomorphic": "Anthropomorphic"}
# Hang guards (armlab_testutils.scaled): Playwright's own defaults (5 s for an expect, 30 s
# for an action) are claims about speed that software WebGL on two busy cores breaks
EXPECT_TIMEOUT = scaled_ms(15.0)   # ms: what the page shows after an action
ACTION_TIMEOUT = scaled_ms(60.0)   # ms: a click or a fill (each waits for animation frames)
PAGE_TIMEOUT = scaled_ms(60.0)     # ms: the page's first render, the GUI's first reply
COMPILE_TIMEOUT = scaled_ms(90.0)  # ms: the first IK of an arm compiles its numba kernel
MOVE_TIMEOUT = scaled_ms(20.0)     # ms: a 2 s move, its settling and the report
TABLE_TIMEOUT = scaled(5.0)        # s: the joints table catching up with the servos
SHOWN = 0.05 + 1e-9       # degrees (mm): the joints table's rounding


def _missing(reason: str) -> None:
    if UNDER_CI:
        pytest.fail(f"{reason} (CI=true: .ci/run installs it, so this is a failure)")
    pytest.skip(reason)


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    if CHROMIUM is None:
        _missing("Debian chromium not installed: apt-get install chromium")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _missing("playwright not installed: pip install -e '.[test]'")
    from playwright.sync_api import expect
    expect.set_options(timeout=EXPECT_TIMEOUT)
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(
            executable_path=CHROMIUM, headless=True,
            args=["--no-sandbox", "--disable-gpu", "--disable-background-networking"])
        yield browser
        browser.close()


@pytest.fixture(scope="module")
def gui_url(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """``armlab gui puma --no-browser --http-port 0``: its first stdout line is its URL."""
    log_path = tmp_path_factory.mktemp("gui") / "armlab-gui.log"
    with log_path.open("w") as log:
        proc = subprocess.Popen(
            [sys.executable, "-m", "armlab", "gui", "puma", "--no-browser", "--http-port",
             "0"], stdout=subprocess.PIPE, stderr=log, text=True)
        lines: queue.Queue[str] = queue.Queue()
        assert proc.stdout is not None
        threading.Thread(target=lambda: lines.put(proc.stdout.readline() if proc.stdout
                                                  else ""), daemon=True).start()
        try:
            url = lines.get(timeout=STARTUP).strip()
        except queue.Empty:
            url = ""
        try:
            assert re.fullmatch(r"http://127\.0\.0\.1:[1-9]\d*", url), \
                f"first stdout line {url!r}; log:\n{log_path.read_text()}"
            yield url
        finally:
            stop_process(proc)


@pytest.fixture(scope="module")
def sag() -> Callable[[str], list[float]]:
    """Where the driver says a robot's loaded servos rest, per joint (degrees, mm;
    :attr:`Arm.sag_tolerance` through the session's worker): the simulated arm the GUI
    opens, ``sim://ROBOT`` on its defaults (physical, held), its compliance servos holding
    gravity short of their goals. Read from a session of its own on the same simulator."""
    known: dict[str, list[float]] = {}

    def of(robot: str) -> list[float]:
        if robot not in known:
            s = Session(robot, connect_options={"clock": VirtualClock()})
            try:
                deadline = time.monotonic() + STARTUP
                while not s.connected:
                    assert time.monotonic() < deadline, f"{robot}: {s.message.text!r}"
                    time.sleep(0.01)
                tolerance = s.worker.sag_tolerance
                assert tolerance is not None
                known[robot] = [float(v) for v in
                                units.joints_to_user(tolerance, s.robot.model.prismatic)]
            finally:
                s.close()
        return known[robot]

    return of


@pytest.fixture(scope="module")
def page(browser: Any, gui_url: str) -> Iterator[Any]:
    from playwright.sync_api import expect
    page = new_page(browser)
    page.goto(gui_url)
    expect(field(page, "X (mm)")).to_be_visible(timeout=PAGE_TIMEOUT)
    expect(page.get_by_text("this tab controls the arm")).to_be_visible()
    dismiss_notifications(page)
    yield page
    page.close()


def new_page(browser: Any) -> Any:
    """A tab whose actions (click, fill, goto) wait :data:`ACTION_TIMEOUT` at most."""
    page = browser.new_page(viewport=VIEWPORT)
    page.set_default_timeout(ACTION_TIMEOUT)
    page.set_default_navigation_timeout(PAGE_TIMEOUT)
    return page


def field(page: Any, label: str) -> Any:
    """The typed field labelled ``label`` (viser's text inputs do not tie their label to
    the input, so the label is found and the input beside it)."""
    return page.locator(f"xpath=//label[normalize-space()='{label}']/ancestor::div"
                        "[contains(@class,'mantine-Flex-root')][1]//input")


def joints_table(page: Any) -> list[tuple[str, float, float | None]]:
    """The joints table in the page: (joint, target, measured or None)."""
    rows = page.locator("table", has_text="measured").locator("tbody tr").all_inner_texts()
    out = []
    for row in rows:
        label, commanded, _, measured = (c.strip() for c in row.split("\t"))
        out.append((label, float(commanded), None if measured == "—" else float(measured)))
    return out


def move_to(page: Any, xyz: tuple[float, float, float], tolerance: list[float],
            moving: Path | None = None) -> list[tuple[str, float, float | None]]:
    """Type the target, Calculate, Move; wait for the servos at the goal, in the page:
    each measured joint within ``tolerance`` (the driver's sag tolerance, :func:`sag`) of
    the commanded one. ``moving``: also a screenshot there once the arm is a third of the
    way."""
    from playwright.sync_api import expect
    for label, value in zip(("X (mm)", "Y (mm)", "Z (mm)"), xyz, strict=True):
        box = field(page, label)
        box.fill(str(value))
        box.press("Enter")
    page.get_by_role("button", name="Calculate").click()
    message = page.locator(".armlab-message")
    # generous: in a fresh checkout the first IK of an arm compiles its numba kernel
    expect(message).to_contain_text("solutions respect the limits", timeout=COMPILE_TIMEOUT)
    expect(page.get_by_text("Tool at")).to_contain_text(
        ", ".join(f"{v:.1f}" for v in xyz))
    page.get_by_role("button", name="Move", exact=True).click()    # waits until enabled
    if moving is not None:
        expect(page.get_by_text("moving…")).to_be_visible()
        _wait_table(page, lambda _, c, m: abs(c) < 1
                    or (m is not None and abs(m) > abs(c) / 3), TABLE_TIMEOUT)
        keep_screenshot(page, moving)
    expect(message).to_contain_text("arrived: ", timeout=MOVE_TIMEOUT)
    return _wait_table(page, lambda j, c, m: m is not None
                       and abs(c - m) <= tolerance[j] + 2 * SHOWN, TABLE_TIMEOUT)


def _wait_table(page: Any, joint_ok: Any, timeout: float
                ) -> list[tuple[str, float, float | None]]:
    """Poll the joints table (it refreshes from the 25 Hz reads) until every joint
    passes ``joint_ok(index, commanded, measured)``."""
    deadline = time.monotonic() + timeout
    while True:
        table = joints_table(page)
        if all(joint_ok(j, c, m) for j, (_, c, m) in enumerate(table)):
            return table
        assert time.monotonic() < deadline, f"joints table still {table}"
        page.wait_for_timeout(50)


#: from now on, the text of every alert the page shows, however briefly, in armlabAlerts
RECORD_ALERTS = """() => {
    window.armlabAlerts = [];
    new MutationObserver(() => {
        for (const alert of document.querySelectorAll('[role="alert"]'))
            window.armlabAlerts.push(alert.textContent);
    }).observe(document.body, {childList: true, subtree: true, characterData: true});
}"""


def open_gui(page: Any, url: str) -> None:
    """``page`` on the GUI at ``url``, once the tab controls the arm (the first tab to
    connect does), viser's notes dismissed."""
    from playwright.sync_api import expect
    page.goto(url)
    expect(page.get_by_text("this tab controls the arm")).to_be_visible(timeout=PAGE_TIMEOUT)
    dismiss_notifications(page)


def dismiss_notifications(page: Any) -> None:
    """viser's "software WebGL rendering" note: true here, and not the GUI's to show."""
    for close in page.locator(".mantine-Notification-root button").all():
        close.click()


def keep_screenshot(page: Any, path: Path) -> None:
    page.screenshot(path=str(path))
    SCREENSHOTS.mkdir(exist_ok=True)
    shutil.copyfile(path, SCREENSHOTS / path.name)


def screenshot(page: Any, tmp_path: Path, name: str) -> Path:
    """The whole page, kept in the test's tmp dir and in tests/screenshots/."""
    dismiss_notifications(page)
    path = tmp_path / name
    keep_screenshot(page, path)
    return path


def select_robot(page: Any, name: str) -> None:
    from playwright.sync_api import expect
    page.get_by_label("Robot", exact=True).click()
    page.get_by_role("option", name=name, exact=True).click()
    expect(page.get_by_text(f"port open: sim://{name}").first).to_be_visible(
        timeout=PAGE_TIMEOUT)
    expect(page.get_by_text("armlab — " + TITLES[name])).to_be_visible()
    # a new arm starts again: its kernels compile (the first time) before it answers
    expect(page.get_by_role("button", name="Calculate")).to_be_enabled(
        timeout=COMPILE_TIMEOUT)


def test_puma_moves_to_a_typed_target(page: Any, tmp_path: Path,
                                      sag: Callable[[str], list[float]]) -> None:
    table = move_to(page, TARGETS["puma"], sag("puma"),
                    moving=tmp_path / "gui_puma_moving.png")
    assert [label for label, _, _ in table] == [f"theta{i} (°)" for i in range(1, 7)]
    assert page.get_by_text("armlab — PUMA").is_visible()
    assert screenshot(page, tmp_path, "gui_puma.png").stat().st_size > 20_000


@pytest.mark.parametrize("robot", ["scara", "anthropomorphic"])
def test_robot_selector_then_move(page: Any, tmp_path: Path, robot: str,
                                  sag: Callable[[str], list[float]]) -> None:
    select_robot(page, robot)
    table = move_to(page, TARGETS[robot], sag(robot))
    assert len(table) == {"scara": 4, "anthropomorphic": 5}[robot]
    if robot == "scara":
        assert [label for label, _, _ in table].count("l5 (mm)") == 1
    screenshot(page, tmp_path, f"gui_{robot}.png")


def test_a_second_tab_watches_until_it_takes_control(page: Any, browser: Any) -> None:
    from playwright.sync_api import TimeoutError as PlaywrightTimeout
    from playwright.sync_api import expect
    other = new_page(browser)
    try:
        other.goto(page.url)
        expect(other.get_by_text(WATCHING)).to_be_visible(timeout=PAGE_TIMEOUT)
        x_here, x_there = (field(p, "X (mm)") for p in (page, other))
        before = float(x_here.input_value())
        # the note closes itself after 4 s, which a loaded machine's typing can outlast:
        # the page records that it was shown, rather than the test racing its lifetime
        other.evaluate(RECORD_ALERTS)
        # the note comes at most every 3 s per tab (a refused value sent twice, on the
        # fill and on Enter, says it once): an attempt the loaded page sent late may fall
        # in an earlier attempt's window, so a later attempt, past it, is asked to say it
        for attempt in range(3):
            x_there.fill(str(123 + attempt))
            x_there.press("Enter")       # ignored, and set back in both tabs
            try:
                other.wait_for_function(
                    "() => window.armlabAlerts.some(text => text.includes('Take control'))",
                    timeout=EXPECT_TIMEOUT)
                break
            except PlaywrightTimeout:
                if attempt == 2:
                    raise
        for box in (x_here, x_there):
            expect(box).to_have_value(re.compile(rf"^{before:g}(\.0+)?$"))
        other.get_by_role("button", name="Take control").click()
        expect(other.get_by_text("this tab controls the arm")).to_be_visible()
        expect(page.get_by_text(WATCHING)).to_be_visible()
    finally:
        other.close()
    expect(page.get_by_text("this tab controls the arm")).to_be_visible()


def _servo_case_pixels(path: Path) -> int:
    """Pixels of the 3D view (between the two panels) in the servo cases' dark slate,
    which only the drawn shapes have (the grid is light, the panels are outside)."""
    import numpy as np
    from PIL import Image
    rgb = np.asarray(Image.open(path).convert("RGB")).astype(int)
    view = rgb[:, 420:1080]
    r, g, b = view[..., 0], view[..., 1], view[..., 2]
    return int(np.count_nonzero((r < 90) & (g < 90) & (b < 110) & (b >= r)))


def test_the_arm_has_its_shapes_and_the_tracking_error_is_plotted(
        page: Any, tmp_path: Path, sag: Callable[[str], list[float]]) -> None:
    """After a move: the arm drawn as capsules and servo boxes (the boxes' dark slate is
    in the 3D view), and the tracking-error tab plotting measured − commanded per joint."""
    from playwright.sync_api import expect
    select_robot(page, "puma")
    move_to(page, (300, -100, 200), sag("puma"))
    page.get_by_role("tab", name="Tracking error").click()
    plot = page.locator(".uplot", has_text="Measured − commanded")
    expect(plot).to_be_visible()
    expect(plot.locator("canvas").first).to_be_visible()
    for i in range(1, 7):
        expect(plot.get_by_text(f"theta{i} (°)")).to_be_visible()
    path = screenshot(page, tmp_path, "gui_puma_tracking.png")
    assert _servo_case_pixels(path) > 100

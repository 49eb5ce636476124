"""The Jog tab in a browser (headless Debian Chromium through Playwright): a press of a
joint's + moves the simulated arm by the step, the keyboard picks a joint and steps it,
a held button repeats steps until it is released, a step past a limit is refused with
its message and nothing moves. The GUI runs in this process (a Session on the physical
simulated arm, ``sim://puma``) so that the test reads the simulator's own joints."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from armlab.app.gui.jog import JogTab, row_label
from armlab.app.gui.session import Session
from armlab.app.gui.view import GuiApp, serve_gui
from armlab.app.jogging import Jog
from armlab_testutils import DEADLINE, STARTUP, scaled
from test_gui_browser import (
    browser,  # noqa: F401  (a fixture)
    field,
    new_page,
    open_gui,
    screenshot,
)

pytestmark = pytest.mark.slow   # starts Chromium

STEP_DEG = 4.0
MOVE = scaled(20.0)             # s: a step planned, streamed and settled


@pytest.fixture(scope="module")
def gui() -> Iterator[tuple[Session, GuiApp]]:
    session = Session("puma")
    app = serve_gui(session, port=0, open_browser=False)
    try:
        yield session, app
    finally:
        app.stop()
        session.close()


@pytest.fixture(scope="module")
def page(browser: Any, gui: tuple[Session, GuiApp]) -> Iterator[Any]:  # noqa: F811
    from playwright.sync_api import expect
    session, app = gui
    page = new_page(browser)
    open_gui(page, app.url)
    page.get_by_role("tab", name="Jog").click()
    step = field(page, "Step (° or mm)")
    step.fill("")                               # an empty step says so beside the field
    step.press("Enter")
    expect(page.get_by_text("Step is empty: type a number (° or mm)")).to_be_visible()
    assert jog_tab(app).jog.step == Jog.step    # and the last valid step stands
    step.fill(str(STEP_DEG))
    step.press("Enter")
    expect(page.get_by_text("Step is empty")).to_be_hidden()
    wait_for(lambda: session.connected and session.measured is not None, STARTUP,
             lambda: session.message.text)
    wait_for(lambda: jog_tab(app).jog.step == STEP_DEG, DEADLINE, lambda: "step not taken")
    yield page
    page.close()


def jog_tab(app: GuiApp) -> JogTab:
    return next(tab for tab in app.bench if isinstance(tab, JogTab))


def wait_for(ok: Any, timeout: float, why: Any = lambda: "") -> None:
    deadline = time.monotonic() + timeout
    while not ok():
        assert time.monotonic() < deadline, why()
        time.sleep(0.02)


def simulated(session: Session) -> np.ndarray:
    """The simulator's joints (rad), read on the bus thread between the driver's jobs."""
    got: list[np.ndarray] = []
    assert session.on_arm("test", lambda arm: arm.link.simulator.joint_positions(),
                          lambda q: got.append(np.array(q, dtype=float)))
    wait_for(lambda: bool(got), DEADLINE)
    return got[0]


def settled(session: Session, app: GuiApp) -> np.ndarray:
    """The simulator's joints once no step is planned, runs or waits."""
    wait_for(lambda: not jog_tab(app).busy and not session.moving
             and not session.worker.busy, MOVE, lambda: session.message.text)
    return simulated(session)


def jog_button(page: Any, name: str, sign: str) -> Any:
    row = page.locator(".mantine-Flex-root", has=page.get_by_text(row_label(name),
                                                                   exact=True))
    return row.get_by_role("button", name=sign, exact=True).first


def tolerance(session: Session, j: int) -> float:
    """How far a measured step may be from the step: the servo's arrival tolerance at
    both ends (the physical arm rests within it of its goals)."""
    tol = session.worker.sag_tolerance
    assert tol is not None
    return float(2 * tol[j])


def test_jog_moves_the_simulated_arm_by_the_step(page, gui, tmp_path: Path):
    session, app = gui
    before = settled(session, app)
    jog_button(page, "theta2", "+").click()
    wait_for(lambda: session.message.text.startswith("arrived"), MOVE,
             lambda: session.message.text)
    after = settled(session, app)
    moved = np.degrees(after - before)
    assert moved[1] == pytest.approx(STEP_DEG, abs=np.degrees(tolerance(session, 1)))
    others = np.delete(moved, 1)
    assert np.all(np.abs(others) <= np.degrees(2 * session.worker.sag_tolerance.max()))
    screenshot(page, tmp_path, "jog-tab.png")


def test_the_keyboard_picks_a_joint_and_steps_it(page, gui):
    session, app = gui
    before = settled(session, app)
    page.locator("body").click(position={"x": 800, "y": 40})     # focus off any field
    page.keyboard.press("3")
    page.keyboard.press("ArrowDown")
    wait_for(lambda: session.message.text.startswith("arrived"), MOVE,
             lambda: session.message.text)
    after = settled(session, app)
    assert np.degrees(after - before)[2] == pytest.approx(
        -STEP_DEG, abs=np.degrees(tolerance(session, 2)))


def test_a_held_button_repeats_steps_until_released(page, gui):
    session, app = gui
    before = settled(session, app)
    button = jog_button(page, "theta1", "+")
    box = button.bounding_box()
    page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    page.mouse.down()
    step = np.radians(STEP_DEG)
    try:   # held until the arm is past its second step
        wait_for(lambda: session.measured is not None
                 and session.measured[0] - before[0] > 1.5 * step, MOVE * 3,
                 lambda: session.message.text)
    finally:
        page.mouse.up()
    after = settled(session, app)
    steps = (after[0] - before[0]) / step     # whole steps, each within the servo's rest
    assert round(steps) >= 2
    assert steps == pytest.approx(round(steps), abs=tolerance(session, 0) / step)
    assert np.allclose(settled(session, app), after,
                       atol=session.worker.tolerance.max())      # released: it stopped


def test_a_step_past_the_limit_is_refused_and_nothing_moves(page, gui):
    from playwright.sync_api import expect
    session, app = gui
    step = field(page, "Step (° or mm)")
    step.fill("60")
    step.press("Enter")
    wait_for(lambda: jog_tab(app).jog.step == 60.0, DEADLINE)
    for _ in range(4):            # theta3 runs -90..90°: the second or third 60° is past it
        session.say("")
        before = settled(session, app)
        jog_button(page, "theta3", "+").click()
        wait_for(lambda: session.message.text != "", MOVE)
        if "outside its limits" in session.message.text:
            break
    expect(page.locator(".armlab-message")).to_contain_text("outside its limits")
    assert "theta3 = " in session.message.text and "at the goal" in session.message.text
    assert np.allclose(settled(session, app), before, atol=session.worker.tolerance.max())

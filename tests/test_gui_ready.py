"""The GUI is ready when it looks ready, and its inputs say what is wrong (no browser).

A session is not ready while its arm's kernels compile (the warm-up, held here at its
first step) or its port is opening: every control is disabled, the status says
"starting", and an action that arrives meanwhile waits and runs once the session is ready.
A typed field that is empty, not a number or out of range says so under itself in user
units, and the action that would use it says which field to fix.
"""

from __future__ import annotations

import html
import threading
from collections.abc import Callable, Iterator
from typing import Any

import pytest

from armlab.app import operations
from armlab.app.gui.panels import assign
from armlab.app.gui.session import Session
from armlab.app.gui.view import GuiApp, serve_gui
from armlab.bus.sim import VirtualClock
from bus_testutils import STARTUP
from test_gui_view import Tab, Waiter


@pytest.fixture
def held(monkeypatch: pytest.MonkeyPatch) -> Iterator[threading.Event]:
    """The warm-up waits at its first step until the event is set (the test's compile)."""
    gate = threading.Event()
    real = operations.inverse

    def inverse(*args: Any, **kwargs: Any) -> operations.Inverse:
        if threading.current_thread().name == "armlab-warm-up":
            gate.wait(STARTUP)          # hang guard: the test sets it
        return real(*args, **kwargs)

    monkeypatch.setattr(operations, "inverse", inverse)
    yield gate
    gate.set()


@pytest.fixture
def make_app() -> Iterator[Callable[..., GuiApp]]:
    made: list[tuple[GuiApp, Session]] = []

    def make(robot: str = "puma") -> GuiApp:
        session = Session(robot, connect_options={"clock": VirtualClock()})
        app = serve_gui(session, port=0, open_browser=False)
        made.append((app, session))
        return app

    yield make
    for app, session in made:
        app.stop()
        session.close()


def test_a_session_starts_until_its_kernels_are_warm_and_its_port_settled(
        held: threading.Event) -> None:
    s = Session("puma", connect_options={"clock": VirtualClock()})
    try:
        assert not s.ready and s.starting == "starting (compiling the arm's kernels)"
        assert not s.wait_ready(0)
        assert s.when_ready("Calculate", s.calculate) is False     # queued, and said
        assert "Calculate runs once the arm is ready" in s.message.text
        assert s.solutions == []
        held.set()
        assert s.wait_ready(STARTUP) and s.starting is None and s.connected
        Waiter(s).until(lambda: "solutions respect the limits" in s.message.text,
                        "the queued Calculate")
        assert s.solutions != []
    finally:
        s.close()


def test_a_robot_switch_starts_again(held: threading.Event) -> None:
    held.set()
    s = Session("puma", connect_options={"clock": VirtualClock()})
    try:
        assert s.wait_ready(STARTUP)
        held.clear()
        seen: list[str | None] = []
        s.subscribe(lambda what: seen.append(s.starting) if what == "ready" else None)
        s.set_robot("scara")
        assert not s.ready and s.starting is not None
        held.set()
        assert s.wait_ready(STARTUP)
        assert seen[0] == "starting (compiling the arm's kernels)" and seen[-1] is None
    finally:
        s.close()


def test_calculate_says_busy_while_it_runs() -> None:
    s = Session("puma", connect_options={"clock": VirtualClock()})
    try:
        assert s.wait_ready(STARTUP)
        busy: list[str | None] = []
        s.subscribe(lambda what: busy.append(s.busy_with) if what == "busy" else None)
        assert s.calculate()
        assert busy == ["calculating", None]
    finally:
        s.close()


def test_sent_is_what_went_to_the_arm_and_measured_ends_with_the_port() -> None:
    s = Session("puma", connect_options={"clock": VirtualClock()})
    try:
        assert s.wait_ready(STARTUP)
        wait = Waiter(s)
        assert s.calculate() and s.sent is None          # planned, nothing sent yet
        goal = s.commanded.copy()
        assert s.move()
        assert s.sent is not None and s.sent.tolist() == pytest.approx(goal.tolist())
        wait.until(lambda: not s.moving and s.measured is not None, "the move's end")
        s.close_port()
        wait.until(lambda: not s.connected, "the port closed")
        assert s.measured is None
    finally:
        s.close()


def test_a_period_of_zero_says_zero_seconds_plainly() -> None:
    s = Session("puma", connect_options={"clock": VirtualClock()})
    try:
        assert s.wait_ready(STARTUP) and s.calculate()
        s.set_period(0.0)
        assert "got 0 s" in s.message.text and "np." not in s.message.text
    finally:
        s.close()


def test_a_starting_app_disables_every_control_and_runs_a_click_once_ready(
        held: threading.Event, make_app: Callable[..., GuiApp]) -> None:
    app = make_app()
    s, p = app.session, app.panels
    assert all(c.disabled for c in p.controls()) and not p.stop.disabled
    assert "starting (compiling the arm's kernels)" in p.status.content
    assign(p.calculate, True)        # viser delivers a disabled button's click too
    assert s.solutions == [] and "Calculate runs once the arm is ready" in s.message.text
    held.set()
    # once ready, the controls are as the session has them: the orientation automatic
    Waiter(s).until(lambda: s.solutions != [] and [c.label for c in p.controls() if c.disabled]
                    == ["Roll (°)", "Pitch (°)", "Yaw (°)"], "the queued Calculate")
    assert "starting" not in p.status.content


def test_a_tab_acting_before_its_connection_is_handled_is_not_taken_for_a_watcher(
        make_app: Callable[..., GuiApp]) -> None:
    app = make_app()
    assert app.session.wait_ready(STARTUP)
    # viser runs our connect callback on its thread pool, and a tab's first event can run
    # before it: here it never runs at all
    app.server._client_connect_cb.clear()  # type: ignore[attr-defined]
    tab = Tab(app.url)
    try:
        wait = Waiter(app.session)
        tab.set(app.panels.robot, "/etc/passwd")
        wait.until(lambda: "Robot takes one of" in app.panels.message.content
                   or app.refused > 0, "the refusal")
        assert app.refused == 0 and "Robot takes one of" in app.panels.message.content
    finally:
        tab.close()


def _note(app: GuiApp, handle: object) -> str:
    note = app.panels.notes[id(handle)]
    return html.unescape(note.content) if note.visible else ""


@pytest.mark.parametrize(("entry", "says"), [
    ("", "X is empty: type a number (mm)"),
    ("abc", "X = 'abc' is not a number (mm)"),
    ("12abc", "X = '12abc' is not a number (mm)"),
    ("9999", "X = 9999 mm is outside its range [-5000, 5000] mm"),
])
def test_a_wrong_target_field_says_why_beside_it_and_changes_nothing(
        make_app: Callable[..., GuiApp], entry: str, says: str) -> None:
    app = make_app()
    s, p = app.session, app.panels
    assert s.wait_ready(STARTUP)
    before = list(s.inputs.target_mm)
    assign(p.x, entry)
    assert says in _note(app, p.x) and "keeps its last valid value, 300" in _note(app, p.x)
    assert s.inputs.target_mm == before
    assign(p.calculate, True)
    assert s.solutions == [] and s.message.text == f"Calculate not done: {says}"
    assign(p.x, "250")
    assert _note(app, p.x) == "" and s.inputs.target_mm[0] == 250.0


def test_a_joint_outside_its_limits_names_the_joint_the_value_and_the_limits(
        make_app: Callable[..., GuiApp]) -> None:
    app = make_app()
    s, p = app.session, app.panels
    assert s.wait_ready(STARTUP)
    lo, hi = p.joint_ranges(s)[1]
    assign(p.joints[1], "200")
    assert f"theta2 = 200° is outside its limits [{lo:g}, {hi:g}]°" in _note(app, p.joints[1])
    assign(p.apply_fk, True)
    assert s.message.text.startswith("Apply FK not done: theta2 = 200°")


def test_a_solution_outside_the_limits_names_its_joints_and_rpy_shows_the_reached_one(
        make_app: Callable[..., GuiApp]) -> None:
    app = make_app()
    s, p = app.session, app.panels
    assert s.wait_ready(STARTUP) and s.calculate()
    outside = [sol for sol in s.solutions if not sol.within_limits]
    assert outside, "the start target has a branch outside the limits"
    names = s.outside_limits(outside[0].q)
    assert names and f"✗ outside: {', '.join(names)}" in p.solutions.content
    reached = s.tool_pose(s.commanded).rpy
    assert [float(h.value) for h in (p.roll, p.pitch, p.yaw)] == pytest.approx(
        reached, abs=1e-3)


def test_a_long_error_is_one_line_with_its_details_folded(
        make_app: Callable[..., GuiApp]) -> None:
    app = make_app()
    text = "the first part of a long error; " + "more words " * 40
    app.session.say(text, "error")
    shown = app.panels.message.content
    assert "<details>" in shown and "max-height" in shown
    assert shown.index("the first part of a long error …") < shown.index("<details>")

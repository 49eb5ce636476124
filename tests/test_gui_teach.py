"""The Teach tab driven from Python, without a browser (a value assigned from Python fires
a control's callbacks as a click would): limp, move the simulated arm by writing its
positions (on the bus thread, through Session.on_arm), save the pose into the project
file, move elsewhere, Go to, and the arm returns."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from armlab.app.gui.panels import assign
from armlab.app.gui.session import Session
from armlab.app.gui.teach import NO_POSES, TeachTab
from armlab.app.gui.view import BENCH, GuiApp, serve_gui
from armlab.bus.sim import VirtualClock
from armlab.model.project import load_project
from test_gui_view import Waiter

TAUGHT = {0: 0.6, 5: -0.8}      # rad: the waist and the tool roll bear no gravity torque


@pytest.fixture
def teach(tmp_path: Path) -> Iterator[tuple[GuiApp, TeachTab, Waiter]]:
    session = Session("puma", project=tmp_path / "lab.project.toml",
                      connect_options={"clock": VirtualClock()})
    app = serve_gui(session, port=0, open_browser=False)
    waiter = Waiter(session)
    try:
        waiter.until(lambda: session.connected and session.measured is not None,
                     "the simulated arm to connect")
        tab = next(t for t in app.bench if isinstance(t, TeachTab))
        yield app, tab, waiter
    finally:
        app.stop()
        session.close()


def move_by_hand(session: Session, joints: dict[int, float]) -> None:
    """Write the simulator's joint positions, on the bus thread (the simulator is not
    thread-safe)."""
    def hand(arm: object) -> None:
        sim = arm.link.simulator  # type: ignore[attr-defined]
        for j, value in joints.items():
            sim.move_by_hand(j, value)
    assert session.on_arm("hand", hand)


def near(session: Session, q: dict[int, float], tol: float) -> bool:
    m = session.measured
    return m is not None and all(abs(m[j] - v) <= tol for j, v in q.items())


def shown(tab: TeachTab, session: Session) -> bool:
    """The live pose reads the measured joints, in degrees."""
    m = session.measured
    return m is not None and all(f"{j.name} {np.degrees(v):.1f}°" in tab.live.content
                                 for j, v in zip(session.robot.joints, m, strict=True))


def test_the_teach_tab_is_on_the_bench() -> None:
    assert TeachTab in BENCH


def test_limp_move_by_hand_save_and_go_back(teach: tuple[GuiApp, TeachTab, Waiter]) -> None:
    app, tab, wait = teach
    s = app.session
    unit = 0.01
    for j in TAUGHT:
        assign(tab.boxes[j], True)
    assign(tab.limp, True)
    wait.until(lambda: tab.limp_joints == frozenset(TAUGHT), "the joints limp")
    assert "theta1, theta6" in tab.state.content
    move_by_hand(s, TAUGHT)
    wait.until(lambda: near(s, TAUGHT, unit), "the measured pose where the hand left it")
    wait.until(lambda: shown(tab, s), "the live pose")
    assign(tab.go, True)                 # nothing saved yet: said, nothing moves
    assert "no saved pose chosen" in s.message.text
    assign(tab.name, "pick")
    assign(tab.save, True)
    wait.until(lambda: "pick" in s.project.poses, "the pose saved")
    saved = load_project(s.robot.model, s.project.path).poses["pick"]
    for j, v in TAUGHT.items():
        assert saved[j] == pytest.approx(v, abs=unit)
    # the shoulder held: saved at its goal (the power-up pose), not where it sags to
    assert saved[1] == pytest.approx(s.robot.home[1], abs=1e-9)
    assert s.measured is not None and abs(s.measured[1] - saved[1]) > unit
    assert tab.poses.value == "pick" and "**pick**" in tab.listing.content
    assign(tab.go, True)                 # still limp: refused
    assert "press Hold here first" in s.message.text and not s.moving
    assign(tab.hold, True)
    wait.until(lambda: not tab.limp_joints and "holding here" in s.message.text, "the hold")
    s.named_pose("home")                 # elsewhere
    wait.until(lambda: not s.moving and near(s, {0: 0.0, 5: 0.0}, unit), "the arm at home")
    before = s.last_report               # the move home's
    assign(tab.go, True)
    wait.until(lambda: s.last_report is not before and not s.moving, "the move's end")
    assert "arrived" in s.message.text   # said before the session's moving falls
    assert near(s, TAUGHT, unit)
    assign(tab.delete, True)
    assert "pick" not in load_project(s.robot.model, s.project.path).poses
    assert tab.poses.value == NO_POSES


@pytest.mark.parametrize(("name", "why"), [
    ("", "name the pose first"),
    ("a\x07b", "must not contain control characters"),
])
def test_a_name_the_file_refuses_is_said_beside_the_field(
        teach: tuple[GuiApp, TeachTab, Waiter], name: str, why: str) -> None:
    app, tab, wait = teach
    assign(tab.name, name)
    assign(tab.save, True)
    wait.until(lambda: why in tab.name_note.content, "the reason beside the field")
    assert not app.session.project.poses
    assert not Path(str(app.session.project.path)).exists()


def test_a_pose_outside_the_limits_is_refused_beside_the_field(
        teach: tuple[GuiApp, TeachTab, Waiter]) -> None:
    """A joint pushed past its limit by hand (the waist's servo turns 0.15° beyond the
    model's -150°): the file refuses the pose, naming the joint."""
    app, tab, wait = teach
    s = app.session
    assign(tab.boxes[0], True)
    assign(tab.limp, True)
    wait.until(lambda: tab.limp_joints, "the waist limp")
    past = float(s.robot.lower[0]) - 0.001
    sim_limit = {0: past}

    def hand(arm: object) -> None:   # move_by_hand keeps to the model's limits
        physics = arm.link.simulator.physics  # type: ignore[attr-defined]
        physics.move_joint(0, past, arm.clock.now())  # type: ignore[attr-defined]
    assert s.on_arm("hand", hand)
    wait.until(lambda: near(s, sim_limit, 0.01), "the waist past its limit")
    assign(tab.name, "far")
    assign(tab.save, True)
    wait.until(lambda: "project not saved" in s.message.text, "the refusal")
    assert "theta1" in tab.name_note.content and "limit" in tab.name_note.content
    assert "far" not in s.project.poses
    assert not np.isnan(s.measured).any()

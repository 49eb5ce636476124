"""The GUI driven from Python, without a browser.

Assigning a viser control's value from Python fires its callbacks at once, as a click or
a typed value in the browser would (``client_id`` None: the program). Waits are on the
session's events (the worker reads the arm at 25 Hz, so they keep coming) with a
deadline. The second tab is a real websocket client speaking viser's protocol.
"""

from __future__ import annotations

import threading
import urllib.request
from collections.abc import Callable, Iterator
from typing import Any

import msgspec
import numpy as np
import pytest
import viser
import websockets.sync.client
from viser import _messages as viser_messages
from websockets.typing import Subprotocol  # the wire protocol a browser speaks

from armlab import units
from armlab.app.gui.panels import PORT_ACTIONS, assign
from armlab.app.gui.session import Session
from armlab.app.gui.view import WATCHING, GuiApp, serve_gui
from armlab.bus.sim import VirtualClock
from bus_testutils import DEADLINE as BUS_DEADLINE
from bus_testutils import STARTUP, HeldClock, come_to_rest

DEADLINE = 2 * BUS_DEADLINE     # s, for anything that involves the bus worker
GOAL_TOL = 1.0      # degrees (mm for the prismatic joint): servo resolution is ~0.3°
SHOWN = 0.05 + 1e-9  # degrees, mm: the joints table's rounding


class Waiter:
    """Wait for a condition on the session, re-checked on every session event."""

    def __init__(self, session: Session):
        self.session = session
        self.cond = threading.Condition()
        session.subscribe(self._changed)

    def _changed(self, _: str) -> None:
        with self.cond:
            self.cond.notify_all()

    def until(self, predicate: Callable[[], object], what: str,
              timeout: float = DEADLINE) -> None:
        with self.cond:
            ok = self.cond.wait_for(predicate, timeout)
        assert ok, f"timed out after {timeout} s waiting for {what}; " \
                   f"message: {self.session.message.text!r}"


class Tab:
    """A browser tab as viser sees one: a websocket that reports its camera (which makes
    it a client) and sends control updates, in viser's own message classes."""

    def __init__(self, url: str):
        protocol = Subprotocol(f"viser-v{viser.__version__}")
        self.ws = websockets.sync.client.connect(url.replace("http://", "ws://"),
                                                 subprotocols=[protocol], max_queue=None)
        self._send(viser_messages.ViewerCameraMessage(
            wxyz=(1.0, 0.0, 0.0, 0.0), position=(1.0, -1.0, 1.0), fov=1.0, near=0.01,
            far=100.0, image_height=600, image_width=800, look_at=(0.0, 0.0, 0.0),
            up_direction=(0.0, 0.0, 1.0)))

    def _send(self, message: Any) -> None:
        self.ws.send(msgspec.msgpack.encode(message.as_serializable_dict()))

    def set(self, handle: Any, value: object) -> None:
        """What the browser sends when a control changes or a button is clicked."""
        self._send(viser_messages.GuiUpdateMessage(handle._impl.uuid, {"value": value}))

    def drag(self, gizmo: Any, position: tuple[float, float, float]) -> None:
        """Grab the gizmo, move it to ``position`` (m), release it."""
        name = gizmo.name
        self._send(viser_messages.TransformControlsDragStartMessage(name))
        self._send(viser_messages.TransformControlsUpdateMessage(
            name, (1.0, 0.0, 0.0, 0.0), position))
        self._send(viser_messages.TransformControlsDragEndMessage(name))

    def close(self) -> None:
        self.ws.close()


@pytest.fixture
def make_app() -> Iterator[Callable[..., tuple[GuiApp, Waiter]]]:
    made: list[tuple[GuiApp, Session]] = []

    def make(robot: str = "puma", *, clock: Any = None) -> tuple[GuiApp, Waiter]:
        options = {"clock": VirtualClock() if clock is None else clock}
        session = Session(robot, connect_options=options)
        app = serve_gui(session, port=0, open_browser=False)
        waiter = Waiter(session)     # after the view: it has shown what the waiter sees
        made.append((app, session))
        # ready: its kernels warm and the simulated arm connected (the controls enabled)
        assert session.wait_ready(STARTUP), session.message.text
        assert session.connected
        return app, waiter

    yield make
    for app, session in made:
        app.stop()
        session.close()


def calculate(app: GuiApp, xyz: tuple[float, float, float]) -> None:
    p = app.panels
    for handle, value in zip((p.x, p.y, p.z), xyz, strict=True):
        assign(handle, value)
    assign(p.calculate, True)


def _user(session: Session, q: np.ndarray | None) -> list[float]:
    assert q is not None
    return [float(v) for v in units.joints_to_user(q, session.robot.model.prismatic)]


def sag(session: Session) -> list[float]:
    """Where the driver says a loaded servo rests, per joint (degrees, mm;
    :attr:`Arm.sag_tolerance`): the physical simulated arm's compliance servos hold
    gravity short of their goals."""
    tolerance = session.worker.sag_tolerance
    assert tolerance is not None, "the port is closed"
    return _user(session, tolerance)


def at_goal(session: Session) -> bool:
    """The measured joints at the commanded ones, each within the driver's sag tolerance."""
    return all(abs(a - b) <= tol for a, b, tol in zip(
        _user(session, session.measured), session.commanded_user(), sag(session),
        strict=True))


def readout_at(app: GuiApp, goal: list[float]) -> bool:
    """The joints table shows the goal in its target and sent columns and the measured
    column within the driver's sag tolerance of it (each within the table's rounding)."""
    for row, q, tol in zip(app.panels.readout.content.splitlines()[2:], goal,
                           sag(app.session), strict=True):
        _, target, sent, measured = (c.strip() for c in row.strip("|").split("|"))
        if "—" in (sent, measured) or abs(float(target) - q) > SHOWN \
                or abs(float(sent) - q) > SHOWN or abs(float(measured) - q) > tol + SHOWN:
            return False
    return True


@pytest.mark.slow
def test_serves_on_localhost_and_keeps_stdout_for_the_url(
        make_app: Callable[..., tuple[GuiApp, Waiter]], capfd: pytest.CaptureFixture[str]
) -> None:
    app, _ = make_app()
    assert capfd.readouterr().out == ""          # `armlab gui` prints only the URL there
    assert app.server.get_host() == "127.0.0.1"
    assert app.url == f"http://127.0.0.1:{app.server.get_port()}"
    assert app.server.get_port() != 0
    with urllib.request.urlopen(app.url, timeout=DEADLINE) as response:
        assert response.status == 200
        assert b"<html" in response.read(4096).lower()


def test_calculate_lists_every_solution_and_move_reaches_the_goal(
        make_app: Callable[..., tuple[GuiApp, Waiter]]) -> None:
    app, wait = make_app()
    s, p = app.session, app.panels
    calculate(app, (300.0, 100.0, 200.0))
    assert s.message.kind == "info", s.message
    rows = [r for r in p.solutions.content.splitlines()[2:]]
    assert len(rows) == len(s.solutions) == 8
    valid = [i for i, sol in enumerate(s.solutions) if sol.within_limits]
    assert sum("✓ ok" in r for r in rows) == len(valid) >= 1
    assert len(p.solution.options) == len(valid) and not p.solution.disabled
    assert "▶" in rows[s.selected or 0]
    assert "Tool at **300.0, 100.0, 200.0** mm" in p.tool_pose.content
    assert not p.move.disabled
    assert all(plot.visible for plot in p.plots) and not p.plots_note.visible
    assert len(p.plots[0].data) == s.robot.n + 1

    assign(p.move, True)
    wait.until(lambda: "arrived: " in p.message.content, "the move shown arrived")
    assert not s.moving and s.message.text.startswith("arrived")
    wait.until(lambda: at_goal(s), "the servos at the goal")
    goal = s.commanded_user()
    wait.until(lambda: readout_at(app, goal), "the joints table at the goal")


def test_unreachable_target_says_why_and_move_stays_disabled(
        make_app: Callable[..., tuple[GuiApp, Waiter]]) -> None:
    app, _ = make_app()
    calculate(app, (2000.0, 0.0, 0.0))
    p = app.panels
    assert app.session.message.kind == "error"
    assert "target out of reach" in p.message.content
    assert 'data-kind="error"' in p.message.content
    assert p.move.disabled and p.solution.disabled and p.solutions.content == ""
    assign(p.move, True)                       # a click on the disabled button does nothing
    assert not app.session.moving and "target out of reach" in p.message.content


def test_manual_orientation_enables_roll_pitch_yaw(
        make_app: Callable[..., tuple[GuiApp, Waiter]]) -> None:
    app, _ = make_app("anthropomorphic")
    s, p = app.session, app.panels
    assert p.roll.disabled and p.pitch.disabled and p.yaw.disabled     # automatic
    # greyed, they show the orientation the arm reaches; manual starts from it
    reached = s.tool_pose(s.commanded).rpy
    assert [float(h.value) for h in (p.roll, p.pitch, p.yaw)] == pytest.approx(reached,
                                                                              abs=1e-3)
    assign(p.orientation, "manual")
    assert not (p.roll.disabled or p.pitch.disabled or p.yaw.disabled)
    assert s.inputs.rpy_deg == pytest.approx(reached, abs=1e-3)
    for handle, value in zip((p.roll, p.pitch, p.yaw), ("180", "0", "30"), strict=True):
        assign(handle, value)
    calculate(app, (200.0, 100.0, 50.0))
    assert not s.inputs.automatic and s.inputs.rpy_deg == [180.0, 0.0, 30.0]
    assert s.solutions, s.message
    if any(sol.orientation_error_deg > 0.005 for sol in s.solutions):
        assert "orient. err" in p.solutions.content      # a 5-DOF arm cannot take any


def test_choosing_another_solution_commands_it(
        make_app: Callable[..., tuple[GuiApp, Waiter]]) -> None:
    app, _ = make_app("scara")
    s, p = app.session, app.panels
    calculate(app, (300.0, 200.0, 150.0))
    assert len(p.solution.options) == 2
    other = next(o for o in p.solution.options if not o.startswith(f"{(s.selected or 0) + 1} "))
    assign(p.solution, other)
    assert s.selected == int(other.split(" ")[0]) - 1
    assert "▶ " + other.split(" ")[0] in p.solutions.content


def test_robot_switch_rebuilds_joints_plots_and_arm(
        make_app: Callable[..., tuple[GuiApp, Waiter]]) -> None:
    app, wait = make_app()
    p = app.panels
    assert len(p.joints) == 6
    assign(p.robot, "scara")
    s = app.session
    assert s.robot.name == "scara"
    assert [h.label for h in p.joints] == s.joint_labels
    assert len(p.joints) == 4 and sum("(mm)" in h.label for h in p.joints) == 1
    l5 = next(h for h in p.joints if "(mm)" in h.label)
    assign(l5, "250")                   # its own limits, in mm, say what is wrong
    assert "= 250 mm is outside its limits [20, 200] mm" in p.notes[id(l5)].content
    assert s.wait_ready(STARTUP), s.message.text      # the SCARA's kernels warm
    assert len(app.scene.commanded.links) == 4 and len(p.plots) == 3
    assert "SCARA" in p.status.content
    wait.until(lambda: s.connected_url == "sim://scara", "the SCARA's simulated bus")
    calculate(app, (300.0, 200.0, 150.0))
    assert not p.move.disabled
    assign(p.move, True)
    wait.until(lambda: not s.moving and s.message.text.startswith("arrived"), "the move")
    wait.until(lambda: at_goal(s), "the SCARA at the goal")


def test_fk_inputs_move_the_commanded_arm(
        make_app: Callable[..., tuple[GuiApp, Waiter]]) -> None:
    app, _ = make_app()
    s, p = app.session, app.panels
    values = [10.0, 20.0, 30.0, 0.0, 40.0, 5.0]
    for handle, value in zip(p.joints, values, strict=True):
        assign(handle, value)
    assert s.commanded_user() == pytest.approx([0.0] * 6)     # nothing until Apply FK
    assign(p.apply_fk, True)
    assert s.commanded_user() == pytest.approx(values)
    tool = s.tool_pose(s.commanded)
    assert f"**{tool.xyz[0]:.1f}, " in p.tool_pose.content
    frames = s.frames(s.commanded)
    arm = app.scene.commanded
    # every link's shapes hang on a frame posed at the link's FK frame
    for link, T in zip(arm.links, frames[1:-1], strict=True):
        np.testing.assert_allclose(link.position, T[:3, 3], atol=1e-6)
        R = viser.transforms.SO3(np.asarray(link.wxyz)).as_matrix()
        np.testing.assert_allclose(R, T[:3, :3], atol=1e-6)
    np.testing.assert_allclose(arm.base.position, frames[0, :3, 3], atol=1e-6)
    np.testing.assert_allclose(arm.tool.position, frames[-1, :3, 3], atol=1e-6)
    assert not p.move.disabled


@pytest.mark.slow
def test_clear_initial_rest_period_gripper_and_toggles(
        make_app: Callable[..., tuple[GuiApp, Waiter]]) -> None:
    app, wait = make_app()
    s, p = app.session, app.panels
    calculate(app, (300.0, 100.0, 200.0))
    assign(p.clear, True)
    assert p.solutions.content == "" and p.move.disabled and not any(x.visible for x in p.plots)
    assign(p.period, 3.0)
    assert s.inputs.period == 3.0
    assign(p.gripper, 10.0)
    fingers = app.scene.commanded.fingers
    assert fingers is not None and float(np.ptp(fingers.points[0, :, 1])) == pytest.approx(0.01)
    assign(p.go_to, "Rest position")
    np.testing.assert_allclose(s.commanded, s.robot.pose("rest"))
    wait.until(lambda: not s.moving and s.message.text.startswith("arrived"), "rest")
    assign(p.go_to, "Initial position")
    np.testing.assert_allclose(s.commanded, s.robot.home)
    assign(p.show_frames, True)
    assert app.scene.frames is not None and app.scene.frames.visible
    assert len(app.scene.frames.batched_positions) == s.robot.n + 2
    assign(p.show_workspace, True)
    wait.until(lambda: app.scene.workspace is not None, "the workspace cloud")
    assert app.scene.workspace is not None and len(app.scene.workspace.points) > 10_000
    assign(p.port, PORT_ACTIONS[1])
    wait.until(lambda: "**closed**" in p.port_state.content and p.move.disabled,
               "the port shown closed")
    assert not s.connected
    assign(p.port, PORT_ACTIONS[0])
    wait.until(lambda: "**open**: sim://puma" in p.port_state.content, "the port shown open")


def test_gizmo_drag_previews_the_ik(make_app: Callable[..., tuple[GuiApp, Waiter]]) -> None:
    app, wait = make_app()
    s = app.session
    tab = Tab(app.url)
    try:
        wait.until(lambda: len(app.tabs) == 1, "the tab to take control")
        tab.drag(app.scene.gizmo, (0.3, -0.1, 0.25))
        wait.until(lambda: s.inputs.target_mm == pytest.approx([300.0, -100.0, 250.0])
                   and s.solutions, "the dragged target's IK")
        assert s.tool_pose(s.commanded).xyz == pytest.approx([300.0, -100.0, 250.0],
                                                                abs=1e-6)
        wait.until(lambda: float(app.panels.x.value) == pytest.approx(300.0)
                   and not app.panels.move.disabled, "the preview shown, ready to move")
    finally:
        tab.close()


@pytest.mark.slow
def test_stop_during_a_move_halts_the_arm(
        make_app: Callable[..., tuple[GuiApp, Waiter]]) -> None:
    """The STOP button while the arm is under way (the clock holds the 4 s move 1 s in
    until STOP is pressed): the move ends there, the panel says so, the arm holds short of
    the goal and the measured arm shows it there."""
    clock = HeldClock()
    app, wait = make_app(clock=clock)
    s, p = app.session, app.panels
    assign(p.period, 4.0)
    calculate(app, (300.0, 100.0, 200.0))
    goal = s.commanded_user()
    clock.hold_at(clock.now() + 1.0)
    assign(p.move, True)
    assert clock.reached.wait(DEADLINE), "the move never got 1 s in"
    assert s.moving
    assign(p.stop, True)
    clock.release()
    wait.until(lambda: not s.moving and "stopped" in p.message.content, "the move stopped")
    assert s.worker.wait_idle(DEADLINE)      # the worker has sent the hold too
    arm = s.worker._arm
    assert arm is not None
    sim = arm.link.simulator  # type: ignore[attr-defined]
    unit = max(b.model.resolution for b in arm.map.bindings)
    # the arm coasts a little past the hold and creeps back on the servos' punch: at rest,
    # it holds within the driver's sag tolerance of the hold (goal = where it was)
    held_q = come_to_rest(clock, sim, unit)
    hold = arm.last_goal
    assert hold is not None and np.all(np.abs(held_q - hold) <= arm.sag_tolerance), \
        (held_q, hold)
    clock.advance(1.0)
    assert np.all(np.abs(sim.joint_positions() - held_q) <= unit)       # it holds
    held = _user(s, held_q)
    assert max(abs(a - b) for a, b in zip(held, goal, strict=True)) > 5.0   # short of it
    wait.until(lambda: max(abs(a - b) for a, b in zip(_user(s, s.measured), held,
                                                      strict=True)) < GOAL_TOL,
               "the measured arm at the held pose")


def test_only_the_controlling_tab_acts(make_app: Callable[..., tuple[GuiApp, Waiter]]) -> None:
    app, wait = make_app()
    x = app.panels.x
    first = Tab(app.url)
    try:
        wait.until(lambda: len(app.tabs) == 1, "the first tab to take control")
        first_id = app.controller
        assert first_id is not None
        second = Tab(app.url)
        wait.until(lambda: len(app.tabs) == 2, "the second tab")
        second_id = next(i for i in app.tabs if i != first_id)
        assert app.control_text(second_id).endswith(f"{WATCHING}**")
        assert "controls" in app.control_text(first_id)
        second.set(x, "123")                              # a watcher types: ignored
        wait.until(lambda: app.refused == 1, "the watcher's event")
        assert app.session.inputs.target_mm[0] == 300.0
        wait.until(lambda: x.value == "300", "the control set back")
        second.set(app.panels.calculate, True)
        wait.until(lambda: app.refused == 2, "the watcher's click")
        assert not app.session.solutions
        first.set(x, "250")                               # the controller types: obeyed
        wait.until(lambda: app.session.inputs.target_mm[0] == 250.0, "the controller")
        app.take_control(second_id)                       # its "Take control" button
        assert app.control_text(first_id).endswith(f"{WATCHING}**")
        second.set(x, "260")
        wait.until(lambda: app.session.inputs.target_mm[0] == 260.0, "the new controller")
        second.close()
        wait.until(lambda: app.controller == first_id, "control back to the remaining tab")
    finally:
        first.close()


def test_the_arm_is_drawn_as_the_models_shapes(
        make_app: Callable[..., tuple[GuiApp, Waiter]]) -> None:
    """A cylinder per capsule of :func:`link_shapes` between two spheres, a box per servo
    of its size, each placed in its link's frame as the model gives it."""
    from armlab.model.geometry import link_shapes
    app, _ = make_app()
    shapes = link_shapes(app.session.robot.model)
    parts = {part.name: part for part in app.scene.commanded.parts}
    for i, link in enumerate(shapes):
        where = f"{app.scene.commanded.name}/link{i + 1}"
        for k, capsule in enumerate(link.capsules):
            body = parts[f"{where}/capsule{k}/body"]
            np.testing.assert_allclose(body.position, (capsule.start + capsule.end) / 2,
                                       atol=1e-7)
            axis = viser.transforms.SO3(np.asarray(body.wxyz)).as_matrix()[:, 2]
            np.testing.assert_allclose(axis * capsule.length, capsule.end - capsule.start,
                                       atol=1e-7)
            for e, point in enumerate((capsule.start, capsule.end)):
                np.testing.assert_allclose(parts[f"{where}/capsule{k}/end{e}"].position,
                                           point, atol=1e-7)
        if link.box is not None:
            box = parts[f"{where}/servo"]
            np.testing.assert_allclose(box.position, link.box.centre, atol=1e-7)
            R = viser.transforms.SO3(np.asarray(box.wxyz)).as_matrix()
            np.testing.assert_allclose(R, link.box.rotation, atol=1e-7)
    boxes = [n for n in parts if n.endswith("/servo")]
    assert len(boxes) == sum(link.box is not None for link in shapes) == 6


def test_the_tracking_plot_follows_a_move(
        make_app: Callable[..., tuple[GuiApp, Waiter]]) -> None:
    app, wait = make_app()
    s, p = app.session, app.panels
    assert p.tracking is not None and not p.tracking.visible and p.tracking_note.visible
    calculate(app, (300.0, 100.0, 200.0))
    assign(p.move, True)
    wait.until(lambda: "arrived: " in p.message.content, "the move shown arrived")
    data = s.tracking_data()
    assert data is not None
    wait.until(lambda: p.tracking is not None and p.tracking.visible
               and len(p.tracking.data[0]) > 10, "the tracking plot")
    assert len(p.tracking.data) == s.robot.n + 1 and not p.tracking_note.visible


def test_a_value_no_control_sends_is_refused_with_its_reason_on_a_disabled_control_too(
        make_app: Callable[..., tuple[GuiApp, Waiter]]) -> None:
    # the robot selector is disabled for an instant as the GUI turns ready; a tab's file
    # path sent then is refused with the reason, never silently
    app, _ = make_app()
    p = app.panels
    p.robot.disabled = True
    p.robot.value = "/etc/passwd"
    assert p.robot.value == app.session.robot.name
    assert "Robot takes one of" in app.session.message.text
    assert "Robot takes one of" in p.message.content

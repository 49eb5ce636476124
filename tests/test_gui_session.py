"""The GUI's logic (armlab.app.gui.session) on the simulated arm, without a browser."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest

from armlab import load_robot
from armlab.app.gui.session import Session
from armlab.bus.sim import VirtualClock
from armlab.errors import KinematicsError, ModelError
from armlab.model import sampled_motion
from armlab.trajectory import point_to_point
from bus_testutils import DEADLINE, STARTUP, HeldClock, come_to_rest, scaled


def wait_for(cond: Callable[[], bool], timeout: float = DEADLINE) -> None:
    deadline = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.005)


@pytest.fixture
def session() -> Iterator[Session]:
    s = Session("puma", connect_options={"clock": VirtualClock()})
    wait_for(lambda: s.connected, STARTUP)    # the physics' kernels may compile first
    yield s
    s.close()


def one_unit(s: Session) -> float:
    return 1.5 * max(b.model.resolution for b in s.worker._arm.map.bindings)  # type: ignore[union-attr]


def sag(s: Session) -> np.ndarray:
    """Where the driver says a loaded servo rests, per joint (:attr:`Arm.sag_tolerance`):
    the physical simulated arm's compliance servos hold gravity short of their goals."""
    tolerance = s.worker.sag_tolerance
    assert tolerance is not None, "the port is closed"
    return tolerance


def test_starts_connected_to_the_simulated_arm(session: Session) -> None:
    assert session.connected_url == "sim://puma"
    wait_for(lambda: session.measured is not None)
    # the arm powers up held at home, resting in its gravity sag; the measured arm is the
    # simulator's (its readings, rounded to a unit)
    measured = session.measured
    assert measured is not None
    assert np.all(np.abs(measured - session.robot.home) <= sag(session)), measured
    sim = session.worker._arm.link.simulator  # type: ignore[union-attr]
    assert np.allclose(measured, sim.joint_positions(), atol=one_unit(session))


def test_calculate_lists_every_solution_and_plans(session: Session) -> None:
    session.set_target([300, 100, 200])
    assert session.calculate()
    assert len(session.solutions) == 8
    assert session.selected is not None
    chosen = session.solutions[session.selected]
    assert chosen.within_limits
    assert session.plan is not None and session.can_move
    # the commanded arm puts the tool on the target
    T = session.robot.fk(session.commanded)
    assert np.allclose(T[:3, 3], [0.3, 0.1, 0.2], atol=1e-9)


def test_unreachable_target_says_why(session: Session) -> None:
    session.set_target([2000, 0, 0])
    assert not session.calculate()
    robot = load_robot("puma")
    from armlab.kinematics.targets import solve_automatic
    with pytest.raises(KinematicsError) as info:
        solve_automatic(robot.model, np.array([2.0, 0.0, 0.0]), robot.home)
    assert session.message.kind == "error"
    assert session.message.text == str(info.value)
    assert "out of reach" in session.message.text
    assert not session.can_move


def test_a_solution_outside_the_limits_cannot_be_chosen(session: Session) -> None:
    session.set_target([300, 100, 200])
    session.calculate()
    bad = [i for i, s in enumerate(session.solutions) if not s.within_limits]
    assert bad
    before = session.commanded.copy()
    assert not session.select(bad[0])
    assert "outside the joint limits" in session.message.text
    assert np.array_equal(session.commanded, before)


def test_move_reaches_the_goal(session: Session) -> None:
    session.set_target([300, -100, 200])
    assert session.calculate()
    goal = session.commanded.copy()
    assert session.move()
    wait_for(lambda: not session.moving)
    # moving is cleared before the report is said: wait for the worker to finish the job
    assert session.worker.wait_idle(DEADLINE)
    assert session.message.text.startswith("arrived"), session.message
    sim = session.worker._arm.link.simulator  # type: ignore[union-attr]
    assert np.all(np.abs(sim.joint_positions() - goal) <= sag(session))


def test_forward_panel_and_limits(session: Session) -> None:
    assert session.set_joints([10, 20, 30, 0, 40, 0])
    assert np.allclose(session.commanded, np.radians([10, 20, 30, 0, 40, 0]))
    assert session.message.text.startswith("tool at ")
    assert not session.set_joints([10, 120, 30, 0, 40, 0])
    assert "theta2" in session.message.text


def test_named_poses_move_the_arm(session: Session) -> None:
    session.named_pose("rest")
    wait_for(lambda: not session.moving and session.worker.wait_idle(DEADLINE))
    assert session.message.text.startswith("arrived"), session.message
    sim = session.worker._arm.link.simulator  # type: ignore[union-attr]
    assert np.all(np.abs(sim.joint_positions() - session.robot.pose("rest")) <= sag(session))


def test_short_period_is_stretched_and_said(session: Session) -> None:
    session.set_period(0.05)
    session.set_joints([90, 60, -60, 0, 90, 0])
    assert session.plan is not None and session.plan.duration > 0.05
    assert "stretched to" in session.message.text


def test_closed_port_refuses_to_move(session: Session) -> None:
    session.close_port()
    wait_for(lambda: not session.connected)
    session.set_joints([10, 0, 0, 0, 0, 0])
    assert not session.can_move
    assert not session.move()
    assert "port is closed" in session.message.text


def test_switching_robot_reconnects_to_its_simulated_arm(session: Session) -> None:
    session.set_robot("scara")
    wait_for(lambda: session.connected)
    assert session.connected_url == "sim://scara"
    assert session.joint_labels == ["theta1 (°)", "theta2 (°)", "l5 (mm)", "theta3 (°)"]


@pytest.mark.slow
def test_stop_halts_a_move_in_progress_and_the_arm_holds() -> None:
    """STOP from another thread while the bus worker streams a move: the move ends at its
    next sample, said as a warning, not an error; the arm holds there, short of the goal,
    and Move is enabled again. The clock holds the move 1.005 s in (the first sample due
    after that is 101, at 1.01 s) for as long as the test takes to press STOP."""
    clock = HeldClock()
    s = Session("puma", connect_options={"clock": clock})
    try:
        wait_for(lambda: s.connected)
        s.set_period(3.0)
        s.set_joints([90, 45, -45, 0, 60, 0])
        plan, goal = s.plan, s.commanded.copy()
        assert plan is not None
        clock.hold_at(clock.now() + 1.005)
        assert s.move()
        assert clock.reached.wait(DEADLINE), "the move never got 1 s in"
        assert s.moving
        s.stop()
        clock.release()
        wait_for(lambda: not s.moving)
        assert s.worker.wait_idle(DEADLINE)
        # the move reports itself stopped (MoveStopped), a warning and no failure
        assert s.message.kind == "warning", s.message
        assert s.message.text == "puma: stopped on request at sample 101 (t = 1.010 s); " \
                                 "the arm holds where it is", s.message
        assert s.can_move
        sim = s.worker._arm.link.simulator  # type: ignore[union-attr]
        held = come_to_rest(clock, sim, one_unit(s) / 1.5)    # the hold (goal = present)
        at_stop = plan.q[100]              # the last sample sent: where the servos went
        # a compliance servo lags its moving goal and rests short of a held one, each
        # within the driver's sag tolerance
        hold = s.worker._arm.last_goal  # type: ignore[union-attr]
        assert hold is not None and np.all(np.abs(held - hold) <= sag(s)), (held, hold)
        assert np.all(np.abs(held - at_stop) <= sag(s)), (held, at_stop)
        assert abs(goal[0] - held[0]) > np.radians(30)        # far short of the goal
        clock.advance(1.0)                 # and a second later it has not moved
        assert np.all(np.abs(sim.joint_positions() - held) <= one_unit(s) / 1.5)
        # and the measured arm (the worker's reads) shows it there
        wait_for(lambda: s.measured is not None
                 and np.allclose(s.measured, held, atol=one_unit(s)))
    finally:
        clock.release()
        s.close()


def test_stop_before_a_queued_move_starts_frees_the_move_button(session: Session) -> None:
    """STOP while the move still waits behind another job: the move is dropped, said so,
    and Move is enabled again (nothing would ever report on the dropped move)."""
    import threading
    release = threading.Event()
    worker = session.worker
    original = worker._do

    def slow(job: object) -> None:
        if getattr(job, "kind", "") == "torque":
            release.wait(DEADLINE)       # the bus thread busy with an earlier job
        original(job)  # type: ignore[arg-type]

    worker._do = slow  # type: ignore[method-assign]
    worker.torque(True)
    session.set_joints([30, 0, 0, 0, 0, 0])
    assert session.move()
    session.stop()
    release.set()
    wait_for(lambda: not session.moving)
    assert session.message.kind == "warning"
    assert "stopped before the move started" in session.message.text
    assert worker.wait_idle(DEADLINE) and session.can_move


def _join_all(threads: list[threading.Thread], timeout: float = STARTUP) -> list[str]:
    """Wait (up to ``timeout`` s in all: a warm-up thread ends once the kernel it compiles
    is done) for ``threads`` to end; the names of those alive."""
    deadline = time.monotonic() + timeout
    for t in threads:
        t.join(max(0.0, deadline - time.monotonic()))
    return [t.name for t in threads if t.is_alive()]


def test_closing_a_session_stops_every_thread_it_started() -> None:
    before = set(threading.enumerate())
    s = Session("puma", connect_options={"clock": VirtualClock()})
    wait_for(lambda: s.connected, STARTUP)
    s.set_robot("scara")              # a second worker and warm-up
    wait_for(lambda: s.connected, STARTUP)
    started = [t for t in threading.enumerate() if t not in before]
    assert {"armlab-measured", "armlab-bus"} <= {t.name for t in started}
    s.close()
    assert _join_all(started) == []
    assert s.threads == []


def test_worker_events_wait_for_the_sessions_lock(session: Session) -> None:
    """The port closing (the worker's thread) does not change the session while an action
    holds its lock; it lands once the lock is free."""
    worker = session.worker
    with session._lock:
        session.close_port()
        wait_for(lambda: not worker.connected)        # the arm is dropped ...
        assert not worker.wait_idle(scaled(0.2))      # ... its event waits for the lock
        assert session.connected_url == "sim://puma"
    wait_for(lambda: not session.connected)
    assert worker.wait_idle(DEADLINE)


def test_a_given_motion_is_plotted_and_followed(session: Session) -> None:
    """Any motion of the arm (here samples from plain arrays) is the plan: plotted in user
    units with the joints' labels, and moved along once the arm is at its start."""
    wait_for(lambda: session.measured is not None)
    robot = session.robot
    start = np.clip(session.measured, robot.lower, robot.upper)  # type: ignore[arg-type]
    goal = np.radians([40, 20, -30, 10, 30, 0])
    planned = point_to_point(robot, start, goal, 1.5, profile="quintic")
    motion = sampled_motion(robot.model, planned.t, planned.q, planned.qd, planned.qdd,
                            source="my samples")
    assert session.set_plan(motion)
    assert session.message.text == "planned my samples: 151 samples over 1.50 s"
    data = session.plot_data()
    assert data is not None and data.labels[0] == "theta1 (°)"
    assert np.allclose(data.qd, np.degrees(motion.qd)) and np.array_equal(data.t, motion.t)
    assert np.array_equal(session.commanded, goal) and session.can_move
    assert session.move()
    wait_for(lambda: not session.moving)
    assert session.worker.wait_idle(DEADLINE)      # the report said (see the move test)
    assert session.message.text.startswith("arrived"), session.message
    sim = session.worker._arm.link.simulator  # type: ignore[union-attr]
    assert np.all(np.abs(sim.joint_positions() - goal) <= sag(session))
    # the arm is at the goal now: the same motion does not start here, and is not re-planned
    wait_for(lambda: session.measured is not None
             and bool(np.all(np.abs(session.measured - goal) <= sag(session))))
    assert session.set_plan(motion) and not session.move()
    assert "not at the start of the given motion" in session.message.text
    scara = load_robot("scara")
    other = sampled_motion(scara.model, [0.0, 1.0], np.tile(scara.home, (2, 1)),
                           np.zeros((2, 4)), np.zeros((2, 4)))
    assert not session.set_plan(other)
    assert "a motion of 4 joints (scara) does not fit puma" in session.message.text


def test_a_given_motion_must_start_within_the_drivers_tolerance(session: Session) -> None:
    """The session judges "the arm is at the motion's start" by the driver's own arrival
    tolerance (1.5 raw units: 0.44° on an AX-12A), not by a looser rule of its own that
    would hand the driver a motion it then refuses."""
    wait_for(lambda: session.measured is not None)
    robot = session.robot
    start = np.clip(session.measured, robot.lower, robot.upper)  # type: ignore[arg-type]
    tolerance = session.worker.tolerance
    assert tolerance is not None and tolerance[0] < 0.01
    start[0] += -0.012 if start[0] > 0 else 0.012      # 0.69°: past the tolerance
    goal = start + np.radians([10, 0, 0, 0, 0, 0])
    planned = point_to_point(robot, start, goal, 1.0, profile="quintic")
    motion = sampled_motion(robot.model, planned.t, planned.q, planned.qd, planned.qdd,
                            source="my samples")
    assert session.set_plan(motion)
    assert not session.move()
    assert "not at the start of the given motion" in session.message.text
    assert not session.moving


# --- the physical simulated arm: tracking error and payload -----------------------------

def test_tracking_error_is_measured_minus_commanded_during_and_after_a_move(
        session: Session) -> None:
    """Each reading since the move started against the move's sample at its time (the
    goal once the move is over): the last one is where the simulator's servos stand,
    read from the simulator itself, less the goal."""
    assert session.tracking_data() is None               # no move yet
    assert session.set_joints([30, 20, -10, 0, 45, 0])
    plan, goal = session.plan, session.commanded.copy()
    assert plan is not None and session.move()
    wait_for(lambda: not session.moving)
    assert session.worker.wait_idle(DEADLINE)
    data = session.tracking_data()
    assert data is not None and data.labels == session.joint_labels
    assert data.error.shape == (data.t.size, 6) and data.t.size > 10
    assert data.t[0] >= 0.0 and np.all(np.diff(data.t) > 0)
    assert data.t[-1] >= plan.duration                 # read on after the move's end
    sim = session.worker._arm.link.simulator  # type: ignore[union-attr]
    np.testing.assert_allclose(data.error[-1], np.degrees(sim.joint_positions() - goal),
                               atol=np.degrees(one_unit(session)))
    # a new move starts a new record
    assert session.set_joints([0, 0, 0, 0, 0, 0]) and session.move()
    wait_for(lambda: not session.moving)
    assert session.worker.wait_idle(DEADLINE)
    again = session.tracking_data()
    assert again is not None and again.t[0] < data.t[-1]
    np.testing.assert_allclose(again.error[-1], np.degrees(sim.joint_positions()),
                               atol=np.degrees(one_unit(session)))


def test_payload_out_of_range_is_refused_and_changes_nothing(session: Session) -> None:
    why = {-0.1: "below its minimum 0 kg", float("nan"): "must be finite",
           1e9: "above its maximum 5 kg", "heavy": "must be a number"}
    for bad, reason in why.items():
        assert not session.set_payload(bad)  # type: ignore[arg-type]
        assert session.message.kind == "error"
        assert session.message.text.startswith("the payload ")
        assert reason in session.message.text, session.message
        assert session.inputs.payload_kg == 0.0
    assert session.connected_url == "sim://puma"


def test_a_real_arm_takes_no_payload() -> None:
    s = Session("puma", bus="loop://", connect=False)
    try:
        assert not s.simulated
        assert not s.set_payload(0.25)
        assert s.message.text == ("the payload is the simulated arm's: the arm on loop:// "
                                  "carries what it carries")
        assert s.inputs.payload_kg == 0.0
    finally:
        s.close()


def test_the_payload_is_the_sim_urls_option() -> None:
    from armlab.app.gui.session import with_payload
    assert with_payload("sim://puma", 0.25) == "sim://puma?payload=0.25"
    assert with_payload("sim://puma?servo=ideal&payload=1", 0.5) == \
        "sim://puma?servo=ideal&payload=0.5"
    assert with_payload("sim://puma?payload=1", 0.0) == "sim://puma"


@pytest.mark.slow
def test_a_payload_makes_the_simulated_arm_sag() -> None:
    """The payload field reopens the physical simulated arm with its ``payload`` option:
    held forward, the shoulder then rests farther from its goal (a compliance servo sags
    by about the gravity torque over its stiffness, and 250 g at the tool adds about half
    the shoulder's load)."""
    s = Session("puma", connect_options={"clock": VirtualClock()})     # physical by default
    try:
        wait_for(lambda: s.connected, STARTUP)    # the physics' kernels may compile first
        pose = [0, 60, 0, 0, 0, 0]        # the upper arm 30° above horizontal, reaching out

        def shoulder_sag() -> float:
            assert s.set_joints(pose) and s.move()
            wait_for(lambda: not s.moving)
            assert s.worker.wait_idle(DEADLINE)
            sim = s.worker._arm.link.simulator  # type: ignore[union-attr]
            return float(np.degrees(sim.joint_positions()[1] - s.commanded[1]))

        light = shoulder_sag()
        assert s.set_payload(0.25)
        url = "sim://puma?payload=0.25"
        wait_for(lambda: s.connected_url == url and s.message.text == f"port open: {url}")
        heavy = shoulder_sag()
        assert abs(heavy) > 1.3 * abs(light) and abs(heavy) > 1.0, (light, heavy)
        assert s.inputs.payload_kg == 0.25
    finally:
        s.close()


def test_a_bench_call_runs_on_the_bus_thread_and_its_failure_is_the_message(
        session: Session) -> None:
    wait_for(lambda: session.connected)
    results: list[tuple[object, str]] = []
    assert session.on_arm("diagnose", lambda arm: arm.joints(),
                          lambda q: results.append((q, threading.current_thread().name)))
    wait_for(lambda: bool(results))
    q, thread = results[0]
    assert thread == session.worker.thread.name and np.shape(q) == (6,)

    def fails(arm: object) -> None:
        raise KinematicsError("J3 at 200° is outside its limit 180°")
    assert session.on_arm("jog", fails)
    wait_for(lambda: "J3 at 200°" in session.message.text)
    assert session.message.kind == "error"
    session.close_port()
    wait_for(lambda: not session.connected)
    assert not session.on_arm("diagnose", lambda arm: None)
    assert "port is closed" in session.message.text


def test_send_streams_a_motion_and_refuses_a_second_one_while_it_runs(
        session: Session) -> None:
    wait_for(lambda: session.connected and session.measured is not None)
    robot = session.robot
    start = session.measured
    assert start is not None
    goal = np.clip(start + 0.05, robot.lower, robot.upper)
    motion = point_to_point(robot, start, goal, 1.0)
    assert session.send(motion, "jog")
    assert session.moving and not session.send(motion, "jog")
    assert "a move is running" in session.message.text
    wait_for(lambda: not session.moving)
    assert session.last_report is not None and session.last_report.arrived


def test_the_session_keeps_the_arms_project_and_saves_it(tmp_path: Path) -> None:
    path = tmp_path / "lab.project.toml"
    s = Session("puma", connect=False, project=path)
    try:
        assert s.project.path == path and not s.project.poses
        seen: list[str] = []
        s.subscribe(seen.append)
        assert s.save_project(s.project.with_pose("pick", s.robot.home))
        assert "project" in seen and "pick = [" in path.read_text()
        assert list(s.project.poses) == ["pick"]
        far = s.project.with_pose("far", np.full(6, 3.0))
        assert not s.save_project(far)
        assert s.message.kind == "error" and "poses.far" in s.message.text
        assert list(s.project.poses) == ["pick"]             # unchanged
    finally:
        s.close()
    path.write_text('[project]\nrobot = "scara"\n')
    with pytest.raises(ModelError, match="this project is for another arm"):
        Session("puma", connect=False, project=path)


def test_a_bench_job_that_moves_the_arm_holds_the_moving_state_until_it_ends(
        session: Session) -> None:
    wait_for(lambda: session.connected)
    release = threading.Event()
    assert session.on_arm_moving("program", lambda arm: release.wait(STARTUP))
    assert session.moving and not session.can_move
    assert not session.send(point_to_point(session.robot, session.robot.home,
                                           session.robot.home, 1.0), "jog")
    assert "a move is running" in session.message.text
    assert not session.on_arm_moving("program", lambda arm: None)
    release.set()
    wait_for(lambda: not session.moving)

    def fails(arm: object) -> None:
        raise KinematicsError("step 2 is out of reach")
    assert session.on_arm_moving("program", fails)
    wait_for(lambda: not session.moving)
    assert "step 2 is out of reach" in session.message.text

"""Programs: the whole plan checked before anything is sent, and the runner on the
simulated arm (to the end, paused and resumed, one step at a time, stopped)."""

from __future__ import annotations

import numpy as np
import pytest

from armlab.app.programs import ProgramRunner, StepProgress
from armlab.bus import Arm
from armlab.bus.sim import VirtualClock
from armlab.errors import ArmlabError
from armlab.model.project import GripperStep, JointMove, LineMove, Program, Wait
from armlab.robot import load_robot
from armlab.trajectory import ProgramError, plan_program
from armlab.trajectory.errors import EnvelopeError, JointRangeError
from armlab.trajectory.program import GRIPPER_TIME
from test_bus_arm import Spy

ROBOT = load_robot("puma")
PICK = np.radians([10.0, -45.0, 30.0, 0.0, 15.0, 0.0])
ABOVE = np.radians([-20.0, -30.0, 40.0, 0.0, 20.0, 0.0])
# shoulder forward level, elbow straight down: the tool 139 mm below the table
DOWN = np.radians([0.0, 90.0, 90.0, 0.0, 0.0, 0.0])


def _program(third: JointMove | LineMove | None = None) -> Program:
    """move to pick, a line 30 mm sideways, [third], gripper, wait, joints."""
    beside = ROBOT.fk(PICK)[:3, 3] + [0.0, 0.03, 0.0]
    steps = [JointMove(PICK, 1.0, "pick"), LineMove(beside, 0.5)]
    steps += [third] if third is not None else []
    steps += [GripperStep(0.02), Wait(0.3), JointMove(ABOVE, 1.0)]
    return Program("demo", tuple(steps))


def test_the_plan_joins_end_to_end_from_the_start_pose() -> None:
    plan = plan_program(ROBOT, _program(), ROBOT.home)
    kinds = [s.kind for s in plan.steps]
    assert kinds == ["move", "line", "gripper", "wait", "joints"]
    np.testing.assert_array_equal(plan.steps[0].start, ROBOT.home)
    for before, after in zip(plan.steps, plan.steps[1:], strict=False):
        np.testing.assert_allclose(after.start, before.end, atol=1e-6)
        assert after.motion.t[0] == 0.0
    np.testing.assert_allclose(plan.steps[0].end, PICK, atol=1e-12)
    np.testing.assert_allclose(ROBOT.fk(plan.steps[1].end)[:3, 3],
                               ROBOT.fk(PICK)[:3, 3] + [0.0, 0.03, 0.0], atol=1e-9)
    # the line keeps the tool's orientation
    np.testing.assert_allclose(ROBOT.fk(plan.steps[1].end)[:3, :3], ROBOT.fk(PICK)[:3, :3],
                               atol=1e-9)
    assert plan.steps[2].duration == pytest.approx(GRIPPER_TIME)
    assert plan.steps[3].duration == pytest.approx(0.3)
    np.testing.assert_allclose(plan.steps[4].end, ABOVE, atol=1e-12)


def test_a_move_too_fast_for_the_servos_is_stretched_not_refused() -> None:
    program = Program("quick", (JointMove(PICK, 0.05), LineMove(
        ROBOT.fk(PICK)[:3, 3] + [0.0, 0.1, 0.0], 0.05)))
    plan = plan_program(ROBOT, program, ROBOT.home)
    assert plan.steps[0].duration > 0.05 and plan.steps[1].duration > 0.05


@pytest.mark.parametrize(("third", "cause", "text"), [
    (JointMove(DOWN, 2.0), EnvelopeError, "floor"),
    (JointMove(np.radians([0.0, 0.0, 0.0, 0.0, 0.0, 400.0]), 2.0), JointRangeError,
     "joint"),
])
def test_a_third_step_that_crosses_the_floor_or_a_limit_is_refused_naming_it(
        third: JointMove, cause: type[ArmlabError], text: str) -> None:
    with pytest.raises(ProgramError) as info:
        plan_program(ROBOT, _program(third), ROBOT.home)
    err = info.value
    assert (err.program, err.step, err.kind) == ("demo", 3, "joints")
    assert isinstance(err.cause, cause)
    message = str(err)
    assert "\n" not in message
    assert message.startswith("program 'demo', step 3 of 6 (joints ")
    assert text in message


def _connect() -> Arm:
    return Arm.connect("puma", "sim://puma", clock=VirtualClock())


def test_a_refused_program_sends_nothing() -> None:
    with _connect() as arm:
        spy = Spy(arm)
        runner = ProgramRunner(ROBOT, _program(JointMove(DOWN, 2.0)))
        with pytest.raises(ProgramError) as info:
            runner.run(arm)
        assert info.value.step == 3
        assert str(info.value).endswith("; nothing was sent")
        assert spy.goals(arm) == []
        assert runner.state == "ready"


def test_a_program_runs_to_its_end_on_the_simulated_arm() -> None:
    log: list[StepProgress] = []
    with _connect() as arm:
        runner = ProgramRunner(ROBOT, _program(), on_progress=log.append)
        assert runner.run(arm) == "done"
        final = arm.joints()
    assert [(p.index, p.state) for p in log] == [
        (k, s) for k in range(1, 6) for s in ("running", "done")]
    assert all(p.report is not None and p.report.arrived for p in log if p.state == "done")
    np.testing.assert_allclose(final, ABOVE, atol=np.radians(2.0))
    assert log[3].line().startswith("step 2/5 line to (")


def test_pause_holds_the_arm_and_resume_plans_the_rest_from_there() -> None:
    log: list[StepProgress] = []
    readings: list[np.ndarray] = []
    runner: ProgramRunner

    def measured(q: np.ndarray) -> None:
        readings.append(q)
        if len(readings) == 10:      # 0.4 s into step 1 (a 1 s move)
            runner.pause()

    with _connect() as arm:
        runner = ProgramRunner(ROBOT, _program(), on_progress=log.append,
                               on_measure=measured)
        assert runner.run(arm) == "paused"
        assert runner.current == 1 and log[-1].state == "paused"
        hold = arm.last_goal
        assert hold is not None
        assert not np.allclose(hold, PICK, atol=np.radians(5.0))   # stopped on the way
        arm.clock.sleep_until(arm.clock.now() + 1.0)
        still = arm.joints()
        arm.clock.sleep_until(arm.clock.now() + 0.5)
        np.testing.assert_allclose(arm.joints(), still, atol=np.radians(0.3))  # holds
        assert np.all(np.abs(still - hold) <= arm.sag_tolerance)
        log.clear()
        assert runner.run(arm) == "done"
        np.testing.assert_allclose(arm.joints(), ABOVE, atol=np.radians(2.0))
    assert [(p.index, p.state) for p in log][:2] == [(1, "running"), (1, "done")]
    assert log[0].duration < 1.0      # the rest of step 1, in the time it had left


def test_step_runs_one_step_at_a_time_and_stop_ends_the_program() -> None:
    log: list[StepProgress] = []
    with _connect() as arm:
        runner = ProgramRunner(ROBOT, _program(), on_progress=log.append)
        assert runner.run(arm, single=True) == "paused"
        assert runner.current == 2
        assert [(p.index, p.state) for p in log] == [(1, "running"), (1, "done")]
        np.testing.assert_allclose(arm.joints(), PICK, atol=np.radians(2.0))
        assert runner.run(arm, single=True) == "paused"
        assert runner.current == 3 and log[-1].index == 2
        runner.stop()
        assert runner.state == "stopped"
        log.clear()
        assert runner.run(arm, single=True) == "paused"     # from step 1 again
        assert log[0].index == 1

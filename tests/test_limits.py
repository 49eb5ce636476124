"""One joint-limits rule (armlab.model.limits): the model, the IK, the planner, the bus
driver, the CLI and the GUI give the same answer for the same joint values.

The rule: inside means within [lower − 1e-9, upper + 1e-9] (rad or m); exactly on a limit
is inside; a value within the tolerance is put exactly on the limit before anything
reports or sends it."""

from __future__ import annotations

import json
import math
import time
import warnings
from collections.abc import Callable

import numpy as np
import pytest

from armlab import GoalLimitError, InputError, JointRangeError, load_robot, point_to_point
from armlab.app.gui.session import Session
from armlab.bus import Arm
from armlab.bus.sim import VirtualClock
from armlab.errors import LimitViolation
from armlab.model import TOLERANCE, JointLimits, load_model
from armlab.robot import Robot
from armlab.trajectory import Trajectory
from armlab.units import joints_to_user
from armlab_testutils import DEADLINE, run_cli

PUMA = load_robot("puma")


def limits_of(lower: list[float], upper: list[float], prismatic: tuple[bool, ...] = ()
              ) -> JointLimits:
    n = len(lower)
    return JointLimits("arm", tuple(f"j{i + 1}" for i in range(n)), np.array(lower),
                       np.array(upper), prismatic or (False,) * n,
                       tuple(f"source {i + 1}" for i in range(n)))


# ------------------------------------------------------------------ the value itself


def test_contains_is_batch_first_and_takes_the_limits_themselves() -> None:
    lim = limits_of([-1.0, 0.0], [1.0, 2.0])
    assert lim.tolerance == TOLERANCE == 1e-9
    assert lim.contains(np.array([-1.0, 2.0])).shape == ()
    assert bool(lim.contains([-1.0, 2.0])) and bool(lim.contains([1.0, 0.0]))
    q = np.array([[[1.0 + 0.9e-9, 0.0], [1.0 + 1.1e-9, 0.0]],
                  [[0.0, -0.9e-9], [0.0, -1.1e-9]]])
    assert lim.contains(q).tolist() == [[True, False], [True, False]]
    assert lim.outside(q)[:, 1].tolist() == [[True, False], [False, True]]
    assert not lim.contains([math.nan, 0.0])
    with pytest.raises(InputError, match=r"arm: joint values must have shape \(n,\) or "
                       r"\(N, n\) with n = 2 \(j1, j2\); got shape \(3,\)"):
        lim.contains([0.0, 0.0, 0.0])


def test_snap_puts_values_within_the_tolerance_exactly_on_the_limit() -> None:
    lim = limits_of([-1.0, 0.0], [1.0, 2.0])
    q = np.array([[1.0 + 0.5e-9, -0.5e-9], [1.0 - 0.5e-9, 2.0 + 3e-9], [0.5, 1e-3]])
    snapped = lim.snap(q)
    assert snapped[0].tolist() == [1.0, 0.0]
    assert snapped[1].tolist() == [1.0, 2.0 + 3e-9]     # beyond the tolerance: untouched
    assert snapped[2].tolist() == [0.5, 1e-3]
    assert q[0, 0] == 1.0 + 0.5e-9                       # a copy


def test_worst_violation_names_the_first_sample_and_its_worst_joint() -> None:
    lim = limits_of([-1.0, 0.0, 0.0], [1.0, 0.1, 0.2], (False, False, True))
    assert lim.worst_violation([1.0, 0.1, 0.2]) is None
    # sample 1 is the first outside; j2 is farther out relative to its range (0.02/0.1)
    # than j1 (0.1/2)
    q = np.array([[0.0, 0.05, 0.1], [1.1, 0.12, 0.1], [5.0, 5.0, 5.0]])
    v = lim.worst_violation(q)
    assert v == LimitViolation(robot="arm", joint="j2", index=1, value=0.12, lower=0.0,
                               upper=0.1, source="source 2", prismatic=False, sample=1)
    assert v.excess == pytest.approx(0.02)
    one = lim.worst_violation([0.0, 0.0, -0.01])
    assert one is not None and one.sample is None and one.joint == "j3" and one.prismatic
    assert one.describe() == ("j3 = -10.000 mm is 10.000 mm outside its limits "
                              "[0.000, 200.000] mm (source 3)")


def test_non_finite_values_are_input_errors_never_violations() -> None:
    lim = limits_of([-1.0, 0.0], [1.0, 2.0])
    with pytest.raises(InputError, match=r"arm: sample 1: j2 = nan is not a finite number"):
        lim.worst_violation([[0.0, 0.0], [0.0, math.nan]])
    with pytest.raises(InputError, match=r"arm: j1 = inf is not a finite number"):
        lim.worst_violation([math.inf, 0.0])


def test_a_tiny_excess_is_shown_with_the_digits_that_make_it_nonzero() -> None:
    v = PUMA.model.limits.worst_violation(PUMA.upper + np.array([3e-9, 0, 0, 0, 0, 0]))
    assert v is not None
    assert v.describe() == ("theta1 = 150.000° is 0.00000017° outside its limits "
                            "[-150.000, 150.000]° (AX-12A range)")


def test_a_value_too_large_for_degrees_is_said_in_si_without_a_warning() -> None:
    # 1e308 rad is no number of degrees (it overflows to inf): the message keeps the SI
    # value the caller gave instead of "inf°", and numpy's overflow warning stays quiet
    v = PUMA.model.limits.worst_violation(np.array([1e308, 0, 0, 0, 0, 0]))
    assert v is not None
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        text = v.describe()
    assert text == ("theta1 = 1e+308 rad is 1e+308 rad outside its limits "
                    "[-150.000, 150.000]° (AX-12A range)")


def test_the_model_and_the_facade_use_the_one_value() -> None:
    model = load_model("scara")
    assert model.limits is model.limits
    assert model.lower is model.limits.lower and model.upper is model.limits.upper
    assert model.limits.sources == tuple(j.limit_source for j in model.joints)
    assert model.limits.prismatic == model.prismatic
    q = np.vstack([model.lower - 0.5e-9, model.upper + 2e-9])
    assert model.within_limits(q).tolist() == [True, False]
    assert load_robot("scara").within_limits(q).tolist() == [True, False]


# ------------------------------------------------------------------ the same answer everywhere


def wait_for(cond: Callable[[], bool], timeout: float = 2 * DEADLINE) -> None:
    deadline = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.005)


def goal(robot: Robot, joint: int, value: float) -> np.ndarray:
    q = robot.home.copy()
    q[joint] = value
    return q


def follow_to(arm: Arm, q_goal: np.ndarray) -> None:
    """Follow a plan home → home whose last sample is ``q_goal`` (the planner is not asked)."""
    robot = arm.robot
    s = point_to_point(robot, robot.home, robot.home, 1.0).samples()
    q = s.q.copy()
    q[-1] = q_goal
    arm.follow(Trajectory.from_samples(robot, s.t, q, s.qd, s.qdd))


def cli_outside(capsys: pytest.CaptureFixture[str], robot: Robot, q: np.ndarray) -> list[str]:
    values = [repr(float(v)) for v in joints_to_user(q, robot.model.prismatic)]
    code, out, err = run_cli(capsys, "fk", robot.name, *values, "--json")
    assert code == 0, err
    outside: list[str] = json.loads(out)["outside_limits"]
    return outside


def test_a_goal_3e_9_past_a_limit_is_refused_everywhere_with_one_answer(
        capsys: pytest.CaptureFixture[str]) -> None:
    """PUMA θ1 = upper + 3 nrad: the planner used to plan it while the model and the
    driver refused it."""
    robot = PUMA
    q = goal(robot, 0, robot.upper[0] + 3e-9)
    assert not robot.within_limits(q)
    assert robot.model.limits.outside(q).tolist() == [True] + [False] * 5
    with pytest.raises(JointRangeError) as planned:
        point_to_point(robot, robot.home, q, 2.0)
    with Arm.connect(robot, clock=VirtualClock()) as arm:
        with pytest.raises(GoalLimitError) as followed:
            follow_to(arm, q)
        with pytest.raises(GoalLimitError) as moved:
            arm.move_to(q, 1.0)
    assert cli_outside(capsys, robot, q) == ["theta1"]
    expected = robot.model.limits.worst_violation(q)
    assert expected is not None and expected.joint == "theta1"
    assert planned.value.violation == expected.at(waypoint="the goal")
    assert moved.value.violation == expected
    assert followed.value.violation.at(sample=None) == expected
    for error in (planned, followed, moved):
        assert "theta1 = 150.000°" in str(error.value)
        assert "0.00000017° outside its limits [-150.000, 150.000]° (AX-12A range)" in str(
            error.value)


@pytest.mark.parametrize("offset", [0.0, 0.9e-9], ids=["exactly", "within-tolerance"])
@pytest.mark.parametrize("side", ["lower", "upper"])
def test_a_goal_on_a_limit_is_taken_everywhere_and_sent_as_the_limit(
        capsys: pytest.CaptureFixture[str], side: str, offset: float) -> None:
    robot = PUMA
    limit = getattr(robot, side)
    beyond = limit + (offset if side == "upper" else -offset)      # outside by ``offset``
    for j in range(robot.n):
        q = goal(robot, j, beyond[j])
        assert robot.within_limits(q), robot.joints[j].name
        assert cli_outside(capsys, robot, q) == []
        plan = point_to_point(robot, robot.home, q, 2.0)
        assert plan.waypoints is not None and plan.waypoints[-1, j] == limit[j]
    # the ideal servos, deliberately: the test pins the goal sent (the limit itself) on a
    # motion from the model's home, and the physical arm powers up held with its loaded
    # shoulder resting 1.2° into its sag, off that start (the driver's start rule refuses)
    with Arm.connect(robot, "sim://puma?servo=ideal", clock=VirtualClock()) as arm:
        assert arm.check_goals(beyond)[0].tolist() == limit.tolist()
        follow_to(arm, beyond)
        assert arm.last_goal is not None and arm.last_goal.tolist() == limit.tolist()


def test_the_gui_session_takes_and_refuses_what_everyone_else_does() -> None:
    s = Session("puma", connect_options={"clock": VirtualClock()})
    try:
        wait_for(lambda: s.connected)
        prismatic = s.robot.model.prismatic
        near = goal(s.robot, 0, s.robot.upper[0] + 0.9e-9)
        assert s.set_joints(list(joints_to_user(near, prismatic)))
        assert s.plan is not None and s.plan.q[-1, 0] == s.robot.upper[0]
        far = goal(s.robot, 0, s.robot.upper[0] + 3e-9)
        assert not s.set_joints(list(joints_to_user(far, prismatic)))
        assert s.message.kind == "error" and "theta1" in s.message.text
    finally:
        s.close()


# ------------------------------------------------------------------ IK: snapped onto the limit


def generic(robot: Robot, joint: int, value: float) -> np.ndarray:
    """A configuration away from every singularity, with ``joint`` at ``value``."""
    f = np.array([0.37, 0.61, 0.43, 0.29, 0.71, 0.53])[:robot.n]
    q = robot.lower + f * (robot.upper - robot.lower)
    q[joint] = value
    return q


@pytest.mark.parametrize(("name", "joint", "side"), [
    ("puma", 0, "upper"), ("puma", 1, "lower"), ("anthropomorphic", 0, "lower"),
    ("scara", 0, "upper"), ("scara", 2, "lower")])
@pytest.mark.parametrize("offset", [0.0, 0.5e-9, -0.5e-9],
                         ids=["on", "just-outside", "just-inside"])
def test_an_ik_solution_within_the_tolerance_of_a_limit_is_the_limit(
        name: str, joint: int, side: str, offset: float) -> None:
    robot = load_robot(name)
    limit = float(getattr(robot, side)[joint])
    outward = 1.0 if side == "upper" else -1.0
    q = generic(robot, joint, limit + outward * offset)
    T = robot.fk(q)
    got = robot.ik(T, q_near=q)
    assert got[joint] == limit
    solutions = robot.ik(T, all=True, q_near=q)
    b = int(np.argmin(np.abs(solutions.q - q).max(axis=1)))
    assert solutions.q[b, joint] == limit and solutions.within_limits[b]
    batch = robot.ik(np.stack([T, T]), q_near=q)
    assert batch[:, joint].tolist() == [limit, limit]


@pytest.mark.parametrize(("name", "joint"), [("puma", 0), ("scara", 2)])
def test_an_ik_solution_beyond_the_tolerance_is_outside_as_for_the_model(
        name: str, joint: int) -> None:
    robot = load_robot(name)
    q = generic(robot, joint, float(robot.upper[joint]) + 3e-9)
    solutions = robot.ik(robot.fk(q), all=True, q_near=q)
    b = int(np.argmin(np.abs(solutions.q - q).max(axis=1)))
    assert solutions.q[b, joint] > robot.upper[joint]
    assert not solutions.within_limits[b]
    np.testing.assert_array_equal(solutions.within_limits, robot.within_limits(solutions.q))


# ------------------------------------------------------------------ NaN and shapes: InputError


def test_nan_or_a_wrong_shape_is_an_input_error_everywhere_never_a_limit_error() -> None:
    robot = PUMA
    nan_goal = goal(robot, 2, math.nan)
    with Arm.connect(robot, clock=VirtualClock()) as arm:
        for bad in (nan_goal, goal(robot, 0, math.inf), robot.home[:5]):
            with pytest.raises(InputError) as info:
                arm.move_to(bad, 1.0)
            assert not isinstance(info.value, GoalLimitError)
        with pytest.raises(InputError, match=r"puma: sample 0: theta3 = nan is not a finite"):
            arm.check_goals(nan_goal, first_sample=0)
        with pytest.raises(InputError, match=r"puma: q needs 6 joint values \(theta1, "
                                              r".*\); got shape \(2, 5\)"):
            arm.check_goals(np.zeros((2, 5)))
    for bad in (nan_goal, robot.home[:5]):
        with pytest.raises(InputError) as info:
            point_to_point(robot, robot.home, bad, 1.0)
        assert not isinstance(info.value, JointRangeError)
        with pytest.raises(InputError):
            robot.ik(robot.fk(robot.home), q_near=bad)

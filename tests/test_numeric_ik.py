"""Numeric IK (Levenberg-Marquardt with limits): success rate on reachable targets,
accuracy measured here from FK, and honest failure on unreachable ones."""

from __future__ import annotations

import math

import numpy as np
import pytest

import armlab
from armlab_testutils import ARMS, get_robot, position_error, random_q, rotation_error

N_TARGETS = 300


@pytest.fixture(scope="module", params=ARMS)
def robot(request: pytest.FixtureRequest) -> armlab.Robot:
    return get_robot(request.param)


@pytest.fixture(scope="module")
def solved(robot: armlab.Robot):
    rng = np.random.default_rng(500 + armlab.SHIPPED_ROBOTS.index(robot.name))
    T = robot.fk(random_q(robot, rng, N_TARGETS))
    results = [robot.ik_numeric(Tk) for Tk in T]
    return robot, T, results


def test_success_rate(solved) -> None:
    robot, _T, results = solved
    rate = np.mean([r.success for r in results])
    assert rate >= 0.99, f"{robot.name}: success rate {rate:.3f}"


def test_successes_are_accurate(solved) -> None:
    robot, T, results = solved
    ok = np.array([r.success for r in results])
    q = np.array([r.q for r in results])
    assert q.shape == (N_TARGETS, robot.n)
    reached = robot.fk(q[ok])
    pos = position_error(reached, T[ok])
    rot = rotation_error(reached[:, :3, :3], T[ok][:, :3, :3])
    assert pos.max() < 1e-9, f"worst position error {pos.max():.3e} m"
    assert rot.max() < 1e-9, f"worst rotation error {rot.max():.3e} rad"
    # the reported errors are the ones measured here
    np.testing.assert_allclose([r.position_error for r in np.array(results)[ok]], pos,
                               rtol=0, atol=1e-15)
    np.testing.assert_allclose([r.orientation_error for r in np.array(results)[ok]], rot,
                               rtol=0, atol=1e-12)
    # solutions respect the limits
    assert robot.within_limits(q).all()


def test_result_fields(solved) -> None:
    robot, _T, results = solved
    r = results[0]
    assert isinstance(r, armlab.NumericIKResult)
    assert r.q.shape == (robot.n,)
    assert r.iterations >= 0 and r.restarts >= 0
    assert isinstance(r.success, bool)


def test_ik_method_numeric_returns_q(robot: armlab.Robot) -> None:
    rng = np.random.default_rng(501)
    for q in random_q(robot, rng, 3):
        T = robot.fk(q)
        got = robot.ik(T, method="numeric")
        assert got.shape == (robot.n,)
        reached = robot.fk(got)
        assert position_error(reached, T) < 1e-9
        assert rotation_error(reached[:3, :3], T[:3, :3]) < 1e-9
        # q_near is the first start: starting at the answer converges at once
        np.testing.assert_allclose(robot.ik(T, method="numeric", q_near=q), q,
                                   rtol=0, atol=1e-12)


def _max_tool_reach(robot: armlab.Robot) -> tuple[np.ndarray, float]:
    """(shoulder point, farthest distance of the tool point from it), from the spec."""
    p = robot.model.parameters
    if robot.name == "puma":
        return np.array([0.0, 0.0, p["l1"]]), p["l2"] + p["l3"] + p["l4"]
    if robot.name == "anthropomorphic":
        return np.array([0.0, 0.0, p["l1"]]), p["l2"] + p["l3"] + p["l4"]
    raise AssertionError


def _lower_bound(robot: armlab.Robot, target: np.ndarray) -> float:
    """The least position error any configuration can reach."""
    if robot.name == "scara":
        p = robot.model.parameters
        radial = math.hypot(target[0], target[1]) - (p["l3"] + p["l4"])
        z_lo = p["l1"] + p["l2"] - 0.2 - p["l6"]
        z_hi = p["l1"] + p["l2"] - 0.02 - p["l6"]
        dz = max(z_lo - target[2], 0.0, target[2] - z_hi)
        return math.hypot(max(radial, 0.0), dz)
    shoulder, reach = _max_tool_reach(robot)
    return float(np.linalg.norm(target - shoulder) - reach)


def test_unreachable_target_fails_honestly(robot: armlab.Robot) -> None:
    T = robot.fk(robot.home).copy()
    T[0, 3] += 2.0            # 2 m away
    result = robot.ik_numeric(T)
    assert not result.success
    bound = _lower_bound(robot, T[:3, 3])
    assert bound > 1.0
    assert result.position_error > 1.0
    # what it reports is what its q reaches, and no configuration does better than bound
    assert result.position_error == pytest.approx(
        float(position_error(robot.fk(result.q), T)), abs=1e-12)
    assert bound - 1e-9 <= result.position_error < bound + 0.05
    assert robot.within_limits(result.q)

    with pytest.raises(armlab.NumericIKError, match="did not converge") as info:
        robot.ik(T, method="numeric")
    err = info.value
    assert err.position_error == pytest.approx(result.position_error, rel=1e-9)
    text = str(err)
    assert text.startswith(f"{robot.name}: numeric IK did not converge after ")
    assert f"best position error {result.position_error * 1e3:.6f} mm" in text
    assert isinstance(err, armlab.KinematicsError)


def test_numeric_rejects_bad_targets(robot: armlab.Robot) -> None:
    T = robot.fk(robot.home).copy()
    with pytest.raises(armlab.InputError, match="one finite 4×4 target"):
        robot.ik_numeric(np.stack([T, T]))
    T[0, 0] = np.nan
    with pytest.raises(armlab.InputError, match="one finite 4×4 target"):
        robot.ik_numeric(T)

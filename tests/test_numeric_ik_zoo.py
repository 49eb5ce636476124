"""Numeric IK with its defaults on every arm of the Toolbox's DH zoo and the shipped ones:
at least 99.9 % of reachable targets solved (targets = FK of random configurations inside
the limits), batched, never a false success (checked here by the plain numpy FK and the
limits), and a failure that says by how much."""

from __future__ import annotations

import numpy as np
import pytest

import armlab
from armlab.kinematics import solve_numeric, solve_numeric_batch, solve_numeric_or_raise
from armlab.kinematics.fk import forward_kinematics, forward_kinematics_reference
from armlab.model import RobotModel
from ik_testutils import pose_errors, random_configurations

pytest.importorskip("roboticstoolbox")
from zoo_testutils import zoo_model

ZOO = ("Puma560", "Stanford", "IRB140", "KR5", "UR3", "UR5", "UR10", "Cobra600", "Panda")
N_TARGETS = 2000
#: the tolerances of the defaults (m, rad)
TOL_POSITION, TOL_ORIENTATION = 1e-10, 1e-9

_MODELS: dict[str, RobotModel] = {}


def _model(name: str) -> RobotModel:
    if name not in _MODELS:
        _MODELS[name] = (armlab.load_robot(name).model if name in armlab.SHIPPED_ROBOTS
                         else zoo_model(name))
    return _MODELS[name]


ARMS = ZOO + armlab.SHIPPED_ROBOTS


@pytest.fixture(scope="module", params=ARMS)
def solved(request: pytest.FixtureRequest):
    model = _model(request.param)
    q = random_configurations(model, N_TARGETS, seed=1500 + ARMS.index(request.param))
    T = forward_kinematics(model, q)
    return model, T, solve_numeric_batch(model, T)


def test_defaults_solve_999_permille_of_reachable_targets(solved) -> None:
    model, _T, result = solved
    rate = float(result.success.mean())
    assert rate >= 0.999, (f"{model.name}: {rate:.4f} of {len(result)} reachable targets "
                           f"solved; worst errors {result.position_error.max():.3g} m, "
                           f"{result.orientation_error.max():.3g} rad")


def test_no_false_success(solved) -> None:
    """Every success reaches its target within the tolerances by the plain numpy FK, and
    its q is inside the limits; every reported error is the one its q reaches."""
    model, T, result = solved
    F = forward_kinematics_reference(model, result.q)
    position = np.linalg.norm(F[:, :3, 3] - T[:, :3, 3], axis=-1)
    _, rotation = pose_errors(model, result.q, T)
    ok = result.success
    assert np.all(position[ok] < TOL_POSITION + 1e-15)
    assert np.all(rotation[ok] < TOL_ORIENTATION + 1e-15)
    assert model.within_limits(result.q).all()
    np.testing.assert_allclose(result.position_error, position, rtol=0, atol=1e-14)
    np.testing.assert_allclose(result.orientation_error, rotation, rtol=0, atol=1e-12)
    # and a failure is one the measure says
    assert np.all((result.position_error >= TOL_POSITION)
                  | (result.orientation_error >= TOL_ORIENTATION) | ok)


def test_batch_answers_what_each_target_gets_alone(solved) -> None:
    model, T, result = solved
    assert result.q.shape == (N_TARGETS, model.n)
    for k in (0, 1, int(np.argmax(result.restarts))):
        alone = solve_numeric(model, T[k])
        np.testing.assert_array_equal(alone.q, result.q[k])
        assert alone.success == result.success[k]
        assert (alone.restarts, alone.iterations) == (result.restarts[k],
                                                      result.iterations[k])
        # the FK of a batch and of one configuration differ in the last bits
        assert alone.position_error == pytest.approx(result[k].position_error, abs=1e-15)


@pytest.mark.parametrize("name", ["UR5", "Panda"])
def test_unreachable_targets_fail_saying_by_how_much(name: str) -> None:
    model = _model(name)
    T = forward_kinematics(model, random_configurations(model, 3, seed=7))
    T[1, 0, 3] += 5.0                     # 5 m beyond: no arm of the zoo reaches it
    result = solve_numeric_batch(model, T, restarts=5)
    assert result.success.tolist() == [True, False, True]
    assert result.position_error[1] > 3.0
    with pytest.raises(armlab.NumericIKError) as info:
        solve_numeric_or_raise(model, T, restarts=5)
    err = info.value
    assert err.target_index == 1 and err.failed == 1
    assert err.position_error == pytest.approx(result.position_error[1], rel=1e-12)
    text = str(err)
    assert text.startswith(f"{model.name}: target 1: numeric IK did not converge after ")
    assert f"best position error {result.position_error[1] * 1e3:.6f} mm" in text
    assert "orientation error" in text
    T[2, 1, 3] += 5.0
    with pytest.raises(armlab.NumericIKError, match=r": target 1 \(first of 2 failed\): "):
        solve_numeric_or_raise(model, T, restarts=5)


def test_the_batch_checks_its_input() -> None:
    model = _model("UR5")
    T = forward_kinematics(model, model.home)
    with pytest.raises(armlab.InputError, match=r"a batch of finite 4×4 targets"):
        solve_numeric_batch(model, T)
    with pytest.raises(armlab.InputError, match="q0 must be"):
        solve_numeric_batch(model, np.stack([T, T, T]), np.zeros((2, model.n)))
    bad = np.stack([T, T])
    bad[1, 0, 0] = np.nan
    with pytest.raises(armlab.InputError, match="NaN or infinity"):
        solve_numeric_batch(model, bad)


def test_robot_ik_numeric_takes_a_batch() -> None:
    robot = armlab.load_robot("puma")
    q = random_configurations(robot.model, 20, seed=9)
    T = robot.fk(q)
    got = robot.ik(T, method="numeric", q_near=q)
    assert got.shape == (20, robot.n)
    np.testing.assert_allclose(got, q, rtol=0, atol=1e-12)    # q_near is each first start
    batch = robot.ik_numeric_batch(T)
    assert isinstance(batch, armlab.NumericIKBatch) and len(batch) == 20
    position, rotation = pose_errors(robot.model, batch.q, T)
    assert batch.success.all() and position.max() < TOL_POSITION
    assert rotation.max() < TOL_ORIENTATION

"""The compiled Newton-Euler paths agree with each other and take input like the FK."""

from __future__ import annotations

import numpy as np
import pytest

import armlab
from armlab.dynamics import rnea
from armlab.kinematics.fk import packed

ARMS = ("scara", "anthropomorphic", "puma")


@pytest.fixture(scope="module", params=ARMS)
def robot(request: pytest.FixtureRequest) -> armlab.Robot:
    return armlab.load_robot(request.param)


def _states(robot: armlab.Robot, N: int, seed: int) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    q = rng.uniform(robot.lower, robot.upper, (N, robot.n))
    return q, rng.normal(size=(N, robot.n)) * 2, rng.normal(size=(N, robot.n)) * 5


@pytest.mark.slow
@pytest.mark.parametrize("N", [16, 63, 64, 65, 301])
@pytest.mark.parametrize("payload", [0.0, 0.4])
def test_blocked_kernel_equals_the_scalar_one(robot: armlab.Robot, N: int,
                                              payload: float) -> None:
    q, qd, qdd = _states(robot, N, N)
    kin = packed(robot.model)
    d = rnea.dyn_params(robot.model, payload)
    g = np.array([0.0, 0.0, -9.81])
    scalar = np.empty((N, robot.n))
    blocked = np.empty((N, robot.n))
    assert rnea._rnea(q, qd, qdd, kin.params, kin.base, d.mass, d.com, d.inertia,
                      d.armature, g, scalar)
    rnea._rnea_blocked(q, qd, qdd, kin.params, kin.base, d.mass, d.com, d.inertia,
                       d.armature, g, blocked)
    np.testing.assert_allclose(blocked, scalar, rtol=0, atol=1e-12 * np.abs(scalar).max())


def test_single_and_batched_calls_agree(robot: armlab.Robot) -> None:
    q, qd, qdd = _states(robot, 40, 1)
    batch = robot.inverse_dynamics(q, qd, qdd)
    singles = np.array([robot.inverse_dynamics(q[k], qd[k], qdd[k]) for k in range(40)])
    np.testing.assert_allclose(batch, singles, rtol=0, atol=1e-12 * np.abs(batch).max())
    M = robot.mass_matrix(q)
    np.testing.assert_allclose(M, np.array([robot.mass_matrix(x) for x in q]), atol=1e-15)


def test_mass_matrix_columns_are_newton_euler(robot: armlab.Robot) -> None:
    """CRBA column j = RNEA at rest with q̈ = e_j and no gravity."""
    q, _, _ = _states(robot, 30, 2)
    M = robot.mass_matrix(q, payload=0.3)
    zeros = np.zeros_like(q)
    for j in range(robot.n):
        unit = np.zeros_like(q)
        unit[:, j] = 1.0
        col = robot.inverse_dynamics(q, zeros, unit, gravity=0.0, payload=0.3)
        np.testing.assert_allclose(M[:, :, j], col, rtol=0, atol=1e-13)


@pytest.mark.slow
def test_shapes_broadcast_like_numpy(robot: armlab.Robot) -> None:
    q, qd, _ = _states(robot, 6, 3)
    q3 = q.reshape(2, 3, robot.n)
    tau = robot.inverse_dynamics(q3, qd[0], np.zeros(robot.n))
    assert tau.shape == (2, 3, robot.n)
    assert robot.mass_matrix(q3).shape == (2, 3, robot.n, robot.n)
    assert robot.gravity_torques(q[0]).shape == (robot.n,)
    assert robot.forward_dynamics(q, qd, np.zeros(robot.n)).shape == (6, robot.n)


@pytest.mark.parametrize("N", [1, 20])
def test_nan_is_an_input_error(robot: armlab.Robot, N: int) -> None:
    q, qd, qdd = _states(robot, N, 4)
    qd[N - 1, 0] = np.nan
    with pytest.raises(armlab.InputError, match="NaN or infinite"):
        robot.inverse_dynamics(q, qd, qdd)
    q[N - 1, 1] = np.inf
    with pytest.raises(armlab.InputError, match="NaN or infinite"):
        robot.mass_matrix(q)


def test_wrong_shape_names_the_argument(robot: armlab.Robot) -> None:
    with pytest.raises(armlab.InputError, match=r"qd must have shape \(n,\)"):
        robot.inverse_dynamics(np.zeros(robot.n), np.zeros(robot.n + 1), np.zeros(robot.n))
    with pytest.raises(armlab.InputError, match="do not broadcast"):
        robot.inverse_dynamics(np.zeros((3, robot.n)), np.zeros((2, robot.n)),
                               np.zeros(robot.n))


def test_payload_must_be_a_mass(robot: armlab.Robot) -> None:
    with pytest.raises(armlab.InputError, match="payload"):
        robot.gravity_torques(robot.home, payload=-1.0)

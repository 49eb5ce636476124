"""Property tests (hypothesis): closed-form IK round trips and the nearest choice at
arbitrary in-limit configurations (limits included), and roll-pitch-yaw round trips.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import armlab
from armlab import spatial
from armlab_testutils import (
    ARMS,
    get_robot,
    joint_distance,
    position_error,
    rot_x,
    rot_y,
    rot_z,
    rotation_error,
)

# derandomize: the same examples on every run (no flaky CI); database=None: no files
SETTINGS = settings(max_examples=250, deadline=None, database=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow])


def configurations(robot: armlab.Robot, margin: float = 0.0
                   ) -> st.SearchStrategy[np.ndarray]:
    """In-limit joint vectors (``margin`` inside each limit), zeros included."""
    return st.tuples(*(st.floats(lo + margin, hi - margin, allow_nan=False,
                                 allow_infinity=False)
                       for lo, hi in zip(robot.lower, robot.upper, strict=True))
                     ).map(np.array)


def far_from_singular(robot: armlab.Robot, q: np.ndarray, margin: float = 1e-3) -> bool:
    report = robot.singularities(q)
    if report.singular:
        return False
    return all(c.measure > margin for c in report.conditions)


@pytest.mark.slow
@pytest.mark.parametrize("name", ARMS)
@SETTINGS
@given(data=st.data())
def test_fk_ik_round_trip(name: str, data: st.DataObject) -> None:
    robot = get_robot(name)
    q = data.draw(configurations(robot), label="q")
    T = robot.fk(q)
    sol = robot.ik(T, all=True)
    assert len(sol.branches) >= 1
    reached = robot.fk(sol.q)
    pos = position_error(reached, T).max()
    rot = rotation_error(reached[:, :3, :3], T[:3, :3]).max()
    assert np.all(sol.orientation_error < 1e-9)
    if far_from_singular(robot, q):
        assert pos < 1e-9
        assert rot < 1e-9
        # the original configuration itself is among the branches (on a singular pose
        # the free joint is taken from q_near instead)
        assert joint_distance(robot, sol.q, q).min() < 1e-7
    else:
        # near singularities the solvers lose digits: the free angle is ill-conditioned there
        assert pos < 1e-6
        assert rot < 1e-6


@pytest.mark.slow
@pytest.mark.parametrize("name", ARMS)
@SETTINGS
@given(data=st.data())
def test_nearest_to_itself(name: str, data: st.DataObject) -> None:
    robot = get_robot(name)
    q = data.draw(configurations(robot), label="q")
    assume(far_from_singular(robot, q))
    T = robot.fk(q)
    got = robot.ik(T, q_near=q)
    assert joint_distance(robot, got, q) < 1e-7
    assert robot.within_limits(got)


@pytest.mark.slow
@pytest.mark.parametrize("name", ARMS)
@SETTINGS
@given(data=st.data())
def test_nearest_reaches_singular_poses_too(name: str, data: st.DataObject) -> None:
    """Any configuration 1e-6 inside the limits, singular ones included: the nearest
    solution is within limits and reproduces the pose (to 1e-6: next to a
    singularity the free angle is ill-conditioned)."""
    robot = get_robot(name)
    q = data.draw(configurations(robot, margin=1e-6), label="q")
    T = robot.fk(q)
    got = robot.ik(T, q_near=q)
    assert robot.within_limits(got)
    reached = robot.fk(got)
    assert position_error(reached, T) < 1e-6
    assert rotation_error(reached[:3, :3], T[:3, :3]) < 1e-6


angles = st.floats(-math.pi, math.pi, allow_nan=False)


@pytest.mark.slow
@SETTINGS
@given(roll=angles, pitch=st.floats(-1.5, 1.5), yaw=angles)
def test_rpy_matrix_rpy_round_trip(roll: float, pitch: float, yaw: float) -> None:
    """Away from gimbal lock (|pitch| < π/2 − 0.07) rpy → matrix → rpy is the identity
    (angles ±π compared modulo 2π), and the matrix is Rz(yaw)·Ry(pitch)·Rx(roll)."""
    R = armlab.matrix_from_rpy([roll, pitch, yaw])
    np.testing.assert_allclose(R, rot_z(yaw) @ rot_y(pitch) @ rot_x(roll), rtol=0, atol=1e-14)
    back = armlab.rpy_from_matrix(R)
    d = np.angle(np.exp(1j * (back - [roll, pitch, yaw])))
    assert np.abs(d).max() < 1e-9


@pytest.mark.slow
@SETTINGS
@given(xyz=st.tuples(*[st.floats(-2, 2)] * 3), roll=angles, pitch=st.floats(-1.5, 1.5),
       yaw=angles)
def test_pose_transform_round_trip(xyz, roll: float, pitch: float, yaw: float) -> None:
    T = armlab.transform_from_pose(xyz, rpy=[roll, pitch, yaw])
    assert T.shape == (4, 4)
    np.testing.assert_array_equal(T[3], [0, 0, 0, 1])
    p, rpy = armlab.pose_from_transform(T)
    np.testing.assert_allclose(p, xyz, rtol=0, atol=0)
    np.testing.assert_allclose(armlab.matrix_from_rpy(rpy), T[:3, :3], rtol=0, atol=1e-12)
    # and the spatial module's rotation_angle agrees with scipy's measure
    assert spatial.rotation_angle(T[:3, :3], np.eye(3)) == pytest.approx(
        float(rotation_error(T[:3, :3], np.eye(3))), abs=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("name", ARMS)
@SETTINGS
@given(data=st.data())
def test_fk_of_target_round_trip(name: str, data: st.DataObject) -> None:
    """FK pose → (xyz, rpy) → robot.target → the same pose (away from gimbal lock)."""
    robot = get_robot(name)
    q = data.draw(configurations(robot), label="q")
    T = robot.fk(q)
    assume(abs(T[2, 0]) < 1 - 1e-6)        # pitch = −asin(R[2, 0]) away from ±π/2
    xyz, rpy = armlab.pose_from_transform(T)
    np.testing.assert_allclose(robot.target(xyz, rpy), T, rtol=0, atol=1e-12)


# ------------------------------------------------ regressions found by the properties


@pytest.mark.parametrize("theta5", [2e-10, 1e-9, 1e-8])
def test_puma_accuracy_next_to_the_wrist_singularity(theta5: float) -> None:
    puma = get_robot("puma")
    q = np.array([0.3, 0.4, -0.6, 0.5, theta5, -0.2])
    T = puma.fk(q)
    sol = puma.ik(T, all=True)
    reached = puma.fk(sol.q)
    assert rotation_error(reached[:, :3, :3], T[:3, :3]).max() < 1e-9


@pytest.mark.parametrize("q", [[0.0, 0.0, 1e-9, 1.0, 0.0], [0.0, 0.0, 1e-8, 1.0, 0.0]])
def test_anthropomorphic_accuracy_with_the_wrist_near_the_base_axis(q: list[float]) -> None:
    anthro = get_robot("anthropomorphic")
    T = anthro.fk(np.array(q))
    sol = anthro.ik(T, all=True)
    reached = anthro.fk(sol.q)
    assert position_error(reached, T).max() < 1e-9
    assert sol.orientation_error.max() < 1e-9       # the pose is exactly reachable


def test_scara_pose_on_the_theta1_limit_near_the_stretched_elbow() -> None:
    scara = get_robot("scara")
    q = np.array([scara.lower[0], -9.604722910427096e-07, 0.125, 0.0])
    assert scara.within_limits(q)
    got = scara.ik(scara.fk(q), q_near=q)
    assert joint_distance(scara, got, q) < 1e-6

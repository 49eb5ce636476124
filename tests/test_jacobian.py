"""Geometric Jacobian against central finite differences of FK, manipulability and the
singularity report.

Finite differences (h = 1e-6): linear rows from the tool position, angular rows from
``rotvec(R(q + h e_j) · R(q − h e_j)ᵀ) / (2h)`` (world frame) or
``rotvec(R(q − h e_j)ᵀ · R(q + h e_j)) / (2h)`` (tool frame).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import armlab
from armlab import kinematics
from armlab_testutils import ARMS, get_robot, random_q, write_user_puma

H = 1e-6
TOL = 1e-7
MM = 1e-3


@pytest.fixture(scope="module", params=ARMS)
def robot(request: pytest.FixtureRequest) -> armlab.Robot:
    return get_robot(request.param)


# The Jacobian is tested through the kinematics layer's functions; the facade's methods
# are checked against them at the end.
def jacobian(robot: armlab.Robot, q, frame: str = "world") -> np.ndarray:
    return kinematics.jacobian(robot.model, q, frame)  # type: ignore[arg-type]


def manipulability(robot: armlab.Robot, q, part: str = "full") -> np.ndarray:
    return kinematics.manipulability(robot.model, q, part)  # type: ignore[arg-type]


def fd_jacobian(robot: armlab.Robot, q: np.ndarray, frame: str = "world") -> np.ndarray:
    """Central-difference Jacobian (N, 6, n) of FK at q (N, n), in the world frame, the
    arm's base frame (FK's poses seen from T_world_0) or the tool frame."""
    N, n = q.shape
    steps = H * np.eye(n)
    Tp = robot.fk(q[:, None, :] + steps[None])       # (N, n, 4, 4)
    Tm = robot.fk(q[:, None, :] - steps[None])
    Rp, Rm = Tp[..., :3, :3], Tm[..., :3, :3]
    if frame in ("world", "base"):
        lin = (Tp[..., :3, 3] - Tm[..., :3, 3]) / (2 * H)
        dR = Rp @ np.swapaxes(Rm, -1, -2)
        if frame == "base":       # the same vectors, in the coordinates of frame 0
            R_0_world = robot.model.base[:3, :3].T
            lin = lin @ R_0_world.T
            dR = R_0_world @ dR @ R_0_world.T
    else:
        R0 = robot.fk(q)[:, None, :3, :3]
        lin = np.einsum("...ji,...j->...i", R0, Tp[..., :3, 3] - Tm[..., :3, 3]) / (2 * H)
        dR = np.swapaxes(Rm, -1, -2) @ Rp
    ang = Rotation.from_matrix(dR.reshape(-1, 3, 3)).as_rotvec().reshape(N, n, 3) / (2 * H)
    return np.swapaxes(np.concatenate([lin, ang], axis=-1), -1, -2)   # (N, 6, n)


@pytest.mark.parametrize("frame", ["world", "base", "tool"])
def test_jacobian_matches_finite_differences(robot: armlab.Robot, frame: str) -> None:
    rng = np.random.default_rng(40)
    q = random_q(robot, rng, 50)
    J = jacobian(robot, q, frame=frame)
    assert J.shape == (50, 6, robot.n)
    np.testing.assert_allclose(J, fd_jacobian(robot, q, frame), rtol=0, atol=TOL)


def test_jacobian_with_base_and_tool(tmp_path) -> None:
    user = armlab.load_robot(write_user_puma(tmp_path))
    q = random_q(user, np.random.default_rng(41), 30)
    assert not np.allclose(user.model.base[:3, :3], np.eye(3))   # base and world differ
    for frame in ("world", "base", "tool"):
        np.testing.assert_allclose(jacobian(user, q, frame=frame), fd_jacobian(user, q, frame),
                                   rtol=0, atol=TOL)


def test_scara_prismatic_column() -> None:
    """l5 is positive downwards: its column is (0, 0, −1, 0, 0, 0), wherever the arm is."""
    scara = get_robot("scara")
    q = random_q(scara, np.random.default_rng(42), 20)
    J = jacobian(scara, q)
    np.testing.assert_allclose(J[:, :, 2], np.broadcast_to([0, 0, -1.0, 0, 0, 0], (20, 6)),
                               rtol=0, atol=1e-15)
    # every revolute axis is vertical: angular rows (0, 0, 1)
    np.testing.assert_allclose(J[:, 3:, [0, 1, 3]], np.broadcast_to(
        np.array([[0, 0, 0], [0, 0, 0], [1.0, 1.0, 1.0]]), (20, 3, 3)), rtol=0, atol=1e-15)


def test_jacobian_batched_shapes(robot: armlab.Robot) -> None:
    rng = np.random.default_rng(43)
    q = random_q(robot, rng, (2, 3))
    J = jacobian(robot, q)
    assert J.shape == (2, 3, 6, robot.n)
    assert jacobian(robot, q[0, 0]).shape == (6, robot.n)
    assert jacobian(robot, q, frame="tool").shape == (2, 3, 6, robot.n)
    for i in range(2):
        for k in range(3):
            np.testing.assert_allclose(J[i, k], jacobian(robot, q[i, k]), rtol=0, atol=1e-15)
    assert kinematics.jacobian(robot.model, q).shape == (2, 3, 6, robot.n)


def test_tool_frame_is_the_rotated_world_frame(robot: armlab.Robot) -> None:
    q = random_q(robot, np.random.default_rng(44), 40)
    R = robot.fk(q)[:, :3, :3]
    Jb, Jt = jacobian(robot, q), jacobian(robot, q, frame="tool")
    Rt = np.swapaxes(R, -1, -2)
    np.testing.assert_allclose(Jt[:, :3], Rt @ Jb[:, :3], rtol=0, atol=1e-14)
    np.testing.assert_allclose(Jt[:, 3:], Rt @ Jb[:, 3:], rtol=0, atol=1e-14)


def test_bad_frame_is_an_input_error(robot: armlab.Robot) -> None:
    with pytest.raises(armlab.InputError, match="frame must be"):
        jacobian(robot, robot.home, frame="local")


# ------------------------------------------------------------------ manipulability


def test_manipulability_is_the_product_of_singular_values(robot: armlab.Robot) -> None:
    q = random_q(robot, np.random.default_rng(45), 60)
    J = fd_jacobian(robot, q)      # independent of armlab's Jacobian
    for part, rows in (("full", slice(0, 6)), ("translation", slice(0, 3)),
                       ("rotation", slice(3, 6))):
        expected = np.prod(np.linalg.svd(J[:, rows], compute_uv=False), axis=-1)
        got = manipulability(robot, q, part=part)
        assert got.shape == (60,)
        np.testing.assert_allclose(got, expected, rtol=1e-6, atol=1e-9)
    # translation, a 3×n block with n ≥ 3: sqrt(det(Jv Jvᵀ))
    Jv = J[:, :3]
    np.testing.assert_allclose(manipulability(robot, q, part="translation"),
                               np.sqrt(np.linalg.det(Jv @ np.swapaxes(Jv, -1, -2))),
                               rtol=1e-6, atol=1e-9)
    with pytest.raises(armlab.InputError, match="part must be one of"):
        manipulability(robot, q, part="linear")


def test_scara_translational_manipulability_closed_form() -> None:
    """|det| of the planar block: l3·l4·|sin θ2| (the prismatic axis adds a unit)."""
    scara = get_robot("scara")
    q = random_q(scara, np.random.default_rng(46), 200)
    l3, l4 = 250 * MM, 247.5 * MM
    np.testing.assert_allclose(manipulability(scara, q, part="translation"),
                               l3 * l4 * np.abs(np.sin(q[:, 1])), rtol=1e-12, atol=1e-15)


def test_manipulability_zero_at_singular_poses() -> None:
    puma = get_robot("puma")
    assert manipulability(puma, puma.home, part="full") < 1e-12       # upright: singular
    scara = get_robot("scara")
    q = np.array([0.3, 0.0, 0.1, -0.2])                              # stretched elbow
    assert manipulability(scara, q, part="translation") < 1e-15
    anthro = get_robot("anthropomorphic")
    q = np.array([0.4, 0.3, 0.0, -0.5, 0.2])                         # θ3 = 0: stretched
    assert manipulability(anthro, q, part="full") < 1e-12
    q_generic = {"puma": [0.3, 0.4, -0.6, 0.5, 0.7, -0.2],
                 "scara": [0.3, 1.1, 0.1, -0.2],
                 "anthropomorphic": [0.4, 0.3, 0.8, -0.5, 0.2]}
    for name, qg in q_generic.items():
        assert manipulability(get_robot(name), qg, part="full") > 1e-4, name


# ------------------------------------------------------------------ singularity report


def _conditions(report: armlab.SingularityReport) -> dict[str, bool]:
    return {c.name: c.singular for c in report.conditions}


def test_puma_home_is_singular() -> None:
    puma = get_robot("puma")
    report = puma.singularities(puma.home)
    assert report.singular
    assert report.rank < report.full_rank == 6
    cond = _conditions(report)
    assert cond["shoulder"] and cond["elbow"] and cond["wrist"]
    assert "SINGULAR" in str(report)


def test_generic_pose_is_not_singular(robot: armlab.Robot) -> None:
    q = {"puma": [0.3, 0.4, -0.6, 0.5, 0.7, -0.2], "scara": [0.3, 1.1, 0.1, -0.2],
         "anthropomorphic": [0.4, 0.3, 0.8, -0.5, 0.2]}[robot.name]
    report = robot.singularities(np.array(q))
    assert not report.singular
    assert report.rank == report.full_rank == min(6, robot.n)
    assert not any(_conditions(report).values())
    assert math.isfinite(report.condition_number)
    assert report.manipulability == pytest.approx(
        float(manipulability(robot, q, part="translation")), rel=1e-12)
    assert len(report.singular_values) == min(6, robot.n)


def test_puma_wrist_singularity_is_named() -> None:
    puma = get_robot("puma")
    q = np.array([0.3, 0.4, -0.6, 0.5, 0.0, -0.2])     # θ5 = 0, otherwise generic
    report = puma.singularities(q)
    assert report.singular
    cond = _conditions(report)
    assert cond == {"shoulder": False, "elbow": False, "wrist": True}
    assert report.rank == 5
    wrist = next(c for c in report.conditions if c.name == "wrist")
    assert wrist.measure < 1e-12


def test_elbow_singularity_is_named() -> None:
    scara = get_robot("scara")
    assert _conditions(scara.singularities(np.array([0.3, 0.0, 0.1, -0.2]))) == {
        "elbow": True}
    anthro = get_robot("anthropomorphic")
    cond = _conditions(anthro.singularities(np.array([0.4, 0.3, 0.0, -0.5, 0.2])))
    assert cond["elbow"] and not cond["shoulder"]
    puma = get_robot("puma")
    cond = _conditions(puma.singularities(np.array([0.3, 0.4, 0.0, 0.5, 0.7, -0.2])))
    assert cond == {"shoulder": False, "elbow": True, "wrist": False}


def test_singularity_report_takes_one_configuration(robot: armlab.Robot) -> None:
    with pytest.raises(armlab.InputError, match="one configuration"):
        robot.singularities(np.zeros((2, robot.n)))


# ------------------------------------------------------------------ the Robot facade



def test_robot_jacobian_method(robot: armlab.Robot) -> None:
    q = random_q(robot, np.random.default_rng(47), 5)
    np.testing.assert_allclose(robot.jacobian(q), jacobian(robot, q), rtol=0, atol=0)
    np.testing.assert_allclose(robot.jacobian(q, frame="tool"), jacobian(robot, q, "tool"),
                               rtol=0, atol=0)


def test_robot_manipulability_method(robot: armlab.Robot) -> None:
    q = random_q(robot, np.random.default_rng(48), 5)
    # the facade's default part is the translation one
    np.testing.assert_allclose(robot.manipulability(q),
                               manipulability(robot, q, part="translation"), rtol=0, atol=0)

"""Forward kinematics against the closed forms of the founding document (the closed forms it
prints), typed here from the document: lengths in mm are
converted to m and angles in degrees to rad by the test, never taken from armlab.

Also: the plain-numpy reference FK against the compiled batched kernels (scalar and
blocked paths, huge angles, ``out=``), result shapes, input errors, and the base/tool
transforms of a user model file.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import armlab
from armlab.kinematics import forward_kinematics_reference
from armlab_testutils import (
    ARMS,
    get_robot,
    random_q,
    rot_z,
    user_base_matrix,
    user_tool_matrix,
    write_user_puma,
)

MM = 1e-3
DEG = math.pi / 180.0
TOL = 1e-12   # m, and on every rotation-matrix entry

# --- the document's values, in the document's units (mm), converted here -------------
SCARA_L1, SCARA_L2, SCARA_L3, SCARA_L4, SCARA_L6 = (v * MM for v in (375, 40, 250, 247.5, 192.5))
ANTHRO_L2, ANTHRO_L3, ANTHRO_L4 = (v * MM for v in (200, 155, 206))
PUMA_L1, PUMA_L2, PUMA_L3, PUMA_L4 = (v * MM for v in (219.55, 251.6, 196.55, 162.21))


@pytest.fixture(scope="module", params=ARMS)
def robot(request: pytest.FixtureRequest) -> armlab.Robot:
    return get_robot(request.param)


# ------------------------------------------------------------------ the closed forms


def scara_golden(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(position (..., 3), rotation (..., 3, 3)); joint order (θ1, θ2, l5, θ3)."""
    t1, t2, l5, t3 = np.moveaxis(np.asarray(q), -1, 0)
    x = SCARA_L4 * np.cos(t1 + t2) + SCARA_L3 * np.cos(t1)
    y = SCARA_L4 * np.sin(t1 + t2) + SCARA_L3 * np.sin(t1)
    z = SCARA_L1 + SCARA_L2 - l5 - SCARA_L6
    return np.stack([x, y, z], axis=-1), rot_z(t1 + t2 + t3)


def anthropomorphic_golden(q: np.ndarray, l1: float) -> tuple[np.ndarray, np.ndarray]:
    """(position p, approach axis a), each (..., 3)."""
    t1, t2, t3, t4, _t5 = np.moveaxis(np.asarray(q), -1, 0)
    s2, c2 = np.sin(t2), np.cos(t2)
    s23, c23 = np.sin(t2 + t3), np.cos(t2 + t3)
    s234, c234 = np.sin(t2 + t3 + t4), np.cos(t2 + t3 + t4)
    c1, s1 = np.cos(t1), np.sin(t1)
    arm = ANTHRO_L3 * s23 + ANTHRO_L2 * s2
    p = np.stack([-c1 * arm - ANTHRO_L4 * s234 * c1,
                  -s1 * arm - ANTHRO_L4 * s234 * s1,
                  l1 + ANTHRO_L3 * c23 + ANTHRO_L2 * c2 + ANTHRO_L4 * c234], axis=-1)
    a = np.stack([-s234 * c1, -s234 * s1, c234], axis=-1)
    return p, a


def puma_wrist_golden(q: np.ndarray) -> np.ndarray:
    """0P4, the wrist centre (..., 3)."""
    t1, t2, t3 = np.moveaxis(np.asarray(q)[..., :3], -1, 0)
    reach = PUMA_L2 * np.sin(t2) + PUMA_L3 * np.sin(t2 + t3)
    return np.stack([np.cos(t1) * reach, np.sin(t1) * reach,
                     PUMA_L1 + PUMA_L2 * np.cos(t2) + PUMA_L3 * np.cos(t2 + t3)], axis=-1)


def check_golden(robot: armlab.Robot, q: np.ndarray, T: np.ndarray,
                 frames: np.ndarray | None = None) -> None:
    """Assert T (..., 4, 4) (and the frames, for the PUMA wrist) match the closed forms."""
    assert T.shape == (*q.shape[:-1], 4, 4)
    np.testing.assert_array_equal(T[..., 3, :], np.broadcast_to([0.0, 0.0, 0.0, 1.0],
                                                                  T[..., 3, :].shape))
    if robot.name == "scara":
        p, R = scara_golden(q)
        np.testing.assert_allclose(T[..., :3, 3], p, rtol=0, atol=TOL)
        np.testing.assert_allclose(T[..., :3, :3], R, rtol=0, atol=TOL)
    elif robot.name == "anthropomorphic":
        p, a = anthropomorphic_golden(q, robot.model.parameters["l1"])
        np.testing.assert_allclose(T[..., :3, 3], p, rtol=0, atol=TOL)
        np.testing.assert_allclose(T[..., :3, 2], a, rtol=0, atol=TOL)
    else:
        assert frames is not None
        wrist = puma_wrist_golden(q)
        np.testing.assert_allclose(frames[..., 4, :3, 3], wrist, rtol=0, atol=TOL)
        z6 = T[..., :3, 2]
        np.testing.assert_allclose(T[..., :3, 3], wrist + PUMA_L4 * z6, rtol=0, atol=TOL)
    # every returned rotation is orthonormal, right-handed
    R = T[..., :3, :3]
    np.testing.assert_allclose(np.swapaxes(R, -1, -2) @ R,
                               np.broadcast_to(np.eye(3), R.shape), rtol=0, atol=1e-13)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, rtol=0, atol=1e-13)


# ------------------------------------------------------------------ model vs the document's data


def test_shipped_limits_and_home_match_the_spec() -> None:
    scara = get_robot("scara")
    assert scara.model.joint_names == ("theta1", "theta2", "l5", "theta3")
    assert [j.prismatic for j in scara.joints] == [False, False, True, False]
    np.testing.assert_allclose(scara.lower, [-150 * DEG, -150 * DEG, 20 * MM, -150 * DEG])
    np.testing.assert_allclose(scara.upper, [150 * DEG, 150 * DEG, 200 * MM, 150 * DEG])
    np.testing.assert_allclose(scara.home, [0, 0, 20 * MM, 0])
    anthro = get_robot("anthropomorphic")
    np.testing.assert_allclose(anthro.lower, np.array([-150, -90, -90, -150, -150]) * DEG)
    np.testing.assert_allclose(anthro.upper, np.array([150, 90, 90, 150, 150]) * DEG)
    assert "l1" in anthro.model.placeholders
    puma = get_robot("puma")
    np.testing.assert_allclose(puma.lower, np.array([-150, -90, -90, -150, -150, -150]) * DEG)
    np.testing.assert_allclose(puma.upper, np.array([150, 90, 90, 150, 150, 150]) * DEG)
    for r in (anthro, puma):
        np.testing.assert_array_equal(r.home, np.zeros(r.n))


# ------------------------------------------------------------------ golden values


def test_golden_batched(robot: armlab.Robot) -> None:
    rng = np.random.default_rng(100)
    q = random_q(robot, rng, 2000)
    T = robot.fk(q)
    frames = robot.fk(q, frames=True)
    check_golden(robot, q, T, frames)
    np.testing.assert_allclose(frames[:, robot.n + 1], T, rtol=0, atol=TOL)


def test_golden_single_calls(robot: armlab.Robot) -> None:
    rng = np.random.default_rng(101)
    q = random_q(robot, rng, 1000)
    T = np.empty((len(q), 4, 4))
    frames = np.empty((len(q), robot.n + 2, 4, 4))
    for k, qk in enumerate(q):
        Tk = robot.fk(qk)
        assert Tk.shape == (4, 4)
        T[k] = Tk
        fk_frames = robot.fk(qk, frames=True)
        assert fk_frames.shape == (robot.n + 2, 4, 4)
        frames[k] = fk_frames
    check_golden(robot, q, T, frames)


def test_golden_at_named_poses(robot: armlab.Robot) -> None:
    for name in ("home", "rest"):
        q = robot.pose(name)
        check_golden(robot, q, robot.fk(q), robot.fk(q, frames=True))


@pytest.mark.parametrize("N", [1, 2, 15, 16, 17, 100, 255, 257, 1000, 1001])
def test_golden_batch_sizes(robot: armlab.Robot, N: int) -> None:
    """Small batches take the scalar kernel, N >= 16 the blocked one (blocks of 256)."""
    rng = np.random.default_rng(200 + N)
    q = random_q(robot, rng, N)
    check_golden(robot, q, robot.fk(q), robot.fk(q, frames=True))


def test_golden_outside_limits(robot: armlab.Robot) -> None:
    """FK does not care about limits: revolute joints over (-2π, 2π)."""
    rng = np.random.default_rng(102)
    q = rng.uniform(-2 * np.pi, 2 * np.pi, (600, robot.n))
    check_golden(robot, q, robot.fk(q), robot.fk(q, frames=True))


def test_scara_frames_base_is_the_fixed_row() -> None:
    """The SCARA's fixed DH row (d = l1) is the base frame, index 0 of the frames."""
    scara = get_robot("scara")
    frames = scara.fk(scara.home, frames=True)
    expected = np.eye(4)
    expected[2, 3] = SCARA_L1
    np.testing.assert_allclose(frames[0], expected, rtol=0, atol=TOL)
    # frame 1 sits at height l1 + l2, at distance l3 along the arm
    np.testing.assert_allclose(frames[1, :3, 3], [SCARA_L3, 0.0, SCARA_L1 + SCARA_L2],
                               rtol=0, atol=TOL)


# ------------------------------------------------------------------ reference vs compiled


def test_reference_matches_batched(robot: armlab.Robot) -> None:
    rng = np.random.default_rng(103)
    q = random_q(robot, rng, 10_000)
    ref = forward_kinematics_reference(robot.model, q)
    fast = robot.fk(q)
    assert ref.shape == fast.shape == (10_000, 4, 4)
    np.testing.assert_allclose(fast, ref, rtol=0, atol=TOL)
    # and the module-level function is the same as the method
    np.testing.assert_array_equal(armlab.kinematics.forward_kinematics(robot.model, q), fast)


@pytest.mark.parametrize("N", [16, 17, 255, 257, 300, 513, 1000])
def test_reference_matches_blocked_kernel(robot: armlab.Robot, N: int) -> None:
    rng = np.random.default_rng(300 + N)
    q = rng.uniform(-3.0, 3.0, (N, robot.n))
    np.testing.assert_allclose(robot.fk(q), forward_kinematics_reference(robot.model, q),
                               rtol=0, atol=TOL)


def _huge(robot: armlab.Robot, rng: np.random.Generator, size: int, scale: float
          ) -> np.ndarray:
    """Random q with revolute joints of magnitude ~scale and prismatic ones in range."""
    q = random_q(robot, rng, size)
    rev = np.array([not j.prismatic for j in robot.joints])
    big = rng.uniform(0.5 * scale, scale, q.shape) * rng.choice([-1.0, 1.0], q.shape)
    return np.where(rev, big, q)


@pytest.mark.parametrize("scale", [5e4, 9.99e4, 2e5, 1e6, 1e9])
def test_huge_angles_single_and_batched(robot: armlab.Robot, scale: float) -> None:
    rng = np.random.default_rng(int(math.log10(scale) * 10))
    q = _huge(robot, rng, 40, scale)
    ref = forward_kinematics_reference(robot.model, q)
    for k in range(5):   # single calls (scalar kernel)
        np.testing.assert_allclose(robot.fk(q[k]), ref[k], rtol=0, atol=TOL)
    np.testing.assert_allclose(robot.fk(q), ref, rtol=0, atol=TOL)   # blocked path


def test_one_huge_row_in_a_block(robot: armlab.Robot) -> None:
    """One |q| ~ 1e6 row sends its whole block of the blocked kernel to the scalar path;
    every row of that block and of the other blocks stays right."""
    rng = np.random.default_rng(104)
    q = random_q(robot, rng, 700)
    q[300, 0] = 1.0e6 + 0.25     # in the second block of 256
    q[650, robot.n - 1] = -3.3e6
    ref = forward_kinematics_reference(robot.model, q)
    np.testing.assert_allclose(robot.fk(q), ref, rtol=0, atol=TOL)
    # the huge angle is the same pose as its value reduced modulo 2π (checked loosely:
    # the reduction itself loses ~1e-10 rad at 1e6)
    q_red = q.copy()
    q_red[300, 0] = math.remainder(q[300, 0], 2 * math.pi)
    np.testing.assert_allclose(robot.fk(q[300]), robot.fk(q_red[300]), rtol=0, atol=1e-9)


# ------------------------------------------------------------------ shapes and out=


def test_shapes(robot: armlab.Robot) -> None:
    rng = np.random.default_rng(105)
    n = robot.n
    assert robot.fk(random_q(robot, rng, ())).shape == (4, 4)
    assert robot.fk(random_q(robot, rng, 7)).shape == (7, 4, 4)
    q3 = random_q(robot, rng, (3, 11))
    T3 = robot.fk(q3)
    assert T3.shape == (3, 11, 4, 4)
    assert robot.fk(q3, frames=True).shape == (3, 11, n + 2, 4, 4)
    assert robot.fk(q3[0, 0], frames=True).shape == (n + 2, 4, 4)
    np.testing.assert_allclose(T3, robot.fk(q3.reshape(-1, n)).reshape(3, 11, 4, 4),
                               rtol=0, atol=TOL)
    np.testing.assert_allclose(T3, forward_kinematics_reference(robot.model, q3),
                               rtol=0, atol=TOL)
    assert robot.fk(np.zeros((0, n))).shape == (0, 4, 4)


def test_accepts_lists_and_non_contiguous_input(robot: armlab.Robot) -> None:
    rng = np.random.default_rng(106)
    q = random_q(robot, rng, 40)
    expected = forward_kinematics_reference(robot.model, q)
    np.testing.assert_allclose(robot.fk(q.tolist()), expected, rtol=0, atol=TOL)
    np.testing.assert_allclose(robot.fk(np.asfortranarray(q)), expected, rtol=0, atol=TOL)
    wide = np.zeros((40, 2 * robot.n))
    wide[:, ::2] = q
    np.testing.assert_allclose(robot.fk(wide[:, ::2]), expected, rtol=0, atol=TOL)
    np.testing.assert_allclose(robot.fk(q[::-1]), expected[::-1], rtol=0, atol=TOL)


@pytest.mark.parametrize("lead", [(5,), (40,), (300,), (3, 7), ()])
def test_out_argument(robot: armlab.Robot, lead: tuple[int, ...]) -> None:
    rng = np.random.default_rng(107)
    q = random_q(robot, rng, lead)
    expected = forward_kinematics_reference(robot.model, q)
    out = np.full((*lead, 4, 4), np.nan)
    result = robot.fk(q, out=out)
    assert result.shape == (*lead, 4, 4)
    assert np.shares_memory(result, out)
    np.testing.assert_allclose(out, expected, rtol=0, atol=TOL)
    # frames into out as well
    out_frames = np.full((*lead, robot.n + 2, 4, 4), np.nan)
    frames = robot.fk(q, frames=True, out=out_frames)
    assert np.shares_memory(frames, out_frames)
    np.testing.assert_allclose(out_frames[..., robot.n + 1, :, :], expected, rtol=0, atol=TOL)


def test_out_argument_rejects_bad_arrays(robot: armlab.Robot) -> None:
    q = np.zeros((20, robot.n))
    for bad in (np.empty((19, 4, 4)), np.empty((20, 4, 4), dtype=np.float32),
                np.empty((20, 4, 8))[:, :, ::2], np.empty((21, 4, 4))):
        with pytest.raises(armlab.InputError, match="out must be a C-contiguous float64"):
            robot.fk(q, out=bad)


# ------------------------------------------------------------------ input errors


def test_wrong_joint_count_is_an_input_error(robot: armlab.Robot) -> None:
    for bad in (np.zeros(robot.n + 1), np.zeros((4, robot.n - 1)), 0.0):
        with pytest.raises(armlab.InputError, match=rf"n = {robot.n}"):
            robot.fk(bad)
    # InputError is also a ValueError
    with pytest.raises(ValueError):
        robot.fk(np.zeros(robot.n + 1))


@pytest.mark.parametrize("N", [1, 15])
def test_nan_in_a_small_batch_is_an_input_error(robot: armlab.Robot, N: int) -> None:
    q = np.zeros((N, robot.n))
    q[N // 2, 1] = np.nan
    with pytest.raises(armlab.InputError, match="NaN or infinite"):
        robot.fk(q)
    q[N // 2, 1] = np.inf
    with pytest.raises(armlab.InputError, match="NaN or infinite"):
        robot.fk(q)


@pytest.mark.parametrize("N", [16, 300])
def test_inf_in_a_large_batch_is_an_input_error(robot: armlab.Robot, N: int) -> None:
    q = np.zeros((N, robot.n))
    q[N - 1, 0] = -np.inf
    with pytest.raises(armlab.InputError, match="NaN or infinite"):
        robot.fk(q)


@pytest.mark.parametrize("N", [16, 300])
def test_nan_in_a_large_batch_is_an_input_error(robot: armlab.Robot, N: int) -> None:
    q = np.zeros((N, robot.n))
    q[N // 2, 1] = np.nan
    with pytest.raises(armlab.InputError, match="NaN or infinite"):
        robot.fk(q)


def test_reference_rejects_nan(robot: armlab.Robot) -> None:
    q = np.zeros((20, robot.n))
    q[3, 0] = np.nan
    with pytest.raises(armlab.InputError, match="NaN or infinite"):
        forward_kinematics_reference(robot.model, q)


# ------------------------------------------------------------------ base and tool


def test_user_model_base_and_tool(tmp_path) -> None:
    path = write_user_puma(tmp_path)
    user = armlab.load_robot(path)
    shipped = get_robot("puma")
    B, Tt = user_base_matrix(), user_tool_matrix()
    np.testing.assert_allclose(user.model.base, B, rtol=0, atol=1e-15)
    np.testing.assert_allclose(user.model.tool, Tt, rtol=0, atol=1e-15)
    rng = np.random.default_rng(108)
    for N in (1, 10, 16, 1000):
        q = random_q(shipped, rng, N)
        expected = B @ shipped.fk(q) @ Tt
        np.testing.assert_allclose(user.fk(q), expected, rtol=0, atol=TOL)
        np.testing.assert_allclose(forward_kinematics_reference(user.model, q), expected,
                                   rtol=0, atol=TOL)
        frames = user.fk(q, frames=True)
        np.testing.assert_allclose(frames[:, 0], np.broadcast_to(B, (N, 4, 4)), rtol=0,
                                   atol=TOL)
        np.testing.assert_allclose(frames[:, -1], expected, rtol=0, atol=TOL)
        # the link frames are the shipped ones carried by the base
        np.testing.assert_allclose(frames[:, 1:-1], B @ shipped.fk(q, frames=True)[:, 1:-1],
                                   rtol=0, atol=TOL)
    q = random_q(shipped, rng, ())
    np.testing.assert_allclose(user.fk(q), B @ shipped.fk(q) @ Tt, rtol=0, atol=TOL)
    # the golden PUMA closed form, in base coordinates: P = 0P4 + (l4 + 50 mm)·z6
    T0 = np.linalg.inv(B) @ user.fk(q)
    np.testing.assert_allclose(T0[:3, 3], puma_wrist_golden(q) + (PUMA_L4 + 50 * MM)
                               * T0[:3, 2], rtol=0, atol=TOL)

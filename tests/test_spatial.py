"""The foundation's transforms and the fast sine/cosine, against hand-built values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from armlab import spatial
from armlab.kinematics.kernels import (
    ATAN_COEFFICIENTS,
    SINCOS_MAX_ARG,
    atan2,
    kernel,
    sincos,
)


def rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def test_rpy_convention_is_fixed_axes_x_then_y_then_z() -> None:
    rng = np.random.default_rng(3)
    for roll, pitch, yaw in rng.uniform(-3, 3, (200, 3)):
        want = rz(yaw) @ ry(pitch) @ rx(roll)
        got = spatial.matrix_from_rpy([roll, pitch, yaw])
        np.testing.assert_allclose(got, want, atol=1e-14)


def test_single_axis_rpy() -> None:
    np.testing.assert_allclose(spatial.matrix_from_rpy([0, 0, math.pi / 2]),
                               [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)
    np.testing.assert_allclose(spatial.matrix_from_rpy([math.pi / 2, 0, 0]),
                               [[1, 0, 0], [0, 0, -1], [0, 1, 0]], atol=1e-15)


def test_batched_rpy_shapes_and_round_trip() -> None:
    rpy = np.random.default_rng(4).uniform([-3, -1.5, -3], [3, 1.5, 3], (5, 7, 3))
    R = spatial.matrix_from_rpy(rpy)
    assert R.shape == (5, 7, 3, 3)
    np.testing.assert_allclose(spatial.rpy_from_matrix(R), rpy, atol=1e-12)


def test_invert_transform_and_pose_round_trip() -> None:
    rng = np.random.default_rng(5)
    T = spatial.transform_from_pose(rng.normal(size=(50, 3)), rng.uniform(-1, 1, (50, 3)))
    np.testing.assert_allclose(spatial.invert_transform(T) @ T,
                               np.broadcast_to(np.eye(4), T.shape), atol=1e-14)
    xyz, rpy = spatial.pose_from_transform(T)
    np.testing.assert_allclose(spatial.transform_from_pose(xyz, rpy), T, atol=1e-14)


def test_dh_transform_matches_the_factor_product() -> None:
    d, theta, a, alpha = 0.2, 0.7, 0.3, -1.1
    T = np.eye(4)
    T[2, 3] = d
    Rz = np.eye(4)
    Rz[:3, :3] = rz(theta)
    Tx = np.eye(4)
    Tx[0, 3] = a
    Rx = np.eye(4)
    Rx[:3, :3] = rx(alpha)
    np.testing.assert_allclose(spatial.dh_transform(d, theta, a, alpha), T @ Rz @ Tx @ Rx,
                               atol=1e-15)


def test_rotation_angle_is_the_geodesic_distance() -> None:
    for angle in (0.0, 1e-9, 0.5, 3.0):
        assert spatial.rotation_angle(np.eye(3), rz(angle)) == pytest.approx(angle, abs=1e-15)


@kernel()   # compiled: the accuracy of the code numba generates
def _sincos_many(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    s = np.empty_like(x)
    c = np.empty_like(x)
    for i in range(x.size):
        s[i], c[i] = sincos(x[i])
    return s, c


@pytest.mark.slow
@pytest.mark.parametrize(("scale", "ulps"), [(1.0, 1), (10.0, 1), (1e3, 2),
                                             (SINCOS_MAX_ARG, 2)])
def test_fast_sincos_within_one_or_two_ulp_of_libm(scale: float, ulps: int) -> None:
    x = np.random.default_rng(6).uniform(-scale, scale, 200_000)
    x[:8] = [0.0, -0.0, math.pi / 4, math.pi / 2, math.pi, -math.pi / 2, 1e-300, 5e-324]
    s, c = _sincos_many(x)
    # ulps of the result, and never worse than that many 1.1e-16 near the zeros
    for got, want in ((s, np.sin(x)), (c, np.cos(x))):
        bound = ulps * np.maximum(np.spacing(np.abs(want)), 1.12e-16)
        assert np.all(np.abs(got - want) <= bound)


@kernel()
def _atan2_many(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    out = np.empty_like(x)
    for i in range(x.size):
        out[i] = atan2(y[i], x[i])
    return out


@pytest.mark.slow
def test_fast_atan2_within_two_ulp_of_libm() -> None:
    rng = np.random.default_rng(7)
    n = 400_000
    # magnitudes over 40 decades, every quadrant and octant, and the edges of the octants
    y = rng.normal(size=n) * np.exp(rng.uniform(-46, 46, n))
    x = rng.normal(size=n) * np.exp(rng.uniform(-46, 46, n))
    angles = rng.uniform(-math.pi, math.pi, 20_000)
    y[:20_000], x[:20_000] = np.sin(angles), np.cos(angles)
    t8 = math.tan(math.pi / 8)
    y[20_000:20_008] = [t8, -t8, 1.0, -1.0, 1.0, 1e-300, 5e-324, 3.0]
    x[20_000:20_008] = [1.0, 1.0, 1.0, -1.0, t8, -1.0, 1.0, -5e-324]
    got, want = _atan2_many(y, x), np.arctan2(y, x)
    assert np.all(np.abs(got - want) <= 2 * np.maximum(np.spacing(np.abs(want)), 5e-324))


@pytest.mark.parametrize(("y", "x"), [(0.0, 0.0), (-0.0, 0.0), (0.0, -0.0), (-0.0, -0.0),
                                      (0.0, 5.0), (-0.0, -5.0), (7.0, 0.0), (-7.0, -0.0),
                                      (2.0, math.inf), (-2.0, -math.inf), (math.inf, 1.0)])
def test_fast_atan2_signed_zeros_and_axes_as_libm(y: float, x: float) -> None:
    got = float(_atan2_many(np.array([y]), np.array([x]))[0])
    want = math.atan2(y, x)
    assert got == want and math.copysign(1.0, got) == math.copysign(1.0, want)


def test_fast_atan2_coefficients_interpolate_at_the_chebyshev_nodes() -> None:
    """The polynomial is what its comment says: g(z) = (atan(√z)/√z − 1)/z interpolated at
    the 11 Chebyshev nodes of [0, tan²(π/8)], recomputed here at 50 digits."""
    mpmath = pytest.importorskip("mpmath")
    with mpmath.workdps(50):
        c = (mpmath.sqrt(2) - 1) ** 2
        nodes = [c / 2 * (1 + mpmath.cos(mpmath.pi * (2 * k + 1) / 22)) for k in range(11)]
        rows = mpmath.matrix([[z ** j for j in range(11)] for z in nodes])
        values = mpmath.matrix([(mpmath.atan(mpmath.sqrt(z)) / mpmath.sqrt(z) - 1) / z
                                for z in nodes])
        coefficients = [float(v) for v in mpmath.lu_solve(rows, values)]
    assert coefficients == pytest.approx(ATAN_COEFFICIENTS, rel=1e-12, abs=1e-15)


# -- the closed forms against scipy's Rotation, the independent implementation ----------

def _scipy_rpy(R: np.ndarray) -> np.ndarray:
    import warnings

    from scipy.spatial.transform import Rotation
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Gimbal lock detected")
        return np.asarray(Rotation.from_matrix(R).as_euler("xyz"))


def test_rpy_closed_forms_match_scipy() -> None:
    from scipy.spatial.transform import Rotation
    rng = np.random.default_rng(11)
    rpy = rng.uniform(-math.pi, math.pi, (5000, 3))
    rpy[:, 1] /= 2
    R = Rotation.from_euler("xyz", rpy).as_matrix()
    np.testing.assert_allclose(spatial.matrix_from_rpy(rpy), R, rtol=0, atol=1e-15)
    np.testing.assert_allclose(spatial.rpy_from_matrix(R), _scipy_rpy(R), rtol=0, atol=1e-11)
    random = Rotation.random(2000, random_state=5).as_matrix()
    np.testing.assert_allclose(spatial.rpy_from_matrix(random), _scipy_rpy(random), rtol=0,
                               atol=1e-11)


def test_quaternions_match_scipy_with_w_never_negative() -> None:
    from scipy.spatial.transform import Rotation
    R = Rotation.random(20000, random_state=8)
    got = spatial.quaternion_from_matrix(R.as_matrix())
    want = R.as_quat()                      # x, y, z, w
    want = np.where(want[:, 3:] < 0, -want, want)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-15 * 4)
    assert np.all(got[:, 3] >= 0) and got.shape == (20000, 4)
    # half turns (w = 0: the sign is free, the axis is not) and the identity, batched
    axes = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0], [1, -1, 0], [0, 1, -1],
                     [1, -1, 1]], dtype=float)
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    half = Rotation.from_rotvec(math.pi * axes).as_matrix()
    q = spatial.quaternion_from_matrix(np.stack([half, half]))
    assert q.shape == (2, 7, 4)
    np.testing.assert_allclose(np.abs(np.einsum("ij,ij->i", q[0, :, :3], axes)), 1.0,
                               atol=1e-15 * 4)
    np.testing.assert_allclose(q[..., 3], 0.0, atol=1e-15 * 4)
    assert spatial.quaternion_from_matrix(np.eye(3)).tolist() == [0.0, 0.0, 0.0, 1.0]


@pytest.mark.parametrize("pitch", [math.pi / 2, -math.pi / 2])
def test_rpy_at_gimbal_lock_sets_yaw_to_zero_as_scipy(pitch: float) -> None:
    rng = np.random.default_rng(12)
    for roll, yaw in rng.uniform(-3, 3, (50, 2)):
        R = rz(yaw) @ ry(pitch) @ rx(roll)
        got = spatial.rpy_from_matrix(R)
        np.testing.assert_allclose(got, _scipy_rpy(R), atol=1e-9)
        assert got[2] == 0.0
        np.testing.assert_allclose(spatial.matrix_from_rpy(got), R, atol=1e-12)


def test_rotation_angle_matches_scipy_also_near_zero_and_pi() -> None:
    from scipy.spatial.transform import Rotation
    a = Rotation.random(50, random_state=7)
    axis = [0.6, 0.0, 0.8]
    for delta in (Rotation.random(50, random_state=8),
                  Rotation.from_rotvec(np.outer(np.logspace(-12, 0, 50), axis)),
                  Rotation.from_rotvec(np.outer(math.pi - np.logspace(-8, -1, 50), axis))):
        got = spatial.rotation_angle(a.as_matrix(), (a * delta).as_matrix())
        np.testing.assert_allclose(got, delta.magnitude(), rtol=1e-9, atol=1e-14)

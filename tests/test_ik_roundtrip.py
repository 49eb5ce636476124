"""Closed-form IK: FK∘IK round trips on every branch, the branch bookkeeping, the nearest
choice, the reduced-DOF arms' orientation handling and the meaning of the elbow labels.

Errors are measured here independently of armlab: position as a Euclidean distance,
rotation as scipy's ``Rotation.from_matrix(Ra.T @ Rb).magnitude()``.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import armlab
from armlab_testutils import (
    ARMS,
    BRANCH_COUNT,
    get_robot,
    joint_distance,
    position_error,
    random_q,
    revolute_mask,
    rot_z,
    rotation_error,
    write_user_puma,
)

N_TARGETS = 10_000
POS_TOL = 1e-9    # m
ROT_TOL = 1e-9    # rad
Q_TOL = 1e-8      # rad or m, joint-space match of the original configuration

EXPECTED_BRANCHES = {
    "scara": ("right", "left"),
    "anthropomorphic": ("front/up", "front/down", "back/up", "back/down"),
    "puma": tuple(f"{s}/{e}/{w}" for s in ("front", "back") for e in ("up", "down")
                  for w in ("noflip", "flip")),
}


@pytest.fixture(scope="module", params=ARMS)
def robot(request: pytest.FixtureRequest) -> armlab.Robot:
    return get_robot(request.param)


@pytest.fixture(scope="module", params=("scara", "anthropomorphic"))
def reduced_robot(request: pytest.FixtureRequest) -> armlab.Robot:
    return get_robot(request.param)


@pytest.fixture(scope="module")
def roundtrip(robot: armlab.Robot) -> tuple[armlab.Robot, np.ndarray, np.ndarray,
                                             armlab.IKSolutions]:
    """10,000 in-limit configurations, their poses and every IK branch of each pose."""
    rng = np.random.default_rng(1000 + armlab.SHIPPED_ROBOTS.index(robot.name))
    q = random_q(robot, rng, N_TARGETS)
    T = robot.fk(q)
    return robot, q, T, robot.ik(T, all=True)


def _branch_poses(robot: armlab.Robot, sol: armlab.IKSolutions) -> np.ndarray:
    """FK of every branch (N, K, 4, 4); NaN rows stay NaN (fk of 0 substituted)."""
    q = np.where(np.isnan(sol.q), 0.0, sol.q)
    return robot.fk(q)


# ------------------------------------------------------------------ batched round trip


def test_batched_result_shapes(roundtrip) -> None:
    robot, _q, _T, sol = roundtrip
    K = BRANCH_COUNT[robot.name]
    assert sol.batched
    assert sol.branches == EXPECTED_BRANCHES[robot.name]
    assert sol.q.shape == (N_TARGETS, K, robot.n)
    for attr in ("valid", "within_limits", "orientation_error", "singular"):
        assert getattr(sol, attr).shape == (N_TARGETS, K), attr
    assert sol.valid.dtype == bool and sol.within_limits.dtype == bool
    assert sol.status.shape == (N_TARGETS,)
    np.testing.assert_array_equal(sol.status, 0)
    assert len(sol) == N_TARGETS


def test_every_valid_branch_reproduces_the_target(roundtrip) -> None:
    robot, _q, T, sol = roundtrip
    reached = _branch_poses(robot, sol)
    target = np.broadcast_to(T[:, None], reached.shape)
    v = sol.valid
    assert v.sum() > 0.9 * v.size
    pos = position_error(reached[v], target[v])
    rot = rotation_error(reached[v][:, :3, :3], target[v][:, :3, :3])
    assert pos.max() < POS_TOL, f"worst position error {pos.max():.3e} m"
    assert rot.max() < ROT_TOL, f"worst rotation error {rot.max():.3e} rad"
    # an exact target: nothing of the orientation is left unhonoured
    assert np.nanmax(sol.orientation_error[v]) < ROT_TOL


def test_original_configuration_is_among_the_solutions(roundtrip) -> None:
    robot, q, _T, sol = roundtrip
    d = joint_distance(robot, sol.q, q[:, None, :])        # (N, K), NaN for invalid rows
    d = np.where(sol.valid, d, np.inf)
    best = d.min(axis=1)
    assert best.max() < Q_TOL, f"worst {best.max():.3e}, at target {int(best.argmax())}"
    # and the matching branch is flagged within limits (the original q is)
    match = d.argmin(axis=1)
    assert np.all(sol.within_limits[np.arange(N_TARGETS), match])


def test_every_branch_label_is_valid_for_most_targets(roundtrip) -> None:
    _robot, _q, _T, sol = roundtrip
    frac = sol.valid.mean(axis=0)
    assert np.all(frac > 0.9), dict(zip(sol.branches, frac, strict=True))
    # and each label is within limits for a fair share of them
    assert np.all(sol.within_limits.mean(axis=0) > 0.3)


def test_within_limits_flag_agrees_with_the_limits(roundtrip) -> None:
    robot, _q, _T, sol = roundtrip
    v = sol.valid
    qv = sol.q[v]
    lo, hi = robot.lower, robot.upper
    margin = np.minimum(qv - lo, hi - qv).min(axis=-1)      # < 0: outside
    clear = np.abs(margin) > 1e-9                          # not on a limit
    np.testing.assert_array_equal(sol.within_limits[v][clear], margin[clear] > 0)
    np.testing.assert_array_equal(robot.within_limits(qv)[clear], margin[clear] > 0)
    assert not np.any(sol.within_limits[~v])


def test_revolute_solutions_are_wrapped(roundtrip) -> None:
    """Revolute joint values come out in (-π, π] (the limits are narrower than 2π)."""
    robot, _q, _T, sol = roundtrip
    rev = revolute_mask(robot)
    vals = sol.q[sol.valid][:, rev]
    assert np.all(vals > -math.pi - 1e-12) and np.all(vals <= math.pi + 1e-12)


def test_invalid_targets_give_nan_rows() -> None:
    """In a batch, unreachable targets do not raise with all=True: their rows are NaN,
    not valid, not within limits, with the reach status set."""
    for name in ARMS:
        robot = get_robot(name)
        rng = np.random.default_rng(7)
        q = random_q(robot, rng, 6)
        T = robot.fk(q)
        T[2, :3, 3] += [3.0, 0.0, 0.0]                 # 3 m away: beyond reach
        T[4, :3, 3] += [0.0, -2.0, 1.0]
        sol = robot.ik(T, all=True)
        for k in (2, 4):
            assert sol.status[k] == 1
            assert not sol.valid[k].any()
            assert not sol.within_limits[k].any()
            assert np.all(np.isnan(sol.q[k]))
        for k in (0, 1, 3, 5):
            assert sol.status[k] == 0
            assert sol.valid[k].all()
            assert not np.isnan(sol.q[k]).any()


def test_inside_inner_limit_status_in_a_batch() -> None:
    puma = get_robot("puma")
    l1, l4 = puma.model.parameters["l1"], puma.model.parameters["l4"]
    T = np.stack([puma.fk(puma.home)] * 3)
    # tool straight up, wrist centre 20 mm beside and above the shoulder
    T[1] = np.eye(4)
    T[1, :3, 3] = [0.02, 0.0, l1 + 0.02 + l4]
    sol = puma.ik(T, all=True)
    assert list(sol.status) == [0, 2, 0]
    assert np.all(np.isnan(sol.q[1])) and not sol.valid[1].any()


# ------------------------------------------------------------------ single target


def test_single_target_all_returns_k_by_n(robot: armlab.Robot) -> None:
    rng = np.random.default_rng(11)
    for q in random_q(robot, rng, 20):
        T = robot.fk(q)
        sol = robot.ik(T, all=True)
        assert not sol.batched
        k = len(sol.branches)
        assert k == BRANCH_COUNT[robot.name]       # generic targets: every branch exists
        assert sol.q.shape == (k, robot.n)
        assert len(sol) == k
        for attr in ("valid", "within_limits", "orientation_error", "singular"):
            assert getattr(sol, attr).shape == (k,)
        assert sol.valid.all()
        reached = robot.fk(sol.q)
        assert position_error(reached, T).max() < POS_TOL
        assert rotation_error(reached[:, :3, :3], T[:3, :3]).max() < ROT_TOL
        assert joint_distance(robot, sol.q, q).min() < Q_TOL


def test_single_and_batched_agree(roundtrip) -> None:
    robot, _q, T, sol = roundtrip
    for k in (0, 1, 2, 3, 4999, N_TARGETS - 1):
        single = robot.ik(T[k], all=True)
        np.testing.assert_allclose(single.q, sol.q[k][sol.valid[k]], rtol=0, atol=1e-12)
        assert single.branches == tuple(b for b, ok in zip(sol.branches, sol.valid[k],
                                                           strict=True) if ok)


# ------------------------------------------------------------------ nearest choice


def _brute_nearest(robot: armlab.Robot, sol: armlab.IKSolutions, q0: np.ndarray
                   ) -> np.ndarray:
    """argmin over the in-limit rows of Σ((q − q0)/range)² for the first len(q0) targets
    of a batched solution (N, K, n) -> (N, n)."""
    n = len(q0)
    qs, within = sol.q[:n], sol.within_limits[:n]
    span = robot.upper - robot.lower
    cost = np.sum(((qs - q0[:, None, :]) / span) ** 2, axis=-1)
    cost = np.where(within, cost, np.inf)
    assert np.all(np.isfinite(cost.min(axis=1)))
    return qs[np.arange(n), cost.argmin(axis=1)]


def test_nearest_matches_brute_force(roundtrip) -> None:
    robot, _q, T, sol = roundtrip
    rng = np.random.default_rng(12)
    n = 3000
    q0 = random_q(robot, rng, n)
    expected = _brute_nearest(robot, sol, q0)
    got = robot.ik(T[:n], q_near=q0)
    assert got.shape == (n, robot.n)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)
    # one common q_near for the whole batch
    common = random_q(robot, rng, ())
    got = robot.ik(T[:n], q_near=common)
    np.testing.assert_allclose(got, _brute_nearest(robot, sol, np.tile(common, (n, 1))),
                               rtol=0, atol=1e-12)
    # single targets
    for k in range(0, 200, 7):
        single = robot.ik(T[k], q_near=q0[k])
        assert single.shape == (robot.n,)
        np.testing.assert_allclose(single, expected[k], rtol=0, atol=1e-12)


def test_nearest_to_the_original_is_the_original(roundtrip) -> None:
    robot, q, T, _sol = roundtrip
    got = robot.ik(T, q_near=q)
    d = joint_distance(robot, got, q)
    assert d.max() < Q_TOL
    assert position_error(robot.fk(got), T).max() < POS_TOL


def test_default_q_near_is_home(roundtrip) -> None:
    robot, _q, T, sol = roundtrip
    n = 2000
    default = robot.ik(T[:n])
    np.testing.assert_array_equal(default, robot.ik(T[:n], q_near=robot.home))
    np.testing.assert_allclose(default, _brute_nearest(robot, sol, np.tile(robot.home, (n, 1))),
                               rtol=0, atol=1e-12)
    np.testing.assert_array_equal(robot.ik(T[0]), default[0])


def test_nearest_solution_is_within_limits(roundtrip) -> None:
    robot, _q, T, _sol = roundtrip
    rng = np.random.default_rng(13)
    got = robot.ik(T[:2000], q_near=rng.uniform(-4, 4, (2000, robot.n)))
    assert robot.within_limits(got).all()


# ------------------------------------------------------------------ reduced-DOF arms


@pytest.fixture(scope="module")
def free_orientation(reduced_robot: armlab.Robot):
    """Reachable positions with arbitrary random orientations, and every branch."""
    robot = reduced_robot
    rng = np.random.default_rng(2000 + len(robot.name))
    N = 3000
    T = robot.fk(random_q(robot, rng, N))
    T[:, :3, :3] = Rotation.random(N, random_state=int(rng.integers(1 << 30))).as_matrix()
    sol = robot.ik(T, all=True)
    keep = sol.status == 0                        # the wrist point may move out of reach
    assert keep.sum() > 300
    T = T[keep]
    sol = robot.ik(T, all=True)
    assert np.all(sol.status == 0)
    return robot, T, sol


def test_free_orientation_position_exact(free_orientation) -> None:
    robot, T, sol = free_orientation
    reached = _branch_poses(robot, sol)[sol.valid]
    target = np.broadcast_to(T[:, None], (*sol.valid.shape, 4, 4))[sol.valid]
    assert position_error(reached, target).max() < POS_TOL


def test_free_orientation_error_is_reported_exactly(free_orientation) -> None:
    robot, T, sol = free_orientation
    reached = _branch_poses(robot, sol)[sol.valid]
    target = np.broadcast_to(T[:, None], (*sol.valid.shape, 4, 4))[sol.valid]
    actual = rotation_error(reached[:, :3, :3], target[:, :3, :3])
    reported = sol.orientation_error[sol.valid]
    np.testing.assert_allclose(reported, actual, rtol=0, atol=1e-9)
    assert np.median(reported) > 0.1      # random orientations are mostly not reachable


@pytest.mark.slow
def test_free_orientation_error_is_minimal_over_the_roll(free_orientation) -> None:
    """No rotation of the reached pose about its own tool z axis comes closer."""
    robot, T, sol = free_orientation
    reached = _branch_poses(robot, sol)[sol.valid][:600]
    target = np.broadcast_to(T[:, None], (*sol.valid.shape, 4, 4))[sol.valid][:600]
    best = rotation_error(reached[:, :3, :3], target[:, :3, :3])
    rolls = np.linspace(-math.pi, math.pi, 360, endpoint=False) + 0.37 * math.pi / 180
    rolled = reached[:, None, :3, :3] @ rot_z(rolls)[None]            # (M, 360, 3, 3)
    angles = rotation_error(rolled, target[:, None, :3, :3])
    assert np.all(angles.min(axis=1) >= best - 1e-12)


def test_anthropomorphic_approach_is_the_projection() -> None:
    """The reached approach axis is the requested one projected onto the vertical plane
    through the base axis and the target point, normalised."""
    robot = get_robot("anthropomorphic")
    rng = np.random.default_rng(14)
    N = 3000
    T = robot.fk(random_q(robot, rng, N))
    T[:, :3, :3] = Rotation.random(N, random_state=15).as_matrix()
    sol = robot.ik(T, all=True)
    reached = _branch_poses(robot, sol)
    p = T[:, :3, 3]
    normal = np.stack([-p[:, 1], p[:, 0], np.zeros(N)], axis=-1)
    normal /= np.linalg.norm(normal, axis=-1, keepdims=True)
    a = T[:, :3, 2]
    proj = a - np.sum(a * normal, axis=-1, keepdims=True) * normal
    norm = np.linalg.norm(proj, axis=-1)
    proj /= norm[:, None]
    ok = sol.valid & (norm[:, None] > 1e-3)
    assert ok.sum() > 1000
    got = reached[..., :3, 2][ok]
    want = np.broadcast_to(proj[:, None], (*sol.valid.shape, 3))[ok]
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)


def test_orientation_warning_for_unreachable_orientation(free_orientation) -> None:
    robot, T, sol = free_orientation
    # targets with a branch within limits, so the nearest IK succeeds
    rows = np.flatnonzero(sol.within_limits.any(axis=1))[:5]
    assert rows.size == 5
    for k in rows:
        with pytest.warns(armlab.OrientationWarning, match="cannot take the requested "
                                                           "orientation") as record:
            q = robot.ik(T[k])
        chosen = robot.ik(T[k], all=True)
        err = chosen.orientation_error[np.argmin(joint_distance(robot, chosen.q, q))]
        assert f"{math.degrees(err):.3f}°" in str(record[0].message)
        assert position_error(robot.fk(q), T[k]) < POS_TOL
    # batched nearest: one warning for the batch
    with pytest.warns(armlab.OrientationWarning):
        robot.ik(T[rows])


def test_no_orientation_warning_for_exact_targets(robot: armlab.Robot) -> None:
    rng = np.random.default_rng(16)
    q = random_q(robot, rng, 200)
    T = robot.fk(q)
    with warnings.catch_warnings():
        warnings.simplefilter("error", armlab.OrientationWarning)
        robot.ik(T, q_near=q)
        for k in range(20):
            robot.ik(T[k], q_near=q[k])
            robot.ik(T[k])


def test_automatic_orientation_targets_are_exact(robot: armlab.Robot) -> None:
    """``robot.target(xyz)`` (automatic orientation) is always an honourable pose."""
    rng = np.random.default_rng(17)
    T = robot.fk(random_q(robot, rng, 500))
    auto = robot.target(T[:, :3, 3])
    assert auto.shape == (500, 4, 4)
    sol = robot.ik(auto, all=True)
    v = sol.valid
    assert np.nanmax(sol.orientation_error[v]) < ROT_TOL
    reached = _branch_poses(robot, sol)[v]
    target = np.broadcast_to(auto[:, None], (*v.shape, 4, 4))[v]
    assert position_error(reached, target).max() < POS_TOL
    assert rotation_error(reached[:, :3, :3], target[:, :3, :3]).max() < ROT_TOL


# ------------------------------------------------------------------ elbow labels


@pytest.mark.parametrize("name, wrist_frame", [("puma", 4), ("anthropomorphic", 3)])
def test_elbow_up_lies_above_the_shoulder_wrist_line(name: str, wrist_frame: int) -> None:
    """"up" branches put the elbow (frame 2 origin) above the line from the shoulder
    (frame 1 origin) to the wrist point, in the vertical plane of the arm; "down" below."""
    robot = get_robot(name)
    rng = np.random.default_rng(18)
    N = 3000
    T = robot.fk(random_q(robot, rng, N))
    sol = robot.ik(T, all=True)
    K = len(sol.branches)
    frames = robot.fk(np.where(sol.valid[..., None], sol.q, 0.0), frames=True)
    S = frames[..., 1, :3, 3]
    E = frames[..., 2, :3, 3]
    W = frames[..., wrist_frame, :3, 3]
    # the three points and the base axis share one vertical plane
    u = (W - S) / np.linalg.norm(W - S, axis=-1, keepdims=True)
    up = np.array([0.0, 0.0, 1.0]) - u[..., 2:3] * u          # 'up', normal to the line
    up_norm = np.linalg.norm(up, axis=-1)
    rel = E - S
    off_line = np.linalg.norm(rel - np.sum(rel * u, axis=-1, keepdims=True) * u, axis=-1)
    height = np.sum(rel * up, axis=-1) / np.maximum(up_norm, 1e-300)
    usable = sol.valid & (up_norm > 0.1) & (off_line > 2e-3)
    for b, label in enumerate(sol.branches):
        m = usable[:, b]
        assert m.sum() > 0.5 * N, label
        if "/up" in label:
            assert np.all(height[m, b] > 0), label
        else:
            assert "/down" in label
            assert np.all(height[m, b] < 0), label
    assert BRANCH_COUNT[name] == K


@pytest.mark.parametrize("name, wrist_frame, sign", [("puma", 4, 1.0),
                                                      ("anthropomorphic", 3, -1.0)])
def test_front_shoulder_is_the_documents_theta1(name: str, wrist_frame: int,
                                                sign: float) -> None:
    """"front" is the document's branch: PUMA θ1 = atan2(Pm_y, Pm_x), anthropomorphic
    θ1 = atan2(−Pm_y, −Pm_x); "back" is θ1 + π."""
    robot = get_robot(name)
    rng = np.random.default_rng(19)
    T = robot.fk(random_q(robot, rng, 2000))
    sol = robot.ik(T, all=True)
    W = robot.fk(sol.q[:, 0], frames=True)[:, wrist_frame, :3, 3]
    rho = np.hypot(W[:, 0], W[:, 1])
    theta1 = np.arctan2(sign * W[:, 1], sign * W[:, 0])
    ok = rho > 1e-3
    for b, label in enumerate(sol.branches):
        want = theta1 if label.startswith("front") else theta1 + math.pi
        d = np.abs(np.angle(np.exp(1j * (sol.q[ok, b, 0] - want[ok]))))
        assert d.max() < 1e-9, label


# ------------------------------------------------------------------ user model


def test_roundtrip_with_base_and_tool(tmp_path) -> None:
    robot = armlab.load_robot(write_user_puma(tmp_path))
    rng = np.random.default_rng(20)
    q = random_q(robot, rng, 2000)
    T = robot.fk(q)
    sol = robot.ik(T, all=True)
    reached = _branch_poses(robot, sol)[sol.valid]
    target = np.broadcast_to(T[:, None], (*sol.valid.shape, 4, 4))[sol.valid]
    assert sol.valid.mean() > 0.9
    assert position_error(reached, target).max() < POS_TOL
    assert rotation_error(reached[:, :3, :3], target[:, :3, :3]).max() < ROT_TOL
    assert joint_distance(robot, robot.ik(T, q_near=q), q).max() < Q_TOL

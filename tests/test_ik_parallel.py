"""The "ur" closed-form family (6R, three parallel axes) on the Toolbox's UR3, UR5, UR10.

Judged by :func:`ik_testutils.check_solution_sets` on 1,000 random configurations per arm;
the solution set's completeness by the Toolbox's numeric ``ik_LM`` started from many
seeds (every solution it finds is among ours); the edge cases (a joint at its limit, the
shoulder, elbow and wrist singularities, near-singular wrists) found again or flagged
with the free joint kept at ``q_near``; and a variant with every sign, offset and the
optional lengths the family accepts.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from armlab.errors import InsideInnerLimitError, ModelError, OutOfReachError
from armlab.kinematics import kernels, solve_ik
from armlab.kinematics.fk import forward_kinematics
from armlab.kinematics.ik import family_of
from armlab.kinematics.singularity import singularity_report
from armlab.model import RobotModel
from armlab.model.robot import DHRow
from armlab.spatial import invert_transform
from ik_testutils import (
    FOUND_TOL,
    check_solution_sets,
    joint_distance,
    pose_errors,
    random_configurations,
)
from zoo_testutils import toolbox_robot, zoo_model

ARMS = ("UR3", "UR5", "UR10")
N_RANDOM = 1_000


@pytest.fixture(scope="module", params=ARMS)
def arm(request: pytest.FixtureRequest) -> RobotModel:
    pytest.importorskip("roboticstoolbox")
    return zoo_model(request.param)


def _phi_to_q(model: RobotModel, phi: np.ndarray) -> np.ndarray:
    """Joint values of DH angles φ (…, 6): q = (φ − offset)/sign, wrapped into (−π, π]."""
    dh = model.dh_table
    q = (phi - dh.offset) * dh.sign
    return np.angle(np.exp(1j * q))


def _q_to_phi(model: RobotModel, q: np.ndarray) -> np.ndarray:
    dh = model.dh_table
    return dh.sign * q + dh.offset


def test_the_zoo_ur_arms_get_the_family(arm: RobotModel) -> None:
    assert family_of(arm) == "ur"


def test_random_targets_every_solution_exact_and_generator_found(arm: RobotModel) -> None:
    q = random_configurations(arm, N_RANDOM, seed=151)
    judged = check_solution_sets(arm, q)
    assert judged.count.max() == 8
    # most random targets have all 8 solutions (the rest: a planar arm out of reach)
    assert np.mean(judged.count == 8) > 0.6
    # the 8 are distinct configurations
    s = judged.solutions
    full = np.flatnonzero(judged.count == 8)[:200]
    for k in full:
        d = joint_distance(arm, s.q[k][:, None], s.q[k][None, :]).max(axis=-1)
        assert np.all(d[~np.eye(8, dtype=bool)] > 1e-6), k


def test_no_numeric_solution_outside_the_closed_form_set(arm: RobotModel) -> None:
    """The Toolbox's ik_LM from 40 random seeds per target finds nothing we miss."""
    robot = toolbox_robot(arm.name)
    q = random_configurations(arm, 30, seed=152)
    T = forward_kinematics(arm, q)
    T0 = np.linalg.inv(arm.base) @ T @ np.linalg.inv(arm.tool)
    s = solve_ik(arm, T, all=True)
    rng = np.random.default_rng(153)
    found = 0
    for k in range(len(q)):
        assert np.allclose(robot.fkine(q[k]).A, T0[k], atol=1e-12)
        ours = s.q[k][s.valid[k]]
        for _ in range(40):
            lm = robot.ik_LM(T0[k], q0=rng.uniform(-np.pi, np.pi, 6), slimit=1,
                             ilimit=100, tol=1e-14, joint_limits=False)
            if not lm.success:
                continue
            found += 1
            distance = joint_distance(arm, ours, np.broadcast_to(lm.q, ours.shape))
            # ik_LM stops at its residual: its joints are within ~1e-6 of a solution, which
            # the distinct solutions (tenths of a radian apart) tell apart
            assert distance.max(axis=-1).min() < 1e-4, (k, lm.q.tolist())
    assert found > 300


def test_a_joint_at_each_limit_is_found_again(arm: RobotModel) -> None:
    q = random_configurations(arm, 12, seed=154)
    for i in range(6):
        q[2 * i, i] = arm.lower[i]
        q[2 * i + 1, i] = arm.upper[i]
    judged = check_solution_sets(arm, q)
    assert np.all(judged.found | judged.singular)   # θ5 = ±180° is the wrist singularity
    T = forward_kinematics(arm, q)
    nearest = solve_ik(arm, T, q_near=q)   # θ3 = ±180° folds the elbow: ill-conditioned
    assert joint_distance(arm, nearest, q).max() < FOUND_TOL


@pytest.mark.parametrize("phi5", [0.0, math.pi])
def test_wrist_singularity_keeps_theta6_at_q_near(arm: RobotModel, phi5: float) -> None:
    """θ6 is q_near's where the planar arm then reaches the wrist-1 point; where it does
    not, θ6 moves just far enough, so that branch's elbow is at its stretch or fold."""
    phi = _q_to_phi(arm, random_configurations(arm, 100, seed=155))
    phi[:, 4] = phi5
    q = _phi_to_q(arm, phi)
    judged = check_solution_sets(arm, q)
    assert judged.singular.all()
    T = forward_kinematics(arm, q)
    at_q = solve_ik(arm, T, q_near=q)   # q_near = the generating configuration: found
    assert joint_distance(arm, at_q, q).max() < FOUND_TOL
    q_near = random_configurations(arm, 100, seed=156)
    s = solve_ik(arm, T, all=True, q_near=q_near)
    moved = np.abs(np.angle(np.exp(1j * (s.q[..., 5] - q_near[:, None, 5])))) > 1e-12
    phi_s = _q_to_phi(arm, np.where(s.valid[..., None], s.q, 0.0))
    at_wrist = s.valid & (np.abs(np.sin(phi_s[..., 4])) < 1e-10)   # (the other shoulder
    assert at_wrist.sum() >= 2 * len(q)                            # branch is not singular)
    assert np.mean(~moved[at_wrist]) > 0.3
    assert np.all(np.abs(np.sin(phi_s[..., 2]))[at_wrist & moved] < 1e-6)
    position, rotation = pose_errors(arm, np.where(s.valid[..., None], s.q, 0.0), T[:, None])
    assert np.where(s.valid, position, 0).max() < 1e-9
    assert np.where(s.valid, rotation, 0).max() < 1e-9


# (θ5 within 1e-9 of its ±180° limit would be put on it: the limits' rule)
@pytest.mark.parametrize("phi5", [1e-12, 1e-10, -1e-9, 1e-8, 1e-6, math.pi - 1e-8])
def test_near_the_wrist_singularity_every_solution_stays_exact(arm: RobotModel,
                                                               phi5: float) -> None:
    phi = _q_to_phi(arm, random_configurations(arm, 200, seed=157))
    phi[:, 4] = phi5
    check_solution_sets(arm, _phi_to_q(arm, _q_to_phi(arm, _phi_to_q(arm, phi))))


@pytest.mark.parametrize("phi3", [0.0, math.pi, 1e-9, -1e-7])
def test_stretched_or_folded_elbow_is_found_or_flagged(arm: RobotModel, phi3: float) -> None:
    phi = _q_to_phi(arm, random_configurations(arm, 200, seed=158))
    phi[:, 2] = phi3
    q = _phi_to_q(arm, phi)
    judged = check_solution_sets(arm, q)
    assert np.all(judged.found | judged.singular)
    if phi3 in (0.0, math.pi):
        assert judged.singular.mean() > 0.9   # the exact fold is flagged (rounding aside)
    report = singularity_report(arm, q[0])
    assert {c.name: c.singular for c in report.conditions}["elbow"]


def _shoulder_singular(model: RobotModel, seed: int, count: int) -> np.ndarray:
    """Configurations with the wrist-2 point in the plane of axes 1 and 2 (θ4 solved by
    bisection on the report's signed measure)."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < count:
        q = random_configurations(model, 1, seed=int(rng.integers(1 << 30)))[0]
        grid = np.linspace(-np.pi, np.pi, 73)
        values = [_along_x1(model, q, v) for v in grid]
        change = [i for i in range(72) if values[i] * values[i + 1] < 0]
        if not change:
            continue
        lo, hi = grid[change[0]], grid[change[0] + 1]
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if _along_x1(model, q, lo) * _along_x1(model, q, mid) <= 0:
                hi = mid
            else:
                lo = mid
        q[3] = 0.5 * (lo + hi)
        out.append(q)
    return np.array(out)


def _along_x1(model: RobotModel, q: np.ndarray, q4: float) -> float:
    """x1 coordinate of frame 5's origin in frame 1 with θ4 = q4, by the DH transforms
    written out."""
    phi = _q_to_phi(model, np.concatenate([q[:3], [q4], q[4:]]))
    frames = [np.eye(4)]
    for i, joint in enumerate(model.joints):
        frames.append(frames[-1] @ _dh(joint.dh.d, phi[i], joint.dh.a, joint.dh.alpha))
    return float((invert_transform(frames[1]) @ np.append(frames[5][:3, 3], 1.0))[0])


def _dh(d: float, theta: float, a: float, alpha: float) -> np.ndarray:
    ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    return np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st],
                     [0, sa, ca, d], [0, 0, 0, 1]])


def test_shoulder_singularity_is_flagged_and_exact(arm: RobotModel) -> None:
    q = _shoulder_singular(arm, 159, 40)
    judged = check_solution_sets(arm, q)
    assert judged.singular.all()
    assert all({c.name: c.singular for c in singularity_report(arm, row).conditions}
               ["shoulder"] for row in q)


def _variant(base: RobotModel, **rows: tuple[float, float, float]) -> RobotModel:
    """The UR5 with other DH rows (d, a, α per ``j<i>``), negative joint signs on joints 2
    and 5, θ offsets on every joint, a rotated base and a tool."""
    joints = []
    offsets = (0.3, -1.0, 0.5, 2.0, -0.7, 1.1)
    for i, joint in enumerate(base.joints):
        d, a, alpha = rows.get(f"j{i + 1}", (joint.dh.d, joint.dh.a, joint.dh.alpha))
        joints.append(dataclasses.replace(joint, dh=DHRow(d, 0.0, a, alpha),
                                          sign=-1.0 if i in (1, 4) else 1.0,
                                          offset=offsets[i]))
    T_base = np.eye(4)
    T_base[:3, :3] = _dh(0, 0.4, 0, 0.3)[:3, :3]
    T_base[:3, 3] = (0.1, -0.2, 0.3)
    T_tool = np.eye(4)
    T_tool[:3, 3] = (0.01, 0.02, 0.05)
    return dataclasses.replace(base, name=f"{base.name}-variant", joints=tuple(joints),
                               base=T_base, tool=T_tool)


VARIANTS = {
    # every twist sign flipped, α2 = 180°, shoulder offset a1, d2, d3, row 6's a6 and α6
    "signs": dict(j1=(0.09, 0.05, -math.pi / 2), j2=(0.02, -0.425, math.pi),
                  j3=(-0.01, 0.39, 0.0), j4=(0.11, 0.0, -math.pi / 2),
                  j5=(0.095, 0.0, math.pi / 2), j6=(0.08, 0.03, math.radians(30))),
    # D = d2 + σ2·d3 + σ·d4 = 0: the wrist-2 point can reach the first axis (θ1 free)
    "no offset": dict(j4=(0.0, 0.0, math.pi / 2), j3=(0.0, -0.39225, math.pi)),
}


@pytest.fixture(scope="module", params=list(VARIANTS))
def variant(request: pytest.FixtureRequest) -> RobotModel:
    pytest.importorskip("roboticstoolbox")
    return _variant(zoo_model("UR5"), **VARIANTS[request.param])


def test_variants_with_any_signs_and_offsets(variant: RobotModel) -> None:
    assert family_of(variant) == "ur"
    judged = check_solution_sets(variant, random_configurations(variant, N_RANDOM, 160))
    assert np.mean(judged.count == 8) > 0.5
    check_solution_sets(variant, _shoulder_singular(variant, 161, 20))
    phi = _q_to_phi(variant, random_configurations(variant, 50, seed=162))
    phi[:, 4] = 0.0
    phi[:, 2] = 0.0
    check_solution_sets(variant, _phi_to_q(variant, phi))


def test_the_first_axis_through_the_wrist_keeps_theta1_at_q_near() -> None:
    pytest.importorskip("roboticstoolbox")
    model = _variant(zoo_model("UR5"), **VARIANTS["no offset"])
    q = _shoulder_singular(model, 163, 20)
    q_near = random_configurations(model, 20, seed=164)
    s = solve_ik(model, forward_kinematics(model, q), all=True, q_near=q_near)
    assert (s.singular | ~s.valid).all()
    front = s.q[:, 0, 0]   # "front/up/noflip": θ1 is q_near's
    assert np.abs(np.angle(np.exp(1j * (front - q_near[:, 0])))).max() < 1e-12
    check_solution_sets(model, q)


def test_a_table_of_another_shape_is_not_this_family(arm: RobotModel) -> None:
    joints = list(arm.joints)
    joints[2] = dataclasses.replace(joints[2], dh=dataclasses.replace(joints[2].dh,
                                                                      alpha=math.pi / 2))
    other = dataclasses.replace(arm, joints=tuple(joints), ik_family="ur")
    with pytest.raises(ModelError, match=r"joints\[2\]\.dh\.alpha.*180"):
        family_of(other)
    assert family_of(dataclasses.replace(other, ik_family="auto")) != "ur"


def test_unreachable_targets_say_why(arm: RobotModel) -> None:
    T = forward_kinematics(arm, arm.home)
    far = T.copy()
    far[:3, 3] *= 10.0
    with pytest.raises(OutOfReachError, match="wrist point"):
        solve_ik(arm, far)
    inside = np.eye(4)   # the wrist-2 point on the first axis: nearer it than |D|
    inside[:3, 3] = (0.0, 0.0, 0.3)
    with pytest.raises(InsideInnerLimitError, match="wrist point"):
        solve_ik(arm, arm.base @ inside @ np.linalg.inv(arm.tool))


def test_python_backend_equals_compiled(arm: RobotModel) -> None:
    q = random_configurations(arm, 20, seed=165)
    T = forward_kinematics(arm, q)
    compiled = solve_ik(arm, T, all=True)
    with kernels.backend("python"):
        interpreted = solve_ik(arm, T, all=True)
    assert np.array_equal(compiled.valid, interpreted.valid)
    assert np.allclose(np.nan_to_num(compiled.q), np.nan_to_num(interpreted.q), atol=1e-12)


def test_armlab_info_names_the_family(arm: RobotModel) -> None:
    from armlab.kinematics.ik import describe_family
    assert describe_family(arm) == "closed form: ur (up to 8 solutions; the whole pose)"

"""Closed-form IK of spherical-wrist arms with any offsets: the Robotics Toolbox's Puma 560
(its convention), IRB 140, KR 5 and Stanford arm, built from the Toolbox's DH zoo, and
the shipped PUMA.

Each is judged by :func:`ik_testutils.check_solution_sets` on random configurations and at
its singularities (stretched or folded elbow, wrist axes 4 and 6 aligned, the wrist
centre on the base axis or, with a shoulder offset, in the plane of the base axis and
joint 2's axis) and joint limits; the Puma 560's solution set is checked against the
Toolbox's own closed form, ``Puma560().ikine_a`` for each of its 8 configurations.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from numpy.typing import NDArray
from scipy.optimize import brentq

import armlab
from armlab.kinematics import solve_ik
from armlab.kinematics.fk import forward_kinematics
from armlab.kinematics.ik import family_of
from armlab.model import RobotModel, load_model
from ik_testutils import (
    check_solution_sets,
    joint_distance,
    pose_errors,
    random_configurations,
)

FloatArray = NDArray[np.float64]

SIX_R = ("puma", "Puma560", "IRB140", "KR5")
ARMS = (*SIX_R, "Stanford")
N = 1500
#: the issue's configuration: the shipped PUMA's elbow exactly stretched, its wrist aligned
STRETCHED = [-0.47923317576525726, -1.4285601102411214, 0, 2.61368002655987, 0,
             -1.3901013333951948]

_MODELS: dict[str, RobotModel] = {}


def arm(name: str) -> RobotModel:
    """The shipped PUMA ("puma") or a Toolbox zoo arm through armlab's converter."""
    if name not in _MODELS:
        if name == "puma":
            _MODELS[name] = load_model("puma")
        else:
            pytest.importorskip("roboticstoolbox")
            from zoo_testutils import zoo_model
            _MODELS[name] = zoo_model(name)
    return _MODELS[name]


def joint_of(model: RobotModel, i: int, phi: float) -> float:
    """The joint value whose DH angle (row i's total θ) is ``phi``."""
    dh = model.dh_table
    return float((phi - dh.offset[i]) / dh.sign[i])


def dh_angle(model: RobotModel, q: FloatArray, i: int) -> FloatArray:
    dh = model.dh_table
    return np.asarray(dh.sign[i] * q[..., i] + dh.offset[i])


def inside(model: RobotModel, q: FloatArray) -> NDArray[np.bool_]:
    return np.all((q >= model.lower) & (q <= model.upper), axis=-1)


def elbow_straight_angles(model: RobotModel) -> list[float]:
    """Joint 3's values (within its limits) that stretch or fold the elbow: upper arm and
    forearm (the elbow–wrist-centre vector) parallel, from the DH table directly."""
    dh = model.dh_table
    eps2 = math.cos(dh.alpha[1])
    forearm = math.atan2(-eps2 * dh.d[3] * math.sin(dh.alpha[2]), dh.a[2])
    out = []
    for straight in (0.0, math.pi, -math.pi):
        q3 = joint_of(model, 2, eps2 * (straight - forearm))
        for wrapped in (q3, q3 - 2 * math.pi, q3 + 2 * math.pi):
            if model.lower[2] <= wrapped <= model.upper[2]:
                out.append(wrapped)
    return out


def wrist_centres(model: RobotModel, q: FloatArray) -> FloatArray:
    """Wrist centres (..., 3): the origin of frame 4, in frame 0."""
    return np.asarray(forward_kinematics(model, q, frames=True)[..., 4, :3, 3])


def on_the_shoulder_singularity(model: RobotModel, q: FloatArray) -> FloatArray | None:
    """q with joint 2 moved so the wrist centre lies in the plane of the base axis and z1
    (its component along x1, from the base axis, zero); None when no joint 2 value within
    the limits does it."""
    def along_x1(q2: float) -> float:
        p = q.copy()
        p[1] = q2
        w = wrist_centres(model, p)
        c1, s1 = math.cos(dh_angle(model, p, 0)), math.sin(dh_angle(model, p, 0))
        return float(w[0] * c1 + w[1] * s1)
    grid = np.linspace(model.lower[1], model.upper[1], 41)
    values = [along_x1(g) for g in grid]
    for lo, hi, flo, fhi in zip(grid, grid[1:], values, values[1:], strict=False):
        if flo * fhi < 0:
            out = q.copy()
            out[1] = brentq(along_x1, lo, hi, xtol=1e-15, rtol=1e-15)
            return out
    return None


# ------------------------------------------------------------------ the family found


@pytest.mark.parametrize("name, family", [("puma", "puma"), ("Puma560", "puma"),
                                          ("IRB140", "puma"), ("KR5", "puma"),
                                          ("Stanford", "stanford")])
def test_the_family_is_found_from_the_dh_table(name: str, family: str) -> None:
    assert family_of(arm(name)) == family


def test_a_table_not_of_the_shape_names_the_row() -> None:
    """Forcing "puma" on the Stanford arm: its third joint is prismatic."""
    model = arm("Stanford")
    forced = dataclasses.replace(model, ik_family="puma")
    with pytest.raises(armlab.ModelError, match=r"joints\[2\]\.type.*expected revolute"):
        family_of(forced)


# ------------------------------------------------------------------ random configurations


@pytest.mark.parametrize("name", ARMS)
def test_random_configurations(name: str) -> None:
    model = arm(name)
    q = random_configurations(model, N, seed=151)
    judged = check_solution_sets(model, q)
    assert judged.count.max() == 8
    assert judged.solutions.valid.any(axis=0).all()     # every branch occurs


def test_the_puma560_has_eight_solutions_everywhere() -> None:
    """Its shoulder offset d3 keeps the wrist centre off the base axis, and its reach
    annulus is wide: every random target has all 8 branches."""
    judged = check_solution_sets(arm("Puma560"), random_configurations(arm("Puma560"), N,
                                                                       seed=152))
    assert np.all(judged.count == 8)


def test_every_toolbox_ikine_a_solution_is_among_ours() -> None:
    rtb = pytest.importorskip("roboticstoolbox")
    from roboticstoolbox.models.DH import Puma560
    puma = Puma560()
    model = arm("Puma560")
    q = random_configurations(model, 200, seed=153)
    configs = [a + b + c for a in "lr" for b in "ud" for c in "nf"]
    theirs = np.full((len(q), len(configs), 6), np.nan)
    for k, qk in enumerate(q):
        T = puma.fkine(qk)
        for c, config in enumerate(configs):
            solution = puma.ikine_a(T, config=config)
            if solution.success:
                theirs[k, c] = solution.q
    assert np.isfinite(theirs).all(axis=-1).mean() > 0.99
    assert rtb is not None
    ours = solve_ik(model, forward_kinematics(model, q), all=True)
    gap = joint_distance(model, theirs[:, :, None, :], ours.q[:, None, :, :]).max(axis=-1)
    gap = np.where(ours.valid[:, None, :], gap, np.inf).min(axis=-1)
    found = gap[np.isfinite(theirs).all(axis=-1)]
    assert found.max() < 1e-6, f"a Toolbox solution {found.max():.3g} from all of ours"
    # and their 8 configurations are 8 distinct solutions, as ours
    assert np.all(ours.valid.sum(axis=1) == 8)


# ------------------------------------------------------------------ singularities


def test_the_issues_stretched_elbow_is_found_again() -> None:
    """At an exactly stretched elbow the elbow angle came out as ±1.5e-8 rad, escaped the
    singularity flag and, the wrist aligned too, flipped θ4: refused or not found."""
    model = arm("puma")
    q = np.array([STRETCHED])
    judged = check_solution_sets(model, q)
    assert judged.solutions.singular[0][judged.solutions.valid[0]].all()
    chosen = solve_ik(model, forward_kinematics(model, q[0]), q_near=q[0])
    assert joint_distance(model, chosen, q[0]).max() < 1e-9


def test_stretched_elbow_and_aligned_wrist_targets_are_never_refused() -> None:
    """The shipped PUMA with θ3 = 0 (elbow stretched) and θ5 = 0: every target is solved
    near its own configuration (2.7 % were refused with JointLimitError)."""
    model = arm("puma")
    q = random_configurations(model, 1000, seed=154)
    q[:, 2] = 0.0
    q[:, 4] = 0.0
    assert check_solution_sets(model, q).singular.all()
    chosen = solve_ik(model, forward_kinematics(model, q), q_near=q)
    assert joint_distance(model, chosen, q).max() < 1e-9


@pytest.mark.parametrize("name", SIX_R)
def test_a_straight_elbow_is_flagged_and_found_again(name: str) -> None:
    model = arm(name)
    angles = elbow_straight_angles(model)
    assert angles, "no stretched or folded elbow within joint 3's limits"
    q = random_configurations(model, 300, seed=155)
    q[:, 2] = np.resize(angles, len(q))
    judged = check_solution_sets(model, q)
    assert judged.found.all() and judged.singular.all()


@pytest.mark.parametrize("name", ARMS)
def test_an_aligned_wrist_keeps_theta4_at_q_near(name: str) -> None:
    """θ5 = 0: axes 4 and 6 aligned, only θ4 + θ6 matters; θ4 is the free joint."""
    model = arm(name)
    q = random_configurations(model, 300, seed=156)
    q[:, 4] = joint_of(model, 4, 0.0)
    assert check_solution_sets(model, q).singular.all()
    T = forward_kinematics(model, q)
    assert joint_distance(model, solve_ik(model, T, q_near=q), q).max() < 1e-9
    near = q.copy()
    near[:, 3] = np.clip(q[:, 3] + 0.2, model.lower[3], model.upper[3])
    every = solve_ik(model, T, all=True, q_near=near)
    # every branch with the wrist aligned (the target's own shoulder and elbow, maybe
    # more) keeps θ4 at q_near's (the flipped wrist: + π)
    aligned = every.valid & every.singular
    assert np.all(aligned.sum(axis=1) >= 2)
    apart = np.angle(np.exp(2j * (every.q[..., 3] - near[:, None, 3]))) / 2
    assert np.abs(apart[aligned]).max() < 1e-12
    position, rotation = pose_errors(model, np.where(every.valid[..., None], every.q, 0.0),
                                     np.broadcast_to(T[:, None], (*every.valid.shape, 4, 4)))
    assert position[every.valid].max() < 1e-9 and rotation[every.valid].max() < 1e-9


@pytest.mark.parametrize("name", ARMS)
def test_the_shoulder_singularity_is_flagged_and_found_again(name: str) -> None:
    """The wrist centre in the plane of the base axis and z1: on the base axis when the
    shoulder has no offset along z1 (θ1 free, kept at q_near), else where the front and
    back shoulders meet."""
    model = arm(name)
    rng = np.random.default_rng(157)
    found = []
    for qk in random_configurations(model, 400, seed=158):
        moved = on_the_shoulder_singularity(model, qk)
        if moved is not None:
            found.append(moved)
        if len(found) == 30:
            break
    assert len(found) == 30
    q = np.array(found)
    assert check_solution_sets(model, q).singular.all()
    T = forward_kinematics(model, q)
    assert joint_distance(model, solve_ik(model, T, q_near=q), q).max() < 1e-9
    rho = np.hypot(*wrist_centres(model, q)[:, :2].T)
    if rho.max() < 1e-9:        # on the base axis: θ1 is free
        near = q.copy()
        near[:, 0] = np.clip(q[:, 0] + rng.uniform(-0.5, 0.5, len(q)), model.lower[0],
                             model.upper[0])
        every = solve_ik(model, T, all=True, q_near=near)
        # the front shoulder at q_near's θ1, the back one at θ1 + π
        apart = np.angle(np.exp(2j * (every.q[..., 0] - near[:, None, 0]))) / 2
        assert np.abs(apart[every.valid]).max() < 1e-12


@pytest.mark.parametrize("name", ARMS)
def test_configurations_at_joint_limits_are_found_again(name: str) -> None:
    model = arm(name)
    rng = np.random.default_rng(159)
    q = random_configurations(model, 600, seed=160)
    rows = np.arange(len(q))
    for _ in range(2):
        joint = rng.integers(0, model.n, len(q))
        q[rows, joint] = np.where(rng.random(len(q)) < 0.5, model.lower[joint],
                                  model.upper[joint])
    judged = check_solution_sets(model, q)
    assert judged.found.all()
    T = forward_kinematics(model, q)
    chosen = solve_ik(model, T, q_near=q)
    assert joint_distance(model, chosen, q).max() < 1e-9 and inside(model, chosen).all()


# ------------------------------------------------------------------ reach


def test_a_wrist_centre_inside_the_shoulder_offset_cylinder_is_refused() -> None:
    """The Puma 560's wrist centre stays d3 = 150.05 mm from the base axis."""
    model = arm("Puma560")
    T = np.eye(4)
    T[:3, 3] = (0.1, 0.0, 0.8)          # the wrist centre (d6 = 0) 100 mm from the axis
    with pytest.raises(armlab.InsideInnerLimitError) as info:
        solve_ik(model, T)
    assert str(info.value) == (f"{model.name}: target inside the inner limit: the wrist centre "
                               "is 100.000 mm from the base axis, 50.050 mm inside the "
                               "minimum reach 150.050 mm")


# ------------------------------------------------------------------ beyond the solver


def _named(robot: armlab.Robot, q: FloatArray) -> dict[str, bool]:
    report = robot.singularities(q)
    return {c.name: c.singular for c in report.conditions}


@pytest.mark.parametrize("name", ARMS)
def test_the_named_singularities_follow_the_table(name: str) -> None:
    """singularity_report's shoulder, elbow and wrist conditions at a generic
    configuration (none) and at each constructed singularity (that one, the Jacobian's
    rank down)."""
    model = arm(name)
    robot = armlab.Robot(model)
    q = random_configurations(model, 1, seed=161)[0]
    assert _named(robot, q) == {"shoulder": False, "elbow": False, "wrist": False}
    wrist = q.copy()
    wrist[4] = joint_of(model, 4, 0.0)
    elbow = q.copy()
    if name == "Stanford":      # the slide normal to the line to the wrist centre
        elbow[2] = joint_of(model, 2, 0.0)
    else:
        elbow[2] = elbow_straight_angles(model)[0]
    shoulder = next(m for m in (on_the_shoulder_singularity(model, p) for p in
                                random_configurations(model, 50, seed=162)) if m is not None)
    for which, at in (("wrist", wrist), ("elbow", elbow), ("shoulder", shoulder)):
        named = _named(robot, at)
        assert named[which], which
        report = robot.singularities(at)
        assert report.rank < report.full_rank, which


def test_analytic_radii_only_where_the_formula_holds() -> None:
    from armlab.trajectory import analytic_radii
    assert analytic_radii(armlab.Robot(arm("puma"))) is not None
    for name in ("Puma560", "IRB140", "KR5", "Stanford"):
        assert analytic_radii(armlab.Robot(arm(name))) is None, name


def test_the_automatic_orientation_keeps_the_roll_free_only_about_the_approach_axis() -> None:
    """With α6 = 90° the last joint does not turn about the tool's approach axis: keeping
    it at q_near would tilt the approach; the target's orientation is honoured instead."""
    from armlab.kinematics.targets import solve_automatic, target_pose
    model = arm("Puma560")
    last = model.joints[5]
    tilted = dataclasses.replace(model, joints=(*model.joints[:5], dataclasses.replace(
        last, dh=dataclasses.replace(last.dh, alpha=math.pi / 2))))
    xyz = np.array([0.45, 0.15, 0.3])
    q = solve_automatic(tilted, xyz)
    position, rotation = pose_errors(tilted, q, target_pose(tilted, xyz))
    assert position < 1e-9 and rotation < 1e-9

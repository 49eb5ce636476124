"""The closed-form families whose arm moves in a plane: SCARA (all axes vertical) and the
anthropomorphic arms (a waist, then a vertical plane: 5-DOF with a roll, 4-DOF with a
pitch). Each is judged by tests/ik_testutils on 1,000 random configurations of the
Toolbox's arms (Cobra 600, Orion 5, AL5D) and of variants of the shipped arms (the prismatic row
moved, signs flipped, α = 180°, offsets), plus the edge cases: a joint at a limit, the
stretched elbow (flagged singular, found again), the free joint kept at ``q_near``, and an
orientation the arm cannot take (the nearest, the rest reported)."""

from __future__ import annotations

import dataclasses
import json
import math
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

import armlab
from armlab.app.cli import main
from armlab.kinematics import forward_kinematics, singularity_report, solve_ik
from armlab.kinematics.ik import OrientationWarning, describe_family, family_of
from armlab.kinematics.targets import automatic_orientation, solve_automatic
from armlab.model import RobotModel
from armlab.model.robot import DHRow, JointKind
from armlab.trajectory.workspace import analytic_radii
from ik_testutils import check_solution_sets, pose_errors, random_configurations

FloatArray = NDArray[np.float64]
DEG = math.pi / 180
N = 1000

# one row: (kind, d, a, α°, θ of a prismatic row, sign, offset, lower, upper), SI
Row = tuple[str, float, float, float, float, float, float, float, float]


def variant(shipped: str, name: str, rows: list[Row],
            tool: FloatArray | None = None) -> RobotModel:
    """A shipped model with its DH rows replaced (its links and servos kept), ik auto."""
    m = armlab.load_robot(shipped).model
    joints = []
    for i, (kind, d, a, alpha, theta, sign, offset, lo, hi) in enumerate(rows):
        j = m.joints[min(i, m.n - 1)]
        prismatic = kind == "P"
        joints.append(dataclasses.replace(
            j, name=f"q{i}", kind=JointKind.PRISMATIC if prismatic else JointKind.REVOLUTE,
            dh=DHRow(0.0 if prismatic else d, theta if prismatic else 0.0, a, alpha * DEG),
            sign=sign, offset=offset, lower=lo, upper=hi))
    mid = np.array([0.5 * (r[7] + r[8]) for r in rows])
    return dataclasses.replace(m, name=name, joints=tuple(joints), ik_family="auto",
                               poses={"home": mid, "rest": mid},
                               tool=m.tool if tool is None else tool)


def zoo(name: str) -> RobotModel:
    from zoo_testutils import zoo_model
    return zoo_model(name)


PI = math.pi
SCARAS = {
    "prismatic-first": [("P", 0, 0.05, 0, 0.3, -1, 0.2, 0, 0.2),
                        ("R", 0.387, 0.325, 180, 0, -1, 0.3, -150 * DEG, 150 * DEG),
                        ("R", 0.02, 0.275, 0, 0, 1, -0.2, -150 * DEG, 150 * DEG),
                        ("R", 0.05, 0.03, 180, 0, -1, 0.1, -PI, PI)],
    "prismatic-between": [("R", 0.387, 0.325, 180, 0, -1, 0.3, -150 * DEG, 150 * DEG),
                          ("P", 0, 0.05, 180, 0.3, -1, 0.2, 0, 0.2),
                          ("R", 0.02, 0.275, 0, 0, 1, -0.2, -150 * DEG, 150 * DEG),
                          ("R", 0.05, 0, 180, 0, -1, 0.1, -PI, PI)],
    "prismatic-last": [("R", 0.387, 0.325, 0, 0, 1, 0, -150 * DEG, 150 * DEG),
                       ("R", 0.02, 0.275, 180, 0, 1, -0.2, -150 * DEG, 150 * DEG),
                       ("R", 0.05, 0, 0, 0, -1, 0.1, -PI, PI),
                       ("P", 0, 0, 180, 0.3, -1, 0.2, 0, 0.2)],
    "signs-flipped": [("R", 0.04, 0.25, 0, 0, -1, 0.5, -150 * DEG, 150 * DEG),
                      ("R", 0, 0.2475, 0, 0, -1, 0, -150 * DEG, 150 * DEG),
                      ("P", 0, 0, 0, 0, 1, 0, 0.02, 0.2),
                      ("R", -0.1925, 0, 0, 0, -1, 0.2, -150 * DEG, 150 * DEG)],
}
ANTHROPOMORPHIC = {
    # signs, α = −90° at the waist and the pitch, a shoulder offset, α = 180° on the
    # shoulder, d's that cancel across the plane, a pitch link, a tilted roll frame
    "offsets": [("R", 0.1, 0.03, -90, 0, -1, 0.2, -150 * DEG, 150 * DEG),
                ("R", 0.02, 0.2, 180, 0, 1, 1.0, -90 * DEG, 90 * DEG),
                ("R", 0.03, 0.155, 0, 0, -1, 0, -90 * DEG, 90 * DEG),
                ("R", -0.01, 0.04, -90, 0, 1, 0.3, -150 * DEG, 150 * DEG),
                ("R", 0.2, 0, 30, 0, -1, 0.1, -150 * DEG, 150 * DEG)],
}
FOUR_DOF = {
    # the OpenManipulator-X's DH rows (its shoulder's 79° kink as offsets)
    "openmanipulator-x": [("R", 0.077, 0, 90, 0, 1, 0, -PI, PI),
                          ("R", 0, 0.130, 0, 0, 1, -1.39, -117 * DEG, 90 * DEG),
                          ("R", 0, 0.124, 0, 0, 1, 1.39, -90 * DEG, 87 * DEG),
                          ("R", 0, 0.126, 0, 0, 1, 0, -103 * DEG, 114 * DEG)],
    "flipped": [("R", 0.077, 0.02, -90, 0, -1, 0.3, -PI, PI),
                ("R", 0.01, 0.130, 180, 0, 1, -1.39, -117 * DEG, 90 * DEG),
                ("R", 0.02, 0.124, 180, 0, -1, 1.39, -90 * DEG, 87 * DEG),
                ("R", 0.01, 0.126, 40, 0, 1, 0, -103 * DEG, 114 * DEG)],
}


def arm(name: str) -> RobotModel:
    if name in ("Cobra600", "Orion5", "AL5D"):
        return zoo(name)
    if name in ("scara", "anthropomorphic"):
        return armlab.load_robot(name).model
    for shipped, table in (("scara", SCARAS), ("anthropomorphic", ANTHROPOMORPHIC),
                           ("anthropomorphic", FOUR_DOF)):
        if name in table:
            return variant(shipped, name, table[name])
    raise KeyError(name)


FAMILY = {"scara": "scara", "Cobra600": "scara", **dict.fromkeys(SCARAS, "scara"),
          "anthropomorphic": "anthropomorphic", "offsets": "anthropomorphic",
          "Orion5": "anthropomorphic4", "AL5D": "anthropomorphic4",
          **dict.fromkeys(FOUR_DOF, "anthropomorphic4")}
#: solutions per generic target: SCARA two elbows; 5-DOF 2 × 2 (both shoulders reach
#: the plane, the pitch link may put one out of reach); 4-DOF one shoulder × 2 elbows
COUNTS = {"scara": {2}, "anthropomorphic": {2, 4}, "anthropomorphic4": {2}}


@pytest.mark.parametrize("name", list(FAMILY))
def test_every_solution_reproduces_the_target_and_the_set_is_whole(name: str) -> None:
    model = arm(name)
    assert family_of(model) == FAMILY[name]
    q = random_configurations(model, N, seed=15)
    judgement = check_solution_sets(model, q)
    assert set(np.unique(judgement.count)) <= COUNTS[FAMILY[name]]
    assert judgement.found.all()


@pytest.mark.parametrize("name", ["Cobra600", "Orion5", "AL5D"])
def test_the_zoo_arms_fk_is_the_toolboxs(name: str) -> None:
    """The arms judged above are the Toolbox's (the converter keeps the table)."""
    from zoo_testutils import toolbox_robot
    robot, model = toolbox_robot(name), zoo(name)
    for q in random_configurations(model, 5, seed=3):
        np.testing.assert_allclose(forward_kinematics(model, q), robot.fkine(q).A,
                                   atol=1e-12)


@pytest.mark.parametrize("name", list(FAMILY))
def test_a_joint_at_each_limit_is_found_again(name: str) -> None:
    model = arm(name)
    base = random_configurations(model, 2 * model.n, seed=7)
    for i in range(model.n):
        base[2 * i, i], base[2 * i + 1, i] = model.lower[i], model.upper[i]
    judgement = check_solution_sets(model, base)
    assert judgement.found.all()
    assert judgement.solutions.within_limits[judgement.solutions.valid].any()


#: the elbow's row and its DH angle θ = sign·q + offset with the elbow stretched (the
#: second link along the first: θ = 0; the Orion 5's forearm has a negative a: 180°)
STRETCHED = {"scara": (1, 0.0), "Cobra600": (1, 0.0), "signs-flipped": (1, 0.0),
             "anthropomorphic": (2, 0.0), "offsets": (2, 0.0), "Orion5": (2, math.pi),
             "openmanipulator-x": (2, 0.0), "AL5D": (2, 0.0)}


@pytest.mark.parametrize("name", list(STRETCHED))
def test_the_stretched_elbow_is_flagged_singular_and_found_again(name: str) -> None:
    model = arm(name)
    q = random_configurations(model, 50, seed=11)
    elbow, theta = STRETCHED[name]
    joint = model.joints[elbow]
    q[:, elbow] = (theta - joint.offset) / joint.sign
    assert model.within_limits(q).all()
    judgement = check_solution_sets(model, q)
    assert judgement.singular.all()
    assert judgement.found.all()
    for row in q:
        assert singularity_report(model, row).singular


@pytest.mark.parametrize("name", ["anthropomorphic", "offsets"])
def test_on_the_base_axis_with_a_vertical_approach_the_waist_keeps_q_near(name: str
                                                                          ) -> None:
    model = arm(name)
    T = np.eye(4)
    # the roll axis (the flange's z turned back by the roll row's α) pointing down
    alpha = model.joints[4].dh.alpha
    T[:3, :3] = np.diag([1.0, -1.0, -1.0]) @ Rotation.from_euler("x", alpha).as_matrix()
    # a point on the base axis that the arm reaches: the shoulder's height, raised
    found = None
    for z in np.linspace(-0.2, 0.6, 161):
        T[:3, 3] = model.base[:3, 3] + [0.0, 0.0, z]
        try:
            found = solve_ik(model, T, all=True)
            break
        except armlab.IKError:
            continue
    assert found is not None and found.singular.all()
    for near in (-0.5, 0.0, 0.7):
        q_near = model.home.copy()
        q_near[0] = near
        s = solve_ik(model, T, all=True, q_near=q_near)
        position, rotation = pose_errors(model, s.q, np.broadcast_to(T, (len(s), 4, 4)))
        assert position.max() < 1e-9 and rotation.max() < 1e-9
        # the plane is free: the front shoulder at θ0 = q_near's, the back one opposite
        for k, branch in enumerate(s.branches):
            turn = 0.0 if branch.startswith("front") else math.pi
            assert abs(np.angle(np.exp(1j * (s.q[k, 0] - near - turn)))) < 1e-12


def _tilted(T: FloatArray, angle: float, axis: str) -> FloatArray:
    out = T.copy()
    out[:3, :3] = T[:3, :3] @ Rotation.from_euler(axis, angle).as_matrix()
    return out


@pytest.mark.parametrize(("name", "axis"), [("Cobra600", "x"), ("prismatic-last", "y"),
                                             ("Orion5", "z"), ("openmanipulator-x", "x"),
                                             ("AL5D", "x")])
def test_an_orientation_the_arm_cannot_take_gets_the_nearest_with_the_rest_reported(
        name: str, axis: str) -> None:
    model = arm(name)
    q = random_configurations(model, 50, seed=5)
    T = forward_kinematics(model, q)
    tilt = 0.05
    wanted = np.array([_tilted(t, tilt, axis) for t in T])
    s = solve_ik(model, wanted, all=True)
    valid = s.valid & (s.status == 0)[:, None]
    assert valid.any(axis=1).all()
    position, rotation = pose_errors(model, np.where(valid[..., None], s.q, 0.0),
                                     np.broadcast_to(wanted[:, None], (*valid.shape, 4, 4)))
    assert position[valid].max() < 1e-9
    # the reported rest is the true one, and no more than the tilt the arm cannot follow
    np.testing.assert_allclose(s.orientation_error[valid], rotation[valid], atol=1e-9)
    assert (s.orientation_error[valid] <= tilt + 1e-9).all()
    assert (s.orientation_error[valid] > 1e-6).all()
    k = int(np.flatnonzero(s.within_limits.any(axis=1))[0])
    with pytest.warns(OrientationWarning):
        solve_ik(model, wanted[k], q_near=q[k])


def test_the_cobra600s_automatic_orientation_points_its_tool_down_at_yaw_0() -> None:
    model = zoo("Cobra600")
    R = automatic_orientation(model, [0.4, 0.2, 0.2])
    np.testing.assert_allclose(R, np.diag([1.0, -1.0, -1.0]), atol=1e-15)
    with warnings.catch_warnings():
        warnings.simplefilter("error", OrientationWarning)
        q = solve_automatic(model, [0.4, 0.2, 0.2])
    T = forward_kinematics(model, q)
    np.testing.assert_allclose(T[:3, 3], [0.4, 0.2, 0.2], atol=1e-12)
    np.testing.assert_allclose(T[:3, :3], R, atol=1e-12)


def test_analytic_radii_only_where_the_formula_holds() -> None:
    cobra = armlab.Robot(zoo("Cobra600"))
    radii = analytic_radii(cobra)
    assert radii is not None and radii.kind == "annulus"
    assert radii.r_max == pytest.approx(0.325 + 0.275)
    theta2 = 88 * DEG
    assert radii.r_min == pytest.approx(math.hypot(0.325 + 0.275 * math.cos(theta2),
                                                   0.275 * math.sin(theta2)))
    assert radii.z_range == pytest.approx((0.387 - 0.21, 0.387))
    for name in ("prismatic-first", "offsets", "openmanipulator-x"):
        assert analytic_radii(armlab.Robot(arm(name))) is None, name


def test_a_table_no_family_fits_says_which_row_and_why() -> None:
    rows = list(ANTHROPOMORPHIC["offsets"])
    rows[3] = ("R", -0.01, 0.04, -45, 0, 1, 0.3, -150 * DEG, 150 * DEG)
    model = variant("anthropomorphic", "tilted-pitch", rows)
    assert family_of(model) is None
    text = describe_family(model)
    assert text.startswith("numeric (no closed-form family fits")
    assert "'anthropomorphic'" in text and "joints[3].dh.alpha = -45.0" in text
    assert describe_family(zoo("Cobra600")) == ("closed form: scara (up to 2 solutions; "
                                                "position and yaw)")


def _info(capsys: pytest.CaptureFixture[str], path: Path) -> tuple[str, dict[str, Any]]:
    assert main(["info", str(path)]) == 0
    text = capsys.readouterr().out
    assert main(["info", str(path), "--json"]) == 0
    return text, json.loads(capsys.readouterr().out)


def test_armlab_info_prints_the_family_and_what_it_solves(
        capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    from zoo_testutils import zoo_text
    path = tmp_path / "cobra600.toml"
    path.write_text(zoo_text("Cobra600"), encoding="utf-8")
    text, d = _info(capsys, path)
    line = "closed form: scara (up to 2 solutions; position and yaw)"
    assert f"  inverse kinematics: {line}\n" in text
    assert (d["ik"], d["ik_solver"]) == ("scara", line)


def test_armlab_info_says_why_no_family_fits(capsys: pytest.CaptureFixture[str],
                                             tmp_path: Path) -> None:
    from zoo_testutils import zoo_text
    # the Cobra 600 with its elbow's α at 170°: no axis vertical after it
    text = zoo_text("Cobra600")
    assert text.count(f"alpha = {math.pi!r}") == 1
    path = tmp_path / "tilted.toml"
    path.write_text(text.replace(f"alpha = {math.pi!r}", f"alpha = {170 * DEG!r}"),
                    encoding="utf-8")
    out, d = _info(capsys, path)
    assert d["ik"] == "numeric"
    assert d["ik_solver"].startswith("numeric (no closed-form family fits; the nearest, "
                                     "'scara', refuses joints[1].dh.alpha = 170.0")
    assert f"  inverse kinematics: {d['ik_solver']}\n" in out

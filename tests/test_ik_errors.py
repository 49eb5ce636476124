"""Closed-form IK errors: their types, attributes and texts.

Expected distances are computed here from the founding document's geometry (shoulder height l1,
wrist point P − l4·a, reach l2 + l3 …), not read back from armlab.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import armlab
from armlab.errors import IKError, KinematicsError, LimitViolation
from armlab_testutils import ARMS, get_robot, random_q

MM = 1e-3
DEG = math.pi / 180.0

# the document's lengths (mm -> m); the anthropomorphic l1 is the model's placeholder
SCARA = {"l1": 375 * MM, "l2": 40 * MM, "l3": 250 * MM, "l4": 247.5 * MM, "l6": 192.5 * MM}
PUMA = {"l1": 219.55 * MM, "l2": 251.6 * MM, "l3": 196.55 * MM, "l4": 162.21 * MM}
ANTHRO = {"l2": 200 * MM, "l3": 155 * MM, "l4": 206 * MM}


def anthro_l1() -> float:
    return get_robot("anthropomorphic").model.parameters["l1"]


def geometry(name: str) -> tuple[str, float, float, float, float]:
    """(point name, shoulder height, wrist offset along -approach, inner, outer reach)."""
    if name == "puma":
        return ("wrist centre", PUMA["l1"], PUMA["l4"], PUMA["l2"] - PUMA["l3"],
                PUMA["l2"] + PUMA["l3"])
    if name == "anthropomorphic":
        return ("wrist point", anthro_l1(), ANTHRO["l4"], ANTHRO["l2"] - ANTHRO["l3"],
                ANTHRO["l2"] + ANTHRO["l3"])
    return ("tool axis", math.nan, math.nan, SCARA["l3"] - SCARA["l4"], SCARA["l3"] + SCARA["l4"])


def wrist_distance(name: str, xyz: np.ndarray) -> float:
    """Distance the solver reports for an automatic-orientation target at ``xyz``: the
    wrist point's distance from the shoulder (approach axis straight down, so the wrist
    point is l4 above the tool point); for the SCARA the tool axis' distance from the
    first joint's axis."""
    _point, l1, l4, _, _ = geometry(name)
    x, y, z = xyz
    if name == "scara":
        return math.hypot(x, y)
    return math.dist((x, y, z + l4), (0.0, 0.0, l1))


@pytest.fixture(scope="module", params=ARMS)
def robot(request: pytest.FixtureRequest) -> armlab.Robot:
    return get_robot(request.param)


# ------------------------------------------------------------------ out of reach


def test_out_of_reach(robot: armlab.Robot) -> None:
    point, _, _, _, outer = geometry(robot.name)
    xyz = np.array([0.9, 0.35, 0.1]) if robot.name != "scara" else np.array([1.2, 0.5, 0.1])
    T = robot.target(xyz)
    distance = wrist_distance(robot.name, xyz)
    excess = distance - outer
    assert excess > 0.5
    expected = (f"{robot.name}: target out of reach: the {point} is {distance / MM:.3f} mm "
                f"from the shoulder, {excess / MM:.3f} mm beyond the maximum reach "
                f"{outer / MM:.3f} mm")
    for kwargs in ({}, {"all": True}, {"q_near": robot.home}):
        with pytest.raises(armlab.OutOfReachError) as info:
            robot.ik(T, **kwargs)
        err = info.value
        assert str(err) == expected
        assert isinstance(err, IKError) and isinstance(err, KinematicsError)
        assert isinstance(err, armlab.ArmlabError)
        assert err.excess == pytest.approx(excess, abs=1e-12)
        assert err.distance == pytest.approx(distance, abs=1e-12)
        assert err.reach == pytest.approx(outer, abs=1e-12)
        assert err.robot == robot.name
        assert err.target_index is None


def test_one_metre_beyond_home(robot: armlab.Robot) -> None:
    """Shift the home pose 1 m sideways: the error's excess is measured in metres."""
    T = robot.fk(robot.home).copy()
    T[1, 3] += 1.0
    with pytest.raises(armlab.OutOfReachError, match=r"mm beyond the maximum reach") as info:
        robot.ik(T)
    assert 0.3 < info.value.excess < 1.0 + 1e-12
    assert f"{info.value.excess / MM:.3f} mm beyond" in str(info.value)


@pytest.mark.parametrize("azimuth_deg", [0.0, 37.0, -120.0, 140.0])
def test_scara_outer_radius_one_millimetre(azimuth_deg: float) -> None:
    """The analytic outer radius l3 + l4 = 497.5 mm: 1 mm beyond is rejected, 1 mm
    inside is solved (z in the prismatic range, automatic orientation)."""
    scara = get_robot("scara")
    outer = SCARA["l3"] + SCARA["l4"]
    assert outer == pytest.approx(497.5 * MM, abs=1e-15)
    z = 0.1   # l5 = l1 + l2 - l6 - z = 122.5 mm, inside 20..200 mm
    c, s = math.cos(azimuth_deg * DEG), math.sin(azimuth_deg * DEG)

    beyond = scara.target([(outer + MM) * c, (outer + MM) * s, z])
    with pytest.raises(armlab.OutOfReachError) as info:
        scara.ik(beyond)
    assert info.value.excess == pytest.approx(1 * MM, abs=1e-12)
    assert ("the tool axis is 498.500 mm from the shoulder, 1.000 mm beyond the maximum "
            "reach 497.500 mm") in str(info.value)

    inside = scara.target([(outer - MM) * c, (outer - MM) * s, z])
    q = scara.ik(inside)
    assert scara.within_limits(q)
    assert q[2] == pytest.approx(SCARA["l1"] + SCARA["l2"] - SCARA["l6"] - z, abs=1e-12)
    T = scara.fk(q)
    np.testing.assert_allclose(T, inside, rtol=0, atol=1e-12)


# ------------------------------------------------------------------ inside the inner limit


def test_inside_inner_limit(robot: armlab.Robot) -> None:
    point, l1, l4, inner, _ = geometry(robot.name)
    if robot.name == "scara":
        xyz = np.array([0.6 * MM, 0.8 * MM, 0.1])        # 1 mm from the first axis
    else:
        xyz = np.array([0.02, 0.0, l1 + 0.01 - l4])      # wrist point 22.4 mm from it
    distance = wrist_distance(robot.name, xyz)
    shortfall = inner - distance
    assert shortfall > 0
    expected = (f"{robot.name}: target inside the inner limit: the {point} is "
                f"{distance / MM:.3f} mm from the shoulder, {shortfall / MM:.3f} mm inside "
                f"the minimum reach {inner / MM:.3f} mm")
    for kwargs in ({}, {"all": True}):
        with pytest.raises(armlab.InsideInnerLimitError) as info:
            robot.ik(robot.target(xyz), **kwargs)
        assert str(info.value) == expected
        assert info.value.shortfall == pytest.approx(shortfall, abs=1e-12)
        assert info.value.reach == pytest.approx(inner, abs=1e-12)
        assert isinstance(info.value, IKError)


# ------------------------------------------------------------------ joint limits


def _describe(v_branch: str, joint: str, value: float, lo: float, hi: float,
              prismatic: bool, source: str) -> str:
    scale, unit = (1 / MM, " mm") if prismatic else (1 / DEG, "°")
    excess = max(lo - value, value - hi)
    return (f"{joint} = {value * scale:.3f}{unit} on branch {v_branch} is "
            f"{excess * scale:.3f}{unit} outside its limits [{lo * scale:.3f}, "
            f"{hi * scale:.3f}]{unit} ({source})")


def test_scara_folded_elbow_violates_theta2() -> None:
    """50 mm from the axis: reachable geometrically (> |l3 − l4|) but θ2 would have to
    fold beyond its ±150° limit on both elbow branches."""
    scara = get_robot("scara")
    l3, l4 = SCARA["l3"], SCARA["l4"]
    r = 0.05
    theta2 = math.acos((r * r - l3 * l3 - l4 * l4) / (2 * l3 * l4))
    assert theta2 > 150 * DEG
    T = scara.target([r, 0.0, 0.1])
    with pytest.raises(armlab.JointLimitError) as info:
        scara.ik(T)
    err = info.value
    assert len(err.violations) == 2
    lo, hi = -150 * DEG, 150 * DEG
    expected_parts = []
    for v, branch, sign in zip(err.violations, ("right", "left"), (1.0, -1.0), strict=True):
        assert isinstance(v, LimitViolation)
        assert v.branch == branch
        assert v.joint == "theta2"
        assert v.value == pytest.approx(sign * theta2, abs=1e-9)
        assert v.excess == pytest.approx(theta2 - 150 * DEG, abs=1e-9)
        assert not v.prismatic
        expected_parts.append(_describe(branch, "theta2", v.value, lo, hi, False,
                                        scara.joints[1].limit_source))
    assert str(err) == ("scara: every branch violates a joint limit: "
                        + "; ".join(expected_parts))
    # the text, independently: θ2 in degrees and its excess over 150°
    assert (f"theta2 = {theta2 / DEG:.3f}° on branch right is {theta2 / DEG - 150:.3f}° "
            f"outside") in str(err)
    # the same target, all=True, gives both branches flagged out of limits
    sol = scara.ik(T, all=True)
    assert not sol.within_limits.any()


def test_scara_prismatic_limit_in_millimetres() -> None:
    scara = get_robot("scara")
    z = 0.3     # l5 = 415 − 192.5 − 300 = −77.5 mm: above the top of the axis
    l5 = SCARA["l1"] + SCARA["l2"] - SCARA["l6"] - z
    with pytest.raises(armlab.JointLimitError) as info:
        scara.ik(scara.target([0.3, 0.1, z]))
    err = info.value
    assert [v.joint for v in err.violations] == ["l5", "l5"]
    for v in err.violations:
        assert v.prismatic
        assert v.value == pytest.approx(l5, abs=1e-12)
        assert v.excess == pytest.approx(20 * MM - l5, abs=1e-12)
    for branch in ("right", "left"):
        assert (f"l5 = -77.500 mm on branch {branch} is 97.500 mm outside its limits "
                f"[20.000, 200.000] mm") in str(err)


def test_puma_every_branch_violates_a_limit() -> None:
    """Wrist centre 0.4 m straight below the shoulder: within reach, but with θ2, θ3
    limited to ±90° no branch gets there."""
    puma = get_robot("puma")
    xyz = np.array([0.05, 0.0, PUMA["l1"] - 0.4 - PUMA["l4"]])
    T = puma.target(xyz)
    sol = puma.ik(T, all=True)
    assert len(sol.branches) == 8 and not sol.within_limits.any()
    with pytest.raises(armlab.JointLimitError) as info:
        puma.ik(T)
    err = info.value
    text = str(err)
    assert text.startswith("puma: every branch violates a joint limit: ")
    assert [v.branch for v in err.violations] == list(sol.branches)
    for b, v in enumerate(err.violations):
        j = puma.model.joint_names.index(v.joint)
        joint = puma.joints[j]
        assert v.value == pytest.approx(sol.q[b, j], abs=1e-12)
        assert not joint.lower <= v.value <= joint.upper
        assert v.excess > 0
        assert v.index == j and v.robot == "puma" and v.source == joint.limit_source
        assert _describe(v.branch, v.joint, v.value, joint.lower, joint.upper, False,
                         joint.limit_source) in text


# ------------------------------------------------------------------ bad input


def test_nan_target_is_an_input_error(robot: armlab.Robot) -> None:
    T = robot.fk(robot.home).copy()
    for bad in (np.nan, np.inf):
        T[0, 3] = bad
        with pytest.raises(armlab.InputError) as info:
            robot.ik(T)
        assert str(info.value) == f"{robot.name}: target contains NaN or infinite values"
        assert isinstance(info.value, ValueError)
        with pytest.raises(armlab.InputError, match="target contains NaN or infinite"):
            robot.ik(T, all=True)
    T = robot.fk(robot.home).copy()
    T[1, 2] = np.nan                   # in the rotation
    with pytest.raises(armlab.InputError, match="NaN or infinite"):
        robot.ik(T)


def test_nan_single_target_all_names_no_index(robot: armlab.Robot) -> None:
    T = robot.fk(robot.home).copy()
    T[0, 3] = np.nan
    with pytest.raises(armlab.InputError) as info:
        robot.ik(T, all=True)
    assert str(info.value) == f"{robot.name}: target contains NaN or infinite values"


@pytest.mark.parametrize("shape", [(3, 3), (4,), (16,), (4, 4, 1), (2, 3, 4, 4), (5, 4, 3)])
def test_wrong_target_shape_is_an_input_error(robot: armlab.Robot, shape) -> None:
    with pytest.raises(armlab.InputError) as info:
        robot.ik(np.zeros(shape))
    assert str(info.value) == (f"{robot.name}: target must be a 4×4 transform or a batch "
                               f"(N, 4, 4); got shape {shape}")


def test_wrong_q_near_is_an_input_error(robot: armlab.Robot) -> None:
    T = robot.fk(random_q(robot, np.random.default_rng(0), 3))
    with pytest.raises(armlab.InputError, match="q_near"):
        robot.ik(T, q_near=np.zeros(robot.n + 1))
    with pytest.raises(armlab.InputError, match="q_near must be"):
        robot.ik(T, q_near=np.zeros((2, robot.n)))
    with pytest.raises(armlab.InputError, match="q_near contains NaN"):
        robot.ik(T[0], q_near=np.full(robot.n, np.nan))


def test_unknown_method_is_rejected(robot: armlab.Robot) -> None:
    with pytest.raises(ValueError, match="method must be"):
        robot.ik(robot.fk(robot.home), method="bogus")


# ------------------------------------------------------------------ batches name the target


def test_batched_nearest_names_the_failing_target(robot: armlab.Robot) -> None:
    rng = np.random.default_rng(1)
    T = robot.fk(random_q(robot, rng, 6))
    bad = 3
    T[bad, :3, 3] += [1.0, 1.0, 0.0]
    with pytest.raises(armlab.OutOfReachError) as info:
        robot.ik(T)
    assert info.value.target_index == bad
    assert str(info.value).startswith(f"{robot.name}: target {bad}: target out of reach: ")


def test_batched_nan_names_the_target(robot: armlab.Robot) -> None:
    T = robot.fk(random_q(robot, np.random.default_rng(2), 5))
    T[4, 2, 3] = np.nan
    for kwargs in ({}, {"all": True}):
        with pytest.raises(armlab.InputError) as info:
            robot.ik(T, **kwargs)
        assert str(info.value) == (f"{robot.name}: target 4: target contains NaN or "
                                   f"infinite values")


def test_batched_joint_limit_names_the_target() -> None:
    scara = get_robot("scara")
    xyz = np.array([[0.3, 0.1, 0.1], [0.05, 0.0, 0.1], [0.2, -0.2, 0.1]])
    with pytest.raises(armlab.JointLimitError) as info:
        scara.ik(scara.target(xyz))
    assert info.value.target_index == 1
    assert str(info.value).startswith("scara: target 1: every branch violates a joint "
                                      "limit: theta2 = ")

"""The model layer: the shipped arms, the servo catalog, user files and malformed files.

Expected values are typed from the founding document in its own units (mm,
degrees, grams, kgf·cm, s/60°) and converted here with the factors below, independently
of ``armlab.units``.
"""

from __future__ import annotations

import math
import shutil
import tomllib
from dataclasses import FrozenInstanceError, dataclass
from itertools import pairwise
from pathlib import Path

import numpy as np
import pytest

import armlab
from armlab.model import JointKind, RobotModel

MM = 1e-3                  # m per mm
DEG = math.pi / 180.0      # rad per degree
GRAM = 1e-3                # kg per g
KGF_CM = 9.80665e-2        # N·m per kgf·cm
RPM = 2.0 * math.pi / 60.0  # rad/s per rpm


def per_60deg(seconds: float) -> float:
    """A hobby-servo speed (seconds per 60°) in rad/s."""
    return (math.pi / 3.0) / seconds


def close(x: float) -> object:
    return pytest.approx(x, rel=1e-12, abs=1e-15)


def data_file(name: str) -> Path:
    return Path(armlab.model.model_path(name))


# --------------------------------------------------------------------------------------
# The shipped arms, row by row from the founding document
# --------------------------------------------------------------------------------------

# (name, kind, d mm, a mm, alpha deg, offset, sign, limits, servo, bus id, mass g, com mm)
# d of a prismatic row and θ of a revolute row are the joint variable: the model keeps 0
# in that field. offset is in degrees (mm for a prismatic joint).
R, P = "revolute", "prismatic"
AX, RX28, RX64 = "AX-12A", "RX-28", "RX-64"
L1_ANTHRO = "l1"   # the placeholder; its value is read from the model

SCARA_ROWS = [
    ("theta1", R, 40.0, 250.0, 0.0, 0.0, 1, (-150, 150), AX, 1, 450.1, (101.85, 0, 0)),
    ("theta2", R, 0.0, 247.5, 0.0, 0.0, 1, (-150, 150), AX, 2, 382.7, (81.6, 0, 0)),
    ("l5", P, 0.0, 0.0, 0.0, 0.0, -1, (20, 200), None, None, 234.3, (0, 0, 0)),
    ("theta3", R, -192.5, 0.0, 0.0, 0.0, 1, (-150, 150), AX, 3, 197.25, (0, 0, 0)),
]
ANTHRO_ROWS = [
    ("theta1", R, L1_ANTHRO, 0.0, 90.0, 0.0, 1, (-150, 150), AX, 1, 320.0, (0, 0, 0)),
    ("theta2", R, 0.0, 200.0, 0.0, 90.0, 1, (-90, 90), RX64, 2, 179.0, (0, 124.86, 0)),
    ("theta3", R, 0.0, 155.0, 0.0, 0.0, 1, (-90, 90), RX28, 3, 140.0, (97.62, 0, 0)),
    ("theta4", R, 0.0, 0.0, 90.0, 90.0, 1, (-150, 150), AX, 4, 98.94, (42.88, 0, 0)),
    ("theta5", R, 206.0, 0.0, 0.0, 0.0, 1, (-150, 150), AX, 5, 197.25, (0, 0, 0)),
]
PUMA_ROWS = [
    ("theta1", R, 219.55, 0.0, -90.0, 0.0, 1, (-150, 150), AX, 1, 570.16, (0, 0, 0)),
    ("theta2", R, 0.0, 251.6, 0.0, -90.0, 1, (-90, 90), RX64, 2, 217.16, (0, 172.78, 0)),
    ("theta3", R, 0.0, 0.0, 90.0, 90.0, 1, (-90, 90), RX28, 3, 177.6, (67.86, 0, 0)),
    ("theta4", R, 196.55, 0.0, -90.0, 0.0, 1, (-150, 150), AX, 4, 93.59, (0, 0, 0)),
    ("theta5", R, 0.0, 0.0, 90.0, 0.0, 1, (-150, 150), AX, 5, 74.98, (14.21, 46.87, 0)),
    ("theta6", R, 162.21, 0.0, 0.0, 0.0, 1, (-150, 150), AX, 6, 87.67, (0, 0, 0)),
]
ROWS = {"scara": SCARA_ROWS, "anthropomorphic": ANTHRO_ROWS, "puma": PUMA_ROWS}
ARMS = list(ROWS)


@pytest.fixture(scope="module")
def models() -> dict[str, RobotModel]:
    return {name: armlab.load_robot(name).model for name in ARMS}


def test_shipped_names() -> None:
    assert tuple(armlab.SHIPPED_ROBOTS) == ("scara", "anthropomorphic", "puma")


@pytest.mark.parametrize("arm", ARMS)
def test_load_robot_returns_a_robot_with_its_model(arm: str) -> None:
    robot = armlab.load_robot(arm)
    assert isinstance(robot, armlab.Robot)
    assert isinstance(robot.model, armlab.RobotModel)
    assert robot.name == robot.model.name == arm
    assert robot.n == robot.model.n == len(ROWS[arm])
    assert robot.model.source == data_file(arm)


@pytest.mark.parametrize("arm", ARMS)
def test_joint_rows_match_the_spec(models: dict[str, RobotModel], arm: str) -> None:
    model = models[arm]
    rows = ROWS[arm]
    assert model.joint_names == tuple(r[0] for r in rows)
    for joint, row in zip(model.joints, rows, strict=True):
        name, kind, d, a, alpha, offset, sign, (lo, hi), _servo, _id, _mass, _com = row
        if d == L1_ANTHRO:
            d = model.parameters["l1"] / MM
        scale = MM if kind == P else DEG
        assert joint.kind is JointKind(kind), name
        assert joint.prismatic is (kind == P)
        assert joint.dh.d == close(d * MM), name
        assert joint.dh.a == close(a * MM), name
        assert joint.dh.alpha == close(alpha * DEG), name
        assert joint.dh.theta == 0.0, name
        assert joint.offset == close(offset * scale), name
        assert joint.sign == sign, name
        assert joint.lower == close(lo * scale), name
        assert joint.upper == close(hi * scale), name
        assert joint.range == close((hi - lo) * scale), name


@pytest.mark.parametrize("arm", ARMS)
def test_model_arrays_follow_the_joints(models: dict[str, RobotModel], arm: str) -> None:
    model = models[arm]
    rows = ROWS[arm]
    np.testing.assert_array_equal(model.lower, [j.lower for j in model.joints])
    np.testing.assert_array_equal(model.upper, [j.upper for j in model.joints])
    assert model.prismatic == tuple(r[1] == P for r in rows)
    table = model.dh_table
    np.testing.assert_array_equal(table.sign, [r[6] for r in rows])
    # right angles give exact zeros, the form the kernels rely on
    for alpha, ca, sa in zip(table.alpha, table.cos_alpha, table.sin_alpha, strict=True):
        if abs(abs(alpha) - math.pi / 2) < 1e-12:
            assert ca == 0.0
            assert sa == math.copysign(1.0, alpha)
        if alpha == 0.0:
            assert (ca, sa) == (1.0, 0.0)


@pytest.mark.parametrize("arm", ARMS)
def test_servos_and_bus_ids(models: dict[str, RobotModel], arm: str) -> None:
    for joint, row in zip(models[arm].joints, ROWS[arm], strict=True):
        servo_name, bus_id = row[8], row[9]
        if servo_name is None:
            assert joint.servo is None
            assert joint.actuator == "board"
            continue
        assert joint.servo is not None, joint.name
        assert joint.actuator == "servo"
        assert joint.servo.model.model == servo_name, joint.name
        assert joint.servo.model is armlab.get_servo(servo_name)
        assert joint.servo.bus_id == bus_id, joint.name
        assert joint.servo.reversed is False
        assert joint.servo.zero_position == 512


def test_bus_ids_follow_joint_order_among_servo_joints(models: dict[str, RobotModel]) -> None:
    # a project decision where the founding document is silent: SCARA 1, 2, 3 (θ3 is joint 4)
    expected = {"scara": [1, 2, None, 3], "anthropomorphic": [1, 2, 3, 4, 5],
                "puma": [1, 2, 3, 4, 5, 6]}
    for arm, ids in expected.items():
        got = [j.servo.bus_id if j.servo else None for j in models[arm].joints]
        assert got == ids, arm


@pytest.mark.parametrize("arm", ARMS)
def test_link_masses_and_coms(models: dict[str, RobotModel], arm: str) -> None:
    for joint, row in zip(models[arm].joints, ROWS[arm], strict=True):
        mass, com = row[10], row[11]
        assert joint.link.mass == close(mass * GRAM), joint.name
        np.testing.assert_allclose(joint.link.com, np.array(com) * MM, rtol=1e-12, atol=0)
        assert joint.link.com.shape == (3,)
        assert joint.link.inertia is None   # point masses, as the document


def test_parameters(models: dict[str, RobotModel]) -> None:
    expected = {
        "scara": {"l1": 375.0, "l2": 40.0, "l3": 250.0, "l4": 247.5, "l6": 192.5},
        "anthropomorphic": {"l2": 200.0, "l3": 155.0, "l4": 206.0},
        "puma": {"l1": 219.55, "l2": 251.6, "l3": 196.55, "l4": 162.21},
    }
    for arm, params in expected.items():
        for key, mm in params.items():
            assert models[arm].parameters[key] == close(mm * MM), (arm, key)


def test_anthropomorphic_l1_is_a_documented_placeholder(models: dict[str, RobotModel]) -> None:
    model = models["anthropomorphic"]
    assert model.placeholders == ("l1",)
    assert model.parameters["l1"] > 0
    assert model.joints[0].dh.d == model.parameters["l1"]
    assert models["scara"].placeholders == ()
    assert models["puma"].placeholders == ()


def test_scara_base_is_transz_l1(models: dict[str, RobotModel]) -> None:
    expected = np.eye(4)
    expected[2, 3] = 375.0 * MM
    np.testing.assert_allclose(models["scara"].base, expected, rtol=1e-12, atol=0)
    # exact right-angle entries, not 1e-17 residues
    assert np.all(models["scara"].base[:3, :3] == np.eye(3))


def test_other_bases_and_all_tools_are_identity(models: dict[str, RobotModel]) -> None:
    for arm in ("anthropomorphic", "puma"):
        assert np.array_equal(models[arm].base, np.eye(4))
    for arm in ARMS:
        assert np.array_equal(models[arm].tool, np.eye(4))


def test_home_poses(models: dict[str, RobotModel]) -> None:
    np.testing.assert_allclose(models["scara"].home, [0, 0, 20 * MM, 0], rtol=1e-12, atol=0)
    assert np.array_equal(models["anthropomorphic"].home, np.zeros(5))
    assert np.array_equal(models["puma"].home, np.zeros(6))
    for arm in ARMS:
        assert models[arm].pose("home") is models[arm].home


@pytest.mark.parametrize("arm", ARMS)
def test_rest_pose_exists_within_limits(models: dict[str, RobotModel], arm: str) -> None:
    model = models[arm]
    rest = model.pose("rest")
    assert rest.shape == (model.n,)
    assert bool(model.within_limits(rest))
    assert np.all(rest >= model.lower) and np.all(rest <= model.upper)
    assert not np.array_equal(rest, model.home)


def test_unknown_pose_is_an_input_error(models: dict[str, RobotModel]) -> None:
    with pytest.raises(armlab.InputError, match="no pose 'sleep'"):
        models["puma"].pose("sleep")


@pytest.mark.parametrize("arm", ARMS)
def test_supply_voltage_and_ik_family(models: dict[str, RobotModel], arm: str) -> None:
    assert models[arm].supply_voltage == 12.0
    assert models[arm].ik_family == arm


@pytest.mark.parametrize("arm", ARMS)
def test_gripper(models: dict[str, RobotModel], arm: str) -> None:
    gripper = models[arm].gripper
    assert gripper is not None
    assert gripper.servo is armlab.get_servo("HS-82MG")
    assert gripper.max_aperture == close(80 * MM)
    assert tuple(gripper.pulse_range) == (600, 2400)
    # linear default calibration: closed at 0°, 80 mm at 180°
    np.testing.assert_allclose(gripper.calibration_angle, [0.0, math.pi], rtol=1e-12)
    np.testing.assert_allclose(gripper.calibration_aperture, [0.0, 80 * MM], rtol=1e-12)
    assert gripper.angle_for_aperture(0.0) == 0.0
    assert gripper.angle_for_aperture(40 * MM) == close(math.pi / 2)
    assert gripper.angle_for_aperture(80 * MM) == close(math.pi)
    with pytest.raises(armlab.InputError, match="aperture"):
        gripper.angle_for_aperture(81 * MM)


def test_models_are_immutable(models: dict[str, RobotModel]) -> None:
    model = models["puma"]
    with pytest.raises(FrozenInstanceError):
        model.name = "other"  # type: ignore[misc]
    with pytest.raises(FrozenInstanceError):
        model.joints[0].lower = 0.0  # type: ignore[misc]
    for array in (model.base, model.tool, model.home, model.lower, model.joints[1].link.com,
                  model.dh_table.d):
        with pytest.raises(ValueError, match="read-only"):
            array[...] = 0.0
    with pytest.raises(TypeError):
        model.poses["home"] = np.ones(6)  # type: ignore[index]
    with pytest.raises(TypeError):
        model.parameters["l1"] = 1.0  # type: ignore[index]


# --------------------------------------------------------------------------------------
# Servo catalog
# --------------------------------------------------------------------------------------

DYNAMIXELS = {"AX-12A": 12, "RX-28": 28, "RX-64": 64}


def test_catalog_contents() -> None:
    catalog = armlab.servo_catalog()
    assert set(catalog) >= {"AX-12A", "RX-28", "RX-64", "HS-82MG"}
    for name, servo in catalog.items():
        assert servo.model == name
        assert armlab.get_servo(name) is servo


@pytest.mark.parametrize(("name", "number"), DYNAMIXELS.items())
def test_dynamixel_position_scale(name: str, number: int) -> None:
    servo = armlab.get_servo(name)
    assert servo.number == number
    assert servo.kind == "dynamixel"
    assert servo.position_max == 1023
    assert servo.position_centre == 512
    assert servo.position_range == close(300 * DEG)
    assert servo.resolution == close(300 * DEG / 1023)
    assert servo.armature > 0


@pytest.mark.parametrize(("name", "mass_g", "gear"),
                         [("AX-12A", 55, 254), ("RX-28", 72, 193), ("RX-64", 125, 200)])
def test_dynamixel_mass_and_gear(name: str, mass_g: float, gear: float) -> None:
    servo = armlab.get_servo(name)
    assert servo.mass == close(mass_g * GRAM)
    assert servo.gear_ratio == gear


def test_nominal_torques_for_the_documents_safety_factors() -> None:
    assert armlab.get_servo("RX-28").nominal_torque == close(28 * KGF_CM)
    assert armlab.get_servo("RX-64").nominal_torque == close(64 * KGF_CM)


def test_gripper_servo_is_pwm() -> None:
    servo = armlab.get_servo("HS-82MG")
    assert servo.kind == "pwm"
    assert servo.position_range == close(180 * DEG)
    assert servo.armature == 0.0


# (servo, V, stall torque N·m, no-load speed rad/s), all from the founding document's table
LISTED_RATINGS = [
    ("AX-12A", 7.0, 12.0 * KGF_CM, per_60deg(0.269)),
    ("AX-12A", 10.0, 16.5 * KGF_CM, per_60deg(0.196)),
    ("AX-12A", 12.0, 1.5, 59 * RPM),
    ("RX-28", 12.0, 28.3 * KGF_CM, per_60deg(0.167)),
    ("RX-28", 16.0, 37.7 * KGF_CM, per_60deg(0.126)),
    ("RX-28", 18.5, 3.7, 85 * RPM),
    ("RX-64", 15.0, 64.4 * KGF_CM, per_60deg(0.188)),
    ("RX-64", 18.0, 77.2 * KGF_CM, per_60deg(0.157)),
    ("RX-64", 18.5, 5.3, 64 * RPM),
]


@pytest.mark.parametrize(("name", "volts", "torque", "speed"), LISTED_RATINGS)
def test_rating_at_a_listed_voltage(name: str, volts: float, torque: float,
                                    speed: float) -> None:
    rating = armlab.get_servo(name).rating_at(volts)
    assert rating.voltage == volts
    assert rating.stall_torque == close(torque)
    assert rating.no_load_speed == close(speed)
    assert rating.extrapolated is False


def test_rx64_at_15_volts_by_hand() -> None:
    rating = armlab.get_servo("RX-64").rating_at(15.0)
    assert rating.stall_torque == close(64.4 * 9.80665e-2)
    assert rating.no_load_speed == close((math.pi / 3) / 0.188)


@pytest.mark.parametrize(("name", "volts"), [("AX-12A", 8.5), ("AX-12A", 11.0),
                                             ("RX-28", 14.0), ("RX-64", 16.5),
                                             ("RX-64", 18.25)])
def test_rating_between_listed_voltages_is_interpolated(name: str, volts: float) -> None:
    listed = sorted((v, t, s) for n, v, t, s in LISTED_RATINGS if n == name)
    (v0, t0, s0), (v1, t1, s1) = next((lo, hi) for lo, hi in pairwise(listed)
                                       if lo[0] < volts < hi[0])
    w = (volts - v0) / (v1 - v0)
    rating = armlab.get_servo(name).rating_at(volts)
    assert rating.voltage == volts
    assert rating.stall_torque == close(t0 + w * (t1 - t0))
    assert rating.no_load_speed == close(s0 + w * (s1 - s0))
    assert rating.extrapolated is False


@pytest.mark.parametrize(("name", "volts", "ref_volts"),
                         [("AX-12A", 6.0, 7.0), ("AX-12A", 14.8, 12.0),
                          ("RX-64", 12.0, 15.0), ("RX-28", 24.0, 18.5)])
def test_rating_outside_listed_voltages_is_proportional_and_marked(
        name: str, volts: float, ref_volts: float) -> None:
    _, _, torque, speed = next(r for r in LISTED_RATINGS if r[0] == name and r[1] == ref_volts)
    rating = armlab.get_servo(name).rating_at(volts)
    assert rating.extrapolated is True
    assert rating.voltage == volts
    assert rating.stall_torque == close(torque * volts / ref_volts)
    assert rating.no_load_speed == close(speed * volts / ref_volts)
    assert f"{ref_volts:g} V" in rating.source


def test_rx64_on_the_12_volt_supply_is_extrapolated() -> None:
    # the arms' supply is 12 V, below the RX-64's listed 15 V
    rating = armlab.get_servo("RX-64").rating_at(12.0)
    assert rating.extrapolated
    assert rating.stall_torque == close(64.4 * KGF_CM * 12 / 15)


def test_pwm_servo_has_no_rating() -> None:
    with pytest.raises(armlab.InputError, match="HS-82MG"):
        armlab.get_servo("HS-82MG").rating_at(5.0)


def test_unknown_servo_is_an_input_error() -> None:
    with pytest.raises(armlab.InputError, match=r"'XL-320'.*AX-12A"):
        armlab.get_servo("XL-320")


# --------------------------------------------------------------------------------------
# A user's own file
# --------------------------------------------------------------------------------------

def _same_model(a: RobotModel, b: RobotModel) -> None:
    assert a.name == b.name and a.n == b.n and a.ik_family == b.ik_family
    for ja, jb in zip(a.joints, b.joints, strict=True):
        assert (ja.name, ja.kind, ja.dh, ja.sign, ja.offset, ja.lower, ja.upper) == (
            jb.name, jb.kind, jb.dh, jb.sign, jb.offset, jb.lower, jb.upper)
        assert ja.link.mass == jb.link.mass
        assert np.array_equal(ja.link.com, jb.link.com)
        assert ja.servo == jb.servo
    assert np.array_equal(a.base, b.base) and np.array_equal(a.tool, b.tool)
    assert set(a.poses) == set(b.poses)
    for key in a.poses:
        assert np.array_equal(a.poses[key], b.poses[key])
    assert dict(a.parameters) == dict(b.parameters)


@pytest.mark.parametrize("arm", ARMS)
def test_a_copied_file_loads_like_the_shipped_one(tmp_path: Path, arm: str) -> None:
    mine = tmp_path / f"my_{arm}.toml"
    shutil.copy(data_file(arm), mine)
    for ref in (mine, str(mine)):
        robot = armlab.load_robot(ref)
        assert robot.model.source == mine
        _same_model(robot.model, armlab.load_robot(arm).model)
    q = armlab.load_robot(arm).pose("rest")
    np.testing.assert_array_equal(armlab.load_robot(mine).fk(q), armlab.load_robot(arm).fk(q))


def test_changing_anthropomorphic_l1_shifts_fk_z_by_the_difference(tmp_path: Path) -> None:
    shipped = data_file("anthropomorphic")
    text = shipped.read_text(encoding="utf-8")
    old_l1 = tomllib.loads(text)["parameters"]["l1"]
    assert text.count(f"l1 = {old_l1!r}") == 1
    new_l1 = 137.25
    mine = tmp_path / "anthro_measured.toml"
    mine.write_text(text.replace(f"l1 = {old_l1!r}", f"l1 = {new_l1!r}"), encoding="utf-8")

    before = armlab.load_robot("anthropomorphic")
    after = armlab.load_robot(mine)
    assert after.model.parameters["l1"] == close(new_l1 * MM)
    assert after.model.placeholders == ("l1",)
    rng = np.random.default_rng(7)
    q = rng.uniform(before.lower, before.upper, size=(200, before.n))
    q = np.vstack([before.home, before.pose("rest"), q])
    T_before, T_after = before.fk(q), after.fk(q)
    dz = (new_l1 - old_l1) * MM
    np.testing.assert_allclose(T_after[:, 2, 3] - T_before[:, 2, 3], dz, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(T_after[:, :3, :3], T_before[:, :3, :3])
    np.testing.assert_array_equal(T_after[:, :2, 3], T_before[:, :2, 3])
    # at home the arm stands upright: z = l1 + l2 + l3 + l4
    assert after.fk(after.home)[2, 3] == close((new_l1 + 200 + 155 + 206) * MM)


def test_missing_file_is_an_input_error(tmp_path: Path) -> None:
    with pytest.raises(armlab.InputError, match="no robot"):
        armlab.load_robot(tmp_path / "nowhere.toml")
    with pytest.raises(armlab.InputError, match="'delta'"):
        armlab.load_robot("delta")


def test_unreadable_path_is_a_model_error(tmp_path: Path) -> None:
    with pytest.raises(armlab.ModelError) as info:
        armlab.load_robot(tmp_path)      # a directory
    assert info.value.path == tmp_path
    assert "cannot be read" in str(info.value)


# --------------------------------------------------------------------------------------
# Malformed files
# --------------------------------------------------------------------------------------
# Each case edits one shipped file: `old` must occur exactly once and becomes `new`.
# `field` is the dotted path the error must name, `value` what it must carry, and
# `shown` how the bad value appears in the message.

@dataclass(frozen=True)
class Case:
    id: str
    arm: str
    old: str
    new: str
    field: str
    value: object
    shown: str


SCARA_GRIPPER = 'calibration = { angle = [0, 180], aperture = [0, 80] }'
SCARA_UNITS = '[units]\nlength = "mm"\nangle = "deg"\nmass = "g"\n'
PUMA_ROW1 = 'dh = { d = "l1", theta = 0, a = 0, alpha = -90 }'

CASES = [
    Case("toml-syntax", "scara", 'name = "scara"', 'name = "scara', "<file>",
         "toml-syntax.toml", "not valid TOML"),
    Case("missing-units", "scara", SCARA_UNITS, "", "units", None,
         "units = None: required field is missing"),
    Case("unknown-unit", "scara", 'length = "mm"', 'length = "inch"', "units.length",
         "inch", "'inch'"),
    Case("unknown-mass-unit", "puma", 'mass = "g"\n', 'mass = "lb"\n', "units.mass", "lb",
         "'lb'"),
    Case("unknown-top-level-field", "scara", "format = 1\n", 'format = 1\ncolour = "red"\n',
         "colour", "red", "'red'"),
    Case("unsupported-format", "puma", "format = 1\n", "format = 2\n", "format", 2, "= 2"),
    Case("misspelt-robot-field", "puma", "supply_voltage = 12.0", "supply_volts = 12.0",
         "robot.supply_volts", 12.0, "12.0"),
    Case("misspelt-joint-field", "scara", "limits = [20, 200]", "limts = [20, 200]",
         "joints[2].limts", [20, 200], "[20, 200]"),
    Case("misspelt-link-field", "puma", "link = { mass = 93.59, com = [0, 0, 0] }",
         "link = { mass = 93.59, cog = [0, 0, 0] }", "joints[3].link.cog", [0, 0, 0],
         "[0, 0, 0]"),
    Case("limits-reversed", "scara", "limits = [20, 200]", "limits = [200, 20]",
         "joints[2].limits", [200, 20], "[200.0, 20.0]"),
    Case("limits-three-numbers", "puma", 'limits = [-90, 90]\nlimit_source = "RX-28',
         'limits = [-90, 0, 90]\nlimit_source = "RX-28', "joints[2].limits", [-90, 0, 90],
         "[-90, 0, 90]"),
    Case("unknown-joint-type", "scara", 'type = "prismatic"', 'type = "linear"',
         "joints[2].type", "linear", "'linear'"),
    Case("non-numeric-dh-angle", "anthropomorphic",
         "dh = { d = 0, theta = 0, a = 0, alpha = 90 }",
         'dh = { d = 0, theta = 0, a = 0, alpha = "90deg" }', "joints[3].dh.alpha", "90deg",
         "'90deg'"),
    Case("boolean-dh-length", "puma", 'dh = { d = 0, theta = 0, a = "l2", alpha = 0 }',
         'dh = { d = true, theta = 0, a = "l2", alpha = 0 }', "joints[1].dh.d", True,
         "True"),
    Case("dh-names-missing-parameter", "puma", 'a = "l2"', 'a = "l7"', "joints[1].dh.a",
         "l7", "'l7'"),
    Case("dh-names-missing-negated-parameter", "scara", 'd = "-l6"', 'd = "-l7"',
         "joints[3].dh.d", "-l7", "'-l7'"),
    Case("base-names-missing-parameter", "scara", '[base]\ndh = { d = "l1"',
         '[base]\ndh = { d = "l9"', "base.dh.d", "l9", "'l9'"),
    Case("non-numeric-parameter", "scara", "l2 = 40.0", 'l2 = "forty"', "parameters.l2",
         "forty", "'forty'"),
    Case("placeholder-names-missing-parameter", "anthropomorphic", 'placeholders = ["l1"]',
         'placeholders = ["l9"]', "robot.placeholders", "l9", "'l9'"),
    Case("unknown-servo-model", "puma", 'model = "RX-28", id = 3',
         'model = "RX-24F", id = 3', "joints[2].servo.model", "RX-24F", "'RX-24F'"),
    Case("bus-id-out-of-range", "anthropomorphic", "id = 5", "id = 300",
         "joints[4].servo.id", 300, "300"),
    Case("duplicate-joint-name", "puma", 'name = "theta5"', 'name = "theta4"',
         "joints[4].name", "theta4", "'theta4'"),
    Case("sign-2", "scara", "\nsign = -1\n", "\nsign = 2\n", "joints[2].sign", 2, "= 2"),
    Case("home-outside-limits", "puma", "home = [0, 0, 0, 0, 0, 0]",
         "home = [0, 100, 0, 0, 0, 0]", "poses.home", [0, 100, 0, 0, 0, 0],
         "theta2 = 100"),
    Case("home-prismatic-outside-limits", "scara", "home = [0, 0, 20, 0]",
         "home = [0, 0, 0, 0]", "poses.home", [0, 0, 0, 0], "l5 = 0"),
    Case("home-missing", "scara", "home = [0, 0, 20, 0]", "", "poses.home", None,
         "required pose is missing"),
    Case("pose-wrong-length", "scara", "rest = [90, -140, 200, 0]", "rest = [90, -140, 200]",
         "poses.rest", [90, -140, 200], "expected 4 numbers, got 3"),
    Case("negative-mass", "anthropomorphic", "link = { mass = 140,", "link = { mass = -140,",
         "joints[2].link.mass", -140, "-140"),
    Case("com-two-numbers", "anthropomorphic", "com = [97.62, 0, 0]", "com = [97.62, 0]",
         "joints[2].link.com", [97.62, 0], "[97.62, 0]"),
    Case("inertia-not-psd", "scara", "link = { mass = 450.1, com = [101.85, 0, 0] }",
         "link = { mass = 450.1, com = [101.85, 0, 0], inertia = [1, 1, 1, 5, 0, 0] }",
         "joints[0].link.inertia", [1, 1, 1, 5, 0, 0], "[1, 1, 1, 5, 0, 0]"),
    Case("inertia-named-missing-diagonal", "scara",
         "link = { mass = 450.1, com = [101.85, 0, 0] }",
         "link = { mass = 450.1, com = [101.85, 0, 0], inertia = { xx = 1, yy = 1 } }",
         "joints[0].link.inertia.zz", None, "required field is missing"),
    Case("inertia-named-unknown", "scara", "link = { mass = 450.1, com = [101.85, 0, 0] }",
         "link = { mass = 450.1, com = [101.85, 0, 0], inertia = "
         "{ ixx = 1, yy = 1, zz = 1 } }", "joints[0].link.inertia.ixx", 1, "unknown field"),
    Case("base-dh-and-xyz", "scara", "[base]\n", "[base]\nxyz = [0, 0, 1]\n", "base.dh",
         {"d": "l1", "theta": 0, "a": 0, "alpha": 0}, "'l1'"),
    Case("gripper-calibration-not-increasing", "scara", SCARA_GRIPPER,
         "calibration = { angle = [0, 60, 120, 180], aperture = [0, 50, 50, 80] }",
         "gripper.calibration.aperture", [0, 50, 50, 80], "[0, 50, 50, 80]"),
    Case("gripper-calibration-not-reaching-max", "puma", "aperture = [0, 80] }",
         "aperture = [0, 70] }", "gripper.calibration.aperture", [0, 70], "[0, 70]"),
    Case("ik-family-unknown", "scara", 'ik = "scara"', 'ik = "delta"', "robot.ik", "delta",
         "'delta'"),
    Case("ik-family-puma-alpha-changed", "puma", PUMA_ROW1, PUMA_ROW1.replace("-90", "-80"),
         "joints[0].dh.alpha", -80.0, "-80"),
    Case("ik-family-scara-prismatic-made-revolute", "scara", 'type = "prismatic"',
         'type = "revolute"', "joints[2].type", "revolute", "'revolute'"),
    Case("duplicate-bus-id", "scara", "id = 3", "id = 2", "joints[3].servo.id", 2, "= 2"),
    Case("unknown-field-in-units", "scara", 'mass = "g"\n', 'mass = "g"\ntorque = "N*m"\n',
         "units.torque", "N*m", "'N*m'"),
    Case("unknown-field-in-gripper-calibration", "scara", SCARA_GRIPPER,
         "calibration = { angle = [0, 180], aperture = [0, 80], aperture_mm = [0, 80] }",
         "gripper.calibration.aperture_mm", [0, 80], "[0, 80]"),
    Case("gripper-calibration-angle-not-monotonic", "scara", SCARA_GRIPPER,
         "calibration = { angle = [0, 120, 90], aperture = [0, 40, 80] }",
         "gripper.calibration.angle", [0, 120, 90], "[0, 120, 90]"),
    Case("gripper-calibration-angle-beyond-servo", "scara", SCARA_GRIPPER,
         "calibration = { angle = [0, 270], aperture = [0, 80] }",
         "gripper.calibration.angle", [0, 270], "[0, 270]"),
    Case("gripper-negative-pulse", "scara", "pulse_range = [600, 2400]",
         "pulse_range = [-600, 2400]", "gripper.pulse_range", [-600, 2400], "[-600, 2400]"),
    Case("servo-and-board-actuator", "scara", 'servo = { model = "AX-12A", id = 1 }',
         'servo = { model = "AX-12A", id = 1 }\nactuator = "board"', "joints[0].actuator",
         "board", "'board'"),
]


def _case_params(cases: list[Case]) -> list[object]:
    return [pytest.param(c, id=c.id) for c in cases]


def write_variant(tmp_path: Path, case: Case) -> Path:
    text = data_file(case.arm).read_text(encoding="utf-8")
    assert text.count(case.old) == 1, f"{case.id}: {case.old!r} must occur once"
    path = tmp_path / f"{case.id}.toml"
    path.write_text(text.replace(case.old, case.new), encoding="utf-8")
    return path


def _equal(found: object, expected: object) -> bool:
    if isinstance(found, bool) or isinstance(expected, bool):
        return found is expected
    if isinstance(expected, float):
        return isinstance(found, int | float) and math.isclose(found, expected, rel_tol=1e-9)
    return found == expected


@pytest.mark.parametrize("case", _case_params(CASES))
def test_malformed_file_raises_model_error_with_context(tmp_path: Path, case: Case) -> None:
    path = write_variant(tmp_path, case)
    with pytest.raises(armlab.ModelError) as info:
        armlab.load_robot(path)
    err = info.value
    text = str(err)
    assert err.path == path
    assert path.name in text
    assert err.field == case.field
    assert case.field in text
    assert _equal(err.value, case.value), err.value
    assert case.shown in text
    assert "\n" not in text


STRUCTURE_CASES = [c for c in CASES if c.id.startswith("ik-family-")
                   and c.id != "ik-family-unknown"]


@pytest.mark.parametrize("case", STRUCTURE_CASES, ids=lambda c: c.id)
def test_ik_family_mismatch_names_the_row(tmp_path: Path, case: Case) -> None:
    # what holds today of the cases above whose `.field` is not exact
    path = write_variant(tmp_path, case)
    with pytest.raises(armlab.ModelError) as info:
        armlab.load_robot(path)
    err = info.value
    assert err.path == path and path.name in str(err)
    assert err.field.endswith(case.field) and case.field in str(err)
    assert _equal(err.value, case.value)
    assert "numeric" in str(err)   # says how to fall back


def test_ik_family_mismatch_loads_with_numeric_ik(tmp_path: Path) -> None:
    case = next(c for c in CASES if c.id == "ik-family-puma-alpha-changed")
    path = write_variant(tmp_path, case)
    text = path.read_text(encoding="utf-8")
    path.write_text(text.replace('ik = "puma"', 'ik = "numeric"'), encoding="utf-8")
    robot = armlab.load_robot(path)
    assert robot.model.ik_family is None
    assert robot.model.joints[0].dh.alpha == close(-80 * DEG)


def test_duplicate_bus_id_is_rejected(tmp_path: Path) -> None:
    # what holds today of the duplicate-bus-id case (its field path is not exact)
    case = next(c for c in CASES if c.id == "duplicate-bus-id")
    path = write_variant(tmp_path, case)
    with pytest.raises(armlab.ModelError, match="duplicate servo bus ID") as info:
        armlab.load_robot(path)
    assert info.value.path == path and path.name in str(info.value)
    assert info.value.value == 2


def test_syntax_error_is_translated_once(tmp_path: Path) -> None:
    case = CASES[0]
    path = write_variant(tmp_path, case)
    line = data_file(case.arm).read_text(encoding="utf-8").splitlines().index(case.old) + 1
    with pytest.raises(armlab.ModelError) as info:
        armlab.load_robot(path)
    assert isinstance(info.value.__cause__, tomllib.TOMLDecodeError)
    assert f"line {line}" in str(info.value)


def test_model_error_is_a_value_error_and_an_armlab_error() -> None:
    assert issubclass(armlab.ModelError, ValueError)
    assert issubclass(armlab.ModelError, armlab.ArmlabError)
    err = armlab.ModelError(None, "joints[2].limits", [1, 0], "reversed")
    assert err.path is None
    assert str(err) == "joints[2].limits = [1, 0]: reversed"


def test_inertia_by_named_components_equals_the_array(tmp_path: Path) -> None:
    """{xx, yy, zz, xy, xz, yz} and the array [Ixx, Iyy, Izz, Ixy, Ixz, Iyz] are one tensor;
    products left out are 0. Values in g·mm², as the file's units say."""
    old = "link = { mass = 450.1, com = [101.85, 0, 0] }"
    forms = {
        "array": "inertia = [900, 800, 700, -30, 20, -10]",
        "named": "inertia = { yy = 800, xx = 900, zz = 700, yz = -10, xy = -30, xz = 20 }",
        "diagonal": "inertia = { xx = 900, yy = 800, zz = 700 }",
    }
    tensors = {}
    for name, form in forms.items():
        path = tmp_path / f"{name}.toml"
        text = data_file("scara").read_text(encoding="utf-8")
        path.write_text(text.replace(old, old[:-2] + ", " + form + " }"), encoding="utf-8")
        tensors[name] = armlab.load_robot(path).model.joints[0].link.inertia
    g_mm2 = 1e-3 * 1e-6
    expected = np.array([[900, -30, 20], [-30, 800, -10], [20, -10, 700]]) * g_mm2
    np.testing.assert_allclose(tensors["array"], expected, rtol=1e-15)
    np.testing.assert_array_equal(tensors["named"], tensors["array"])
    np.testing.assert_allclose(tensors["diagonal"], np.diag([900, 800, 700]) * g_mm2,
                               rtol=1e-15)


def test_the_file_accepts_every_closed_form_family_and_no_other() -> None:
    # the loader's list of `ik` values (the model layer cannot import kinematics) and the
    # families kinematics has must name the same ones
    from armlab.kinematics.ik import AUTO, FAMILIES, NUMERIC
    from armlab.model.loader import IK_FAMILIES
    assert sorted(IK_FAMILIES) == sorted([AUTO, NUMERIC, *FAMILIES])
    assert len(set(IK_FAMILIES)) == len(IK_FAMILIES)

"""The model file describes any serial DH arm: the Robotics Toolbox's DH zoo, converted
by armlab's own converter (:func:`armlab.model.from_toolbox`) and loaded by its loader,
agrees with the Toolbox on FK, the Jacobian and inverse dynamics to rounding error at
seeded random configurations; and the file's new fields (a generic actuator, no supply
voltage without Dynamixel servos, a 4 × 4 base or tool) load, or are refused naming the
file and the field.

The Toolbox's compiled ``rne`` mishandles a rotated base (the P8's: it disagrees with
the potential energy's gradient); its own Python ``rne_python`` is used for such arms.
"""

from __future__ import annotations

import re
from types import SimpleNamespace

import numpy as np
import pytest

from armlab.dynamics import friction_torques, gravity_torques, inverse_dynamics
from armlab.errors import InputError, ModelError
from armlab.kinematics import forward_kinematics, jacobian
from armlab.model import RobotModel, from_toolbox, model_from_text, to_toolbox
from zoo_testutils import ZOO, toolbox_robot, zoo_model, zoo_text

SAMPLES = 40
G = 9.81


def _states(model, seed):   # type: ignore[no-untyped-def]
    rng = np.random.default_rng(seed)
    q = rng.uniform(model.lower, model.upper, size=(SAMPLES, model.n))
    return q, rng.normal(size=q.shape), rng.normal(size=q.shape)


@pytest.mark.parametrize("name", ZOO)
def test_zoo_kinematics_agree_with_the_toolbox(name: str) -> None:
    model, robot = zoo_model(name), toolbox_robot(name)
    q, _, _ = _states(model, 1)
    for qi in q:
        np.testing.assert_allclose(forward_kinematics(model, qi), robot.fkine(qi).A,
                                   rtol=0, atol=1e-12)
        np.testing.assert_allclose(jacobian(model, qi), robot.jacob0(qi), rtol=0,
                                   atol=1e-12)


def _has_dynamics(robot) -> bool:   # type: ignore[no-untyped-def]
    return any(float(link.m) > 0 or float(link.Jm) > 0 for link in robot.links)


DYNAMIC = [name for name in ZOO if name in ("Puma560", "Stanford", "IRB140", "UR3", "UR5",
                                            "UR10", "P8", "TwoLink", "Panda")]


@pytest.mark.parametrize("name", DYNAMIC)
def test_zoo_inverse_dynamics_agree_with_the_toolbox(name: str) -> None:
    """τ = rne(q, q̇, q̈), the armature (Jm·G²) included on both sides, friction off."""
    model, robot = zoo_model(name), toolbox_robot(name).nofriction(True, True)
    assert _has_dynamics(robot)
    rotated = not np.allclose(robot.base.R, np.eye(3))
    rne = robot.rne_python if rotated else robot.rne
    q, qd, qdd = _states(model, 2)
    for args in zip(q, qd, qdd, strict=True):
        expected = rne(*args, gravity=[0.0, 0.0, -G])
        got = inverse_dynamics(model, *args, gravity=G)
        np.testing.assert_allclose(got, expected, rtol=1e-10,
                                   atol=1e-10 * max(1.0, float(np.abs(expected).max())))


LINK_PARAMETERS = ("a", "d", "alpha", "theta", "offset", "isprismatic", "isflip", "m", "r",
                   "I", "Jm", "G", "B", "Tc")


@pytest.mark.parametrize("name", ZOO)
def test_converting_back_reproduces_the_toolbox_arm(name: str) -> None:
    """to_toolbox(from_toolbox(robot)) has the robot's every parameter (to rounding: the
    modified arms' links go through the standard frames and back), its convention, its
    limits where it gives them, its base and tool."""
    robot, back = toolbox_robot(name), to_toolbox(zoo_model(name))
    assert back.mdh == robot.mdh and back.n == robot.n
    for i, (given, got) in enumerate(zip(robot.links, back.links, strict=True)):
        for key in LINK_PARAMETERS:
            np.testing.assert_allclose(np.asarray(getattr(got, key), dtype=float),
                                       np.asarray(getattr(given, key), dtype=float),
                                       rtol=1e-14, atol=1e-15, err_msg=f"link {i} {key}")
        if given.qlim is not None:
            np.testing.assert_array_equal(got.qlim, given.qlim)
    np.testing.assert_allclose(back.base.A, robot.base.A, rtol=0, atol=1e-15)
    np.testing.assert_allclose(back.tool.A, robot.tool.A, rtol=0, atol=1e-15)


def test_a_modified_file_loads_as_the_standard_rows_its_chain_equals() -> None:
    """The Panda's modified rows: standard row i takes row i's d, θ and row i+1's a, α;
    the base takes row 1's RotX(α)·TransX(a) (here identity: a = α = 0)."""
    model, robot = zoo_model("Panda"), toolbox_robot("Panda")
    assert model.modified_lead == (robot.links[0].a, robot.links[0].alpha)
    for i, joint in enumerate(model.joints):
        nxt = robot.links[i + 1] if i + 1 < robot.n else None
        assert joint.dh.d == robot.links[i].d
        assert joint.dh.a == (nxt.a if nxt else 0.0)
        assert joint.dh.alpha == (nxt.alpha if nxt else 0.0)


def test_an_unknown_dh_convention_is_refused_naming_the_field() -> None:
    text = zoo_text("Panda").replace('dh = "modified"', 'dh = "craig"')
    with pytest.raises(ModelError, match=r"robot\.dh = 'craig': expected one of "
                       r"'standard', 'modified'"):
        model_from_text(text)


@pytest.mark.parametrize("name", ["Puma560", "Stanford", "P8"])
def test_without_the_armature_both_give_the_links_alone(name: str) -> None:
    """armature=False against the Toolbox robot with every Jm set to 0."""
    model, robot = zoo_model(name), toolbox_robot(name).nofriction(True, True)
    assert any(float(link.Jm) > 0 for link in robot.links)
    for link in robot.links:
        link.Jm = 0.0
    q, qd, qdd = _states(model, 4)
    for args in zip(q[:10], qd[:10], qdd[:10], strict=True):
        expected = robot.rne_python(*args, gravity=[0.0, 0.0, -G])
        got = inverse_dynamics(model, *args, gravity=G, armature=False)
        np.testing.assert_allclose(got, expected, rtol=1e-10,
                                   atol=1e-10 * max(1.0, float(np.abs(expected).max())))


def test_the_puma_560_keeps_its_motor_side_parameters() -> None:
    """The Toolbox's motor-side Jm, G (negative on joints 1 and 3) reach the generic
    actuator; the armature is Jm·G²; friction is moved to the joint side."""
    model, robot = zoo_model("Puma560"), toolbox_robot("Puma560")
    for joint, link in zip(model.joints, robot.links, strict=True):
        drive = joint.drive
        assert joint.actuator == "generic" and drive is not None and joint.servo is None
        assert drive.gear_ratio == link.G and drive.motor_inertia == link.Jm
        assert joint.armature == pytest.approx(link.Jm * link.G**2, rel=1e-15)
        assert drive.viscous == pytest.approx(link.B * link.G**2, rel=1e-15)
        assert drive.coulomb == pytest.approx((link.Tc[0] * abs(link.G),
                                               -link.Tc[1] * abs(link.G)), rel=1e-15)
    assert model.supply_voltage is None


_LINK_FIELDS = ("a", "d", "alpha", "theta", "offset", "isprismatic", "isflip", "qlim",
                "m", "r", "I", "Jm", "G", "B", "Tc")


def _duck(robot):   # type: ignore[no-untyped-def]
    """A stand-in with the DHRobot's attributes the converter reads (which a Toolbox
    robot will not let a test change, e.g. qlim = None on a prismatic joint)."""
    links = [SimpleNamespace(**{k: getattr(link, k) for k in _LINK_FIELDS})
             for link in robot.links]
    return SimpleNamespace(name=robot.name, manufacturer=robot.manufacturer, links=links,
                           base=robot.base, tool=robot.tool, mdh=robot.mdh)


def test_a_toolbox_joint_without_limits_gets_the_stated_choice() -> None:
    """The Cobra 600's last joint has qlim = None: ±180°, and the file says so."""
    model = zoo_model("Cobra600")
    assert (model.joints[3].lower, model.joints[3].upper) == (-np.pi, np.pi)
    assert "±180°" in model.joints[3].limit_source
    robot = _duck(toolbox_robot("Cobra600"))
    robot.links[2].qlim = None          # a prismatic joint's limits cannot be guessed
    with pytest.raises(InputError, match=r"joint 3 is prismatic .* prismatic_limits"):
        from_toolbox(robot)
    text = from_toolbox(robot, prismatic_limits=(0.0, 0.2))
    assert model_from_text(text).joints[2].upper == 0.2


def test_the_toolbox_irb140_unit_slip_is_refused_naming_the_field() -> None:
    """The Toolbox's own IRB 140 puts link 2's COM 198 km away; armlab refuses it."""
    pytest.importorskip("roboticstoolbox")
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from roboticstoolbox.models import DH
        robot = DH.IRB140()
    with pytest.raises(ModelError, match=re.escape("joints[1].link.com = ")):
        model_from_text(from_toolbox(robot))


# ----------------------------------------------------------------------------------
# the file's fields, on the converted Puma 560's text
# ----------------------------------------------------------------------------------

def _edited(old: str, new: str, count: int = 1) -> str:
    text = zoo_text("Puma560")
    assert old in text
    return text.replace(old, new, count)


def test_supply_voltage_is_required_only_by_dynamixel_servos_or_the_board() -> None:
    servo = _edited("actuator = { gear_ratio = -62.6111",
                    'servo = { model = "MX-106", id = 1 }\n# { gear_ratio = -62.6111')
    servo = re.sub(r"\n# \{[^\n]*", "", servo)
    with pytest.raises(ModelError, match=r"robot\.supply_voltage = None: required: joint "
                       r"q1 is driven by a Dynamixel servo"):
        model_from_text(servo.replace("limits = [-2.792526803190927, 2.792526803190927]",
                                      "limits = [-2.6, 2.6]"))


@pytest.mark.parametrize(("old", "new", "field", "problem"), [
    ("gear_ratio = -62.6111", "gear_ratio = 0", "joints[0].actuator.gear_ratio",
     "must not be 0"),
    ("viscous = 5.801821767950799", "viscous = -1", "joints[0].actuator.viscous",
     "must not be negative"),
    ("coulomb = [24.7313845, 27.2358285]", "coulomb = [24.7, -1]",
     "joints[0].actuator.coulomb", "expected magnitudes"),
    ("motor_inertia = 0.0002", "motor_inertia = 0.0002, torque = 3",
     "joints[0].actuator.torque", "unknown field"),
    ("motor_inertia = 0.0002", "motor_inertia = 0.0002, effort = -3",
     "joints[0].actuator.effort", "must be positive"),
])
def test_a_bad_generic_actuator_is_refused_naming_the_field(
        old: str, new: str, field: str, problem: str) -> None:
    with pytest.raises(ModelError, match=re.escape(field) + r" = .*" + re.escape(problem)):
        model_from_text(_edited(old, new))


def test_a_generic_actuator_gives_its_effort_and_velocity_in_si() -> None:
    text = _edited("motor_inertia = 0.0002", "motor_inertia = 0.0002, effort = 97.6, "
                   "velocity = 8.0")
    drive = model_from_text(text).joints[0].drive
    assert drive is not None and (drive.effort, drive.velocity) == (97.6, 8.0)


IDENTITY = "matrix = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], " \
           "[0.0, 0.0, 0.0, 1.0]]"


def test_a_base_matrix_loads_as_given() -> None:
    c, s = float(np.cos(0.3)), float(np.sin(0.3))
    rows = [[c, -s, 0.0, 0.1], [s, c, 0.0, -0.2], [0.0, 0.0, 1.0, 0.5], [0.0, 0.0, 0.0, 1.0]]
    text = _edited(IDENTITY, "matrix = " + repr(rows))
    np.testing.assert_allclose(model_from_text(text).base, rows, rtol=0, atol=1e-15)


@pytest.mark.parametrize(("rows", "problem"), [
    ("[[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1]]", "last row"),
    ("[[1, 0, 0, 0], [0, 2, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]", "not a rotation"),
    ("[[-1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]", "det = -1"),
    ("[[1, 0, 0], [0, 1, 0], [0, 0, 1]]", "expected 4 rows of 4 numbers"),
])
def test_a_bad_matrix_is_refused_naming_the_field(rows: str, problem: str) -> None:
    for table in ("base", "tool"):
        text = zoo_text("Puma560").replace(f"[{table}]\n{IDENTITY}",
                                           f"[{table}]\nmatrix = {rows}")
        with pytest.raises(ModelError, match=re.escape(f"{table}.matrix = ") + ".*"
                           + re.escape(problem)):
            model_from_text(text)


def _random_toolbox_arm(seed: int, modified: bool,   # type: ignore[no-untyped-def]
                        flips: bool = False):
    """A seeded random 6-joint Toolbox arm: prismatic joints (flipped ones if ``flips``),
    offsets, every link with mass, COM and a full inertia tensor, motor inertia and
    friction, a rotated base and tool."""
    pytest.importorskip("roboticstoolbox")
    import roboticstoolbox as rtb
    from spatialmath import SE3
    rng = np.random.default_rng(seed)
    links = []
    for i in range(6):
        prismatic = i in (2, 4)
        A = rng.normal(size=(3, 3))
        kinds = ((rtb.PrismaticMDH if prismatic else rtb.RevoluteMDH) if modified
                 else (rtb.PrismaticDH if prismatic else rtb.RevoluteDH))
        common = dict(a=rng.uniform(-0.3, 0.3), alpha=rng.uniform(-np.pi, np.pi),
                      offset=rng.uniform(-0.5, 0.5), m=rng.uniform(0.5, 3.0),
                      r=rng.uniform(-0.1, 0.1, 3), I=A @ A.T * 0.01 + np.eye(3) * 0.01,
                      Jm=rng.uniform(0, 1e-4), G=rng.choice([-1, 1]) * rng.uniform(1, 100),
                      B=rng.uniform(0, 1e-3), Tc=[rng.uniform(0, 0.1), -rng.uniform(0, 0.1)],
                      flip=bool(rng.integers(2)) and flips,
                      qlim=[0.1, 0.5] if prismatic else [-2.5, 2.5])
        variable = ({"theta": rng.uniform(-np.pi, np.pi)} if prismatic
                    else {"d": rng.uniform(-0.3, 0.3)})
        links.append(kinds(**variable, **common))
    base = SE3.Rx(rng.uniform(-1, 1)) * SE3.Trans(*rng.uniform(-0.2, 0.2, 3))
    tool = SE3.Ry(rng.uniform(-1, 1)) * SE3.Trans(*rng.uniform(-0.1, 0.1, 3))
    return rtb.DHRobot(links, name=f"random{seed}", base=base, tool=tool)


@pytest.mark.parametrize("modified", [False, True], ids=["standard", "modified"])
@pytest.mark.parametrize("seed", range(4))
def test_random_arms_agree_with_the_toolbox(seed: int, modified: bool) -> None:
    """Beyond the zoo: random arms in either convention, prismatic and flipped joints,
    full inertia tensors, friction and a rotated base (the Python rne, see the module
    doc): FK, Jacobian, rne with friction, and back."""
    robot = _random_toolbox_arm(seed, modified)
    _agree(robot, modified, seed, dynamics=True)


@pytest.mark.parametrize("modified", [False, True], ids=["standard", "modified"])
def test_random_arms_with_flipped_joints(modified: bool) -> None:
    """A flipped Toolbox joint (q enters as −q + offset) is ``sign = -1``: FK, Jacobian
    and the parameters back agree. The Toolbox's rne returns a flipped joint's torque
    about its axis, not the force conjugate to q (its sign is wrong there; its compiled
    rne differs further), so the dynamics are judged by the potential energy instead:
    armlab's gravity torques are its gradient."""
    robot = _random_toolbox_arm(7, modified, flips=True)
    assert any(link.isflip for link in robot.links)
    model = _agree(robot, modified, 7, dynamics=False)
    q = _states(model, 7)[0][0]

    def energy(qi: np.ndarray) -> float:
        frames = forward_kinematics(model, qi, frames=True)
        return sum(j.link.mass * G * float((T[:3, :3] @ j.link.com + T[:3, 3])[2])
                   for j, T in zip(model.joints, frames[1:], strict=False))
    step = 1e-6
    gradient = [(energy(q + step * e) - energy(q - step * e)) / (2 * step)
                for e in np.eye(model.n)]
    np.testing.assert_allclose(gravity_torques(model, q), gradient, rtol=1e-6, atol=1e-6)


def _agree(robot, modified: bool, seed: int,   # type: ignore[no-untyped-def]
           dynamics: bool) -> RobotModel:
    model = model_from_text(from_toolbox(robot))
    assert (model.modified_lead is not None) == modified
    q, qd, qdd = _states(model, seed)
    for args in zip(q[:10], qd[:10], qdd[:10], strict=True):
        np.testing.assert_allclose(forward_kinematics(model, args[0]),
                                   robot.fkine(args[0]).A, rtol=0, atol=1e-12)
        np.testing.assert_allclose(jacobian(model, args[0]), robot.jacob0(args[0]),
                                   rtol=0, atol=1e-12)
        if not dynamics:
            continue
        expected = robot.rne_python(*args, gravity=[0.0, 0.0, -G])
        got = inverse_dynamics(model, *args, gravity=G) + friction_torques(model, args[1])
        np.testing.assert_allclose(got, expected, rtol=1e-10, atol=1e-10)
    back = to_toolbox(model)
    for given, got_link in zip(robot.links, back.links, strict=True):
        for key in LINK_PARAMETERS:
            np.testing.assert_allclose(np.asarray(getattr(got_link, key), dtype=float),
                                       np.asarray(getattr(given, key), dtype=float),
                                       rtol=1e-13, atol=1e-14, err_msg=key)
    return model


def test_a_nameless_toolbox_robot_gets_a_name() -> None:
    robot = _duck(toolbox_robot("Planar2"))
    robot.name = ""
    assert model_from_text(from_toolbox(robot)).name == "toolbox-arm"

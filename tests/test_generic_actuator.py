"""A generic actuator's figures are the ones every layer uses: its friction in
``friction_torques`` (the Toolbox's ``rne`` with friction to rounding), its velocity as
the trajectory's speed limit, its effort and velocity in ``armlab info``."""

from __future__ import annotations

import numpy as np
import pytest

from armlab.dynamics import friction_torques, inverse_dynamics
from armlab.errors import InputError
from armlab.model import load_model, model_from_text
from armlab.trajectory import motion_limits
from armlab_testutils import run_cli
from zoo_testutils import toolbox_robot, zoo_model, zoo_text

G = 9.81


@pytest.mark.parametrize("name", ["Puma560", "P8"])
def test_friction_makes_the_toolbox_rne_with_its_friction(name: str) -> None:
    """rne with the Toolbox's motor-side friction (B·G², Tc·|G|, asymmetric) =
    inverse_dynamics + friction_torques; P8's rotated base takes the Python rne."""
    model, robot = zoo_model(name), toolbox_robot(name)
    rne = robot.rne if np.allclose(robot.base.R, np.eye(3)) else robot.rne_python
    rng = np.random.default_rng(5)
    q = rng.uniform(model.lower, model.upper, size=(30, model.n))
    qd, qdd = rng.normal(size=q.shape), rng.normal(size=q.shape)
    qd[0] = 0.0                                   # at rest: no Coulomb term
    qd[1] = -qd[1]
    got = inverse_dynamics(model, q, qd, qdd) + friction_torques(model, qd)
    for k in range(len(q)):
        expected = rne(q[k], qd[k], qdd[k], gravity=[0.0, 0.0, -G])
        np.testing.assert_allclose(got[k], expected, rtol=1e-10, atol=1e-9)


def test_friction_of_a_servo_arm_is_its_catalog_estimate() -> None:
    model = load_model("puma")
    servo = model.joints[0].servo
    assert servo is not None
    qd = np.array([0.5, -0.5, 0.0, 0.0, 0.0, 0.0])
    tau = friction_torques(model, qd)
    assert tau[0] == pytest.approx(servo.model.viscous_friction * 0.5
                                   + servo.model.coulomb_friction, rel=1e-15)
    assert tau[2] == 0.0 and tau.shape == (6,)
    assert friction_torques(model, np.zeros((4, 2, 6))).shape == (4, 2, 6)
    with pytest.raises(InputError, match="qd"):
        friction_torques(model, np.full(6, np.nan))


def _with_figures() -> str:
    text = zoo_text("Puma560")
    old = "actuator = { gear_ratio = -62.6111"
    assert old in text
    return text.replace(old, "actuator = { effort = 97.6, velocity = 2.5, "
                             "gear_ratio = -62.6111", 1)


def test_the_velocity_of_a_generic_actuator_is_the_speed_limit() -> None:
    limits = motion_limits(model_from_text(_with_figures()))
    assert limits.velocity[0] == 2.5
    assert limits.velocity_source[0] == "the generic actuator's velocity"
    assert "gives no velocity" in limits.velocity_source[1]


def test_info_names_the_generic_actuator(capsys: pytest.CaptureFixture[str],
                                        tmp_path: object) -> None:
    from pathlib import Path
    path = Path(str(tmp_path)) / "puma560.toml"
    path.write_text(_with_figures(), encoding="utf-8")
    code, out, _ = run_cli(capsys, "info", str(path))
    assert code == 0
    assert "generic actuator (97.6 N·m, 143.239 deg/s, gear -62.6111)" in out


def test_an_arm_of_generic_actuators_needs_no_supply_until_servos_are_sized() -> None:
    """The plant builds (every joint torque-input: a generic actuator has no servo law);
    sizing Dynamixel servos for it asks for the supply it lacks."""
    from armlab.dynamics import size_actuators
    from armlab.sim import ServoBank
    from armlab.sim.servo_laws import ACT_NONE
    model = zoo_model("Puma560")
    bank = ServoBank(model)
    assert list(bank.kind) == [ACT_NONE] * model.n
    with pytest.raises(InputError, match="Puma 560 has no supply_voltage: none of its "
                       "joints is driven by a Dynamixel servo or the board"):
        size_actuators(model)

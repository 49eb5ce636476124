"""A generic actuator's figures are the ones every layer uses: its friction in
``friction_torques`` (the Toolbox's ``rne`` with friction to rounding), its velocity as
the trajectory's speed limit, its effort and velocity in ``armlab info``."""

from __future__ import annotations

from pathlib import Path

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


def test_an_arm_of_generic_actuators_needs_no_supply() -> None:
    """The plant builds (every joint torque-input: a generic actuator has no servo law);
    sizing it sizes no Dynamixel, so it needs no supply either."""
    from armlab.dynamics import size_actuators
    from armlab.sim import ServoBank
    from armlab.sim.servo_laws import ACT_NONE
    model = zoo_model("Puma560")
    bank = ServoBank(model)
    assert list(bank.kind) == [ACT_NONE] * model.n
    assert size_actuators(model, samples=64).supply is None


def _puma_with_efforts(tmp_path: Path, efforts: list[float]) -> Path:
    """The Toolbox's Puma 560 with an effort and a velocity (2 rad/s: the file is SI)
    on each joint."""
    text = zoo_text("Puma560")
    for effort in efforts:
        assert "actuator = { gear_ratio" in text
        text = text.replace("actuator = { gear_ratio",
                            f"actuator = {{ effort = {effort}, velocity = "
                            "2.0, gear_ratio_", 1)
    path = tmp_path / "puma560.toml"
    path.write_text(text.replace("gear_ratio_", "gear_ratio"), encoding="utf-8")
    return path


def test_sizing_compares_a_generic_actuator_with_its_effort_without_a_supply(
        tmp_path: Path) -> None:
    """No Dynamixel is sized, so no supply is asked; each joint's governing torque (the
    worst holding torque: the shoulder's is the arm's weight, about 46 N·m) is checked
    against its effort, the shoulder found too weak by the difference."""
    from armlab.dynamics import gravity_torques, size_actuators
    model = load_model(_puma_with_efforts(tmp_path, [100, 30, 100, 100, 100, 100]))
    report = size_actuators(model, samples=256)
    assert report.supply is None
    # the reference: the largest shoulder torque over 20,000 random poses in the limits
    rng = np.random.default_rng(3)
    q = rng.uniform(model.lower, model.upper, size=(20000, 6))
    sampled = float(np.max(np.abs(gravity_torques(model, q)[:, 1])))
    shoulder = report.joints[1]
    assert sampled * (1 - 1e-12) <= shoulder.required <= sampled * 1.01
    check = shoulder.actuator
    assert check is not None and not check.ok
    assert check.torque_short == pytest.approx(shoulder.required - 30.0, rel=1e-12)
    assert check.torque_factor == pytest.approx(30.0 / shoulder.required, rel=1e-12)
    others = [j.actuator for k, j in enumerate(report.joints) if k != 1]
    assert all(a is not None and a.ok and a.torque_short == 0.0 for a in others)


def test_armlab_size_says_which_generic_actuator_is_too_weak_or_too_slow(
        capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    path = _puma_with_efforts(tmp_path, [100, 30, 100, 100, 100, 100])
    model = load_model(path)
    t = np.linspace(0.0, 1.0, 101)
    q = np.zeros((t.size, 6))
    q[:, 0] = 1.5 * t**2                # the waist reaches 3 rad/s: over its 2 rad/s
    qd, qdd = np.zeros_like(q), np.zeros_like(q)
    qd[:, 0], qdd[:, 0] = 3.0 * t, 3.0
    rows = np.column_stack([t, q, qd, qdd])
    names = [f"{p}{k + 1}" for p in ("q", "qd", "qdd") for k in range(model.n)]
    csv = tmp_path / "move.csv"
    np.savetxt(csv, rows, delimiter=",", header="t," + ",".join(names), comments="")
    code, out, err = run_cli(capsys, "size", str(path), "--samples", "256",
                             "--trajectory", str(csv))
    assert code == 0, err
    assert "supply" not in out.splitlines()[0]
    lines = {line.split()[0]: line for line in out.splitlines()
             if line.startswith("    q") and "effort" in line}
    assert "TOO WEAK by" in lines["q2"] and "speed ok" in lines["q2"]
    assert "TOO SLOW by 57.3 deg/s" in lines["q1"]     # 1 rad/s short
    assert "torque ok" in lines["q3"] and "speed ok" in lines["q3"]

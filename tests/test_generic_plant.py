"""A generic actuator on the simulated plant: its input torque saturates at ±effort and it
feels its viscous and Coulomb friction (the servos' friction law, b·q̇ + c·tanh(q̇/v_s)),
against scipy's DOP853 of the same equations."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from armlab.dynamics import forward_dynamics
from armlab.model import RobotModel, model_from_text
from armlab.sim import servo_laws as laws
from armlab.sim.plant import Plant
from armlab.sim.servos import ServoBank
from zoo_testutils import zoo_text

EFFORT = 5.0


def _puma(effort: bool) -> RobotModel:
    """The Toolbox's Puma 560 (generic actuators, the Toolbox's friction), each joint
    given an effort of 5 N·m or none."""
    text = zoo_text("Puma560")
    if effort:
        text = text.replace("actuator = { gear_ratio",
                            f"actuator = {{ effort = {EFFORT}, gear_ratio")
    return model_from_text(text)


def _reference(model: RobotModel, qd0: np.ndarray, tau: np.ndarray, times: np.ndarray,
               friction: bool) -> np.ndarray:
    """q̇ at ``times`` by DOP853 of q̈ = forward_dynamics(q, q̇, τ − friction), no gravity,
    the friction written out from the model's figures."""
    n = model.n
    f = model.friction

    def rhs(_t: float, x: np.ndarray) -> np.ndarray:
        qd = x[n:]
        drag = np.zeros(n)
        if friction:
            c = np.where(qd >= 0, f[:, 1], f[:, 2])
            drag = f[:, 0] * qd + c * np.tanh(qd / laws.GENERIC_SMOOTH)
        qdd = forward_dynamics(model, x[:n], qd, tau - drag, gravity=0.0)
        return np.concatenate([qd, qdd])

    sol = solve_ivp(rhs, (0.0, times[-1]), np.concatenate([model.home, qd0]),
                    method="DOP853", t_eval=times, rtol=1e-11, atol=1e-12)
    assert sol.success
    return np.asarray(sol.y[n:].T)


def _run(plant: Plant, steps: int, chunks: int, tau: np.ndarray) -> np.ndarray:
    out = []
    for _ in range(chunks):
        plant.step(steps, tau)
        out.append(plant.qd)
    return np.array(out)


def test_a_torque_above_the_effort_accelerates_the_joint_as_the_effort_does() -> None:
    model = _puma(effort=True)
    over = np.array([20.0, -30.0, 12.0, 8.0, -6.0, 50.0])     # every one beyond 5 N·m
    at = np.sign(over) * EFFORT
    a = Plant(model, gravity=0.0, servos=ServoBank(model, friction=False), stops=False)
    b = Plant(model, gravity=0.0, servos=ServoBank(model, friction=False), stops=False)
    got, same = _run(a, 20, 10, over), _run(b, 20, 10, at)
    np.testing.assert_array_equal(got, same)
    np.testing.assert_allclose(a.tau, at, rtol=0, atol=0)        # what the drive exerts
    times = 0.02 * np.arange(1, 11)
    np.testing.assert_allclose(got, _reference(model, np.zeros(6), at, times, False),
                               rtol=0, atol=1e-7)
    # without an effort the same torque goes through whole
    free = _puma(effort=False)
    c = Plant(free, gravity=0.0, servos=ServoBank(free, friction=False), stops=False)
    assert np.max(np.abs(_run(c, 20, 10, over) - got)) > 1.0


def test_friction_brakes_a_free_joint_as_viscous_and_coulomb_friction_predict() -> None:
    """The waist spun at 1.5 rad/s and the wrist at −2 rad/s, no torque: the Puma's own
    friction (the waist's 5.8 N·m·s/rad and 24.7 / 27.2 N·m) stops them."""
    model = _puma(effort=False)
    qd0 = np.array([1.5, 0.0, 0.0, 0.0, 0.0, -2.0])
    plant = Plant(model, gravity=0.0, qd=qd0, stops=False, servos=ServoBank(model))
    got = _run(plant, 10, 40, np.zeros(6))
    times = 0.01 * np.arange(1, 41)
    expected = _reference(model, qd0, np.zeros(6), times, True)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-5)
    assert abs(got[-1, 0]) < laws.GENERIC_SMOOTH and abs(got[-1, 5]) < laws.GENERIC_SMOOTH
    assert got[4, 0] < 0.9 * qd0[0]           # braking, not coasting
    # without friction the same joint keeps turning
    coast = Plant(model, gravity=0.0, qd=qd0, stops=False,
                  servos=ServoBank(model, friction=False))
    coast.step(400)
    assert coast.qd[0] > 0.5


@pytest.mark.parametrize("effort", [False, True])
def test_the_bank_holds_a_generic_actuators_effort_and_friction(effort: bool) -> None:
    model = _puma(effort=effort)
    bank = ServoBank(model)
    row = bank.params[0]
    assert list(bank.kind) == [laws.ACT_NONE] * 6
    assert row[laws.P_STALL] == (EFFORT if effort else 0.0)
    assert (row[laws.P_VISCOUS], row[laws.P_COULOMB], row[laws.P_COULOMB_NEG]) == tuple(
        model.friction[0])


def test_mujoco_gives_a_generic_joint_its_friction_and_saturates_its_input() -> None:
    """The exported model's damping and frictionloss are the actuators' viscous and
    (moving positively) Coulomb friction; MuJoCo's plant clips the input at the effort."""
    pytest.importorskip("mujoco")
    from armlab.sim.mujoco_model import compile_spec, mujoco_spec
    from armlab.sim.mujoco_plant import MujocoPlant
    # the UR5 (the Toolbox's Puma has inertias MuJoCo refuses), given figures
    text = zoo_text("UR5").replace(
        "actuator = { gear_ratio = 1.0, motor_inertia = 0.0, viscous = 0.0, coulomb = "
        "[0.0, 0.0] }", f"actuator = {{ effort = {EFFORT}, viscous = 0.7, coulomb = "
        "[0.4, 0.3], armature = 0.05 }")
    model = model_from_text(text)
    assert model.friction[5].tolist() == [0.7, 0.4, 0.3]
    m = compile_spec(mujoco_spec(model, contacts=False), model)
    np.testing.assert_allclose(m.dof_damping, model.friction[:, 0], rtol=1e-12)
    np.testing.assert_allclose(m.dof_frictionloss, model.friction[:, 1], rtol=1e-12)
    over = np.array([20.0, -30.0, 12.0, 8.0, -6.0, 50.0])
    at = np.sign(over) * EFFORT
    runs = []
    for tau in (over, at):
        plant = MujocoPlant(model, gravity=0.0, contacts=False, stops=False,
                            servos=ServoBank(model, friction=False))
        runs.append(_run(plant, 20, 5, tau))
    np.testing.assert_array_equal(runs[0], runs[1])
    assert np.max(np.abs(runs[0])) > 0.1

"""The armature is part of the model: every dynamics function includes it unless asked
not to, so forward and inverse dynamics invert each other, and the model file says it.

- Round trip: ``forward_dynamics(q, q̇, inverse_dynamics(q, q̇, q̈)) = q̈`` at seeded
  random states, single calls and batches, for the three shipped arms (1e-9).
- ``mass_matrix`` is the columns of Newton-Euler (q̇ = 0, g = 0, q̈ = e_j), with and
  without the armature; Lagrange-Euler and the symbolic D agree with both.
- ``armature=False`` is the links alone: the same arm with every armature set to 0 in
  its file gives the same numbers with the flag left at its default.
- The model file: the servo catalog's estimate by default, ``armature``, or
  ``motor_inertia × gear_ratio²``; bad values name the file and the field.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import armlab
from armlab import dynamics
from armlab.dynamics import symbolic
from armlab.dynamics.lagrange import lagrange_euler, lagrange_terms
from armlab.model import load_model, servo_catalog
from armlab_testutils import ARMS, get_robot, random_q, shipped_model_text

RTOL = 1e-9


def _states(robot: armlab.Robot, seed: int, count: int
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    scale = np.where(robot.model.prismatic, 0.2, 2.0)
    q = random_q(robot, rng, count)
    return (q, rng.normal(size=(count, robot.n)) * scale,
            rng.normal(size=(count, robot.n)) * scale)


def _rel(actual: np.ndarray, reference: np.ndarray) -> float:
    return float(np.max(np.abs(actual - reference)) / np.max(np.abs(reference)))


# -- the round trip ---------------------------------------------------------------------

@pytest.mark.parametrize("payload", [0.0, 0.25])
@pytest.mark.parametrize("name", ARMS)
def test_forward_dynamics_inverts_inverse_dynamics(name: str, payload: float) -> None:
    robot = get_robot(name)
    q, qd, qdd = _states(robot, 1, 300)
    tau = robot.inverse_dynamics(q, qd, qdd, payload=payload)
    assert _rel(robot.forward_dynamics(q, qd, tau, payload=payload), qdd) < RTOL
    for k in range(5):   # single states take the other kernels
        tau_k = robot.inverse_dynamics(q[k], qd[k], qdd[k], payload=payload)
        assert _rel(robot.forward_dynamics(q[k], qd[k], tau_k, payload=payload),
                    qdd[k]) < RTOL


@pytest.mark.parametrize("name", ARMS)
def test_unit_accelerations_come_back(name: str) -> None:
    """The issue's example: q̈ = 1 everywhere in, ones out (not 0.75, 1.03, ...)."""
    robot = get_robot(name)
    q, qd, _ = _states(robot, 2, 50)
    ones = np.ones(robot.n)
    for k in range(len(q)):
        back = robot.forward_dynamics(q[k], qd[k], robot.inverse_dynamics(q[k], qd[k], ones))
        np.testing.assert_allclose(back, ones, rtol=0, atol=RTOL)


# -- one D everywhere -------------------------------------------------------------------

@pytest.mark.parametrize("armature", [True, False])
@pytest.mark.parametrize("name", ARMS)
def test_mass_matrix_is_the_columns_of_newton_euler(name: str, armature: bool) -> None:
    robot = get_robot(name)
    q, _, _ = _states(robot, 3, 40)
    M = robot.mass_matrix(q, payload=0.1, armature=armature)
    zeros = np.zeros_like(q)
    for j in range(robot.n):
        unit = np.zeros_like(q)
        unit[:, j] = 1.0
        col = robot.inverse_dynamics(q, zeros, unit, gravity=0.0, payload=0.1,
                                     armature=armature)
        np.testing.assert_allclose(M[:, :, j], col, rtol=0, atol=1e-13)
    D, _, _ = lagrange_terms(robot.model, q, zeros, payload=0.1, armature=armature)
    assert _rel(D, M) < RTOL


@pytest.mark.parametrize("name", ARMS)
def test_armature_is_the_models_on_the_diagonal(name: str) -> None:
    robot = get_robot(name)
    q, qd, qdd = _states(robot, 4, 100)
    arm = robot.model.armature
    assert _rel(robot.mass_matrix(q) - robot.mass_matrix(q, armature=False),
                np.broadcast_to(np.diag(arm), (100, robot.n, robot.n))) < 1e-12
    with_arm = robot.inverse_dynamics(q, qd, qdd)
    assert _rel(with_arm - robot.inverse_dynamics(q, qd, qdd, armature=False),
                arm * qdd) < 1e-9
    assert _rel(lagrange_euler(robot.model, q, qd, qdd), with_arm) < RTOL


@pytest.mark.slow
def test_symbolic_mass_matrix_includes_the_armature() -> None:
    model = get_robot("scara").model
    q = random_q(get_robot("scara"), np.random.default_rng(5), 20)
    qd = np.zeros_like(q)
    for armature in (True, False):
        D = symbolic.derive(model, armature=armature).compile()(q, qd)[0]
        assert _rel(D, dynamics.mass_matrix(model, q, armature=armature)) < RTOL
    assert symbolic.cache_key(model) != symbolic.cache_key(model, armature=False)


# -- armature=False is the links alone --------------------------------------------------

def _zero_armature_text(name: str) -> str:
    """The shipped file with ``armature = 0`` on every joint."""
    text = shipped_model_text(name)
    out, count = re.subn(r"\n(\[\[joints\]\]\n)", r"\n\1armature = 0\n", text)
    assert count == get_robot(name).n
    return out


@pytest.mark.parametrize("name", ARMS)
def test_armature_false_equals_the_links_alone(name: str, tmp_path: Path) -> None:
    path = tmp_path / f"{name}_bare.toml"
    path.write_text(_zero_armature_text(name), encoding="utf-8")
    bare = armlab.load_robot(path)
    assert np.all(bare.model.armature == 0.0)
    robot = get_robot(name)
    q, qd, qdd = _states(robot, 6, 80)
    np.testing.assert_array_equal(robot.mass_matrix(q, armature=False), bare.mass_matrix(q))
    np.testing.assert_array_equal(robot.inverse_dynamics(q, qd, qdd, armature=False),
                                  bare.inverse_dynamics(q, qd, qdd))
    np.testing.assert_array_equal(lagrange_euler(robot.model, q, qd, qdd, armature=False),
                                  lagrange_euler(bare.model, q, qd, qdd))
    np.testing.assert_array_equal(robot.gravity_torques(q), bare.gravity_torques(q))


# -- the model file ---------------------------------------------------------------------

@pytest.mark.parametrize("name", ARMS)
def test_shipped_arms_take_the_catalog_armature(name: str) -> None:
    model = get_robot(name).model
    catalog = servo_catalog()
    for joint, value in zip(model.joints, model.armature, strict=True):
        if joint.servo is None:          # the SCARA's board-driven prismatic axis
            assert value == 0.0
        else:
            assert value == catalog[joint.servo.model.model].armature > 0


def _edit_joint(tmp_path: Path, name: str, joint: str, fields: str) -> Path:
    """The shipped file with ``fields`` added to the joint named ``joint``."""
    text = shipped_model_text(name)
    old = f'name = "{joint}"\n'
    assert old in text
    path = tmp_path / f"{name}_edited.toml"
    path.write_text(text.replace(old, f"{old}{fields}\n"), encoding="utf-8")
    return path


def test_armature_field_in_file_units(tmp_path: Path) -> None:
    # puma.toml is in g and mm: 2e6 g·mm² = 2e-3 kg·m²
    model = load_model(_edit_joint(tmp_path, "puma", "theta2", "armature = 2e6"))
    assert model.armature[1] == pytest.approx(2e-3, rel=1e-15)
    assert model.armature[0] == servo_catalog()["AX-12A"].armature
    # a prismatic joint's armature is a mass: 50 g
    scara = load_model(_edit_joint(tmp_path, "scara", "l5", "armature = 50"))
    assert scara.armature[2] == pytest.approx(0.05, rel=1e-15)


def test_motor_inertia_times_gear_ratio_squared(tmp_path: Path) -> None:
    path = _edit_joint(tmp_path, "puma", "theta3", "motor_inertia = 90\ngear_ratio = 150")
    model = load_model(path)
    assert model.armature[2] == pytest.approx(90 * 150**2 * 1e-9, rel=1e-14)
    # a Dynamixel joint's gear ratio defaults to its servo's (the RX-28's 193)
    model = load_model(_edit_joint(tmp_path, "puma", "theta3", "motor_inertia = 90"))
    assert model.armature[2] == pytest.approx(90 * 193**2 * 1e-9, rel=1e-14)
    # the board-driven prismatic axis: rad per mm, so inertia × ratio² is a mass
    path = _edit_joint(tmp_path, "scara", "l5", "motor_inertia = 5\ngear_ratio = 2")
    assert load_model(path).armature[2] == pytest.approx(0.02, rel=1e-14)   # 20 g


@pytest.mark.parametrize(("name", "joint", "fields", "field", "problem"), [
    ("puma", "theta2", "armature = -1", "joints[1].armature", "must not be negative"),
    ("puma", "theta2", 'armature = "heavy"', "joints[1].armature", "expected a number"),
    ("puma", "theta2", "armature = 1\nmotor_inertia = 2", "joints[1].motor_inertia",
     "not both"),
    ("puma", "theta2", "gear_ratio = 200", "joints[1].gear_ratio", "needs motor_inertia"),
    ("puma", "theta2", "motor_inertia = 1\ngear_ratio = 0", "joints[1].gear_ratio",
     "must be positive"),
    ("scara", "l5", "motor_inertia = 500", "joints[2].gear_ratio",
     "required field is missing"),
])
def test_bad_armature_fields_name_file_and_field(tmp_path: Path, name: str, joint: str,
                                                 fields: str, field: str,
                                                 problem: str) -> None:
    path = _edit_joint(tmp_path, name, joint, fields)
    with pytest.raises(armlab.ModelError) as info:
        load_model(path)
    assert info.value.field == field
    assert info.value.path == path
    assert problem in str(info.value) and str(path) in str(info.value)

"""Dynamics as identities between independent algorithms (style.md, "Numerics").

- The document's Lagrange-Euler (``armlab.dynamics.lagrange``, numpy) against the
  compiled Newton-Euler (``armlab.dynamics.rnea``): τ, D, H and C at thousands of
  seeded random states per arm, with and without payload, for point masses and for a
  user model with full inertia tensors.
- Both against Pinocchio (rnea, crba, generalized gravity), built from the same DH table
  by ``benchmarks/anchors.py``.
- Structure: D symmetric, positive definite with the armature and singular without it
  (the point-mass models), C = τ at rest, H = τ without gravity and q̈, H quadratic in
  q̇, C linear in g, a payload is a point mass at the tool, forward ∘ inverse dynamics =
  identity, energy conserved in free motion.
- The armature is part of the model in every algorithm (D + diag(armature), τ +
  armature · q̈), and ``armature=False`` is the links alone in every algorithm.
- Lagrange-Euler rejects bad input with the same messages as Newton-Euler.

Every comparison is relative to the size of the reference (per state, the norm of the
vector or the Frobenius norm of the matrix), so it means the same for the light SCARA as
for the PUMA.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

import armlab
from armlab import dynamics, kinematics
from armlab.dynamics.lagrange import lagrange_euler, lagrange_terms
from armlab.errors import InputError
from armlab_testutils import ARMS, get_robot, random_q, shipped_model_text, write_user_puma

RTOL = 1e-9
N_STATES = 1000          # per arm, Lagrange-Euler against Newton-Euler
N_PIN = 200              # per arm, against Pinocchio
PAYLOAD = 0.25           # kg, the document's design payload
G = 9.81


# --------------------------------------------------------------------------------------
# Arms and states
# --------------------------------------------------------------------------------------

def _rod_inertia(mass_g: float, length_mm: float, radius_mm: float, seed: int) -> list[float]:
    """A solid rod's inertia about its COM, turned by a seeded random rotation so the
    products of inertia are nonzero: ``[Ixx, Iyy, Izz, Ixy, Ixz, Iyz]`` in g·mm²."""
    axial = 0.5 * mass_g * radius_mm**2
    transverse = mass_g * (3 * radius_mm**2 + length_mm**2) / 12
    R = Rotation.random(random_state=seed).as_matrix()
    I = R @ np.diag([transverse, transverse, axial]) @ R.T
    return [I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]


_LINK = re.compile(r"link = \{ mass = ([0-9.]+), com = (\[[^\]]*\]) \}")


def _with_inertia(text: str) -> str:
    """Model text with a rod-like inertia tensor added to every ``link = {...}`` table."""
    count = 0

    def add(match: re.Match[str]) -> str:
        nonlocal count
        count += 1
        values = ", ".join(repr(float(v)) for v in _rod_inertia(
            float(match.group(1)), 60.0 + 30.0 * count, 12.0, seed=count))
        return f"link = {{ mass = {match.group(1)}, com = {match.group(2)}, inertia = [{values}] }}"

    out = _LINK.sub(add, text)
    assert count == text.count("\nlink = "), "a link table did not match"
    return out


def _replace(text: str, old: str, new: str) -> str:
    assert old in text, f"shipped model changed layout: {old!r} not found"
    return text.replace(old, new)


def _scara_variant(text: str) -> str:
    """The SCARA with θ2 counting the other way (sign = -1, beside the prismatic axis's),
    a rotated, shifted base and a rotated, offset tool."""
    text = _replace(text, 'name = "theta2"\ntype = "revolute"\n',
                    'name = "theta2"\ntype = "revolute"\nsign = -1\n')
    text = _replace(text, '[base]\ndh = { d = "l1", theta = 0, a = 0, alpha = 0 }\n',
                    "[base]\nxyz = [5, 6, 375]\nrpy = [10, -20, 30]\n")
    return _replace(text, "[tool]\nxyz = [0, 0, 0]\nrpy = [0, 0, 0]\n",
                    "[tool]\nxyz = [10, 20, -30]\nrpy = [10, 20, 30]\n")


@pytest.fixture(scope="module")
def user_models(tmp_path_factory: pytest.TempPathFactory) -> dict[str, armlab.Robot]:
    """User models with full inertia tensors: the PUMA with its shipped base; the PUMA on
    a rotated, shifted base with a 50 mm tool (so the payload sits off the last joint's
    axis); the SCARA with a reversed revolute joint, rotated base and tool."""
    directory = tmp_path_factory.mktemp("models")
    plain = directory / "puma_inertia.toml"
    plain.write_text(_with_inertia(shipped_model_text("puma")), encoding="utf-8")
    based = write_user_puma(directory)
    based.write_text(_with_inertia(based.read_text(encoding="utf-8")), encoding="utf-8")
    scara = directory / "scara_inertia_reversed.toml"
    scara.write_text(_with_inertia(_scara_variant(shipped_model_text("scara"))),
                     encoding="utf-8")
    robots = {"puma_inertia": armlab.load_robot(plain),
              "puma_inertia_user_base": armlab.load_robot(based),
              "scara_inertia_reversed": armlab.load_robot(scara)}
    for robot in robots.values():
        assert all(j.link.inertia is not None for j in robot.joints)
    assert list(robots["scara_inertia_reversed"].model.dh_table.sign) == [1, -1, -1, 1]
    return robots


USER_MODELS = ("puma_inertia", "puma_inertia_user_base", "scara_inertia_reversed")
CASES = (*ARMS, *USER_MODELS)


def _robot(name: str, user_models: dict[str, armlab.Robot]) -> armlab.Robot:
    return user_models[name] if name in user_models else get_robot(name)


def _seed(name: str, salt: int = 0) -> np.random.Generator:
    return np.random.default_rng([sum(map(ord, name)), salt])


def random_state(robot: armlab.Robot, rng: np.random.Generator, count: int
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q uniform within the limits; q̇, q̈ normal, 2 rad/s (0.2 m/s for prismatic)."""
    scale = np.where(robot.model.prismatic, 0.2, 2.0)
    q = random_q(robot, rng, count)
    qd = rng.normal(size=(count, robot.n)) * scale
    qdd = rng.normal(size=(count, robot.n)) * scale
    return q, qd, qdd


def relative_error(actual: np.ndarray, reference: np.ndarray, matrix: bool = False
                   ) -> np.ndarray:
    """Per state: ‖actual − reference‖ / ‖reference‖ (Frobenius for matrices)."""
    axes = (-2, -1) if matrix else (-1,)
    diff = np.sqrt(np.sum((np.asarray(actual) - reference) ** 2, axis=axes))
    size = np.sqrt(np.sum(np.asarray(reference) ** 2, axis=axes))
    assert np.all(size > 0), "a zero reference makes the relative check meaningless"
    return np.asarray(diff / size)


def assert_close(actual: np.ndarray, reference: np.ndarray, rtol: float = RTOL,
                 matrix: bool = False) -> None:
    err = relative_error(actual, reference, matrix)
    worst = int(np.argmax(err))
    assert err[worst] <= rtol, f"relative error {err[worst]:.2e} > {rtol:g} at state {worst}"


# --------------------------------------------------------------------------------------
# Lagrange-Euler = Newton-Euler
# --------------------------------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("payload", [0.0, PAYLOAD])
@pytest.mark.parametrize("name", CASES)
def test_lagrange_euler_equals_newton_euler(name: str, payload: float,
                                            user_models: dict[str, armlab.Robot]) -> None:
    robot = _robot(name, user_models)
    model = robot.model
    q, qd, qdd = random_state(robot, _seed(name), N_STATES)
    tau = lagrange_euler(model, q, qd, qdd, payload=payload)
    D, H, C = lagrange_terms(model, q, qd, payload=payload)
    assert_close(tau, dynamics.inverse_dynamics(model, q, qd, qdd, payload=payload))
    assert_close(D, dynamics.mass_matrix(model, q, payload=payload), matrix=True)
    assert_close(H, dynamics.coriolis_torques(model, q, qd, payload=payload))
    assert_close(C, dynamics.gravity_torques(model, q, payload=payload))


@pytest.mark.slow
@pytest.mark.parametrize("name", CASES)
def test_lagrange_euler_equals_newton_euler_on_small_batches(
        name: str, user_models: dict[str, armlab.Robot]) -> None:
    """Newton-Euler takes another kernel for one state or a few: check it too."""
    robot = _robot(name, user_models)
    model = robot.model
    q, qd, qdd = random_state(robot, _seed(name, 12), 20)
    tau = lagrange_euler(model, q, qd, qdd, payload=PAYLOAD)
    D, H, C = lagrange_terms(model, q, qd, payload=PAYLOAD)
    one = np.array([dynamics.inverse_dynamics(model, *s, payload=PAYLOAD)
                    for s in zip(q, qd, qdd, strict=True)])
    assert_close(one, tau)
    assert_close(dynamics.inverse_dynamics(model, q[:5], qd[:5], qdd[:5], payload=PAYLOAD),
                 tau[:5])
    for k in range(3):
        assert_close(dynamics.mass_matrix(model, q[k], payload=PAYLOAD)[None], D[k:k + 1],
                     matrix=True)
        assert_close(dynamics.coriolis_torques(model, q[k], qd[k], payload=PAYLOAD)[None],
                     H[k:k + 1])
        assert_close(dynamics.gravity_torques(model, q[k], payload=PAYLOAD)[None], C[k:k + 1])


def test_lagrange_euler_is_batch_first() -> None:
    robot = get_robot("puma")
    q, qd, qdd = random_state(robot, _seed("batch"), 6)
    tau = lagrange_euler(robot.model, q, qd, qdd)
    one = lagrange_euler(robot.model, q[2], qd[2], qdd[2])
    assert one.shape == (6,)
    np.testing.assert_allclose(one, tau[2], rtol=1e-14, atol=1e-15)
    grid = lagrange_euler(robot.model, q.reshape(2, 3, 6), qd.reshape(2, 3, 6), qdd[0])
    assert grid.shape == (2, 3, 6)
    D, H, C = lagrange_terms(robot.model, q.reshape(3, 2, 6), qd[0])
    assert (D.shape, H.shape, C.shape) == ((3, 2, 6, 6), (3, 2, 6), (3, 2, 6))


# --------------------------------------------------------------------------------------
# Against Pinocchio
# --------------------------------------------------------------------------------------

def _pinocchio(robot: armlab.Robot, payload: float) -> tuple[Any, Any, Any]:
    """A Pinocchio model of the same arm, links as armlab's model gives them; the payload
    is a separate point mass at the tool origin, added as Pinocchio adds inertias."""
    pin = pytest.importorskip("pinocchio")
    anchors = pytest.importorskip("benchmarks.anchors")
    model = robot.model
    rows = [anchors.DHRow(j.kind.value, j.dh.d, j.dh.theta, j.dh.a, j.dh.alpha, j.sign,
                          j.offset) for j in model.joints]
    inertias = [pin.Inertia(j.link.mass, np.array(j.link.com),
                            np.zeros((3, 3)) if j.link.inertia is None
                            else np.array(j.link.inertia))
                for j in model.joints]
    if payload:
        inertias[-1] = inertias[-1] + pin.Inertia(payload, np.array(model.tool[:3, 3]),
                                                  np.zeros((3, 3)))
    pmodel, pdata, _ = anchors.pinocchio_model(rows, model.base, model.tool,
                                               inertias=inertias, armature=model.armature)
    pmodel.gravity.linear[:] = [0.0, 0.0, -G]
    return pin, pmodel, pdata


@pytest.mark.parametrize("payload", [0.0, PAYLOAD])
@pytest.mark.parametrize("name", CASES)
def test_against_pinocchio(name: str, payload: float,
                           user_models: dict[str, armlab.Robot]) -> None:
    robot = _robot(name, user_models)
    model = robot.model
    pin, pmodel, pdata = _pinocchio(robot, payload)
    q, qd, qdd = random_state(robot, _seed(name, 1), N_PIN)
    tau_pin = np.array([pin.rnea(pmodel, pdata, *s) for s in zip(q, qd, qdd, strict=True)])
    upper = np.array([np.triu(pin.crba(pmodel, pdata, x)) for x in q])
    M_pin = upper + np.swapaxes(np.triu(upper, 1), -1, -2)
    g_pin = np.array([pin.computeGeneralizedGravity(pmodel, pdata, x) for x in q])

    tau = lagrange_euler(model, q, qd, qdd, payload=payload)
    D, _, C = lagrange_terms(model, q, qd, payload=payload)
    assert_close(tau, tau_pin)
    assert_close(D, M_pin, matrix=True)
    assert_close(C, g_pin)
    assert_close(dynamics.inverse_dynamics(model, q, qd, qdd, payload=payload), tau_pin)
    assert_close(dynamics.mass_matrix(model, q, payload=payload), M_pin, matrix=True)
    assert_close(dynamics.gravity_torques(model, q, payload=payload), g_pin)


# --------------------------------------------------------------------------------------
# The mass matrix
# --------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", CASES)
def test_mass_matrix_symmetric_and_positive_definite_with_armature(
        name: str, user_models: dict[str, armlab.Robot]) -> None:
    robot = _robot(name, user_models)
    q = random_q(robot, _seed(name, 2), 500)
    D, _, _ = lagrange_terms(robot.model, q, np.zeros_like(q), armature=False)
    np.testing.assert_allclose(D, np.swapaxes(D, -1, -2), rtol=0, atol=1e-15)
    M = dynamics.mass_matrix(robot.model, q)
    arm = robot.model.armature
    assert np.all(arm > 0) or name.startswith("scara")   # the SCARA's board joint has none
    assert_close(M, D + np.diag(arm), matrix=True)
    assert_close(lagrange_terms(robot.model, q, np.zeros_like(q))[0], M, matrix=True)
    assert np.all(np.linalg.eigvalsh(M) > 0)


@pytest.mark.parametrize("name", ARMS)
def test_point_mass_model_is_singular_without_armature(name: str) -> None:
    """The last joint's point mass sits on its own axis (the founding document): it feels no
    inertia, so D's last row and column vanish and D is singular."""
    robot = get_robot(name)
    q = random_q(robot, _seed(name, 3), 200)
    for D in (lagrange_terms(robot.model, q, np.zeros_like(q), armature=False)[0],
              dynamics.mass_matrix(robot.model, q, armature=False)):
        scale = np.linalg.norm(D, axis=(-2, -1))
        assert np.all(np.abs(D[:, -1, :]) <= 1e-14 * scale[:, None])
        assert np.all(np.abs(D[:, :, -1]) <= 1e-14 * scale[:, None])
        eig = np.linalg.eigvalsh(D)
        assert np.all(np.abs(eig[:, 0]) <= 1e-14 * scale)
        assert np.all(eig[:, 1] > 1e-9 * scale)      # only the last joint is free


@pytest.mark.parametrize("name", USER_MODELS)
def test_full_inertia_model_is_positive_definite_without_armature(
        name: str, user_models: dict[str, armlab.Robot]) -> None:
    robot = user_models[name]
    q = random_q(robot, _seed(name, 11), 200)
    D, _, _ = lagrange_terms(robot.model, q, np.zeros_like(q), armature=False)
    assert np.all(np.linalg.eigvalsh(D)[:, 0] > 0)


# --------------------------------------------------------------------------------------
# C, H and τ as special cases of one another
# --------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", CASES)
def test_gravity_is_inverse_dynamics_at_rest(name: str,
                                             user_models: dict[str, armlab.Robot]) -> None:
    robot = _robot(name, user_models)
    model = robot.model
    q = random_q(robot, _seed(name, 4), 500)
    rest = np.zeros_like(q)
    C = lagrange_terms(model, q, rest)[2]
    assert_close(dynamics.inverse_dynamics(model, q, rest, rest), C)
    assert_close(lagrange_euler(model, q, rest, rest), dynamics.gravity_torques(model, q))


@pytest.mark.parametrize("name", CASES)
def test_coriolis_is_inverse_dynamics_without_gravity_or_acceleration(
        name: str, user_models: dict[str, armlab.Robot]) -> None:
    robot = _robot(name, user_models)
    model = robot.model
    q, qd, _ = random_state(robot, _seed(name, 5), 500)
    H = lagrange_terms(model, q, qd)[1]
    zero = np.zeros_like(q)
    assert_close(dynamics.inverse_dynamics(model, q, qd, zero, gravity=0.0), H)
    # H does not depend on g
    assert_close(lagrange_terms(model, q, qd, gravity=3.7)[1], H, rtol=1e-14)


@pytest.mark.parametrize("name", CASES)
def test_coriolis_is_quadratic_in_velocity(name: str,
                                           user_models: dict[str, armlab.Robot]) -> None:
    robot = _robot(name, user_models)
    model = robot.model
    q, qd, _ = random_state(robot, _seed(name, 6), 500)
    H = lagrange_terms(model, q, qd)[1]
    assert_close(lagrange_terms(model, q, 2 * qd)[1], 4 * H, rtol=1e-13)
    assert_close(lagrange_terms(model, q, -qd)[1], H, rtol=1e-13)
    assert_close(dynamics.coriolis_torques(model, q, 2 * qd),
                 4 * dynamics.coriolis_torques(model, q, qd), rtol=1e-13)


@pytest.mark.parametrize("name", CASES)
def test_gravity_scales_linearly_with_g(name: str,
                                        user_models: dict[str, armlab.Robot]) -> None:
    robot = _robot(name, user_models)
    model = robot.model
    q = random_q(robot, _seed(name, 7), 300)
    rest = np.zeros_like(q)
    C = lagrange_terms(model, q, rest)[2]
    for g in (1.62, 2 * G, -G):
        assert_close(lagrange_terms(model, q, rest, gravity=g)[2], C * g / G, rtol=1e-13)
        assert_close(dynamics.gravity_torques(model, q, gravity=g), C * g / G)
    assert np.all(lagrange_terms(model, q, rest, gravity=0.0)[2] == 0.0)


# --------------------------------------------------------------------------------------
# A payload is a point mass at the tool origin
# --------------------------------------------------------------------------------------

def _tool_jacobian(robot: armlab.Robot, q: np.ndarray) -> np.ndarray:
    """Linear Jacobian of the tool origin, world frame, (N, 3, n)."""
    return kinematics.jacobian(robot.model, q)[..., :3, :]


@pytest.mark.parametrize("name", CASES)
def test_payload_is_a_point_mass_at_the_tool(name: str,
                                             user_models: dict[str, armlab.Robot]) -> None:
    """Adding m kg changes C by Jᵀ(0, 0, m g), D by m JᵀJ and H by m Jᵀ(J̇ q̇), J the
    tool point's linear Jacobian (J̇ q̇ by central differences along q̇)."""
    robot = _robot(name, user_models)
    model = robot.model
    q, qd, _ = random_state(robot, _seed(name, 8), 300)
    D0, H0, C0 = lagrange_terms(model, q, qd)
    D1, H1, C1 = lagrange_terms(model, q, qd, payload=PAYLOAD)
    J = _tool_jacobian(robot, q)
    weight = np.array([0.0, 0.0, PAYLOAD * G])
    assert_close(C1 - C0, np.einsum("kai,a->ki", J, weight))
    assert_close(D1 - D0, PAYLOAD * np.swapaxes(J, -1, -2) @ J, matrix=True)
    h = 1e-6
    dJ = (_tool_jacobian(robot, q + h * qd) - _tool_jacobian(robot, q - h * qd)) / (2 * h)
    bias = np.einsum("kai,kaj,kj->ki", J, dJ, qd) * PAYLOAD
    assert_close(H1 - H0, bias, rtol=1e-6)
    # the same for Newton-Euler's torques as a whole
    assert_close(dynamics.gravity_torques(model, q, payload=PAYLOAD)
                 - dynamics.gravity_torques(model, q), np.einsum("kai,a->ki", J, weight))


# --------------------------------------------------------------------------------------
# Forward dynamics and energy
# --------------------------------------------------------------------------------------

@pytest.mark.parametrize("payload", [0.0, PAYLOAD])
@pytest.mark.parametrize("name", CASES)
def test_forward_dynamics_inverts_inverse_dynamics(
        name: str, payload: float, user_models: dict[str, armlab.Robot]) -> None:
    """τ = D q̈ + H + C from Lagrange-Euler (the armature in D, as the model holds it);
    forward dynamics gives q̈ back. The full-inertia models also without the armature
    (their links alone have a positive definite D)."""
    robot = _robot(name, user_models)
    model = robot.model
    q, qd, qdd = random_state(robot, _seed(name, 9), 500)
    tau = lagrange_euler(model, q, qd, qdd, payload=payload)
    assert_close(dynamics.forward_dynamics(model, q, qd, tau, payload=payload), qdd)
    if name in USER_MODELS:
        bare = lagrange_euler(model, q, qd, qdd, payload=payload, armature=False)
        back = dynamics.forward_dynamics(model, q, qd, bare, payload=payload, armature=False)
        assert_close(back, qdd, rtol=1e-7)   # the links alone are less well conditioned


def _energy_function(robot: armlab.Robot) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """E(q, q̇) = ½ q̇ᵀ D q̇ + Σ m_i g z_ci, batched ``(N,)`` (D with the armature).

    D from Lagrange-Euler; the COM heights from the FK link frames (link i's frame is
    index i of ``fk(q, frames=True)``)."""
    model = robot.model
    mass = np.array([j.link.mass for j in model.joints])
    com = np.array([[*j.link.com, 1.0] for j in model.joints])          # (n, 4)

    def energy(q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        D = lagrange_terms(model, q, qd)[0]
        kinetic = 0.5 * np.einsum("ki,kij,kj->k", qd, D, qd)
        frames = robot.fk(q, frames=True)[:, 1:robot.n + 1]               # (N, n, 4, 4)
        z_com = np.einsum("knj,nj->kn", frames[..., 2, :], com)
        return np.asarray(kinetic + G * z_com @ mass)

    return energy


@pytest.mark.slow
@pytest.mark.parametrize("name", ARMS)
def test_energy_is_conserved_in_free_motion(name: str) -> None:
    """τ = 0 under gravity for 5 s (DOP853, rtol = atol = 1e-12): the drift of E stays
    below 1e-6 of the energy in play (max of |E₀| and the largest kinetic energy)."""
    robot = get_robot(name)
    model, n = robot.model, robot.n
    rng = _seed(name, 10)
    q0 = random_q(robot, rng, 1)[0]
    qd0 = rng.normal(size=n) * np.where(model.prismatic, 0.1, 1.0)
    zero = np.zeros(n)

    def rhs(_t: float, x: np.ndarray) -> np.ndarray:
        return np.concatenate([x[n:], dynamics.forward_dynamics(model, x[:n], x[n:], zero)])

    sol = solve_ivp(rhs, (0.0, 5.0), np.concatenate([q0, qd0]), method="DOP853",
                    rtol=1e-12, atol=1e-12)
    assert sol.success, sol.message
    q, qd = sol.y[:n].T, sol.y[n:].T
    E = _energy_function(robot)(q, qd)
    kinetic = 0.5 * np.einsum("ki,kij,kj->k", qd, lagrange_terms(model, q, qd)[0], qd)
    scale = max(abs(E[0]), kinetic.max())
    assert kinetic.max() > 1e-3 * scale, "the arm hardly moved"
    drift = np.max(np.abs(E - E[0])) / scale
    assert drift < 1e-6, f"energy drift {drift:.2e} of {scale:.3g} J"


def test_potential_energy_gradient_is_gravity_torque() -> None:
    """C = ∂V/∂q (the founding document), by central differences of the V used above."""
    robot = get_robot("puma")
    q = random_q(robot, _seed("grad"), 50)
    energy = _energy_function(robot)
    zero = np.zeros_like(q)
    h = 1e-6
    grad = np.stack([(energy(q + h * e, zero) - energy(q - h * e, zero)) / (2 * h)
                     for e in np.eye(robot.n)], axis=-1)
    assert_close(grad, lagrange_terms(robot.model, q, zero)[2], rtol=1e-7)


# --------------------------------------------------------------------------------------
# Bad input
# --------------------------------------------------------------------------------------

def test_lagrange_euler_rejects_bad_input() -> None:
    model = get_robot("puma").model
    q = np.zeros(6)
    with pytest.raises(InputError, match=r"puma: q must have shape \(n,\) or \(N, n\) with "
                                         r"n = 6; got \(5,\)"):
        lagrange_euler(model, np.zeros(5), q, q)
    with pytest.raises(InputError, match=r"puma: qd must have shape .* got \(\)"):
        lagrange_euler(model, q, 0.0, q)
    with pytest.raises(InputError, match=r"puma: qdd must have shape .* got \(3, 7\)"):
        lagrange_euler(model, q, q, np.zeros((3, 7)))
    with pytest.raises(InputError, match="puma: q contains NaN or infinite values"):
        lagrange_euler(model, np.full(6, np.nan), q, q)
    with pytest.raises(InputError, match="puma: qd contains NaN or infinite values"):
        lagrange_terms(model, q, np.array([0, 0, np.inf, 0, 0, 0]))
    with pytest.raises(InputError, match="puma: qdd contains NaN or infinite values"):
        lagrange_euler(model, q, q, np.array([0, 0, 0, 0, 0, np.nan]))
    with pytest.raises(InputError, match=r"do not broadcast"):
        lagrange_euler(model, np.zeros((3, 6)), np.zeros((4, 6)), q)
    with pytest.raises(InputError, match="gravity must be a finite acceleration"):
        lagrange_euler(model, q, q, q, gravity=float("nan"))
    with pytest.raises(InputError, match="payload must be a mass in kg"):
        lagrange_terms(model, q, q, payload=-0.1)


def test_newton_euler_and_lagrange_euler_agree_on_what_is_bad() -> None:
    """The same wrong shapes and NaNs are errors for both algorithms."""
    model = get_robot("scara").model
    good = np.zeros(4)
    for bad in (np.zeros(3), np.full(4, np.nan), np.zeros((2, 5))):
        for args in ((bad, good, good), (good, bad, good), (good, good, bad)):
            with pytest.raises(InputError):
                lagrange_euler(model, *args)
            with pytest.raises(InputError):
                dynamics.inverse_dynamics(model, *args)


@pytest.mark.parametrize("value", [np.nan, np.inf])
def test_forward_dynamics_rejects_non_finite_torque_for_one_state(value: float) -> None:
    model = get_robot("puma").model
    tau = np.zeros(6)
    tau[2] = value
    with pytest.raises(InputError, match="tau contains NaN or infinite"):
        dynamics.forward_dynamics(model, np.zeros(6), np.zeros(6), tau)


def test_forward_dynamics_rejects_non_finite_torque_in_a_batch() -> None:
    model = get_robot("puma").model
    tau = np.zeros((2, 6))
    tau[1, 2] = np.nan
    with pytest.raises(InputError, match="NaN or infinite"):
        dynamics.forward_dynamics(model, np.zeros(6), np.zeros(6), tau)

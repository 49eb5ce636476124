"""Symbolic dynamics (armlab.dynamics.symbolic) against armlab's numeric Newton-Euler.

- the generated code = Newton-Euler (mass matrix, Coriolis, gravity) at 1,000 random
  states per arm, with and without payload, and for a user's model file;
- the formulas' structure: D symmetric entry for entry, H a quadratic form in q̇, C
  linear in the symbol g;
- hand-derivable golden values: the SCARA's D, H, C written out (a two-link planar arm
  with point masses, the founding document);
- the Markdown, LaTeX and Python outputs, the cache, the progress bar and the command.
"""

from __future__ import annotations

import argparse
import io
import json
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import sympy as sp

import armlab
from armlab.app import cmd_equations
from armlab.app.results import to_json
from armlab.dynamics import coriolis_torques, gravity_torques, mass_matrix
from armlab.dynamics import symbolic as sym
from armlab.errors import InputError
from armlab.model import RobotModel, get_servo, load_model
from armlab_testutils import ARMS, shipped_model_text

pytestmark = pytest.mark.slow   # sympy derivations and compiled code

STATES = 1000
TOL = 1e-9
PAYLOAD = 0.25          # kg, the document's design payload


@pytest.fixture(autouse=True)
def _private_cache(tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch
                   ) -> None:
    """Never touch the user's ~/.cache from a test."""
    monkeypatch.setenv("ARMLAB_CACHE_DIR", str(tmp_path_factory.mktemp("cache")))


_DERIVED: dict[tuple[str, float], sym.SymbolicDynamics] = {}


def derived(name: str, payload: float = 0.0) -> sym.SymbolicDynamics:
    """One cold derivation per (arm, payload) for the session."""
    key = (name, payload)
    if key not in _DERIVED:
        _DERIVED[key] = sym.derive(load_model(name), payload=payload)
    return _DERIVED[key]


def states(model: RobotModel, seed: int, count: int = STATES) -> tuple[np.ndarray, np.ndarray]:
    """Random joints inside the limits and rates up to ±3 rad/s (m/s), ``(count, n)``."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(model.lower, model.upper, size=(count, model.n))
    qd = rng.uniform(-3.0, 3.0, size=(count, model.n))
    return q, qd


def assert_close(got: np.ndarray, want: np.ndarray, what: str, floor: float = 0.0) -> None:
    """Per state: ‖got − want‖ ≤ 1e-9 ‖want‖ (Frobenius for matrices), + ``floor``."""
    count = want.shape[0]
    err = np.linalg.norm((got - want).reshape(count, -1), axis=1)
    ref = np.linalg.norm(want.reshape(count, -1), axis=1)
    bad = np.flatnonzero(err > TOL * ref + floor)
    assert bad.size == 0, (f"{what}: {bad.size} of {count} states off, worst relative error "
                           f"{np.max(err[bad] / np.maximum(ref[bad], 1e-300)):.3g} at state "
                           f"{bad[0]}")


def check_against_newton_euler(model: RobotModel, result: sym.SymbolicDynamics, payload: float,
                               seed: int, rounding_floor: bool = False) -> None:
    """The generated code at ``STATES`` random states. ``rounding_floor``: allow, besides
    the relative error, 1e-13 of the arm's scale (m·L²·q̇², m·g·L), for arms whose H or C
    may vanish identically (left with rounding noise alone)."""
    q, qd = states(model, seed)
    D, H, C = result.compile()(q, qd)
    D_ref = mass_matrix(model, q, payload=payload)
    floor_h = floor_c = 0.0
    if rounding_floor:
        floor_h = 1e-13 * float(np.max(np.linalg.norm(D_ref, axis=(1, 2)))) * 9.0
        floor_c = 1e-13 * 9.81 * float(np.sum([j.link.mass for j in model.joints]) + payload)
    assert_close(D, D_ref, "D")
    assert_close(H, coriolis_torques(model, q, qd, payload=payload), "H", floor_h)
    assert_close(C, gravity_torques(model, q, payload=payload), "C", floor_c)


# ----------------------------------------------------------------------- = Newton-Euler
@pytest.mark.parametrize("name", ARMS)
def test_generated_code_equals_newton_euler(name: str) -> None:
    check_against_newton_euler(load_model(name), derived(name), 0.0, seed=1)


@pytest.mark.parametrize("name", ARMS)
def test_generated_code_equals_newton_euler_with_payload(name: str) -> None:
    check_against_newton_euler(load_model(name), derived(name, PAYLOAD), PAYLOAD, seed=2)


@pytest.mark.parametrize("name", ARMS)
def test_gravity_is_a_symbol_entering_linearly(name: str) -> None:
    result = derived(name)
    g = result.g
    assert isinstance(g, sp.Symbol) and g.name == "g"
    for entry in result.C:
        assert sp.diff(entry, g, 2) == 0
        assert entry.subs(g, 0) == 0
    assert any(entry.has(g) for entry in result.C)
    for entry in [*(e for row in result.D for e in row), *result.H]:
        assert not entry.has(g)
    assert not any(expr.has(g) for _, expr in result.assignments)
    model = load_model(name)
    q, qd = states(model, seed=3, count=200)
    f = result.compile()
    for value in (1.0, 3.7, 9.81):
        assert_close(f(q, qd, g=value)[2], gravity_torques(model, q, gravity=value),
                     f"C at g = {value}")
    np.testing.assert_array_equal(f(q, qd, g=0.0)[2], 0.0)
    np.testing.assert_allclose(f(q, qd, g=3.7)[2], 3.7 * f(q, qd, g=1.0)[2], rtol=1e-14,
                               atol=1e-300)


@pytest.mark.parametrize("name", ARMS)
def test_mass_matrix_is_symmetric_entry_for_entry(name: str) -> None:
    D = derived(name).D
    n = len(D)
    for j in range(n):
        for k in range(j + 1, n):
            assert D[j][k] == D[k][j], (j, k)
            assert sp.expand(D[j][k] - D[k][j]) == 0


@pytest.mark.parametrize("name", ARMS)
def test_h_is_a_quadratic_form_in_the_rates(name: str) -> None:
    result = derived(name)
    lam = sp.Symbol("lam")
    scaled = {x: lam * x for x in result.qd}
    rates = set(result.qd)
    for entry in result.H:
        assert sp.expand(entry.xreplace(scaled) - lam**2 * entry) == 0
    # the coefficients are functions of q alone: no intermediate depends on q̇
    assert not any(expr.free_symbols & rates for _, expr in result.assignments)
    assert not any(e.free_symbols & rates for row in result.D for e in row)
    assert not any(e.free_symbols & rates for e in result.C)


@pytest.mark.parametrize("name", ARMS)
def test_model_numbers_are_constants_and_right_angles_exact(name: str) -> None:
    """Only q, q̇, g and named intermediates are symbols; no leftover π or float offsets
    inside the trigonometric functions (offsets of ±90° become exact sin/cos)."""
    result = derived(name)
    allowed = {*result.q, *result.qd, result.g, *(s for s, _ in result.assignments)}
    for _, expr in result.assignments:
        assert expr.free_symbols <= allowed
        assert not expr.has(sp.pi)
        if expr.has(sp.cos, sp.sin):       # only as c_i = cos(q_i), s_i = sin(q_i)
            assert expr.func in (sp.cos, sp.sin) and expr.args[0] in result.q, expr


@pytest.mark.parametrize("name", ARMS)
def test_h_is_the_christoffel_form_of_d(name: str) -> None:
    """Lagrange-Euler without Newton-Euler: H = Ḋ q̇ − ½ ∂(q̇ᵀ D q̇)/∂q, the derivatives
    of the generated D by central differences."""
    model = load_model(name)
    f = derived(name).compile()
    q, qd = states(model, seed=10, count=50)
    n, h = model.n, 1e-6
    dD = np.empty((len(q), n, n, n))           # [state, i, j, k] = ∂D_ij/∂q_k
    for k in range(n):
        step = np.zeros(n)
        step[k] = h
        dD[..., k] = (f(q + step, qd)[0] - f(q - step, qd)[0]) / (2 * h)
    want = (np.einsum("sijk,sj,sk->si", dD, qd, qd)
            - 0.5 * np.einsum("sjki,sj,sk->si", dD, qd, qd))
    got = f(q, qd)[1]
    scale = np.linalg.norm(f(q, qd)[0], axis=(1, 2)) * 9.0
    assert np.all(np.linalg.norm(got - want, axis=1) <= 1e-7 * scale)


# ----------------------------------------------------------------------- a user's model file
def _user_model_text() -> str:
    """puma.toml with other lengths, a rotated, shifted base, a tool offset, one link with
    rotational inertia, a reversed joint, an offset and a twist that are not right angles."""
    text = shipped_model_text("puma")
    edits = [
        ("l1 = 219.55\nl2 = 251.6\nl3 = 196.55\nl4 = 162.21",
         "l1 = 240.0\nl2 = 300.5\nl3 = 180.25\nl4 = 120.0"),
        ('ik = "puma"', 'ik = "numeric"'),
        ("[base]\nxyz = [0, 0, 0]\nrpy = [0, 0, 0]", "[base]\nxyz = [100, -50, 20]\n"
         "rpy = [30, -20, 90]"),
        ("[tool]\nxyz = [0, 0, 0]\nrpy = [0, 0, 0]", "[tool]\nxyz = [10, 0, 50]\n"
         "rpy = [0, 0, 0]"),
        ("link = { mass = 177.6, com = [67.86, 0, 0] }",
         "link = { mass = 177.6, com = [67.86, 5, -3], "
         "inertia = [150000, 140000, 30000, 2000, -1500, 1000] }"),
        ('dh = { d = "l3", theta = 0, a = 0, alpha = -90 }\noffset = 0',
         'dh = { d = "l3", theta = 0, a = 0, alpha = -90 }\noffset = 17\nsign = -1'),
        ('dh = { d = "l4", theta = 0, a = 0, alpha = 0 }',
         'dh = { d = "l4", theta = 0, a = 15, alpha = 25 }'),
    ]
    for old, new in edits:
        assert old in text, f"shipped puma.toml changed layout: {old!r}"
        text = text.replace(old, new)
    return text.replace('name = "puma"', 'name = "my_puma"')


@pytest.fixture(scope="module")
def user_model(tmp_path_factory: pytest.TempPathFactory) -> RobotModel:
    path = tmp_path_factory.mktemp("models") / "my_puma.toml"
    path.write_text(_user_model_text(), encoding="utf-8")
    return load_model(path)


@pytest.mark.parametrize("payload", [0.0, PAYLOAD])
def test_user_model_file_derives_and_matches(user_model: RobotModel, payload: float) -> None:
    assert user_model.joints[2].link.inertia is not None
    result = sym.derive(user_model, payload=payload)
    assert result.name == "my_puma" and result.n == 6
    check_against_newton_euler(user_model, result, payload, seed=4)
    # the base is tilted: gravity now loads the base joint too
    assert result.C[0] != 0
    names = {str(s) for s, _ in result.assignments}
    assert {"ct4", "st4"} <= names         # the 17° offset keeps its own cos/sin
    assert any(n.startswith("Iw3") for n in names)


def test_user_model_through_the_robot_facade(user_model: RobotModel) -> None:
    robot = armlab.Robot(user_model)
    f = sym.derive(robot.model).compile()
    q, qd = states(user_model, seed=5, count=50)
    qdd = np.random.default_rng(6).uniform(-5, 5, size=q.shape)
    D, H, C = f(q, qd)
    tau = np.einsum("...jk,...k->...j", D, qdd) + H + C
    assert_close(tau, robot.inverse_dynamics(q, qd, qdd), "τ = D q̈ + H + C")


def _random_model_text(seed: int) -> str:
    """A random serial arm: 2-7 joints, some prismatic, any twist, offset and sign, COMs
    anywhere, full inertia tensors, a rotated base and a tool offset."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 8))

    def angle() -> float:
        return float(rng.choice([0.0, 90.0, -90.0, 180.0, rng.uniform(-180, 180)]))

    def triple(scale: float) -> str:
        return ", ".join(f"{v:.6g}" for v in rng.uniform(-scale, scale, 3))

    lines = ["format = 1", "[robot]", f'name = "random{seed}"', 'title = "random arm"',
             'ik = "numeric"', "supply_voltage = 12.0", "[units]", 'length = "mm"',
             'angle = "deg"', 'mass = "g"']
    home = []
    for i in range(n):
        prismatic = rng.random() < 0.3
        home.append(20 if prismatic else 0)     # the board's axis reaches 20..200 mm
        A = rng.normal(size=(3, 3))
        I = A @ A.T * 2e4
        inertia = [I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]
        d, a = rng.uniform(-200, 200, 2)
        lines += [
            "[[joints]]", f'name = "j{i + 1}"',
            f'type = "{"prismatic" if prismatic else "revolute"}"',
            f"dh = {{ d = {0 if prismatic else d:.6g}, theta = {angle() if prismatic else 0},"
            f" a = {a:.6g}, alpha = {angle()} }}",
            f"sign = {int(rng.choice([1, -1]))}", f"offset = {angle() if not prismatic else 0}",
            f"limits = {[20, 200] if prismatic else [-150, 150]}", 'actuator = "board"',
            f"link = {{ mass = {rng.uniform(20, 500):.6g}, com = [{triple(100)}]"
            + (f", inertia = [{', '.join(f'{v:.8g}' for v in inertia)}] }}"
               if rng.random() < 0.7 else " }"),
        ]
    lines += ["[base]", f"xyz = [{triple(100)}]", f"rpy = [{triple(180)}]", "[tool]",
              f"xyz = [{triple(80)}]", "rpy = [0, 0, 0]", "[poses]",
              f"home = {home}"]
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("seed", range(24))
def test_random_models_derive_and_match(seed: int, tmp_path: Path) -> None:
    path = tmp_path / f"random{seed}.toml"
    path.write_text(_random_model_text(seed), encoding="utf-8")
    model = load_model(path)
    payload = 0.0 if seed % 2 else PAYLOAD
    result = sym.derive(model, payload=payload)
    check_against_newton_euler(model, result, payload, seed=100 + seed,
                               rounding_floor=True)
    n = model.n
    assert all(result.D[j][k] == result.D[k][j] for j in range(n) for k in range(n))


# ----------------------------------------------------------------------- golden values
def test_scara_written_out_matches_the_two_link_closed_form() -> None:
    """The SCARA's dynamics by hand: point masses m1 at l3 + d1 from axis 1, m2 at
    l4 + d2 from axis 2, m3 + m4 on axis 2's far end (l4); all axes vertical. D's
    diagonal adds the AX-12A's armature at the three servo joints (none at the board's
    prismatic axis)."""
    result = derived("scara")
    ax = get_servo("AX-12A").armature
    m1, m2, m34 = 0.4501, 0.3827, 0.2343 + 0.19725
    l3, l4, r1, r2 = 0.25, 0.2475, 0.25 + 0.10185, 0.2475 + 0.0816
    c2, s2 = sp.Symbol("c2", real=True), sp.Symbol("s2", real=True)
    qd1, qd2 = result.qd[0], result.qd[1]
    k = m2 * l3 * r2 + m34 * l3 * l4
    want = {
        (0, 0): m1 * r1**2 + m2 * (l3**2 + r2**2) + m34 * (l3**2 + l4**2) + 2 * k * c2 + ax,
        (0, 1): m2 * r2**2 + m34 * l4**2 + k * c2,
        (1, 1): m2 * r2**2 + m34 * l4**2 + ax,
    }
    for (j, kk), expected in want.items():
        got = result.substituted(result.D[j][kk])
        assert got is not None
        assert _poly_close(got, expected), (j, kk, got)
    assert result.D[2][2] == pytest.approx(m34) and result.D[3][3] == pytest.approx(ax)
    assert _poly_close(result.substituted(result.H[0]), -k * s2 * (2 * qd1 * qd2 + qd2**2))
    assert _poly_close(result.substituted(result.H[1]), k * s2 * qd1**2)
    # the prismatic axis points down (sign −1): holding it up takes −(m3 + m4) g
    assert _poly_close(result.C[2], -m34 * result.g)
    assert result.C[0] == result.C[1] == result.C[3] == 0


def _poly_close(got: Any, want: Any, tol: float = 1e-12) -> bool:
    diff = sp.expand(got - want)
    return all(abs(float(t.as_coeff_Mul()[0])) < tol for t in sp.Add.make_args(diff))


@pytest.mark.parametrize("name", ARMS)
def test_written_out_entries_evaluate_like_newton_euler(name: str) -> None:
    result = derived(name)
    model = load_model(name)
    q, qd = states(model, seed=7, count=3)
    D = mass_matrix(model, q)
    C = gravity_torques(model, q)
    H = coriolis_torques(model, q, qd)
    checked = 0
    for label, _, full in sym._written_out(result):
        index = [int(i) - 1 for i in re.findall(r"\d+", label)]
        for k in range(len(q)):
            values: dict[Any, float] = {result.g: 9.81}
            for i in range(model.n):
                values[result.q[i]] = q[k, i]
                values[result.qd[i]] = qd[k, i]
                values[sp.Symbol(f"c{i + 1}", real=True)] = np.cos(q[k, i])
                values[sp.Symbol(f"s{i + 1}", real=True)] = np.sin(q[k, i])
            got = float(full.xreplace(values))
            ref = {"D": D[k][tuple(index)] if len(index) == 2 else None,
                   "H": H[k][index[0]], "C": C[k][index[0]]}[label[0]]
            scale = {"D": np.linalg.norm(D[k]), "H": np.linalg.norm(H[k]),
                     "C": np.linalg.norm(C[k])}[label[0]]
            assert abs(got - ref) <= TOL * scale + 1e-15, (label, k, got, ref)
            checked += 1
    assert checked > 0


# ----------------------------------------------------------------------- outputs
@pytest.mark.parametrize("name", ARMS)
def test_markdown_has_every_entry_and_g(name: str) -> None:
    result = derived(name)
    text = result.to_markdown()
    n = result.n
    assert text.startswith("# Dynamics of")
    for j in range(1, n + 1):
        assert f"H[{j}] = " in text and f"C[{j}] = " in text
        for k in range(j, n + 1):
            assert f"D[{j},{k}] = " in text
    c_section = text.split("## C (gravity)")[1]
    assert re.search(r"\bg\b", c_section)
    assert text.count("```") % 2 == 0
    assert f"({len(result.assignments)}, in evaluation order)" in text


@pytest.mark.parametrize("name", ARMS)
def test_latex_is_a_balanced_document_with_every_entry(name: str) -> None:
    result = derived(name)
    text = result.to_latex()
    n = result.n
    assert text.startswith(r"\documentclass") and text.rstrip().endswith(r"\end{document}")
    assert text.count(r"\begin{align*}") == text.count(r"\end{align*}") > 0
    assert text.count("{") == text.count("}")
    for j in range(1, n + 1):
        assert f"H_{{{j}}} &= " in text and f"C_{{{j}}} &= " in text
        for k in range(j, n + 1):
            assert f"D_{{{j}{k}}} &= " in text
    assert re.search(r"C_\{\d\} &= [^\n]*\bg\b", text)
    assert not re.search(r"[^\x00-\x7f]", text), "non-ASCII characters"


def test_latex_escapes_the_title() -> None:
    text = derived("scara").to_latex()
    title = text.splitlines()[5]
    assert "θ" not in title and r"$\theta$1" in title


@pytest.mark.parametrize("name", ARMS)
def test_python_source_is_a_module_with_batch_first_shapes(name: str) -> None:
    result = derived(name)
    source = result.to_python_source()
    namespace: dict[str, Any] = {}
    exec(compile(source, "generated", "exec"), namespace)
    f = namespace["dynamics"]
    n = result.n
    assert namespace["N_JOINTS"] == n
    q, qd = states(load_model(name), seed=8, count=6)
    D, H, C = f(q[0], qd[0])
    assert D.shape == (n, n) and H.shape == (n,) and C.shape == (n,)
    D, H, C = f(q.reshape(2, 3, n), qd.reshape(2, 3, n))
    assert D.shape == (2, 3, n, n) and H.shape == (2, 3, n) and C.shape == (2, 3, n)
    H1 = f(q, qd[0])[1]                   # q̇ broadcast against a batch of q
    np.testing.assert_allclose(H1[2], f(q[2], qd[0])[1], rtol=1e-14, atol=1e-300)
    with pytest.raises(ValueError, match=rf"\(\.\.\., {n}\)"):
        f(np.zeros(n + 1), np.zeros(n + 1))
    assert result.compile() is result.compile()


def test_the_loop_kernel_fills_the_same_arrays() -> None:
    result = derived("anthropomorphic")
    namespace: dict[str, Any] = {}
    exec(compile(result.to_python_source(), "generated", "exec"), namespace)
    q, qd = states(load_model("anthropomorphic"), seed=11, count=5)
    out = np.empty((5, 5, 5)), np.empty((5, 5)), np.empty((5, 5))
    namespace["dynamics_kernel"](q, qd, 9.81, *out)       # plain Python, no numba
    for got, want in zip(out, namespace["dynamics"](q, qd), strict=True):
        np.testing.assert_array_equal(got, want)


def test_jit_compiled_kernel_equals_newton_euler(tmp_path: Path) -> None:
    model = load_model("puma")
    f = derived("puma").compile(jit=True)
    assert derived("puma").compile(jit=True) is f
    q, qd = states(model, seed=12)
    D, H, C = f(q, qd)
    assert_close(D, mass_matrix(model, q), "D (jit)")
    assert_close(H, coriolis_torques(model, q, qd), "H (jit)")
    assert_close(C, gravity_torques(model, q), "C (jit)")
    D1, H1, C1 = f(q[:6].reshape(2, 3, 6), qd[0], g=1.0)
    assert D1.shape == (2, 3, 6, 6) and H1.shape == (2, 3, 6) and C1.shape == (2, 3, 6)
    np.testing.assert_allclose(C1.reshape(6, 6) * 9.81, C[:6], rtol=1e-12, atol=1e-15)
    with pytest.raises(ValueError, match=r"\(\.\.\., 6\)"):
        f(np.zeros(5), np.zeros(5))
    kernels = list((sym.cache_dir() / "kernels").glob("armlab_symbolic_*.py"))
    assert [k.read_text(encoding="utf-8") for k in kernels] == [
        derived("puma").to_python_source()]


def test_jit_without_a_writable_cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    blocker = tmp_path / "not-a-directory"
    blocker.write_text("", encoding="utf-8")
    monkeypatch.setenv("ARMLAB_CACHE_DIR", str(blocker))
    model = load_model("scara")
    f = sym.derive(model).compile(jit=True)
    q, qd = states(model, seed=13, count=100)
    assert_close(f(q, qd)[0], mass_matrix(model, q), "D (jit, uncached)")


def test_negative_payload_is_refused() -> None:
    with pytest.raises(InputError, match="payload"):
        sym.derive(load_model("scara"), payload=-1.0)


# ----------------------------------------------------------------------- progress and cache
def test_progress_goes_from_zero_to_one() -> None:
    seen: list[tuple[float, str]] = []
    sym.derive(load_model("anthropomorphic"), progress=lambda f, m: seen.append((f, m)))
    fractions = [f for f, _ in seen]
    assert fractions[0] == 0.0 and fractions[-1] == 1.0
    assert fractions == sorted(fractions)
    assert all(isinstance(m, str) and m for _, m in seen)


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_text_progress_bar() -> None:
    log = io.StringIO()
    bar = sym.TextProgress(log, width=10)
    for i in range(21):
        bar(i / 20, f"step {i}")
    lines = log.getvalue().splitlines()
    assert len(lines) == 11                            # one per tenth on a plain stream
    assert lines[-1] == "[##########] 100.0% step 20"
    tty = _Terminal()
    bar = sym.TextProgress(tty, width=4)
    bar(0.5, "half")
    bar(1.0, "done")
    assert tty.getvalue() == "\r[##..]  50.0% half\r[####] 100.0% done\n"


def test_cache_roundtrip(tmp_path: Path) -> None:
    model = load_model("puma")
    cold = sym.load_or_derive(model, payload=PAYLOAD, directory=tmp_path)
    files = list(tmp_path.iterdir())
    assert not cold.from_cache and len(files) == 1
    assert files[0].name == f"symbolic-puma-{sym.cache_key(model, PAYLOAD)}.json"
    warm = sym.load_or_derive(model, payload=PAYLOAD, directory=tmp_path)
    assert warm.from_cache and warm.seconds == cold.seconds
    assert warm.assignments == cold.assignments
    assert (warm.D, warm.H, warm.C) == (cold.D, cold.H, cold.C)
    assert warm.to_python_source() == cold.to_python_source()
    assert warm.to_markdown() == cold.to_markdown()
    check_against_newton_euler(model, warm, PAYLOAD, seed=9)


def test_rendered_text_is_kept_in_the_cache(tmp_path: Path,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    model = load_model("anthropomorphic")
    cold = sym.load_or_derive(model, directory=tmp_path)
    markdown = sym.render(cold, "markdown")
    assert sym.render(cold, "markdown") is markdown
    (path,) = tmp_path.iterdir()
    stored = json.loads(path.read_text(encoding="utf-8"))["renders"]
    assert stored["markdown"] == markdown and stored["python"] == cold.to_python_source()

    def refuse(*args: object) -> str:
        raise AssertionError("rendered again instead of read from the cache")

    monkeypatch.setattr(sym.SymbolicDynamics, "to_markdown", refuse)
    warm = sym.load_or_derive(model, directory=tmp_path)
    assert warm.from_cache and warm.cache_path == path
    assert sym.render(warm, "markdown") == markdown
    with pytest.raises(InputError, match="format must be one of markdown, latex, python"):
        sym.render(warm, "html")


def test_compile_never_runs_code_from_the_cache(tmp_path: Path) -> None:
    model = load_model("scara")
    sym.load_or_derive(model, directory=tmp_path)
    (path,) = tmp_path.iterdir()
    data = json.loads(path.read_text(encoding="utf-8"))
    data["renders"]["python"] = "raise SystemExit('tampered')\n"
    path.write_text(json.dumps(data), encoding="utf-8")
    warm = sym.load_or_derive(model, directory=tmp_path)
    assert warm.from_cache
    q = np.zeros(4)
    np.testing.assert_allclose(warm.compile()(q, q)[2], gravity_torques(model, q),
                               rtol=1e-12, atol=1e-15)


def test_cache_key_follows_the_numbers(user_model: RobotModel) -> None:
    puma = load_model("puma")
    keys = {sym.cache_key(puma), sym.cache_key(puma, PAYLOAD), sym.cache_key(user_model),
            sym.cache_key(load_model("scara"))}
    assert len(keys) == 4
    assert sym.cache_key(puma) == sym.cache_key(load_model("puma"))


def test_damaged_cache_is_derived_again(tmp_path: Path) -> None:
    model = load_model("scara")
    sym.load_or_derive(model, directory=tmp_path)
    (path,) = tmp_path.iterdir()
    path.write_text("{not json", encoding="utf-8")
    again = sym.load_or_derive(model, directory=tmp_path)
    assert not again.from_cache
    json.loads(path.read_text(encoding="utf-8"))          # rewritten whole
    data = json.loads(path.read_text(encoding="utf-8"))
    data["code_version"] = -1
    path.write_text(json.dumps(data), encoding="utf-8")
    assert not sym.load_or_derive(model, directory=tmp_path).from_cache


def test_cache_directory_from_the_environment(tmp_path: Path,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("ARMLAB_CACHE_DIR", str(tmp_path / "here"))
    assert sym.cache_dir() == tmp_path / "here"
    monkeypatch.delenv("ARMLAB_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert sym.cache_dir() == tmp_path / "xdg" / "armlab"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert sym.cache_dir() == Path.home() / ".cache" / "armlab"


# ----------------------------------------------------------------------- the command
def _command(argv: list[str]) -> tuple[Any, str]:
    """Run ``armlab equations`` through its own register() (the CLI wires the module)."""
    parser = argparse.ArgumentParser(prog="armlab")
    sub = parser.add_subparsers(dest="command", required=True)
    cmd_equations.register(sub)
    args = parser.parse_args(["equations", *argv])
    data, text = args.handler(args)
    return to_json(data), text            # what --json prints


def test_command_json_and_progress(capsys: pytest.CaptureFixture[str]) -> None:
    data, text = _command(["scara", "--json", "--format", "latex", "--payload", "0.1"])
    assert set(data) >= {"robot", "format", "text", "seconds"}
    assert data["robot"] == "scara" and data["format"] == "latex"
    assert data["text"].startswith(r"\documentclass") and text == data["text"].rstrip("\n")
    assert data["seconds"] > 0 and data["payload_kg"] == 0.1 and not data["from_cache"]
    json.dumps(data)
    err = capsys.readouterr().err
    assert "100.0%" in err and "[" in err
    again, _ = _command(["scara", "--json", "--format", "latex", "--payload", "0.1"])
    assert again["from_cache"] and again["text"] == data["text"]
    assert "loaded from cache" in capsys.readouterr().err


def test_command_writes_python_to_a_file(tmp_path: Path) -> None:
    out = tmp_path / "puma_dynamics.py"
    data, text = _command(["puma", "--format", "python", "-o", str(out), "--no-cache"])
    assert text == str(out) and data["path"] == str(out)
    namespace: dict[str, Any] = {}
    exec(compile(out.read_text(encoding="utf-8"), str(out), "exec"), namespace)
    q = np.full(6, 0.3)
    np.testing.assert_allclose(namespace["dynamics"](q, q)[2],
                               gravity_torques(load_model("puma"), q), rtol=1e-12,
                               atol=1e-15)


def test_command_no_cache_leaves_no_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch
                                         ) -> None:
    monkeypatch.setenv("ARMLAB_CACHE_DIR", str(tmp_path))
    data, text = _command(["anthropomorphic", "--no-cache"])
    assert text.startswith("# Dynamics of") and not data["from_cache"]
    assert list(tmp_path.iterdir()) == []


def test_command_errors(tmp_path: Path) -> None:
    with pytest.raises(SystemExit):     # the option refuses a negative mass as it parses
        _command(["scara", "--payload", "-2"])
    with pytest.raises(InputError, match="payload"):
        cmd_equations.equations_report(armlab.load_robot("scara"), payload=-2.0)
    with pytest.raises(InputError, match="cannot write the equations"):
        _command(["scara", "-o", str(tmp_path / "missing" / "x.md")])
    with pytest.raises(InputError, match="format"):
        cmd_equations.equations_report(armlab.load_robot("scara"), "html")

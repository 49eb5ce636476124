"""The kernel interface (:mod:`armlab.kinematics.kernels`): lazy numba, an interpreted
backend that gives the compiled answers, and a cache that notices changed helpers.

- Importing the robot, kinematics and dynamics layers imports no numba (a fresh
  subprocess checks ``sys.modules``).
- The ``"python"`` backend (the kernels' source run by the interpreter) equals the
  compiled one for FK (one configuration, frames, a batch), every closed-form IK branch,
  the Jacobian, the singularity report, numeric IK and Newton-Euler, on all three arms.
- numba's cache is keyed on the kernel's file only; a change to an inlined helper in
  another file must still reach the kernel (a temporary copy of the package).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import armlab
from armlab.kinematics import kernels
from armlab_testutils import ARMS, get_robot, random_q, scaled

# every test here compiles kernels or starts interpreters
pytestmark = pytest.mark.slow

#: the interpreter and the compiled code round differently (fastmath contractions, the
#: fast sincos against math.sin/cos): agreement to this, in m, rad and their products
TOL = 1e-12
SRC = Path(armlab.__file__).resolve().parent.parent


def _run(code: str, env: dict[str, str] | None = None) -> str:
    done = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True,
                          text=True, timeout=scaled(600), env=env, check=False)
    assert done.returncode == 0, done.stderr
    return done.stdout.strip()


def test_importing_the_layers_imports_no_numba() -> None:
    out = _run("""
        import sys
        import armlab.robot, armlab.kinematics, armlab.dynamics
        print(sorted(m for m in sys.modules if m == "numba" or m.startswith("numba.")))
    """)
    assert out == "[]"


def test_python_backend_never_imports_numba() -> None:
    out = _run("""
        import sys
        import numpy as np
        from armlab.robot import load_robot
        from armlab.kinematics import kernels
        kernels.set_backend("python")
        r = load_robot("puma")
        T = r.fk(np.radians([0, 30, 45, 0, -30, 0]))
        r.ik(T, all=True), r.ik(T), r.jacobian(r.home), r.singularities(r.home)
        print("numba" in sys.modules)
    """)
    assert out == "False"


def _both(fn):  # type: ignore[no-untyped-def]
    with kernels.backend("python"):
        slow = fn()
    assert kernels.current_backend() == "numba"
    return slow, fn()


@pytest.mark.parametrize("name", ARMS)
def test_python_backend_equals_compiled_fk_and_jacobian(name: str) -> None:
    robot = get_robot(name)
    q = random_q(robot, np.random.default_rng(1), 40)
    for args in ((q[0],), (q[:5],), (q,)):                 # scalar and blocked kernels
        slow, fast = _both(lambda: robot.fk(*args))        # noqa: B023
        np.testing.assert_allclose(slow, fast, rtol=0, atol=TOL)
    slow, fast = _both(lambda: robot.fk(q[:7], frames=True))
    np.testing.assert_allclose(slow, fast, rtol=0, atol=TOL)
    slow, fast = _both(lambda: robot.jacobian(q[3]))
    np.testing.assert_allclose(slow, fast, rtol=0, atol=TOL)
    slow, fast = _both(lambda: robot.singularities(q[3]))
    np.testing.assert_allclose(slow.singular_values, fast.singular_values, rtol=0, atol=TOL)
    assert [c.singular for c in slow.conditions] == [c.singular for c in fast.conditions]


@pytest.mark.parametrize("name", ARMS)
def test_python_backend_equals_compiled_ik_on_every_branch(name: str) -> None:
    robot = get_robot(name)
    q = random_q(robot, np.random.default_rng(2), 12)
    for T in robot.fk(q):
        slow, fast = _both(lambda: robot.ik(T, all=True))  # noqa: B023
        assert slow.branches == fast.branches and len(fast.branches) > 0
        np.testing.assert_allclose(slow.q, fast.q, rtol=0, atol=1e-10)
        np.testing.assert_array_equal(slow.within_limits, fast.within_limits)
        np.testing.assert_array_equal(slow.singular, fast.singular)
        np.testing.assert_allclose(slow.orientation_error, fast.orientation_error,
                                   rtol=0, atol=1e-10)
    T = robot.fk(q)
    slow, fast = _both(lambda: robot.ik(T, all=True))       # a batch: every column
    np.testing.assert_array_equal(slow.valid, fast.valid)
    np.testing.assert_allclose(slow.q[slow.valid], fast.q[fast.valid], rtol=0, atol=1e-10)


def test_python_backend_equals_compiled_dynamics_and_numeric_ik() -> None:
    robot = get_robot("puma")
    rng = np.random.default_rng(3)
    q = random_q(robot, rng, 20)
    qd, qdd = rng.normal(size=(2, 20, robot.n))
    for args in ((q[0], qd[0], qdd[0]), (q, qd, qdd)):
        slow, fast = _both(lambda: robot.inverse_dynamics(*args))   # noqa: B023
        np.testing.assert_allclose(slow, fast, rtol=0, atol=1e-10 * np.abs(fast).max())
    slow, fast = _both(lambda: robot.mass_matrix(q[:3]))
    np.testing.assert_allclose(slow, fast, rtol=0, atol=1e-12)
    T = robot.fk(q[4])
    slow, fast = _both(lambda: robot.ik_numeric(T, q[4] + 0.05))
    np.testing.assert_allclose(slow.q, fast.q, rtol=0, atol=1e-9)


def test_backend_names_are_checked() -> None:
    with pytest.raises(armlab.InputError, match="numba, python"):
        kernels.set_backend("cuda")  # type: ignore[arg-type]


def test_cache_follows_a_changed_helper(tmp_path: Path) -> None:
    """A helper changes in kernels.py, fk.py does not: the FK kernel must see it. The
    copy's first run stores the cache, the second loads it (proving the cache is used),
    the third runs after the helper changed."""
    root = tmp_path / "src"
    shutil.copytree(SRC / "armlab", root / "armlab",
                    ignore=shutil.ignore_patterns("__pycache__", "*.nb[ic]"))
    env = {**os.environ, "PYTHONPATH": str(root)}
    env.pop("NUMBA_CACHE_DIR", None)
    probe = """
        import numpy as np
        from armlab.kinematics import fk
        from armlab.model import load_model
        T = fk.forward_kinematics(load_model("scara"), np.zeros(4))
        stats = fk._fk_scalar.compiled().stats
        print(repr(float(T[0, 3])), sum(stats.cache_hits.values()))
    """
    x0, hits0 = _run(probe, env).split()
    x1, hits1 = _run(probe, env).split()
    assert (x1, int(hits0), int(hits1)) == (x0, 0, 1)
    source = root / "armlab" / "kinematics" / "kernels.py"
    text = source.read_text(encoding="utf-8")
    old = "        M[r, 3] = a * n0 + m2 * d + M[r, 3]\n"
    assert text.count(old) == 1
    source.write_text(text.replace(old, "        M[r, 3] = a * n0 + m2 * d + M[r, 3] + 1.0\n"),
                      encoding="utf-8")
    x2, _ = _run(probe, env).split()
    assert float(x2) == pytest.approx(float(x0) + 4.0)    # four rows, each +1 m along x

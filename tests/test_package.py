"""The package as a whole: its facades, its layering, its units discipline, its quality
gates (ruff, mypy) and its runnable examples."""

from __future__ import annotations

import ast
import importlib
import importlib.metadata
import importlib.util
import io
import os
import re
import shutil
import subprocess
import sys
import tokenize
import types
from pathlib import Path

import pytest

import armlab
from armlab_testutils import scaled

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
PKG = SRC / "armlab"
EXAMPLES = ROOT / "examples"


# --------------------------------------------------------------------------------------
# __all__ matches what the facades really export
# --------------------------------------------------------------------------------------

FACADES = ["armlab", "armlab.model", "armlab.kinematics", "armlab.dynamics",
           "armlab.trajectory", "armlab.sim", "armlab.control", "armlab.bus",
           "armlab.bus.sim"]


def _public_attributes(module: types.ModuleType) -> set[str]:
    """Public, non-module attributes that armlab defines (data has no ``__module__``)."""
    names = set()
    for name, value in vars(module).items():
        if name.startswith("_") or isinstance(value, types.ModuleType):
            continue
        origin = getattr(value, "__module__", None)
        if origin is None or origin == "armlab" or origin.startswith("armlab."):
            names.add(name)
    return names


@pytest.mark.parametrize("name", FACADES)
def test_all_names_exist(name: str) -> None:
    module = importlib.import_module(name)
    assert len(module.__all__) == len(set(module.__all__)), "duplicates in __all__"
    missing = [n for n in module.__all__ if not hasattr(module, n)]
    assert missing == []


@pytest.mark.parametrize("name", FACADES)
def test_every_public_attribute_is_in_all(name: str) -> None:
    module = importlib.import_module(name)
    # import the rest of the package first, so that submodules imported elsewhere cannot
    # hide a name (they are modules, and modules are not counted)
    for sub in _all_module_names():
        if not sub.endswith("__main__"):      # running it would start the CLI
            importlib.import_module(sub)
    assert sorted(_public_attributes(module) - set(module.__all__)) == []


@pytest.mark.parametrize("name", FACADES)
def test_star_import_gives_exactly_all(name: str) -> None:
    namespace: dict[str, object] = {}
    exec(f"from {name} import *", namespace)
    namespace.pop("__builtins__")
    assert set(namespace) == set(importlib.import_module(name).__all__)


def test_facade_reexports_are_the_same_objects() -> None:
    assert armlab.load_robot is armlab.robot.load_robot
    assert armlab.ModelError is armlab.errors.ModelError
    assert armlab.RobotModel is armlab.model.RobotModel
    assert armlab.IKSolutions is armlab.kinematics.IKSolutions
    assert armlab.__version__ == importlib.metadata.version("armlab")


def test_public_attribute_scan_sees_what_it_should() -> None:
    fake = types.ModuleType("armlab.fake")

    def exported() -> None: ...

    def forgotten() -> None: ...

    forgotten.__module__ = exported.__module__ = "armlab.fake"
    fake.exported, fake.forgotten, fake._private = exported, forgotten, forgotten
    fake.CONSTANT = (1, 2)                     # data: counts as armlab's
    fake.sub = types.ModuleType("armlab.fake.sub")   # a module: not counted
    fake.Path = Path                           # defined elsewhere: not counted
    assert _public_attributes(fake) == {"exported", "forgotten", "CONSTANT"}


# --------------------------------------------------------------------------------------
# Layering: imports point down the layer order only
# --------------------------------------------------------------------------------------

# Lowest first. A module may import modules of its own layer and of the layers before
# it, never of a later one. Insert later layers where they belong, e.g.
#   ("dynamics", ("armlab.dynamics",)) after kinematics (robot binds it as methods),
#   ("trajectory", ...), ("bus", ...) after robot (they take a Robot).
# "armlab" (the package's __init__, the user facade) matches that module only.
LAYERS: list[tuple[str, tuple[str, ...]]] = [
    ("foundation", ("armlab.errors", "armlab.units", "armlab.spatial", "armlab.checks")),
    ("model", ("armlab.model",)),
    ("kinematics", ("armlab.kinematics",)),
    ("dynamics", ("armlab.dynamics",)),
    ("robot", ("armlab.robot",)),
    ("trajectory", ("armlab.trajectory",)),
    ("sim", ("armlab.sim",)),
    ("control", ("armlab.control",)),
    ("recording", ("armlab.recording",)),
    ("bus", ("armlab.bus",)),
    ("facade", ("armlab",)),
    ("app", ("armlab.app", "armlab.__main__")),
]
# foundation modules that import nothing from armlab at all (errors imports units, to
# format quantities in its messages)
LEAVES = {"armlab.units"}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _module_files() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted(PKG.rglob("*.py"))}


def _all_module_names() -> list[str]:
    return sorted(_module_files())


def layer_of(module: str) -> int:
    """Index into LAYERS; KeyError for a module no layer claims."""
    best, best_len = None, -1
    for index, (_, prefixes) in enumerate(LAYERS):
        for prefix in prefixes:
            if prefix == "armlab":
                hit = module == "armlab"
            else:
                hit = module == prefix or module.startswith(prefix + ".")
            if hit and len(prefix) > best_len:
                best, best_len = index, len(prefix)
    if best is None:
        raise KeyError(module)
    return best


def imported_modules(source: str, module: str, is_package: bool,
                     known: set[str]) -> list[tuple[int, str]]:
    """(line, armlab module) for every import in ``source``, wherever it sits (functions,
    ``if TYPE_CHECKING`` blocks included). ``from pkg import name`` counts as importing
    ``pkg.name`` when that is a module in ``known``, else as importing ``pkg``."""
    tree = ast.parse(source)
    package = module if is_package else module.rpartition(".")[0]
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base_parts = package.split(".")
                base_parts = base_parts[:len(base_parts) - (node.level - 1)]
                base = ".".join(base_parts + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            for alias in node.names:
                full = f"{base}.{alias.name}"
                found.append((node.lineno, full if full in known else base))
    return [(line, name) for line, name in found
            if name == "armlab" or name.startswith("armlab.")]


def layering_violations(files: dict[str, str], known: set[str],
                        packages: set[str]) -> list[str]:
    problems = []
    for module, source in sorted(files.items()):
        try:
            own = layer_of(module)
        except KeyError:
            problems.append(f"{module}: no layer in LAYERS claims it")
            continue
        for line, target in imported_modules(source, module, module in packages, known):
            if target == module:
                continue
            if module in LEAVES:
                problems.append(f"{module}:{line} imports {target}; {module} may import "
                                f"nothing from armlab")
                continue
            try:
                theirs = layer_of(target)
            except KeyError:
                problems.append(f"{module}:{line} imports {target}, which no layer claims")
                continue
            if theirs > own:
                problems.append(f"{module}:{line} ({LAYERS[own][0]}) imports {target} "
                                f"({LAYERS[theirs][0]}), a later layer")
    return problems


def test_every_module_has_a_layer() -> None:
    unclaimed = []
    for module in _module_files():
        try:
            layer_of(module)
        except KeyError:
            unclaimed.append(module)
    assert unclaimed == []


@pytest.mark.slow
def test_imports_point_down_the_layers() -> None:
    files = _module_files()
    sources = {m: p.read_text(encoding="utf-8") for m, p in files.items()}
    packages = {m for m, p in files.items() if p.name == "__init__.py"}
    assert len(sources) > 20       # the scan really sees the package
    assert layering_violations(sources, set(files), packages) == []


def test_layering_check_catches_violations() -> None:
    known = {"armlab", "armlab.errors", "armlab.units", "armlab.spatial", "armlab.model",
             "armlab.model.loader", "armlab.kinematics", "armlab.kinematics.fk",
             "armlab.robot", "armlab.app", "armlab.app.cli"}
    packages = {"armlab", "armlab.model", "armlab.kinematics", "armlab.app"}
    cases = {
        "armlab.units": "from armlab import errors\n",                     # leaf imports
        "armlab.spatial": "import armlab.model\n",                         # upward
        "armlab.model.loader": "from ..kinematics import fk\n",            # relative, upward
        "armlab.kinematics.fk": "def f():\n    from armlab.robot import Robot\n",  # lazy
        "armlab.robot": "from armlab import load_robot\n",                 # the facade
    }
    for module, source in cases.items():
        assert len(layering_violations({module: source}, known, packages)) == 1, module
    fine = {
        "armlab.spatial": "from armlab.errors import InputError\n",
        "armlab.kinematics.fk": "from armlab.model import RobotModel\nfrom . import ik\n",
        "armlab.app.cli": "import armlab\nfrom armlab.robot import Robot\n",
        "armlab": "from armlab.robot import Robot\n",
    }
    assert layering_violations(fine, known, packages) == []


# --------------------------------------------------------------------------------------
# Units are converted in one place (armlab.units), not in kinematics or the Robot facade
# --------------------------------------------------------------------------------------
# The scan looks at code only: comments, docstrings and plain string literals are
# blanked first; f-strings are kept as their {expressions} (ast.unparse of each).
# Numbers are compared by value, so 1e3, 1000., 1_000 and 1E+3 all count, while 1e-30
# or 0.0010001 do not.

UNIT_FILES = [*sorted((PKG / "kinematics").glob("*.py")), PKG / "robot.py"]
NUMBER = re.compile(r"(?<![\w.])(?:\d[\d_]*\.?[\d_]*|\.\d[\d_]*)(?:[eE][+-]?\d+)?(?![\w.])")
CONVERSION_CALL = re.compile(r"\b(?:np|numpy|math)\s*\.\s*(?:degrees|radians|deg2rad|rad2deg)"
                             r"\b|\bimport\b[^\n]*\b(?:degrees|radians|deg2rad|rad2deg)\b")
# literals that are not unit conversions: the Levenberg-Marquardt damping factor
ALLOWED_LINES = [re.compile(r"^\s*lam\s*=\s*1e-3\s*$")]


def _is_unit_factor(token: str) -> bool:
    value = float(token.replace("_", ""))
    return (value in (1000.0, 1e-3, 180.0) or 57.29 <= value < 57.30
            or 0.017453 <= value < 0.017454)


def code_text(source: str) -> tuple[list[str], list[tuple[int, str]]]:
    """Source lines with comments, docstrings and strings blanked, plus the (line, code)
    of every f-string expression."""
    lines = source.splitlines(keepends=True)
    blank: list[tuple[tuple[int, int], tuple[int, int]]] = []
    # Python ≥ 3.12 tokenizes f-strings into parts: blank each whole f-string (its
    # expressions are taken from the AST below, as on 3.11)
    fstring_start = getattr(tokenize, "FSTRING_START", None)
    fstring_end = getattr(tokenize, "FSTRING_END", None)
    depth, opened = 0, (0, 0)
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if fstring_start is not None and tok.type == fstring_start:
            if depth == 0:
                opened = tok.start
            depth += 1
        elif fstring_end is not None and tok.type == fstring_end:
            depth -= 1
            if depth == 0:
                blank.append((opened, tok.end))
        elif depth == 0 and tok.type in (tokenize.COMMENT, tokenize.STRING):
            blank.append((tok.start, tok.end))
    for (r0, c0), (r1, c1) in reversed(blank):   # later spans first keeps offsets valid
        if r0 == r1:
            line = lines[r0 - 1]
            lines[r0 - 1] = line[:c0] + " " * (c1 - c0) + line[c1:]
        else:
            lines[r0 - 1] = lines[r0 - 1][:c0] + "\n"
            for r in range(r0, r1 - 1):
                lines[r] = "\n"
            lines[r1 - 1] = " " * c1 + lines[r1 - 1][c1:]
    expressions = [(node.lineno, ast.unparse(node.value)) for node in ast.walk(ast.parse(source))
                   if isinstance(node, ast.FormattedValue)]
    return lines, expressions


def unit_conversions(source: str) -> list[tuple[int, str]]:
    lines, expressions = code_text(source)
    original = source.splitlines()
    hits = []
    for lineno, text in [*enumerate(lines, start=1), *expressions]:
        found = [m.group() for m in NUMBER.finditer(text) if _is_unit_factor(m.group())]
        found += [m.group() for m in CONVERSION_CALL.finditer(text)]
        if found and not any(p.match(original[lineno - 1]) for p in ALLOWED_LINES):
            hits += [(lineno, f) for f in found]
    return hits


def test_unit_scan_covers_the_files() -> None:
    names = {p.name for p in UNIT_FILES}
    assert {"fk.py", "ik.py", "jacobian.py", "targets.py", "robot.py"} <= names


def test_unit_scan_catches_conversions_and_ignores_the_rest() -> None:
    source = '''"""Docstring: 1000 mm = 1 m, 180° = pi, np.degrees(x)."""
import math
import numpy as np
from math import degrees
x = 1                 # comment: * 1e3, 180 / pi
y = x * 1e3
z = x / 1_000.0
w = math.radians(x) + np.degrees (x)
v = f"{x * 1E-3:.3f} and {np.rad2deg(x)} but 1000 here is text"
u = "plain 180 string"
t = 1e-30 + 0.0010001 + 11800 + 1.8e2 + 57.29577951308232 + np.float64(x)
lam = 1e-3
def f():
    """180 again."""
    return x * 0.017453292519943295
'''
    found = sorted(f for _, f in unit_conversions(source))
    assert found == sorted(["import degrees", "1e3", "1_000.0", "math.radians",
                            "np.degrees", "0.001", "np.rad2deg", "1.8e2",
                            "57.29577951308232", "0.017453292519943295"])


def _unit_params() -> list[object]:
    params = []
    for path in UNIT_FILES:
        rel = path.relative_to(PKG).as_posix()
        params.append(pytest.param(path, id=rel))
    return params


@pytest.mark.parametrize("path", _unit_params())
def test_no_unit_conversion_outside_units(path: Path) -> None:
    hits = unit_conversions(path.read_text(encoding="utf-8"))
    assert [f"{path.name}:{line}: {what}" for line, what in hits] == []


# --------------------------------------------------------------------------------------
# Quality gates
# --------------------------------------------------------------------------------------

def _tool(module: str, *argv: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", module, *argv], cwd=ROOT, capture_output=True,
                          text=True, timeout=scaled(600), check=False)


def _require(module: str) -> None:
    assert importlib.util.find_spec(module) is not None or shutil.which(module), (
        f"{module} is not installed (pip install -e '.[test]')")


@pytest.mark.slow
def test_ruff_clean() -> None:
    _require("ruff")
    proc = _tool("ruff", "check", "src", "tests", "examples")
    assert proc.returncode == 0, proc.stdout + proc.stderr


@pytest.mark.slow
def test_mypy_clean() -> None:
    _require("mypy")
    proc = _tool("mypy")           # [tool.mypy] in pyproject.toml: strict, files = src/armlab
    assert proc.returncode == 0, proc.stdout + proc.stderr


# --------------------------------------------------------------------------------------
# Examples run
# --------------------------------------------------------------------------------------

EXAMPLE_FILES = sorted(EXAMPLES.glob("*.py"))


def test_there_are_examples() -> None:
    assert EXAMPLES / "quickstart.py" in EXAMPLE_FILES


@pytest.mark.slow
@pytest.mark.parametrize("path", EXAMPLE_FILES, ids=lambda p: p.name)
def test_example_runs(path: Path, tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, str(path)], cwd=tmp_path, capture_output=True,
                          text=True, timeout=scaled(300), check=False)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stdout.strip(), "an example should show what it does"
    assert "Traceback" not in proc.stderr


def _quick_start() -> list[str]:
    text = (ROOT / "README.md").read_text()
    block = text.split("## Quick start", 1)[1].split("```sh", 1)[1].split("```", 1)[0]
    return [line.strip() for line in block.strip().splitlines()]


def test_ci_runs_the_readmes_test_command() -> None:
    install_and_run, test = _quick_start()
    assert test in (ROOT / ".ci" / "run").read_text().splitlines()
    assert install_and_run == ("python3 -m venv .venv && .venv/bin/python -m pip install -e . "
                               "&& .venv/bin/python -m armlab gui")


def test_the_readmes_main_job_is_a_command() -> None:
    from armlab.app.cli import _parser
    command = _quick_start()[0].split(".venv/bin/python -m armlab ", 1)[1].split()
    args = _parser().parse_args([*command, "--no-browser"])
    assert args.command == "gui" and args.robot == ["puma"] and args.bus is None


# --------------------------------------------------------------------------------------
# Words that are true: the README, the docstrings and the layer order agree
# --------------------------------------------------------------------------------------

def _readme_architecture() -> list[str]:
    text = (ROOT / "README.md").read_text()
    block = text.split("## Architecture", 1)[1].split("```", 2)[1]
    return [line.split()[0] for line in block.splitlines() if line.startswith("armlab/")]


def test_readmes_architecture_lists_the_layers_in_import_order() -> None:
    order = []
    for entry in _readme_architecture():
        module = "armlab." + entry.removeprefix("armlab/").rstrip("/,").removesuffix(".py")
        order.append(layer_of(module.rstrip(".")))
    assert order == sorted(order), list(zip(_readme_architecture(), order, strict=True))


def test_package_docstrings_number_their_layer_as_the_layer_order_does() -> None:
    """``Layer k`` in a package docstring is the package's place among the layers above
    the foundation (model = 1)."""
    numbered = 0
    for path in sorted(PKG.glob("*/__init__.py")):
        doc = ast.get_docstring(ast.parse(path.read_text())) or ""
        match = re.match(r"Layer (\d+)", doc)
        if match:
            numbered += 1
            assert int(match.group(1)) == layer_of(_module_name(path)), path
    assert numbered >= 5


@pytest.mark.parametrize("tree", ["benchmarks", "examples"])
def test_scripts_import_only_names_armlab_has(tree: str) -> None:
    """The benchmarks and examples run outside the suite: every armlab name they import
    must exist (a name removed from the package breaks them silently otherwise)."""
    import importlib
    import importlib.util
    missing = []
    for path in sorted((ROOT / tree).rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("armlab"):
                module = importlib.import_module(node.module or "")
                missing += [f"{path.relative_to(ROOT)}: {node.module}.{a.name}"
                            for a in node.names if not hasattr(module, a.name)
                            and importlib.util.find_spec(f"{node.module}.{a.name}") is None]
    assert not missing, missing


SPEC_CITATION = re.compile(r"\b(robots|methods|bus|dynamixel|physics|firmware)\.md\b|"
                           r"\bspec (robots|methods|bus|dynamixel)|shared/spe[c]")


@pytest.mark.parametrize("tree", ["src", "tests", "benchmarks", "examples"])
def test_nothing_cites_files_outside_the_repository(tree: str) -> None:
    """The design notes the project started from are not in the repository: code and
    docstrings state the fact (or name the document or manual it comes from)."""
    cites = [f"{p.relative_to(ROOT)}:{i}" for p in sorted((ROOT / tree).rglob("*"))
             if p.suffix in (".py", ".toml") and "__pycache__" not in p.parts
             for i, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1)
             if SPEC_CITATION.search(line)]
    assert not cites, cites


# --------------------------------------------------------------------------------------
# The quick loop: `pytest -m "not slow"` leaves out every test that starts a process
# --------------------------------------------------------------------------------------

#: calls that start another process (a Python, the console script, a simulated bus, a
#: browser); a test that makes one, directly or through a helper of its module, is slow
PROCESS_CALLS = {"subprocess.run", "subprocess.Popen", "subprocess.check_output",
                 "start_sim_bus", "sync_playwright"}


def _calls(node: ast.AST) -> set[str]:
    return {ast.unparse(n.func) for n in ast.walk(node) if isinstance(n, ast.Call)}


def _is_slow_mark(node: ast.expr) -> bool:
    return ast.unparse(node).startswith("pytest.mark.slow")


def _unmarked_process_tests(tree: ast.Module) -> list[str]:
    module_slow = any(isinstance(n, ast.Assign) and ast.unparse(n.targets[0]) == "pytestmark"
                      and "pytest.mark.slow" in ast.unparse(n.value) for n in tree.body)
    functions = {n.name: n for n in tree.body if isinstance(n, ast.FunctionDef)}
    starts: set[str] = set(PROCESS_CALLS)
    grown = True
    while grown:              # helpers of the module that (transitively) start a process
        new = {name for name, f in functions.items() if _calls(f) & starts} - starts
        starts |= new
        grown = bool(new)
    return [name for name, f in functions.items()
            if name.startswith("test_") and name in starts and not module_slow
            and not any(_is_slow_mark(d) for d in f.decorator_list)]


@pytest.mark.parametrize("path", sorted((ROOT / "tests").glob("test_*.py")), ids=lambda p: p.name)
def test_tests_that_start_processes_are_marked_slow(path: Path) -> None:
    assert _unmarked_process_tests(ast.parse(path.read_text())) == []


def test_the_slow_mark_check_sees_helpers_and_module_marks() -> None:
    code = ("def helper():\n    subprocess.run(['x'])\n"
            "def test_direct():\n    subprocess.Popen(['x'])\n"
            "def test_through_helper():\n    helper()\n"
            "@pytest.mark.slow\ndef test_marked():\n    helper()\n"
            "def test_quick():\n    assert 1\n")
    assert _unmarked_process_tests(ast.parse(code)) == ["test_direct", "test_through_helper"]
    assert _unmarked_process_tests(ast.parse("pytestmark = pytest.mark.slow\n" + code)) == []


# --------------------------------------------------------------------------------------
# Waits on real time are hang guards that scale with the machine
# --------------------------------------------------------------------------------------
# A literal number of seconds (or ms) in a timeout is a claim that this machine is fast
# enough; every such wait goes through armlab_testutils.scaled (or DEADLINE, STARTUP, ...
# built from it), and durations a test reasons about run on a simulated clock. The scan
# finds literals (numbers and arithmetic on them only) where a test waits on real time:
# a keyword timeout / *_timeout / deadline, the timeout argument of wait, join, select,
# ..., a parameter default or a name called *timeout* / *deadline*, and the clock plus a
# literal; also a sleep outside a polling loop (sleep-to-wait), and a Playwright file that
# leaves Playwright's own 5 s / 30 s defaults in place.

#: method name -> index of its timeout argument
TIMEOUT_ARGUMENTS = {"wait": 0, "join": 0, "wait_idle": 0, "wait_for": 1, "result": 0,
                     "select": 3, "create_connection": 1, "communicate": 1}
TIMEOUT_NAME = re.compile(r"(?i)(^|_)(timeout|deadline)s?$|^wait$")
WALL_CLOCKS = {"time.monotonic", "time.perf_counter", "time.time", "monotonic",
               "perf_counter"}
SLEEPS = {"time.sleep", "sleep"}
#: (file, code) of literals that are not waits on real time, each with why
TIMING_ALLOWED = {
    # the CPU burnt to show that a virtual clock's sleep costs no wall time
    ("test_bus_sim_faults.py", "time.perf_counter() + 0.002"),
}


def _is_literal(node: ast.AST | None) -> bool:
    """A number, or arithmetic on numbers only (``2 * 60``, ``-1.5``)."""
    if isinstance(node, ast.Constant):
        return isinstance(node.value, int | float) and not isinstance(node.value, bool)
    if isinstance(node, ast.UnaryOp):
        return _is_literal(node.operand)
    if isinstance(node, ast.BinOp):
        return _is_literal(node.left) and _is_literal(node.right)
    return False


def _literal_waits(tree: ast.Module) -> list[tuple[int, str]]:
    """(line, code) of every literal wait on real time in a test module."""
    hits: list[ast.AST] = []
    # in a polling loop (a while that checks its deadline) a short wait is the poll's period
    loops = {id(n) for loop in ast.walk(tree) if isinstance(loop, ast.While)
             for n in ast.walk(loop)}
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            if id(node) in loops:
                continue
            hits += [k.value for k in node.keywords
                     if k.arg and TIMEOUT_NAME.search(k.arg) and _is_literal(k.value)]
            name = ast.unparse(node.func)
            index = TIMEOUT_ARGUMENTS.get(name.rsplit(".", 1)[-1])
            if index is not None and index < len(node.args) and _is_literal(node.args[index]):
                hits.append(node.args[index])
            if name in SLEEPS or name.endswith(".wait_for_timeout"):
                hits.append(node)
        elif isinstance(node, ast.BinOp) and isinstance(node.op, ast.Add):
            sides = (node.left, node.right)
            if any(isinstance(s, ast.Call) and ast.unparse(s.func) in WALL_CLOCKS
                   for s in sides) and any(_is_literal(s) for s in sides):
                hits.append(node)
        elif isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            args = node.args
            positional = [*args.posonlyargs, *args.args]
            pairs = [*zip(positional[len(positional) - len(args.defaults):], args.defaults,
                          strict=True), *zip(args.kwonlyargs, args.kw_defaults, strict=True)]
            hits += [d for a, d in pairs if TIMEOUT_NAME.search(a.arg) and _is_literal(d)]
        elif isinstance(node, ast.Assign | ast.AnnAssign):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            if any(isinstance(t, ast.Name) and TIMEOUT_NAME.search(t.id) for t in targets) \
                    and _is_literal(node.value):
                hits.append(node)
    return sorted({(n.lineno, ast.unparse(n)) for n in hits})


def _playwright_defaults_left(tree: ast.Module) -> list[str]:
    """What a module that drives a browser leaves at Playwright's unscaled defaults."""
    calls = _calls(tree)
    if not any(c.endswith("sync_playwright") for c in calls):
        return []
    needed = {"expect.set_options": "expect's 5 s", ".set_default_timeout": "actions' 30 s"}
    return [what for call, what in needed.items() if not any(c.endswith(call) for c in calls)]


@pytest.mark.parametrize("path", sorted((ROOT / "tests").glob("*.py")), ids=lambda p: p.name)
def test_waits_on_real_time_scale_with_the_machine(path: Path) -> None:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    hits = [f"{path.name}:{line}: {code}" for line, code in _literal_waits(tree)
            if (path.name, code) not in TIMING_ALLOWED]
    hits += [f"{path.name}: Playwright's default ({what}) is not scaled"
             for what in _playwright_defaults_left(tree)]
    assert hits == [], ("a literal wait on real time: use armlab_testutils.scaled(seconds) "
                        "(or DEADLINE), or a simulated clock", hits)


def test_the_wait_scan_finds_literal_waits_and_passes_scaled_ones() -> None:
    bad = ("import time\nTIMEOUT = 30\n"
           "def f(timeout=20.0):\n    proc.wait(timeout=15)\n    t.join(0.5)\n"
           "    select.select([a], [], [], 60)\n    cond.wait_for(ok, 2 * 5)\n"
           "    deadline = time.monotonic() + 10\n    time.sleep(1)\n"
           "    expect(x).to_be_visible(timeout=30_000)\n    page.wait_for_timeout(500)\n")
    assert [line for line, _ in _literal_waits(ast.parse(bad))] == [2, 3, 4, 5, 6, 7, 8, 9,
                                                                   10, 11]
    good = ("TIMEOUT = scaled(30)\n"
            "def f(timeout=DEADLINE):\n    proc.wait(timeout=scaled(15))\n    t.join(DEADLINE)\n"
            "    select.select([a], [], [], STARTUP)\n    deadline = time.monotonic() + DEADLINE\n"
            "    while not done():\n        time.sleep(0.005)\n        t.join(0.01)\n"
            "    clock.sleep_until(1.0)\n    clock.advance(0.2)\n    ', '.join(names)\n"
            "    d.get('k', 0)\n    settings(deadline=None)\n")
    assert _literal_waits(ast.parse(good)) == []
    browser = "with sync_playwright() as p:\n    page = p.chromium.launch().new_page()\n"
    assert _playwright_defaults_left(ast.parse(browser)) == ["expect's 5 s", "actions' 30 s"]
    browser += "    expect.set_options(timeout=T)\n    page.set_default_timeout(T)\n"
    assert _playwright_defaults_left(ast.parse(browser)) == []


def test_hang_guards_stretch_with_the_load_and_the_factor(monkeypatch: pytest.MonkeyPatch
                                                          ) -> None:
    import armlab_testutils as t
    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    monkeypatch.setattr(os, "getloadavg", lambda: (1.0, 0.0, 0.0))    # half of two cores
    monkeypatch.delenv("ARMLAB_TEST_TIME_SCALE", raising=False)
    assert t.scaled(10.0) == 10.0 and t.scaled_ms(2.0) == 2000.0      # never below 1
    monkeypatch.setattr(os, "getloadavg", lambda: (5.0, 0.0, 0.0))    # 2.5 per core
    assert t.scaled(10.0) == 25.0
    monkeypatch.setenv("ARMLAB_TEST_TIME_SCALE", "3")
    assert t.scaled(10.0) == 75.0
    for bad in ("0", "-1", "nan", "inf", "fast"):
        monkeypatch.setenv("ARMLAB_TEST_TIME_SCALE", bad)
        with pytest.raises(ValueError, match=f"ARMLAB_TEST_TIME_SCALE .*'{bad}'"):
            t.scaled(1.0)

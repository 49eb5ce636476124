"""Start-up: ``import armlab`` and the kinematics commands load only what they use, and
the start-up benchmark runs (its figures are the benchmark's business, not a test's)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

import armlab
from armlab_testutils import scaled

ROOT = Path(__file__).resolve().parents[1]

#: packages too slow to import for a command that does not need them
HEAVY = ("matplotlib", "sympy", "scipy.spatial", "viser", "numba", "armlab.bus")


def loaded_after(code: str) -> list[str]:
    """The :data:`HEAVY` modules in ``sys.modules`` after a fresh interpreter ran ``code``."""
    probe = (f"{code}\nimport json, sys\n"
             f"print(json.dumps([m for m in {HEAVY!r} if m in sys.modules]))")
    proc = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          timeout=scaled(300), check=False)
    assert proc.returncode == 0, proc.stderr
    return list(json.loads(proc.stdout.splitlines()[-1]))


@pytest.mark.slow
def test_import_armlab_loads_no_heavy_module() -> None:
    assert loaded_after("import armlab") == []


@pytest.mark.slow
def test_from_armlab_import_a_name_loads_only_its_layers() -> None:
    assert loaded_after("from armlab import InputError, matrix_from_rpy") == []
    assert "armlab.bus" in loaded_after("from armlab import Arm")


COMMANDS = {
    "fk": ["fk", "puma", "0", "30", "45", "0", "-30", "0"],
    "ik": ["ik", "puma", "300", "100", "200"],
    "info": ["info", "puma"],
    "info --json": ["info", "scara", "--json"],
}


@pytest.mark.slow
@pytest.mark.parametrize("argv", COMMANDS.values(), ids=COMMANDS.keys())
def test_kinematics_commands_load_no_heavy_module(argv: list[str]) -> None:
    run = f"from armlab.app.cli import main\nassert main({argv!r}) == 0"
    assert loaded_after(run) == []


@pytest.mark.slow
def test_the_probe_sees_a_heavy_import() -> None:
    assert loaded_after("import sympy") == ["sympy"]


def test_every_facade_name_has_a_source() -> None:
    exported = set(armlab.__all__) - {"__version__"}
    assert set(armlab._SOURCES) == exported
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        armlab.nothing  # noqa: B018


@pytest.mark.slow
def test_the_startup_benchmark_prints_its_table() -> None:
    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "bench_startup.py"),
                           "--repeat", "1", "--markdown"], capture_output=True, text=True,
                          timeout=scaled(600), check=False)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[0].startswith("| command |") and "ratio to the anchor" in lines[0]
    rows = [line.split(" | ")[0].lstrip("| ") for line in lines[2:]]
    assert rows == ['python3 -c "import numpy"', "import armlab",
                    "armlab fk puma 0 30 45 0 -30 0", "armlab ik puma 300 100 200",
                    "armlab info puma"]
    assert all("×" in line for line in lines[2:])

"""``armlab run FILE PROGRAM``: a project's program on the simulated arm, one line per
step; a program refused at a step says so in one line, exits 2 and sends nothing;
``--check`` plans only."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from armlab.app.cli import main
from armlab.bus import Arm
from armlab_testutils import STARTUP

PROJECT = """\
[project]
robot = "puma"

[poses]
above = [18.4, 31.9, 79.3, 0.0, 68.8, 0.0]

[[programs.demo]]
move = "above"
period = 1.0
[[programs.demo]]
line = [300, 100, 150]
period = 0.5
[[programs.demo]]
gripper = 20
[[programs.demo]]
wait = 0.2
[[programs.demo]]
move = "home"
period = 1.0

[[programs.down]]
move = "above"
[[programs.down]]
wait = 0.1
[[programs.down]]
joints = [0, 90, 90, 0, 0, 0]
"""


@pytest.fixture
def project(tmp_path: Path) -> Path:
    path = tmp_path / "puma.project.toml"
    path.write_text(PROJECT)
    return path


def test_run_prints_one_line_per_step_and_ends_home(project: Path,
                                                    capsys: pytest.CaptureFixture[str]
                                                    ) -> None:
    assert main(["run", str(project), "demo", "--bus", "sim://puma?servo=ideal"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split(":")[0] for line in lines[:5]] == [
        "step 1/5 move to above", "step 2/5 line to (300.0, 100.0, 150.0) mm",
        "step 3/5 gripper 20.0 mm", "step 4/5 wait 0.2 s", "step 5/5 move to home"]
    assert all(": done in " in line for line in lines[:5])
    assert lines[5] == "program 'demo' on sim://puma?servo=ideal: done"


def test_a_refused_program_exits_2_naming_the_step_and_sends_nothing(
        project: Path, capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    sent: list[str] = []
    monkeypatch.setattr(Arm, "follow", lambda self, *a, **k: sent.append("follow"))
    monkeypatch.setattr(Arm, "gripper", lambda self, *a, **k: sent.append("gripper"))
    assert main(["run", str(project), "down"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and sent == []
    assert err.count("\n") == 1
    assert err.startswith("armlab: error: program 'down', step 3 of 3 (joints 0.0°, 90.0°")
    assert "floor" in err and err.rstrip().endswith("nothing was sent")


def test_an_unknown_program_names_the_known_ones(project: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", str(project), "nope"]) == 2
    assert "no program 'nope'; its programs: demo, down" in capsys.readouterr().err


@pytest.mark.slow
def test_check_plans_the_whole_program_in_a_subprocess(project: Path) -> None:
    done = subprocess.run([sys.executable, "-m", "armlab", "run", str(project), "demo",
                           "--check"], capture_output=True, text=True, timeout=STARTUP)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0] == "step 1/5 move to above: 1.00 s"
    assert lines[-1].startswith("program 'demo' checked on sim://puma: 5 steps")
    assert lines[-1].endswith("nothing was sent")

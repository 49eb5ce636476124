"""``armlab teach``: limp joints, the arm moved by hand (the simulator's positions
written between the lines typed), named poses saved into the project file, the arm
holding at the end of the input and on Ctrl-C."""

from __future__ import annotations

import io
import math
import os
import signal
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from armlab.app.cli import main
from armlab.app.cmd_teach import teach_on
from armlab.bus import Arm
from armlab.bus.sim import VirtualClock
from armlab.model import load_model
from armlab.model.project import load_project
from armlab_testutils import STARTUP, scaled

GOAL, PRESENT, TORQUE_ENABLE = 30, 36, 24


class Typed(io.StringIO):
    """Lines typed one by one, each after ``before(k)`` (the hand moving the arm)."""

    def __init__(self, lines: list[str], before: Callable[[int], None]):
        super().__init__()
        self.lines, self.before, self.k = lines, before, 0

    def readline(self, size: int | None = -1) -> str:   # type: ignore[override]
        if self.k >= len(self.lines):
            return ""
        self.before(self.k)
        self.k += 1
        line = self.lines[self.k - 1]
        if line == "^C":
            raise KeyboardInterrupt
        return line + "\n"


def held_where_it_is(arm: Arm, sid: int) -> bool:
    """Every servo's torque on; servo ``sid`` (the one taught) holding where it is."""
    return all(arm.link.read_value(s, TORQUE_ENABLE, 1) == 1 for s in arm.map.servo_ids) \
        and arm.link.read_value(sid, GOAL, 2) == arm.link.read_value(sid, PRESENT, 2)


def test_names_typed_save_the_poses_the_hand_left_and_the_arm_holds_at_the_end(
        tmp_path: Path) -> None:
    path = tmp_path / "lab.project.toml"
    taught = [0.5, -0.4]
    with Arm.connect("puma", "sim://puma", clock=VirtualClock()) as arm:
        def hand(k: int) -> None:
            if k < len(taught):
                arm.link.simulator.move_by_hand(0, taught[k])
        out = io.StringIO()
        report = teach_on(arm, path, [0], lines=Typed(["first", "", "bad\x07name"], hand),
                          out=out)
        assert held_where_it_is(arm, 1) and not arm.limp_joints
    text = out.getvalue()
    assert text.startswith("limp: theta1.")
    assert "saved 'first'" in text and "pose: theta1 -22.9°" in text
    assert "not saved:" in text and "must not contain control characters" in text
    assert list(report.saved) == ["first"]
    poses = load_project(arm.model, path).poses
    assert list(poses) == ["first"]
    assert poses["first"][0] == pytest.approx(taught[0], abs=0.006)


def test_ctrl_c_holds_the_arm_where_it_is(tmp_path: Path) -> None:
    with Arm.connect("puma", "sim://puma?servo=ideal", clock=VirtualClock()) as arm:
        arm.torque(True)

        def hand(k: int) -> None:
            arm.link.simulator.move_by_hand(5, 1.0)
        out = io.StringIO()
        teach_on(arm, tmp_path / "x.project.toml", [5], lines=Typed(["^C"], hand), out=out)
        assert held_where_it_is(arm, 6)
        assert arm.joints()[5] == pytest.approx(1.0, abs=0.006)
        here = f"theta6 {math.degrees(arm.joints()[5]):.1f}°"
        assert "holding: " in out.getvalue() and here in out.getvalue()
    assert not (tmp_path / "x.project.toml").exists()


@pytest.mark.parametrize(("argv", "message"), [
    (["teach", "puma", "--limp", "0"], "--limp: '0' is not a joint of puma: give 1..6"),
    (["teach", "puma", "--limp", "elbow"], "'elbow' is not a joint"),
])
def test_bad_joints_are_one_line(argv: list[str], message: str,
                                 capsys: pytest.CaptureFixture[str], tmp_path: Path,
                                 monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(argv) != 0
    out, err = capsys.readouterr()
    assert out == "" and len(err.splitlines()) == 1 and message in err, err


def _armlab(tmp_path: Path, *argv: str, **kwargs: object) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-m", "armlab", *argv], cwd=tmp_path,
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=os.environ.copy(),
                            **kwargs)  # type: ignore[call-overload]


@pytest.mark.slow
def test_armlab_teach_saves_a_named_pose_from_stdin(tmp_path: Path) -> None:
    proc = _armlab(tmp_path, "teach", "puma", "--project", "lab.project.toml", "--limp",
                   "1", "theta6")
    out, err = proc.communicate("rest here\n\n", timeout=STARTUP + scaled(60))
    assert proc.returncode == 0, err
    assert "limp: theta1, theta6." in err and "saved 'rest here'" in err
    assert "holding: theta1" in err
    assert out.strip().endswith("poses saved in lab.project.toml: rest here")
    poses = load_project(load_model("puma"), tmp_path / "lab.project.toml").poses
    assert list(poses) == ["rest here"]


@pytest.mark.slow
def test_armlab_teach_holds_on_ctrl_c(tmp_path: Path) -> None:
    proc = _armlab(tmp_path, "teach", "puma", "--limp", "1")
    assert proc.stderr is not None
    first = proc.stderr.readline()              # the arm is limp: teaching has begun
    assert first.startswith("limp: theta1."), first
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=scaled(60))
    assert proc.returncode == 0, err
    assert "holding: theta1" in err and out.strip().endswith(": none")
    assert not list(tmp_path.iterdir())          # nothing saved, no file made

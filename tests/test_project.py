"""The project file: named poses and programs beside the model, in mm and degrees."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from armlab.errors import ModelError
from armlab.model import load_model
from armlab.model.project import (
    GripperStep,
    JointMove,
    LineMove,
    Program,
    Wait,
    load_project,
    project_path,
    save_project,
)

PUMA = load_model("puma")


def test_a_shipped_arm_keeps_its_project_in_the_working_directory(tmp_path: Path) -> None:
    assert project_path(PUMA) == Path("puma.project.toml")
    model_file = tmp_path / "myarm.toml"
    model_file.write_text(Path(PUMA.source or "").read_text())
    assert project_path(load_model(model_file)) == tmp_path / "myarm.project.toml"


def test_a_missing_file_is_an_empty_project(tmp_path: Path) -> None:
    project = load_project(PUMA, tmp_path / "none.project.toml")
    assert not project.poses and not project.programs


def test_poses_and_programs_round_trip_in_user_units(tmp_path: Path) -> None:
    path = tmp_path / "puma.project.toml"
    pick = np.radians([10, -45, 30, 0, 15, 0])
    project = load_project(PUMA, path).with_pose("pick", pick)
    steps = (JointMove(pick, 1.5, "pick"), LineMove(np.array([0.3, 0.1, 0.15]), 2.5),
             GripperStep(0.02), Wait(0.5), JointMove(PUMA.home))
    save_project(PUMA, project.with_program(Program("demo", steps)))
    text = path.read_text()
    assert "pick = [" in text and "300.0" in text and "20.0" in text    # mm and degrees
    back = load_project(PUMA, path)
    assert np.allclose(back.poses["pick"], pick)
    got = back.programs["demo"].steps
    assert isinstance(got[0], JointMove) and got[0].pose == "pick" and got[0].period == 1.5
    assert isinstance(got[1], LineMove) and np.allclose(got[1].xyz, [0.3, 0.1, 0.15])
    assert got[2] == GripperStep(0.02) and got[3] == Wait(0.5)
    assert isinstance(got[4], JointMove) and np.allclose(got[4].q, 0.0)


def test_a_pose_outside_the_limits_is_refused_and_nothing_is_written(tmp_path: Path) -> None:
    path = tmp_path / "puma.project.toml"
    save_project(PUMA, load_project(PUMA, path).with_pose("ok", PUMA.home))
    before = path.read_text()
    bad = load_project(PUMA, path).with_pose("far", np.radians([170, 0, 0, 0, 0, 0]))
    with pytest.raises(ModelError, match=r"poses\.far .* joint theta1 = 170 is outside its "
                                         r"limits \[-150, 150\]"):
        save_project(PUMA, bad)
    assert path.read_text() == before and sorted(p.name for p in tmp_path.iterdir()) == [
        "puma.project.toml"]


@pytest.mark.parametrize(("text", "message"), [
    ('[project]\nrobot = "scara"\n', r"project\.robot = 'scara': this project is for "
                                     r"another arm; this one is 'puma'"),
    ('[project]\nrobot = "puma"\n[[programs.a]]\nmove = "nope"\n',
     r"programs\.a\[0\]\.move = 'nope': no such pose; known: home, rest"),
    ('[project]\nrobot = "puma"\n[[programs.a]]\nwait = 1\nline = [1, 2, 3]\n',
     r"programs\.a\[0\] = .*: a step has exactly one of move, joints, line, gripper, wait"),
    ('[project]\nrobot = "puma"\n[[programs.a]]\nwait = 1\nperiod = 2\n',
     r"programs\.a\[0\]\.period = 2: unknown field"),
    ('[project]\nrobot = "puma"\n[[programs.a]]\njoints = [0, 0, 0]\n',
     r"programs\.a\[0\]\.joints = .*: expected 6 numbers, got 3"),
    ('[project]\nrobot = "puma"\n[[programs.a]]\ngripper = 500\n',
     r"programs\.a\[0\]\.gripper = 500: beyond the gripper's largest aperture"),
    ('[project]\nrobot = "puma"\n[[programs.a]]\nmove = "home"\nperiod = -1\n',
     r"programs\.a\[0\]\.period = -1: must be positive"),
])
def test_a_malformed_file_names_the_file_and_the_field(tmp_path: Path, text: str,
                                                       message: str) -> None:
    path = tmp_path / "p.project.toml"
    path.write_text(text)
    with pytest.raises(ModelError, match=message) as info:
        load_project(PUMA, path)
    assert str(info.value).startswith(str(path))

"""``armlab convert``: a Toolbox DH robot to an armlab file and an armlab file to the
Toolbox's Python, both ways agreeing with the Toolbox; bad sources exit 2 in one line."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from armlab.kinematics import forward_kinematics
from armlab.model import load_model
from armlab_testutils import run_cli
from zoo_testutils import toolbox_robot

PARAMETERS = ("a", "d", "alpha", "theta", "offset", "isprismatic", "isflip", "m", "r", "I",
              "Jm", "G", "B", "Tc", "qlim")


@pytest.mark.parametrize("name", ["Puma560", "Panda", "Cobra600"])
def test_a_toolbox_robot_becomes_a_file_armlab_loads(capsys: pytest.CaptureFixture[str],
                                                     tmp_path: Path, name: str) -> None:
    path = tmp_path / f"{name}.toml"
    code, out, err = run_cli(capsys, "convert", f"rtb:{name}", "-o", str(path))
    assert (code, err, out.strip()) == (0, "", str(path))
    model, robot = load_model(path), toolbox_robot(name)
    rng = np.random.default_rng(3)
    for q in rng.uniform(model.lower, model.upper, size=(20, model.n)):
        np.testing.assert_allclose(forward_kinematics(model, q), robot.fkine(q).A,
                                   rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", ["Puma560", "Panda", "Stanford"])
def test_the_printed_python_rebuilds_the_toolbox_robot(capsys: pytest.CaptureFixture[str],
                                                       tmp_path: Path, name: str) -> None:
    path = tmp_path / "arm.toml"
    assert run_cli(capsys, "convert", f"rtb:{name}", "-o", str(path))[0] == 0
    code, out, err = run_cli(capsys, "convert", str(path), "--to", "rtb-python")
    assert (code, err) == (0, "")
    namespace: dict[str, object] = {}
    exec(compile(out, "converted.py", "exec"), namespace)
    rebuilt, robot = namespace["robot"], toolbox_robot(name)
    assert rebuilt.mdh == robot.mdh   # type: ignore[attr-defined]
    for given, got in zip(robot.links, rebuilt.links, strict=True):   # type: ignore[attr-defined]
        for key in PARAMETERS:
            np.testing.assert_allclose(np.asarray(getattr(got, key), dtype=float),
                                       np.asarray(getattr(given, key), dtype=float),
                                       rtol=1e-14, atol=1e-15, err_msg=key)


def test_json_gives_the_text(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run_cli(capsys, "convert", "rtb:UR5", "--json")
    data = json.loads(out)
    assert code == 0 and (data["source"], data["to"]) == ("rtb:UR5", "armlab")
    assert 'name = "UR5"' in data["text"]


@pytest.mark.parametrize(("argv", "message"), [
    (["rtb:Nope"], "no Robotics Toolbox DH robot 'Nope'; choices: AL5D, "),
    (["rtb:IRB140"], "the Toolbox's IRB140 converts to a file armlab refuses: "
                     "joints[1].link.com = 198290.0"),
    (["puma", "--to", "armlab"], "--to armlab takes rtb:NAME, not 'puma'"),
    (["rtb:UR5", "--to", "rtb-python"], "--to rtb-python takes an armlab model file"),
])
def test_a_bad_source_exits_2_in_one_line(capsys: pytest.CaptureFixture[str],
                                          argv: list[str], message: str) -> None:
    pytest.importorskip("roboticstoolbox")
    code, out, err = run_cli(capsys, "convert", *argv)
    assert code == 2 and out == "" and message in err and err.count("\n") == 1

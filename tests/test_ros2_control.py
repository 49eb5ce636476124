"""``armlab ros2-control``: the URDF's ``<ros2_control>`` block and the controllers' YAML,
read back with ElementTree, yourdfpy and PyYAML (none of armlab's code), against the
model; and the bridge's command without the ``ros2`` extra."""

from __future__ import annotations

import json
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from armlab.dynamics.ros2_control import PLACEHOLDER_PLUGIN, controllers_yaml, ros2_control_urdf
from armlab_testutils import get_robot, run_cli

ROBOTS = ["scara", "anthropomorphic", "puma", "puma_x"]


def _params(element: ET.Element) -> dict[str, str]:
    return {p.attrib["name"]: (p.text or "") for p in element.findall("param")}


@pytest.mark.parametrize("name", ROBOTS)
def test_one_joint_per_model_joint_with_its_limits_and_interfaces(name: str) -> None:
    model = get_robot(name).model
    root = ET.fromstring(ros2_control_urdf(model))
    systems = root.findall("ros2_control")
    assert len(systems) == 1
    system = systems[0]
    assert system.attrib == {"name": model.name, "type": "system"}
    assert system.findtext("hardware/plugin") == PLACEHOLDER_PLUGIN
    assert _params(system.find("hardware")) == {"robot": model.name,
                                                "protocol": str(model.bus_protocol)}
    joints = system.findall("joint")
    assert [j.attrib["name"] for j in joints] == list(model.joint_names)
    for el, joint, home in zip(joints, model.joints, model.home, strict=True):
        (command,) = el.findall("command_interface")
        assert command.attrib["name"] == "position"
        assert {k: float(v) for k, v in _params(command).items()} == {
            "min": joint.lower, "max": joint.upper}
        states = el.findall("state_interface")
        assert [s.attrib["name"] for s in states] == ["position", "velocity"]
        assert float(_params(states[0])["initial_value"]) == home


@pytest.mark.parametrize("name", ROBOTS)
def test_the_urdf_around_it_is_the_plain_export_and_names_the_same_joints(
        name: str, tmp_path: Path) -> None:
    yourdfpy = pytest.importorskip("yourdfpy", reason="yourdfpy reads the URDF")
    robot = get_robot(name)
    text = ros2_control_urdf(robot.model)
    root = ET.fromstring(text)
    root.remove(root.find("ros2_control"))
    plain = ET.fromstring(robot.to_urdf())
    assert len(plain) == len(root) > robot.model.n
    assert ET.canonicalize(ET.tostring(root), strip_text=True) == \
        ET.canonicalize(ET.tostring(plain), strip_text=True)
    path = tmp_path / f"{name}.urdf"
    path.write_text(text)
    urdf = yourdfpy.URDF.load(path, build_scene_graph=False, load_meshes=False)
    moving = [j for j in urdf.robot.joints if j.type != "fixed"]
    control = [j.attrib["name"] for j in ET.fromstring(text).iter("joint")
               if j.find("command_interface") is not None]
    assert [j.name for j in moving] == control
    for j, joint in zip(moving, robot.model.joints, strict=True):
        assert (j.limit.lower, j.limit.upper) == (joint.lower, joint.upper)


@pytest.mark.parametrize("name", ROBOTS)
def test_controllers_yaml_names_the_joints_and_the_two_controllers(name: str) -> None:
    yaml = pytest.importorskip("yaml", reason="PyYAML reads the controllers file")
    model = get_robot(name).model
    data = yaml.safe_load(controllers_yaml(model))
    manager = data["controller_manager"]["ros__parameters"]
    assert manager["joint_state_broadcaster"]["type"] == \
        "joint_state_broadcaster/JointStateBroadcaster"
    assert manager["joint_trajectory_controller"]["type"] == \
        "joint_trajectory_controller/JointTrajectoryController"
    jtc = data["joint_trajectory_controller"]["ros__parameters"]
    assert jtc == {"joints": list(model.joint_names), "command_interfaces": ["position"],
                   "state_interfaces": ["position", "velocity"]}


def test_a_named_plugin_replaces_the_placeholder_and_its_comment() -> None:
    model = get_robot("puma").model
    text = ros2_control_urdf(model, plugin="mock_components/GenericSystem")
    assert ET.fromstring(text).findtext("ros2_control/hardware/plugin") == \
        "mock_components/GenericSystem"
    assert "PLACEHOLDER: armlab ships no ros2_control" not in text
    assert "PLACEHOLDER: armlab ships no ros2_control" in ros2_control_urdf(model)


def test_cli_writes_both_files_beside_each_other(tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "arm.urdf"
    code, stdout, err = run_cli(capsys, "ros2-control", "scara", "-o", str(out))
    assert (code, err) == (0, "")
    yaml_path = tmp_path / "arm_controllers.yaml"
    assert stdout.splitlines() == [str(out), str(yaml_path)]
    model = get_robot("scara").model
    assert out.read_text() == ros2_control_urdf(model)
    assert yaml_path.read_text() == controllers_yaml(model)


def test_cli_json_holds_both_texts(capsys: pytest.CaptureFixture[str]) -> None:
    code, stdout, _ = run_cli(capsys, "ros2-control", "puma", "--json")
    data = json.loads(stdout)
    model = get_robot("puma").model
    assert code == 0
    assert data["urdf"] == ros2_control_urdf(model)
    assert data["controllers"] == controllers_yaml(model)
    assert data["plugin"] == PLACEHOLDER_PLUGIN


@pytest.mark.parametrize("argv", [
    ["ros2-control", "puma", "--plugin", "my plugin"],
    ["ros2-control", "puma", "--plugin", "<x>"],
    ["ros2-control", "puma", "-o", "/nonexistent-armlab-dir/p.urdf"],
    ["ros2-control", "puma", "--controllers", "/nonexistent-armlab-dir/c.yaml"],
])
def test_bad_input_is_one_line_and_writes_nothing(argv: list[str], tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str],
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    code, stdout, err = run_cli(capsys, *argv)
    assert code == 2 and stdout == ""
    assert len(err.splitlines()) == 1 and err.startswith("armlab: error: ")
    assert ("plugin" in err) if "--plugin" in argv else ("does not exist" in err)
    assert list(tmp_path.iterdir()) == []


def test_the_bridge_without_the_extra_says_what_to_install(
        capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "rclpy", None)      # import rclpy raises ImportError
    code, stdout, err = run_cli(capsys, "ros2", "scara")
    assert (code, stdout) == (2, "")
    assert len(err.splitlines()) == 1
    assert "pip install 'armlab[ros2]'" in err and "rclpy" in err

"""Export an arm for ``ros2_control``: its URDF with a ``<ros2_control>`` block, and a
controllers file for labs that run ROS 2 themselves.

``ros2_control_urdf(model)`` is :func:`armlab.dynamics.urdf.to_urdf`'s URDF (the same
links, joints, limits and inertials) with one ``<ros2_control type="system">`` element
before ``</robot>``:

- ``<hardware><plugin>``: :data:`PLACEHOLDER_PLUGIN` unless another is named. No
  ``ros2_control`` hardware interface for armlab's servos ships with armlab: the name is a
  placeholder for the lab's own plugin (an XML comment says so). ``mock_components/
  GenericSystem`` (ros2_control's own test hardware, which echoes each command into its
  state) makes the file run as it is, with no arm attached. Parameters: ``robot`` (the
  model's name) and ``protocol`` (the bus's Dynamixel protocol, 1 or 2);
- one ``<joint>`` per model joint, named as the model's joints (and the URDF's), with a
  ``position`` command interface whose ``min``/``max`` are the joint's limits (SI: rad, or
  m for a prismatic joint), and ``position`` (its ``initial_value`` the model's home
  pose) and ``velocity`` state interfaces.

``controllers_yaml(model)`` is the ``controller_manager`` parameters file: a
``joint_state_broadcaster`` and a ``joint_trajectory_controller`` over the model's joints,
commanding position and reading position and velocity, at :data:`UPDATE_RATE` Hz (the
rate armlab's own driver streams goals at).
"""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

from armlab.dynamics.urdf import to_urdf
from armlab.errors import InputError
from armlab.model import RobotModel

__all__ = ["JOINT_STATE_BROADCASTER", "JOINT_TRAJECTORY_CONTROLLER", "PLACEHOLDER_PLUGIN",
           "UPDATE_RATE", "controllers_yaml", "ros2_control_urdf"]

#: the hardware plugin written by default: a name for the lab's own interface, not a
#: plugin that exists
PLACEHOLDER_PLUGIN = "armlab_hardware/DynamixelArmSystem"
#: the controller manager's update rate, Hz (armlab's driver streams a goal every 10 ms)
UPDATE_RATE = 100
JOINT_STATE_BROADCASTER = "joint_state_broadcaster"
JOINT_TRAJECTORY_CONTROLLER = "joint_trajectory_controller"


def ros2_control_urdf(model: RobotModel, *, plugin: str = PLACEHOLDER_PLUGIN,
                      payload: float = 0.0) -> str:
    """The URDF of ``model`` (:func:`~armlab.dynamics.urdf.to_urdf`, ``payload`` kg at
    the tool) with its ``<ros2_control>`` block (module docstring); ``plugin`` is the
    hardware interface's class name."""
    plugin = _checked_plugin(plugin)
    urdf = to_urdf(model, payload=payload)
    block = _control_element(model, plugin)
    ET.indent(block, space="  ", level=1)
    text = "  " + ET.tostring(block, encoding="unicode") + "\n"
    end = urdf.rindex("</robot>")
    return urdf[:end] + text + urdf[end:]


def _checked_plugin(plugin: str) -> str:
    """A class name as pluginlib takes it (``package/Class``): no spaces, no markup."""
    if (not isinstance(plugin, str) or not plugin or any(c.isspace() for c in plugin)
            or any(c in plugin for c in "<>&\"'")):
        raise InputError(f"plugin must be a class name such as {PLACEHOLDER_PLUGIN!r} "
                         f"(no spaces or markup); got {plugin!r}")
    return plugin


def _control_element(model: RobotModel, plugin: str) -> ET.Element:
    system = ET.Element("ros2_control", name=model.name, type="system")
    hardware = ET.SubElement(system, "hardware")
    if plugin == PLACEHOLDER_PLUGIN:
        hardware.append(ET.Comment(
            f" {PLACEHOLDER_PLUGIN} is a PLACEHOLDER: armlab ships no ros2_control "
            "hardware interface. Put the lab's plugin here, or "
            "mock_components/GenericSystem to run without an arm "))
    ET.SubElement(hardware, "plugin").text = plugin
    _param(hardware, "robot", model.name)
    _param(hardware, "protocol", str(model.bus_protocol))
    for joint, home in zip(model.joints, model.home, strict=True):
        el = ET.SubElement(system, "joint", name=joint.name)
        command = ET.SubElement(el, "command_interface", name="position")
        _param(command, "min", repr(float(joint.lower)))
        _param(command, "max", repr(float(joint.upper)))
        state = ET.SubElement(el, "state_interface", name="position")
        _param(state, "initial_value", repr(float(home)))
        ET.SubElement(el, "state_interface", name="velocity")
    return system


def _param(parent: ET.Element, name: str, value: str) -> None:
    ET.SubElement(parent, "param", name=name).text = value


def controllers_yaml(model: RobotModel) -> str:
    """The ``controller_manager`` parameters of ``model``'s controllers (module
    docstring), as YAML text; strings are written as JSON strings, which YAML reads as
    the same strings."""
    joints = ", ".join(json.dumps(name) for name in model.joint_names)
    return "\n".join([
        f"# ros2_control controllers for armlab model {model.name!r}: joint names as in",
        "# the URDF that `armlab ros2-control` writes; SI units (rad, m).",
        "controller_manager:",
        "  ros__parameters:",
        f"    update_rate: {UPDATE_RATE}",
        f"    {JOINT_STATE_BROADCASTER}:",
        "      type: joint_state_broadcaster/JointStateBroadcaster",
        f"    {JOINT_TRAJECTORY_CONTROLLER}:",
        "      type: joint_trajectory_controller/JointTrajectoryController",
        "",
        f"{JOINT_TRAJECTORY_CONTROLLER}:",
        "  ros__parameters:",
        f"    joints: [{joints}]",
        "    command_interfaces: [position]",
        "    state_interfaces: [position, velocity]",
        "",
    ])

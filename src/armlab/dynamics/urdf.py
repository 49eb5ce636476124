"""Export an armlab DH model as URDF (kinematics, joint limits and inertials).

``to_urdf(model, payload=0.25)`` returns the XML text. The tree is a chain::

    base_link ─(theta1)→ theta1_link ─ ... ─(theta3)→ theta3_link ─(tool_joint, fixed)→ tool

``base_link`` is armlab's world frame (the base transform sits in the first joint's
origin), one link per DH row is named ``<joint>_link``, and ``tool`` is the tool frame.
Units are SI: m, rad, kg, kg·m², N·m (N for a prismatic joint), rad/s (m/s).

Decomposition (exact, and the URDF joint value is armlab's q: same sign, same zero)
-----------------------------------------------------------------------------------
A DH row is ``A_i(q) = TransZ(d)·RotZ(θ)·TransX(a)·RotX(α)`` with ``sign·q + offset`` in
θ (revolute) or d (prismatic). TransZ and RotZ commute, so every row splits into::

    A_i(q) = TransZ(dc_i) · M_i(q) · E_i,     E_i = RotZ(θc_i)·TransX(a_i)·RotX(α_i)

    revolute:  dc = d,       M = RotZ(sign·q),   θc = offset
    prismatic: dc = offset,  M = TransZ(sign·q), θc = θ

The URDF joint i carries ``M_i`` (axis ``0 0 sign``) and its origin is
``E_{i−1}·TransZ(dc_i)`` (``base·TransZ(dc_1)`` for the first joint): the origin's
rotation is ``RotZ(θc_{i−1})·RotX(α_{i−1})``, written exactly as rpy
``(α_{i−1}, 0, θc_{i−1})``; only the base and tool rotations go through scipy's
``Rotation``. The fixed tool joint's origin is ``E_n·tool``.

So a link frame is **not** the DH frame: ``<joint>_link`` sits on joint i's axis, turned
(or slid) by the joint but before row i's constant ``E_i``; DH frame i is
``link_frame_i · E_i``. Each link's ``<inertial>`` origin is therefore
``E_i·TransX/Y/Z(com_i)`` (rpy ``(α_i, 0, θc_i)``), which puts the inertial frame at the
COM with the DH frame's axes: mass, COM and inertia about the COM are armlab's own
(:func:`armlab.dynamics.link_inertia`, payload included), unrotated.

Inertials and limits
--------------------
- Each tensor is written positive definite: :func:`~armlab.dynamics.positive_inertia`
  raises principal moments below :data:`~armlab.dynamics.INERTIA_FLOOR` (1e-12 kg·m²)
  to it, so the document's point masses (a zero tensor) load in MuJoCo, which rejects a
  moving body without inertia, and everywhere else; the dynamics move by less than
  1e-11. MuJoCo's URDF importer turns each ``<limit effort>`` into the joint's
  actuator-force range (``actfrcrange``); it clamps only actuator forces, and the file
  declares no actuator, so the imported model moves as armlab's.
- URDF wants a strictly positive mass: a massless link gets no ``<inertial>`` (an XML
  comment says so); a massless link with rotational inertia cannot be written and is an
  :class:`~armlab.errors.InputError`.
- Effort and velocity limits are the servo's stall torque and no-load speed at the
  model's supply voltage (``ServoModel.rating_at``, which marks extrapolated figures).
  A joint without a rated rotary servo (the SCARA's prismatic axis, driven by the
  controller board) gets the placeholders :data:`PLACEHOLDER_EFFORT` and
  :data:`PLACEHOLDER_VELOCITY`, flagged in an XML comment: they are not data.
- Not exported: the servos' armature (URDF has no standard field for it), the gripper
  and collisions; visuals only when asked.

Visuals
-------
``to_urdf(model, visuals=True)`` adds each link's shapes (:func:`armlab.model.link_shapes`,
what the GUI draws and MuJoCo collides with) as ``<visual>`` elements, so a viewer that
draws a URDF's geometry (Foxglove's 3D panel, RViz) shows the arm and not only its
frames: a capsule becomes a ``<cylinder>`` between its end centres and a ``<sphere>`` on
each end (URDF has no capsule), a servo case a ``<box>``. The shapes are given in link
i's DH frame, so each visual's origin is ``E_i`` times the shape's placement there. The
default export has none.
"""

from __future__ import annotations

import warnings
import xml.etree.ElementTree as ET
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from armlab.dynamics.inertia import LinkInertia, link_inertia, positive_inertia
from armlab.errors import InputError
from armlab.model import Joint, JointKind, LinkShapes, RobotModel, link_shapes
from armlab.spatial import rpy_from_matrix

__all__ = ["BASE_LINK", "PLACEHOLDER_EFFORT", "PLACEHOLDER_VELOCITY", "TOOL_JOINT",
           "TOOL_LINK", "dh_to_link", "link_name", "link_names", "to_urdf"]

FloatArray = NDArray[np.float64]

BASE_LINK = "base_link"
TOOL_LINK = "tool"
TOOL_JOINT = "tool_joint"

#: effort limit for a joint without a rated rotary servo (N for prismatic, N·m for
#: revolute). A placeholder, not data: the document gives no force for the SCARA's
#: micromotor axis.
PLACEHOLDER_EFFORT = {JointKind.PRISMATIC: 10.0, JointKind.REVOLUTE: 1.0}
#: velocity limit for such a joint (m/s, rad/s); a placeholder as well (0.02 m/s runs the
#: SCARA's 180 mm stroke in 9 s).
PLACEHOLDER_VELOCITY = {JointKind.PRISMATIC: 0.02, JointKind.REVOLUTE: 1.0}


@dataclass(frozen=True)
class _Placement:
    """A rigid transform with the rpy that URDF writes for its rotation."""

    T: FloatArray       # (4, 4)
    rpy: FloatArray     # (3,), R = Rz(y)·Ry(p)·Rx(r)

    @classmethod
    def of(cls, T: FloatArray) -> _Placement:
        return cls(T, _rpy(T[:3, :3]))

    def then(self, T: FloatArray) -> _Placement:
        """``self · T``; the rpy stays exact when ``T`` does not rotate."""
        out = self.T @ T
        if np.array_equal(T[:3, :3], np.eye(3)):
            return _Placement(out, self.rpy)
        return _Placement.of(out)


def link_name(joint: Joint) -> str:
    """The URDF link that joint ``joint`` moves."""
    return f"{joint.name}_link"


def link_names(model: RobotModel) -> tuple[str, ...]:
    """The URDF's links in chain order: :data:`BASE_LINK`, one per DH row, :data:`TOOL_LINK`."""
    return (BASE_LINK, *(link_name(joint) for joint in model.joints), TOOL_LINK)


def dh_to_link(model: RobotModel) -> FloatArray:
    """``(n, 4, 4)``: ``E_i⁻¹``, so that row i's URDF link frame is ``T_world_i · E_i⁻¹``
    for DH frame ``T_world_i`` (``E_i = RotZ(θc)·TransX(a)·RotX(α)``, the module
    docstring). Exact: the inverse of a rotation is its transpose."""
    out = np.empty((model.n, 4, 4))
    for i, joint in enumerate(model.joints):
        E = _after(joint, _split(joint)[1]).T
        out[i] = np.eye(4)
        out[i, :3, :3] = E[:3, :3].T
        out[i, :3, 3] = -E[:3, :3].T @ E[:3, 3]
    return out


def to_urdf(model: RobotModel, *, payload: float = 0.0, name: str | None = None,
            visuals: bool = False) -> str:
    """URDF text for ``model``, with ``payload`` kg at the tool origin lumped into the last
    link; ``name`` is the robot's name in the file (default: the model's); ``visuals``:
    each link's shapes as ``<visual>`` elements (default: none). See the module docstring
    for the frames."""
    links = link_inertia(model, payload)
    _check_names(model)
    robot = ET.Element("robot", name=model.name if name is None else name)
    _comment(robot, _header(model, links, visuals))
    if visuals:
        for material, rgba in _MATERIALS.items():
            ET.SubElement(ET.SubElement(robot, "material", name=material), "color",
                          rgba=rgba)
    shapes = link_shapes(model) if visuals else None
    ET.SubElement(robot, "link", name=BASE_LINK)
    parent = BASE_LINK
    before = _Placement.of(np.asarray(model.base, dtype=float))   # base, then E_{i−1}
    for i, joint in enumerate(model.joints):
        dc, theta_c = _split(joint)
        _joint(robot, model, joint, parent, before.then(_trans_z(dc)))
        after = _after(joint, theta_c)
        link = _link(robot, joint, i, links, after)
        if shapes is not None:
            _visuals(link, shapes[i], after)
        parent, before = link_name(joint), after
    _comment(robot, f"tool frame: E_{model.n} of the last DH row, then the model's tool "
             "transform")
    tool = ET.SubElement(robot, "joint", name=TOOL_JOINT, type="fixed")
    _origin(tool, before.then(np.asarray(model.tool, dtype=float)))
    ET.SubElement(tool, "parent", link=parent)
    ET.SubElement(tool, "child", link=TOOL_LINK)
    ET.SubElement(robot, "link", name=TOOL_LINK)
    ET.indent(robot, space="  ")
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"


def _split(joint: Joint) -> tuple[float, float]:
    """``(dc, θc)``: the row's constant TransZ before the motion and RotZ after it."""
    if joint.prismatic:
        return joint.offset, joint.dh.theta
    return joint.dh.d, joint.offset


def _cos_sin(angle: float) -> tuple[float, float]:
    """cos and sin with exact zeros at right angles (as the model's DH table)."""
    c, s = float(np.cos(angle)), float(np.sin(angle))
    return (0.0 if abs(c) < 1e-15 else c), (0.0 if abs(s) < 1e-15 else s)


def _trans_z(d: float) -> FloatArray:
    T = np.eye(4)
    T[2, 3] = d
    return T


def _after(joint: Joint, theta_c: float) -> _Placement:
    """``E_i = RotZ(θc)·TransX(a)·RotX(α)``, whose rpy is exactly ``(α, 0, θc)``."""
    ct, st = _cos_sin(theta_c)
    ca, sa = _cos_sin(joint.dh.alpha)
    a = joint.dh.a
    T = np.array([[ct, -st * ca, st * sa, a * ct],
                  [st, ct * ca, -ct * sa, a * st],
                  [0.0, sa, ca, 0.0],
                  [0.0, 0.0, 0.0, 1.0]])
    return _Placement(T, np.array([joint.dh.alpha, 0.0, theta_c]))


def _rpy(R: FloatArray) -> FloatArray:
    if np.array_equal(R, np.eye(3)):
        return np.zeros(3)
    with warnings.catch_warnings():
        # at pitch ±90° scipy picks roll = 0 and warns; the rpy still gives R exactly
        warnings.filterwarnings("ignore", message="Gimbal lock detected")
        return rpy_from_matrix(R)


def _fmt(values: Iterable[float]) -> str:
    """Floats at repr precision (round-trip exact), no negative zeros."""
    return " ".join(repr(float(v) + 0.0) for v in values)


def _origin(parent: ET.Element, placement: _Placement) -> None:
    ET.SubElement(parent, "origin", xyz=_fmt(placement.T[:3, 3]), rpy=_fmt(placement.rpy))


def _comment(parent: ET.Element, text: str) -> None:
    # XML forbids "--" inside a comment (the padding keeps a final "-" off its end)
    while "--" in text:
        text = text.replace("--", "- -")
    parent.append(ET.Comment(f" {text} "))


def _header(model: RobotModel, links: LinkInertia, visuals: bool) -> str:
    lines = [f"armlab model {model.name!r}" + (f" ({model.title})" if model.title else ""),
             "exported by armlab.dynamics.urdf.to_urdf; SI units (m, rad, kg, kg m^2).",
             f"{BASE_LINK} is armlab's world frame; <joint>_link frames are NOT the DH "
             "frames:",
             "DH frame i = <joint i>_link * RotZ(theta_c)*TransX(a)*RotX(alpha) of row i, "
             "and each inertial origin",
             "is that DH frame moved to the link's COM (axes of the DH frame). Joint values "
             "equal armlab's q.",
             f"payload: {links.payload!r} kg lumped into the last link at the tool origin.",
             ("visuals: armlab's link shapes (capsules as a cylinder and two spheres, "
              "servo cases as boxes); not exported: servo armature, gripper, collisions."
              if visuals else
              "not exported: servo armature, gripper, visuals, collisions.")]
    if model.placeholders:
        lines.append("the model's placeholder parameters (not given by its source): "
                     + ", ".join(model.placeholders) + ".")
    return "\n     ".join(lines)


def _joint(robot: ET.Element, model: RobotModel, joint: Joint, parent: str,
           origin: _Placement) -> None:
    effort, velocity, note = _effort_velocity(model, joint)
    _comment(robot, f"joint {joint.name}: {note}")
    el = ET.SubElement(robot, "joint", name=joint.name, type=joint.kind.value)
    _origin(el, origin)
    ET.SubElement(el, "parent", link=parent)
    ET.SubElement(el, "child", link=link_name(joint))
    ET.SubElement(el, "axis", xyz=_fmt((0.0, 0.0, joint.sign)))
    ET.SubElement(el, "limit", lower=_fmt([joint.lower]), upper=_fmt([joint.upper]),
                  effort=_fmt([effort]), velocity=_fmt([velocity]))


def _effort_velocity(model: RobotModel, joint: Joint) -> tuple[float, float, str]:
    """Effort and velocity limits and a note saying where they come from."""
    servo = joint.servo
    reason = None
    if servo is None:
        reason = "driven by the controller board (actuator = \"board\"), no servo data"
    elif joint.prismatic:
        reason = f"a rotary {servo.model.model} with no transmission data in the model"
    elif not servo.model.ratings:
        reason = f"the {servo.model.model} has no torque/speed rating in the catalog"
    if reason is not None or servo is None:
        unit = ("N, m/s" if joint.prismatic else "N m, rad/s")
        return (PLACEHOLDER_EFFORT[joint.kind], PLACEHOLDER_VELOCITY[joint.kind],
                f"effort and velocity are PLACEHOLDERS ({unit}), not data: {reason}")
    rating = servo.model.rating_at(model.servo_supply)
    note = (f"effort = stall torque, velocity = no-load speed of the {servo.model.model} "
            f"at {model.supply_voltage:g} V ({rating.source})")
    if rating.extrapolated:
        note += ", EXTRAPOLATED beyond the listed voltages"
    return rating.stall_torque, rating.no_load_speed, note


def _link(robot: ET.Element, joint: Joint, i: int, links: LinkInertia,
          dh_frame: _Placement) -> ET.Element:
    el = ET.SubElement(robot, "link", name=link_name(joint))
    mass, inertia = float(links.mass[i]), links.inertia[i]
    if mass <= 0.0:
        if np.any(inertia != 0.0):
            raise InputError(f"link of joint {joint.name}: mass is 0 but its inertia is "
                             "not; URDF needs a positive mass for an <inertial>")
        _comment(el, "massless link: no <inertial> (URDF needs a positive mass)")
        return el
    inertial = ET.SubElement(el, "inertial")
    com = np.eye(4)
    com[:3, 3] = links.com[i]
    _origin(inertial, dh_frame.then(com))
    ET.SubElement(inertial, "mass", value=_fmt([mass]))
    tensor = positive_inertia(inertia)
    ET.SubElement(inertial, "inertia",
                  {key: _fmt([tensor[r, c]]) for key, (r, c) in _INERTIA_KEYS.items()})
    return el


#: the visuals' materials, by name (RGBA, 0..1): aluminium links, dark servo cases
_MATERIALS = {"armlab_link": "0.75 0.75 0.78 1", "armlab_servo": "0.15 0.15 0.17 1"}


def _visuals(link: ET.Element, shapes: LinkShapes, dh_frame: _Placement) -> None:
    """``link``'s shapes as ``<visual>`` elements; ``dh_frame`` is ``E_i``, the link's DH
    frame in its URDF frame, where the shapes are given."""
    for capsule in shapes.capsules:
        r = _fmt([capsule.radius])
        middle = _pose(0.5 * (capsule.start + capsule.end),
                       _z_along(capsule.end - capsule.start))
        _visual(link, dh_frame.then(middle), "cylinder", "armlab_link", radius=r,
                length=_fmt([capsule.length]))
        for end in (capsule.start, capsule.end):
            _visual(link, dh_frame.then(_pose(end, np.eye(3))), "sphere", "armlab_link",
                    radius=r)
    box = shapes.box
    if box is not None:
        _visual(link, dh_frame.then(_pose(box.centre, box.rotation)), "box", "armlab_servo",
                size=_fmt(box.size))


def _visual(link: ET.Element, origin: _Placement, shape: str, material: str,
            **size: str) -> None:
    el = ET.SubElement(link, "visual")
    _origin(el, origin)
    ET.SubElement(ET.SubElement(el, "geometry"), shape, size)
    ET.SubElement(el, "material", name=material)


def _pose(p: FloatArray, R: FloatArray) -> FloatArray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, p
    return T


def _z_along(u: FloatArray) -> FloatArray:
    """A rotation whose z axis points along ``u`` (3,) (a URDF cylinder's axis)."""
    z = u / np.linalg.norm(u)
    helper = np.eye(3)[int(np.argmin(np.abs(z)))]     # the axis farthest from z
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


_INERTIA_KEYS = {"ixx": (0, 0), "ixy": (0, 1), "ixz": (0, 2),
                 "iyy": (1, 1), "iyz": (1, 2), "izz": (2, 2)}


def _check_names(model: RobotModel) -> None:
    """URDF link and joint names must be unique (Pinocchio also mixes both in its
    frames): ``<joint>_link``, base_link, tool and tool_joint must not collide."""
    names = [BASE_LINK, TOOL_LINK, TOOL_JOINT]
    for joint in model.joints:
        for candidate in (joint.name, link_name(joint)):
            if candidate in names:
                raise InputError(f"{model.name}: joint {joint.name!r} gives the URDF name "
                                 f"{candidate!r}, which is already used; rename the joint")
            names.append(candidate)

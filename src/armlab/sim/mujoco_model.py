"""The arm as a MuJoCo model, built from the armlab model directly.

MuJoCo is optional (``pip install 'armlab[mujoco]'``, MuJoCo 4) and imported only inside
these functions; without it they raise :class:`~armlab.errors.SimulationError` naming the
extra. The model never goes through MuJoCo's URDF importer, which turns each URDF
``<limit effort>`` into a hidden clamp on the joint's actuator forces.

:func:`to_mjcf` writes the MJCF itself, every number at full (repr) precision, and
:func:`mujoco_spec` is the ``mujoco.MjSpec`` MuJoCo parses from it: MuJoCo's own XML
writer (``MjSpec.to_xml``) keeps six significant digits, which would move the file's arm
by parts in a million away from the one in memory.

What the model holds (SI, radians):

- one body per link, its frame the link's DH frame at q = 0 (so MuJoCo's qpos is
  armlab's q), its joint on the row's axis (z of the previous frame, ``sign`` applied);
  the link's own mass, COM and inertia, each principal moment raised to
  :data:`~armlab.dynamics.INERTIA_FLOOR` (:func:`~armlab.dynamics.positive_inertia`;
  MuJoCo rejects a moving body without inertia, and the document's links are point
  masses); each joint's armature; its range the servo's mechanical stops (the whole
  raw position range), a joint without a servo its joint limits;
- the link geometry (:func:`armlab.model.link_shapes`), a table plane at z = 0 of the
  world and, with ``contacts``, collisions of every link with the table and with every
  link but its neighbours (excluded pairs: each link with the one before it, the first
  with the world it stands on, and the links whose shapes already touch at the home
  pose: joined through a link of no length, as a spherical wrist's, or a short stroke);
- one ``dcmotor`` actuator per driven joint, named as the joint, its ``nominal`` the
  servo's rating (voltage, stall torque, no-load speed at the output, gear 1), so MuJoCo
  derives K = V/ω0 and R = K·V/τs as the catalog does; its input is the terminal
  voltage (duty × V), its force range ± the torque limit; viscous friction as joint
  damping, Coulomb friction as joint frictionloss (a generic actuator's too: MuJoCo's
  frictionloss is one magnitude, the one when moving positively; its effort clips the
  plant's input torque, :func:`armlab.sim.servo_laws.add_input`);
- the tool as site ``tool`` on the last link; a payload is a point mass at the tool,
  lumped into the last link's inertial as armlab's dynamics lump it; gravity along −z;
  the RK4 integrator at 1 ms.

The drives come from a :class:`~armlab.sim.servos.ServoBank` when one is given (its
supply voltage, its registers' torque limit, its friction setting), otherwise from the
catalog at the model's supply voltage with the power-up torque limit (the stall torque).
"""

from __future__ import annotations

import copy
import xml.etree.ElementTree as ET
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from armlab.dynamics import G, LinkInertia, link_inertia, positive_inertia
from armlab.errors import InputError, SimulationError
from armlab.model import Joint, RobotModel, link_shapes
from armlab.sim import servo_laws as law
from armlab.sim.servos import ServoBank
from armlab.spatial import dh_transform

__all__ = ["MUJOCO_EXTRA", "TABLE", "TOOL_SITE", "compile_spec", "import_mujoco",
           "mujoco_spec", "to_mjcf"]

FloatArray = NDArray[np.float64]

#: what to install for the MuJoCo engine
MUJOCO_EXTRA = "pip install 'armlab[mujoco]'"
TABLE = "table"
TOOL_SITE = "tool"
_TIMESTEP = 1e-3
_LINK_RGBA = "0.75 0.75 0.78 1"
_SERVO_RGBA = "0.15 0.15 0.17 1"


def import_mujoco() -> Any:
    """The ``mujoco`` module (4.x), or a SimulationError naming the extra to install."""
    try:
        import mujoco
    except ImportError:
        raise SimulationError(f"MuJoCo is not installed: {MUJOCO_EXTRA}") from None
    if not str(mujoco.__version__).startswith("4."):
        raise SimulationError(f"MuJoCo {mujoco.__version__} is installed, armlab needs "
                              f"4.x: {MUJOCO_EXTRA}")
    return mujoco


@dataclass(frozen=True)
class _Drive:
    """A joint's DC motor at the output, SI: the rating and the torque limit."""

    voltage: float
    stall_torque: float
    no_load_speed: float
    torque_limit: float


@dataclass(frozen=True)
class _JointSetup:
    stops: tuple[float, float]
    viscous: float
    coulomb: float
    drive: _Drive | None


def mujoco_spec(model: RobotModel, *, payload: float = 0.0, gravity: float = G,
                servos: ServoBank | None = None, contacts: bool = True) -> Any:
    """A ``mujoco.MjSpec`` of ``model`` (see the module doc), ``payload`` kg at the tool,
    gravity ``gravity`` m/s² along −z, drives from ``servos`` or the catalog."""
    mujoco = import_mujoco()
    return mujoco.MjSpec.from_string(to_mjcf(model, payload=payload, gravity=gravity,
                                             servos=servos, contacts=contacts))


def to_mjcf(model: RobotModel, *, payload: float = 0.0, gravity: float = G,
            servos: ServoBank | None = None, contacts: bool = True) -> str:
    """MJCF text of the model (see the module doc): a file MuJoCo loads unchanged."""
    mujoco = import_mujoco()
    if not np.isfinite(gravity):
        raise InputError(f"gravity must be finite, got {gravity!r}")
    links = link_inertia(model, payload)     # refuses a bad payload before any work
    setups = _setups(model, servos)
    root = ET.Element("mujoco", model=model.name)
    ET.SubElement(root, "compiler", angle="radian", inertiafromgeom="false")
    ET.SubElement(root, "option", timestep=_fmt([_TIMESTEP]), integrator="RK4",
                  gravity=_fmt([0.0, 0.0, -float(gravity)]))
    world = ET.SubElement(root, "worldbody")
    collide = "1" if contacts else "0"
    ET.SubElement(world, "geom", name=TABLE, type="plane", size="1 1 0.01",
                  contype=collide, conaffinity=collide)
    _add_links(world, model, links, setups, collide)
    contact = ET.SubElement(root, "contact")
    previous = "world"
    for joint in model.joints:
        ET.SubElement(contact, "exclude", body1=previous, body2=joint.name)
        previous = joint.name
    actuators = ET.SubElement(root, "actuator")
    for joint, setup in zip(model.joints, setups, strict=True):
        if setup.drive is not None:
            _add_dcmotor(actuators, joint.name, setup.drive)
    if contacts:
        for first, second in _touching_at_home(mujoco, model, _text(root)):
            ET.SubElement(contact, "exclude", body1=first, body2=second)
    return _text(root)


def compile_spec(spec: Any, model: RobotModel) -> Any:
    """``spec.compile()``; MuJoCo's refusal becomes a SimulationError naming the model."""
    try:
        return spec.compile()
    except ValueError as exc:
        raise SimulationError(f"{model.name}: MuJoCo cannot compile the model: "
                              f"{str(exc).strip()}") from exc


def _text(root: ET.Element) -> str:
    tree = copy.deepcopy(root)
    ET.indent(tree, space="  ")
    return ET.tostring(tree, encoding="unicode") + "\n"


def _fmt(values: Iterable[float]) -> str:
    """Floats at repr precision (MuJoCo's own writer keeps six digits), no negative 0."""
    return " ".join(repr(float(v) + 0.0) for v in values)


def _touching_at_home(mujoco: Any, model: RobotModel, text: str) -> list[tuple[str, str]]:
    """The link pairs whose shapes already touch at the home pose: links joined through
    a link of no length (a spherical wrist's servos sit on one another) or a short stroke
    are one mechanism, and their rough shapes must not push them apart."""
    compiled = compile_spec(mujoco.MjSpec.from_string(text), model)
    data = mujoco.MjData(compiled)
    data.qpos[:] = model.home
    mujoco.mj_forward(compiled, data)
    pairs = set()
    for contact in data.contact[:data.ncon]:
        bodies = sorted(int(compiled.geom_bodyid[g]) for g in (contact.geom1, contact.geom2))
        if bodies[0] > 0:        # the table (world) stays a contact
            pairs.add((compiled.body(bodies[0]).name, compiled.body(bodies[1]).name))
    return sorted(pairs)


def _setups(model: RobotModel, servos: ServoBank | None) -> tuple[_JointSetup, ...]:
    if servos is None:
        return tuple(_catalog_setup(model, j) for j in model.joints)
    if servos.model is not model:
        raise InputError(f"the servo bank is for {servos.model.name}, not {model.name}")
    return tuple(_bank_setup(servos, i) for i in range(model.n))


def _catalog_setup(model: RobotModel, joint: Joint) -> _JointSetup:
    """A joint as the catalog describes its servo (power-up torque limit: the stall)."""
    binding = joint.servo
    if binding is None and joint.drive is not None:     # a generic actuator's friction
        return _JointSetup((joint.lower, joint.upper), joint.drive.viscous,
                           joint.drive.coulomb[0], None)
    if binding is None:
        return _JointSetup((joint.lower, joint.upper), 0.0, 0.0, None)
    servo = binding.model
    drive = None
    if servo.ratings and not joint.prismatic:
        motor = servo.motor(model.servo_supply)
        drive = _Drive(motor.voltage, motor.stall_torque, motor.no_load_speed,
                       motor.stall_torque)
    return _JointSetup(binding.stops, servo.viscous_friction, servo.coulomb_friction, drive)


def _bank_setup(servos: ServoBank, i: int) -> _JointSetup:
    p, regs = servos.params[i], servos.regs[i]
    drive = None
    if servos.kind[i] != law.ACT_NONE:
        drive = _Drive(float(p[law.P_VOLTAGE]), float(p[law.P_STALL]),
                       float(p[law.P_NO_LOAD]),
                       float(regs[law.R_TORQUE_LIMIT] * p[law.P_STALL]))
    lower, upper = (float(v) for v in servos.stops[i])
    return _JointSetup((lower, upper), float(p[law.P_VISCOUS]), float(p[law.P_COULOMB]),
                       drive)


def _rest_row(joint: Joint) -> FloatArray:
    """``A_i(0)``: row i at q = 0, the body's placement in its parent."""
    if joint.prismatic:
        d, theta = joint.offset, joint.dh.theta
    else:
        d, theta = joint.dh.d, joint.offset
    return np.asarray(dh_transform(d, theta, joint.dh.a, joint.dh.alpha), dtype=float)


def _quat(R: FloatArray) -> FloatArray:
    """The unit quaternion (w, x, y, z) of rotation ``R``, w ≥ 0."""
    x, y, z, w = Rotation.from_matrix(R).as_quat()
    quat = np.array([w, x, y, z])
    return quat if w >= 0 else -quat


def _pose(name: str, T: FloatArray) -> dict[str, str]:
    return {"name": name, "pos": _fmt(T[:3, 3]), "quat": _fmt(_quat(T[:3, :3]))}


def _add_links(world: ET.Element, model: RobotModel, links: LinkInertia,
               setups: tuple[_JointSetup, ...], collide: str) -> None:
    """The chain of link bodies, the tool site on the last (payload in its inertial)."""
    parent, placement = world, np.asarray(model.base, dtype=float)
    for i, (joint, setup, shapes) in enumerate(zip(model.joints, setups, link_shapes(model),
                                                   strict=True)):
        body = ET.SubElement(parent, "body", _pose(joint.name, placement @ _rest_row(joint)))
        tensor = positive_inertia(links.inertia[i])
        ET.SubElement(body, "inertial", pos=_fmt(links.com[i]),
                      mass=_fmt([links.mass[i]]),
                      fullinertia=_fmt([tensor[0, 0], tensor[1, 1], tensor[2, 2],
                                        tensor[0, 1], tensor[0, 2], tensor[1, 2]]))
        _add_joint(body, model, i, setup)
        for k, capsule in enumerate(shapes.capsules):
            ET.SubElement(body, "geom", name=f"{joint.name}_capsule{k}", type="capsule",
                          fromto=_fmt([*capsule.start, *capsule.end]),
                          size=_fmt([capsule.radius]), contype=collide,
                          conaffinity=collide, rgba=_LINK_RGBA)
        if shapes.box is not None:
            ET.SubElement(body, "geom", name=f"{joint.name}_servo", type="box",
                          pos=_fmt(shapes.box.centre), quat=_fmt(_quat(shapes.box.rotation)),
                          size=_fmt(0.5 * shapes.box.size), contype=collide,
                          conaffinity=collide, rgba=_SERVO_RGBA)
        parent, placement = body, np.eye(4)
    ET.SubElement(parent, "site", _pose(TOOL_SITE, np.asarray(model.tool, dtype=float)))


def _add_joint(body: ET.Element, model: RobotModel, i: int, setup: _JointSetup) -> None:
    """Joint i in its body: on z of the previous frame, seen from frame i."""
    joint = model.joints[i]
    T_i_prev = np.linalg.inv(_rest_row(joint))
    ET.SubElement(body, "joint", name=joint.name,
                  type="slide" if joint.prismatic else "hinge", pos=_fmt(T_i_prev[:3, 3]),
                  axis=_fmt(joint.sign * T_i_prev[:3, 2]), range=_fmt(setup.stops),
                  limited="true", armature=_fmt([model.armature[i]]),
                  damping=_fmt([setup.viscous]), frictionloss=_fmt([setup.coulomb]))


def _add_dcmotor(actuators: ET.Element, name: str, drive: _Drive) -> None:
    """A voltage-driven DC motor on joint ``name``: the output-side rating, gear 1, its
    force range ± the torque limit (MuJoCo's ``saturation``; 0 would mean none)."""
    el = ET.SubElement(actuators, "dcmotor", name=name, joint=name,
                       nominal=_fmt([drive.voltage, drive.stall_torque, drive.no_load_speed]),
                       ctrlrange=_fmt([-drive.voltage, drive.voltage]), ctrllimited="true")
    if drive.torque_limit > 0:
        el.set("saturation", _fmt([drive.torque_limit, 0.0, 0.0]))

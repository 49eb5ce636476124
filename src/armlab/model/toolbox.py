"""Between the Robotics Toolbox's DH robots and armlab's model files.

:func:`from_toolbox` writes the TOML text of an armlab model file for a Toolbox
``DHRobot`` (``roboticstoolbox.models.DH.Puma560()`` and its zoo); load it with
:func:`armlab.model.model_from_text` or save it and :func:`armlab.model.load_model` it.
:func:`to_toolbox` builds the Toolbox robot back from an armlab model, and
:func:`toolbox_code` prints the Python that builds it (``armlab convert FILE --to
rtb-python``).

The Toolbox is never imported by this module at import time: :func:`from_toolbox` reads
the robot's attributes (``links`` with ``a, d, alpha, theta, offset, isprismatic, isflip,
qlim, m, r, I, Jm, G, B, Tc``; ``base``, ``tool``, ``mdh``, ``name``), and
:func:`to_toolbox` imports ``roboticstoolbox`` when called.

What the file then says, in SI (``[units]`` m, rad, kg):

- the DH rows (a flipped Toolbox joint gets ``sign = -1``; the Toolbox's ``q`` enters as
  ``±q + offset`` as armlab's does);
- the limits, or where the Toolbox gives none (``qlim = None``) ±180° for a revolute
  joint; a prismatic joint without limits is refused unless ``prismatic_limits`` is given;
- each link's mass, centre of mass and inertia tensor (about the COM, link frame), the
  inertia written as named components, so the Toolbox's 6-vector order
  ``[Ixx Iyy Izz Ixy Iyz Ixz]`` never has to be remembered;
- a generic actuator per joint: the Toolbox's motor-side ``Jm``, ``G``, ``B`` and ``Tc``
  as ``motor_inertia``, ``gear_ratio`` (sign kept), and joint-side friction
  ``viscous = B·G²``, ``coulomb = [Tc⁺·|G|, −Tc⁻·|G|]``;
- base and tool as 4 × 4 matrices; ``home`` the Toolbox's ``qz`` (zeros) brought inside
  the limits.

The Toolbox has no effort or speed limits and no gravity other than its ``gravity``
vector; the file carries none (armlab's gravity is 9.81 m/s² down the world's −z).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from armlab.errors import InputError
from armlab.model._modified import modified_from_standard
from armlab.model.robot import DHRow, Joint, Link, RobotModel

__all__ = ["DEFAULT_REVOLUTE_LIMITS", "from_toolbox", "to_toolbox", "toolbox_code",
           "toolbox_frames", "toolbox_links"]

#: rad: the limits a revolute joint the Toolbox gives none (``qlim = None``) gets
DEFAULT_REVOLUTE_LIMITS = (-math.pi, math.pi)


def _num(x: float) -> str:
    """A float as TOML, exactly (Python's shortest repr round-trips)."""
    value = float(x)
    if not math.isfinite(value):
        raise InputError(f"not a finite number: {value!r}")
    return repr(value + 0.0)     # + 0.0: no "-0.0"


def _array(values: Sequence[float] | np.ndarray) -> str:
    return "[" + ", ".join(_num(v) for v in values) + "]"


def _limits(link: Any, i: int, prismatic_limits: tuple[float, float] | None
            ) -> tuple[tuple[float, float], str]:
    if link.qlim is not None:
        lo, hi = (float(v) for v in np.asarray(link.qlim, dtype=float).ravel()[:2])
        return (lo, hi), "the Toolbox's qlim"
    if not link.isprismatic:
        return DEFAULT_REVOLUTE_LIMITS, "none in the Toolbox: ±180° chosen"
    if prismatic_limits is None:
        raise InputError(f"joint {i + 1} is prismatic and the Toolbox gives no limits "
                         "(qlim = None); give prismatic_limits=(lower, upper) in m")
    return (float(prismatic_limits[0]), float(prismatic_limits[1])), "given on conversion"


def _actuator(link: Any, i: int) -> str:
    G = float(link.G)
    tc_pos, tc_neg = (float(v) for v in np.asarray(link.Tc, dtype=float).ravel()[:2])
    if tc_pos < 0 or tc_neg > 0:
        raise InputError(f"joint {i + 1}: Coulomb friction Tc = [{tc_pos:g}, {tc_neg:g}] "
                         "does not oppose the motion (expected Tc⁺ >= 0 >= Tc⁻)")
    parts = [f"gear_ratio = {_num(G)}", f"motor_inertia = {_num(link.Jm)}",
             f"viscous = {_num(float(link.B) * G * G)}",
             f"coulomb = {_array([tc_pos * abs(G), -tc_neg * abs(G)])}"]
    return "actuator = { " + ", ".join(parts) + " }"


def _link(link: Any) -> str:
    I = np.asarray(link.I, dtype=float).reshape(3, 3)
    inertia = ", ".join(f"{k} = {_num(I[r, c])}" for k, (r, c) in
                        (("xx", (0, 0)), ("yy", (1, 1)), ("zz", (2, 2)), ("xy", (0, 1)),
                         ("xz", (0, 2)), ("yz", (1, 2))))
    com = np.asarray(link.r, dtype=float).ravel()
    return (f"link = {{ mass = {_num(link.m)}, com = {_array(com)}, "
            f"inertia = {{ {inertia} }} }}")


def _joint(link: Any, i: int, prismatic_limits: tuple[float, float] | None) -> list[str]:
    (lo, hi), source = _limits(link, i, prismatic_limits)
    prismatic = bool(link.isprismatic)
    d = 0.0 if prismatic else float(link.d)
    theta = float(link.theta) if prismatic else 0.0
    return [
        "[[joints]]",
        f'name = "q{i + 1}"',
        f'type = "{"prismatic" if prismatic else "revolute"}"',
        f"dh = {{ d = {_num(d)}, theta = {_num(theta)}, a = {_num(link.a)}, "
        f"alpha = {_num(link.alpha)} }}",
        f"sign = {-1 if link.isflip else 1}",
        f"offset = {_num(link.offset)}",
        f"limits = {_array([lo, hi])}",
        f"limit_source = {json.dumps(source)}",
        _actuator(link, i),
        _link(link),
        "",
    ]


def _matrix(T: Any) -> str:
    A = np.asarray(getattr(T, "A", T), dtype=float).reshape(4, 4)
    return "matrix = [" + ", ".join(_array(row) for row in A) + "]"


def _home(robot: Any, limits: list[tuple[float, float]]) -> list[float]:
    lo, hi = np.array(limits).T
    return [float(v) for v in np.clip(np.zeros(len(limits)), lo, hi)]


def from_toolbox(robot: Any, *, name: str | None = None,
                 prismatic_limits: tuple[float, float] | None = None) -> str:
    """The TOML text of an armlab model file for a Robotics Toolbox ``DHRobot`` (module
    doc): SI units, every joint a generic actuator. ``name`` defaults to the robot's;
    ``prismatic_limits`` (m) serves a prismatic joint the Toolbox gives no limits."""
    links = list(robot.links)
    modified = bool(getattr(robot, "mdh", False))
    label = name if name is not None else (str(robot.name or "").strip() or "toolbox-arm")
    limits = [_limits(link, i, prismatic_limits)[0] for i, link in enumerate(links)]
    lines = [
        f"# armlab robot description converted from the Robotics Toolbox's {robot.name}",
        "# (roboticstoolbox DHRobot). SI units. A revolute joint the Toolbox gives no",
        "# limits gets ±180° (its limit_source says so); friction is joint side.",
        "",
        "format = 1",
        "",
        "[robot]",
        f"name = {json.dumps(label)}",
        f"title = {json.dumps(_title(robot))}",
        *(['dh = "modified"         # Craig\'s rows: RotX(alpha)·TransX(a)·RotZ(theta)·TransZ(d)']
          if modified else []),
        "",
        "[units]",
        'length = "m"',
        'angle = "rad"',
        'mass = "kg"',
        "",
    ]
    for i, link in enumerate(links):
        lines += _joint(link, i, prismatic_limits)
    lines += ["[base]", _matrix(robot.base), "", "[tool]", _matrix(robot.tool), "",
              "[poses]", f"home = {_array(_home(robot, limits))}", ""]
    return "\n".join(lines)


def _title(robot: Any) -> str:
    maker = str(getattr(robot, "manufacturer", "") or "").strip()
    return f"{maker} {robot.name}".strip() + " (from the Robotics Toolbox)"


def toolbox_links(model: RobotModel) -> tuple[bool, list[tuple[str, dict[str, Any]]]]:
    """What builds ``model``'s Toolbox robot: whether it is modified DH, and per joint the
    Toolbox link class's name (``RevoluteDH``, ``PrismaticMDH``, ...) and its keyword
    arguments (plain floats and lists). :func:`to_toolbox` and :func:`toolbox_code` both
    build from these."""
    rows = [j.dh for j in model.joints]
    bodies = [j.link for j in model.joints]
    modified = model.modified_lead is not None
    if model.modified_lead is not None:
        rows, bodies, _ = modified_from_standard(model.joints, model.base,
                                                 model.modified_lead)
    suffix = "MDH" if modified else "DH"
    return modified, [(("Prismatic" if j.prismatic else "Revolute") + suffix,
                       _link_arguments(j, row, body))
                      for j, row, body in zip(model.joints, rows, bodies, strict=True)]


def toolbox_frames(model: RobotModel) -> tuple[list[list[float]], list[list[float]]]:
    """The Toolbox robot's base and tool, 4 × 4 as nested lists (the base without the
    modified file's first RotX·TransX, which the Toolbox's first link holds)."""
    base = np.array(model.base)
    if model.modified_lead is not None:
        base = modified_from_standard(model.joints, base, model.modified_lead)[2]
    return _rounded(base).tolist(), _rounded(model.tool).tolist()


def to_toolbox(model: RobotModel) -> Any:
    """The Robotics Toolbox ``DHRobot`` of ``model`` (imports ``roboticstoolbox``): its
    DH rows (modified ones again for a file that gave modified rows), limits, links, the
    generic actuators' motor-side parameters, base and tool."""
    import roboticstoolbox as rtb  # the Toolbox is an optional dependency
    from spatialmath import SE3  # type: ignore[import-untyped]

    _, specs = toolbox_links(model)
    base, tool = toolbox_frames(model)
    links = [getattr(rtb, kind)(**{k: np.array(v) if isinstance(v, list) else v
                                   for k, v in kwargs.items()}) for kind, kwargs in specs]
    return rtb.DHRobot(links, name=model.name, base=SE3(np.array(base), check=False),
                       tool=SE3(np.array(tool), check=False))


def toolbox_code(model: RobotModel) -> str:
    """Python source that builds ``model``'s Toolbox ``DHRobot`` (as :func:`to_toolbox`)
    and names it ``robot``; every number exact."""
    _, specs = toolbox_links(model)
    base, tool = toolbox_frames(model)
    lines = [f"# {model.name}: the Robotics Toolbox DHRobot of an armlab model (SI units)",
             "import numpy as np", "import roboticstoolbox as rtb",
             "from spatialmath import SE3", "", "links = ["]
    for kind, kwargs in specs:
        args = ", ".join(f"{k}={_code(v)}" for k, v in kwargs.items())
        lines.append(f"    rtb.{kind}({args}),")
    lines += ["]", f"robot = rtb.DHRobot(links, name={json.dumps(model.name)},",
              f"                     base=SE3(np.array({_code(base)}), check=False),",
              f"                     tool=SE3(np.array({_code(tool)}), check=False))", ""]
    return "\n".join(lines)


def _code(value: object) -> str:
    if isinstance(value, bool):
        return repr(value)
    if isinstance(value, list):
        return "[" + ", ".join(_code(v) for v in value) + "]"
    return _num(float(value))   # type: ignore[arg-type]


def _rounded(T: np.ndarray) -> np.ndarray:
    out = np.array(T, dtype=float)
    out[np.abs(out) < 1e-15] = 0.0
    return out


def _link_arguments(joint: Joint, row: DHRow, link: Link) -> dict[str, Any]:
    drive = joint.drive
    G = drive.gear_ratio if drive is not None else 1.0
    # the Toolbox's armature is Jm·G²: a file's motor inertia as it is, any other
    # armature (given as such, or a servo's estimate) divided by G²
    Jm = (drive.motor_inertia if drive is not None and drive.motor_inertia > 0
          else joint.armature / G**2)
    B = drive.viscous / G**2 if drive is not None else 0.0
    Tc = ([drive.coulomb[0] / abs(G), -drive.coulomb[1] / abs(G)] if drive is not None
          else [0.0, 0.0])
    I = np.zeros((3, 3)) if link.inertia is None else np.array(link.inertia)
    variable = {"theta": row.theta} if joint.prismatic else {"d": row.d}
    return {**variable, "a": row.a, "alpha": row.alpha, "offset": joint.offset,
            "qlim": [joint.lower, joint.upper], "m": link.mass,
            "r": [float(v) for v in link.com], "I": I.tolist(), "Jm": Jm, "G": G, "B": B,
            "Tc": Tc, "flip": joint.sign < 0}

"""A project: the named poses and programs a lab keeps for one arm, in a TOML file.

A project file sits beside its model (``arm.toml`` → ``arm.project.toml``; for a shipped
arm, whose model lives in the package, ``ROBOT.project.toml`` in the working directory:
:func:`project_path`). Lengths are in millimetres and angles in degrees, as the CLI and
the GUI show them; :func:`load_project` returns SI::

    [project]
    robot = "puma"                        # the arm's model name (checked on load)

    [poses]                               # one value per joint: degrees, mm if prismatic
    pick = [10.0, -45.0, 30.0, 0.0, 15.0, 0.0]

    [[programs.demo]]                     # a program: its steps, in order
    move = "pick"                         # a joint move to a pose: the project's, or
    period = 2.0                          #   the model's (home, rest); period s, optional
    [[programs.demo]]
    joints = [0, 30, 60, 0, 0, 0]         # a joint move to these values
    [[programs.demo]]
    line = [300, 100, 150]                # the tool in a straight line to x, y, z (mm),
    period = 1.5                          #   its orientation kept
    [[programs.demo]]
    gripper = 20                          # the gripper's aperture (mm)
    [[programs.demo]]
    wait = 0.5                            # s

A step without ``period`` takes :data:`DEFAULT_PERIOD` (the planner stretches a move the
servos cannot make that fast). A missing file is an empty project; a malformed one is a
:class:`~armlab.errors.ModelError` naming the file and the field. :func:`save_project`
writes the whole file again (comments are not kept).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import MappingProxyType

import numpy as np
import tomli_w
from numpy.typing import NDArray

from armlab import units
from armlab.errors import ModelError
from armlab.model._fields import Fields, read_toml
from armlab.model.loader import SHIPPED_ROBOTS, load_model, read_pose
from armlab.model.robot import RobotModel

__all__ = ["DEFAULT_PERIOD", "MAX_STEPS", "GripperStep", "JointMove", "LineMove", "Program",
           "Project", "Step", "Wait", "load_project", "project_model", "project_path",
           "save_project"]

FloatArray = NDArray[np.float64]

DEFAULT_PERIOD = 2.0        # s, a move step's period when the file gives none
MAX_STEPS = 1000            # steps of one program
MAX_WAIT = 3600.0           # s, one wait step
MAX_PERIOD = 600.0          # s, one move step
MAX_REACH_MM = 5000.0       # |x|, |y|, |z| of a line's end (mm)
_STEP_KINDS = ("move", "joints", "line", "gripper", "wait")


@dataclass(frozen=True)
class JointMove:
    """A joint move to ``q (n,)`` (SI); ``pose`` the name it was given by, if any."""
    q: FloatArray
    period: float = DEFAULT_PERIOD
    pose: str | None = None


@dataclass(frozen=True)
class LineMove:
    """The tool in a straight line to ``xyz (3,)`` (m, base frame), orientation kept."""
    xyz: FloatArray
    period: float = DEFAULT_PERIOD


@dataclass(frozen=True)
class GripperStep:
    aperture: float             # m


@dataclass(frozen=True)
class Wait:
    seconds: float


Step = JointMove | LineMove | GripperStep | Wait


@dataclass(frozen=True)
class Program:
    name: str
    steps: tuple[Step, ...]


@dataclass(frozen=True)
class Project:
    """One arm's poses (name → ``q (n,)`` SI) and programs (name → :class:`Program`);
    ``path``: where it is loaded from and saved to."""
    robot: str
    path: Path | None = None
    poses: Mapping[str, FloatArray] = field(default_factory=lambda: MappingProxyType({}))
    programs: Mapping[str, Program] = field(default_factory=lambda: MappingProxyType({}))

    def with_pose(self, name: str, q: FloatArray) -> Project:
        """This project with pose ``name`` set to ``q`` (SI; checked when saved)."""
        poses = {**self.poses, name: np.array(q, dtype=float)}
        return replace(self, poses=MappingProxyType(poses))

    def without_pose(self, name: str) -> Project:
        return replace(self, poses=MappingProxyType(
            {k: v for k, v in self.poses.items() if k != name}))

    def with_program(self, program: Program) -> Project:
        programs = {**self.programs, program.name: program}
        return replace(self, programs=MappingProxyType(programs))

    def without_program(self, name: str) -> Project:
        return replace(self, programs=MappingProxyType(
            {k: v for k, v in self.programs.items() if k != name}))

    def pose(self, model: RobotModel, name: str) -> FloatArray:
        """Pose ``name``: the project's, else the model's (home, rest); KeyError if none."""
        if name in self.poses:
            return self.poses[name]
        return model.poses[name]


def project_path(model: RobotModel) -> Path:
    """Where ``model``'s project file is by default: beside its model file, or
    ``ROBOT.project.toml`` in the working directory for a shipped arm."""
    source = model.source
    if source is None or (model.name in SHIPPED_ROBOTS and _in_package(source)):
        return Path(f"{model.name}.project.toml")
    return source.with_name(f"{source.stem}.project.toml")


def _in_package(path: Path) -> bool:
    return Path(__file__).resolve().parent in path.resolve().parents


def project_model(path: Path | str) -> RobotModel:
    """The model of the arm the project file ``path`` is for (its ``[project] robot``): a
    shipped arm by name, else the model file beside it (``arm.project.toml`` →
    ``arm.toml``). A missing file or field is a :class:`ModelError` naming it."""
    path = Path(path)
    head = Fields(read_toml(path), path).table("project")
    robot = head.label("robot")
    if robot.lower() in SHIPPED_ROBOTS:
        return load_model(robot)
    beside = path.with_name(path.name.removesuffix(".project.toml") + ".toml")
    if not path.name.endswith(".project.toml") or not beside.is_file():
        raise head.error("robot", robot, f"not a shipped arm ({', '.join(SHIPPED_ROBOTS)}) "
                         f"and no model file beside the project ({beside.name})")
    return load_model(beside)


def load_project(model: RobotModel, path: Path | str | None = None) -> Project:
    """``model``'s project from ``path`` (default :func:`project_path`); an empty one
    when the file does not exist."""
    path = project_path(model) if path is None else Path(path)
    if not path.exists():
        return Project(model.name, path)
    root = Fields(read_toml(path), path)
    root.reject_unknown(["project", "poses", "programs"])
    head = root.table("project")
    head.reject_unknown(["robot"])
    robot = head.label("robot")
    if robot != model.name:
        raise head.error("robot", robot, f"this project is for another arm; this one is "
                         f"{model.name!r}")
    scales = units.joints_from_user(np.ones(model.n), model.prismatic)
    poses_f = root.table("poses", required=False)
    poses = {name: read_pose(poses_f, name, model.joints, scales) for name in poses_f.data}
    project = Project(model.name, path, MappingProxyType(poses))
    programs_f = root.table("programs", required=False)
    programs = {}
    for name in programs_f.data:
        programs_f.check_label(name, name)
        steps = programs_f.tables(name, most=MAX_STEPS)
        programs[name] = Program(name, tuple(_step(f, model, project, scales)
                                             for f in steps))
    return replace(project, programs=MappingProxyType(programs))


def _step(f: Fields, model: RobotModel, project: Project, scales: FloatArray) -> Step:
    kinds = [k for k in _STEP_KINDS if f.has(k)]
    if len(kinds) != 1:
        raise ModelError(f.path, f.where, dict(f.data),
                         f"a step has exactly one of {', '.join(_STEP_KINDS)}")
    kind = kinds[0]
    period = f.number("period", DEFAULT_PERIOD, positive=True, at_most=MAX_PERIOD)
    allowed = [kind, "period"] if kind in ("move", "joints", "line") else [kind]
    f.reject_unknown(allowed)
    if kind == "move":
        name = f.label("move")
        try:
            q = project.pose(model, name)
        except KeyError:
            known = sorted({*project.poses, *model.poses})
            raise f.error("move", name, f"no such pose; known: {', '.join(known)}") from None
        return JointMove(np.array(q), period, name)
    if kind == "joints":
        return JointMove(np.array(read_pose(f, "joints", model.joints, scales)), period)
    if kind == "line":
        xyz = units.length_from_user(f.numbers("line", length=3, at_most=MAX_REACH_MM))
        return LineMove(np.asarray(xyz, dtype=float), period)
    if kind == "gripper":
        if model.gripper is None:
            raise f.error("gripper", f.data["gripper"], f"{model.name} has no gripper")
        mm = f.number("gripper", nonnegative=True)
        aperture = float(units.length_from_user(mm))
        if aperture > model.gripper.max_aperture:
            raise f.error("gripper", f.data["gripper"], "beyond the gripper's largest aperture "
                          f"{float(units.length_to_user(model.gripper.max_aperture)):g} mm")
        return GripperStep(aperture)
    return Wait(f.number("wait", nonnegative=True, at_most=MAX_WAIT))


def save_project(model: RobotModel, project: Project, path: Path | str | None = None) -> Path:
    """Write ``project`` (to ``path``, else its own path, else :func:`project_path`) and
    return where. The text written is read back first: a pose outside the limits or a
    name that is not a label is the same :class:`ModelError` a load gives, and nothing
    is written."""
    target = Path(path) if path is not None else project.path or project_path(model)
    text = tomli_w.dumps(_document(model, project))
    tmp = target.with_name(target.name + ".tmp")
    tmp.write_text("# armlab project: poses and programs (mm, degrees)\n" + text,
                   encoding="utf-8")
    try:
        load_project(model, tmp)
    except ModelError as exc:
        tmp.unlink()
        raise ModelError(target, exc.field, exc.value, exc.problem) from None
    tmp.replace(target)
    return target


def _document(model: RobotModel, project: Project) -> dict[str, object]:
    prismatic = model.prismatic

    def user(q: FloatArray) -> list[float]:
        return [round(float(v), 6) for v in units.joints_to_user(q, prismatic)]

    doc: dict[str, object] = {"project": {"robot": model.name}}
    doc["poses"] = {name: user(q) for name, q in project.poses.items()}
    doc["programs"] = {name: [_step_table(s, user) for s in p.steps]
                       for name, p in project.programs.items() if p.steps}
    return doc


def _step_table(step: Step, user: Callable[[FloatArray], list[float]]) -> dict[str, object]:
    match step:
        case JointMove(pose=str() as pose, period=period):
            return {"move": pose, "period": period}
        case JointMove(q=q, period=period):
            return {"joints": user(q), "period": period}
        case LineMove(xyz=xyz, period=period):
            return {"line": [round(float(v), 6) for v in units.length_to_user(xyz)],
                    "period": period}
        case GripperStep(aperture=aperture):
            return {"gripper": round(float(units.length_to_user(aperture)), 6)}
        case Wait(seconds=seconds):
            return {"wait": seconds}
    raise TypeError(f"not a program step: {step!r}")

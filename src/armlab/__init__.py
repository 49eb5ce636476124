"""armlab: design, analyse and drive small servo-built arms.

Layers (each imports only those before it)::

    model → kinematics → dynamics → robot (facade) → trajectory → sim (the plant) →
    control → bus → app (CLI, GUI)

Everything a user needs is importable from here; the subpackages are the layers. A
motion — a robot's joint values over time, ``t (N,)`` s and ``q, qd, qdd (N, n)`` SI with
the robot's name, joint names and prismatic flags — is one protocol, :class:`Motion`:
a planned :class:`Trajectory`, a Cartesian line and a :class:`SampledMotion` (from
:func:`sampled_motion` or a file, :func:`read_motion_csv` / :func:`read_motion_json`)
all conform, and sizing, the plots, :meth:`Arm.follow`, the file writers and the GUI
take any of them.
"""

from __future__ import annotations

import importlib
import typing

if typing.TYPE_CHECKING:
    from armlab import errors, spatial, units
    from armlab.bus import (
        Arm,
        BusError,
        BusTimeoutError,
        DriverError,
        GoalLimitError,
        MoveStopped,
        ServoError,
        open_bus,
    )
    from armlab.control import Tracking, computed_torque, servo_feedforward, track
    from armlab.errors import (
        ArmlabError,
        IKError,
        InputError,
        InsideInnerLimitError,
        JointLimitError,
        KinematicsError,
        ModelError,
        ModelWarning,
        NumericIKError,
        OutOfReachError,
        SimulationError,
    )
    from armlab.kinematics import (
        IKSolutions,
        NumericIKBatch,
        NumericIKResult,
        OrientationWarning,
        SingularityReport,
    )
    from armlab.model import (
        Motion,
        RobotModel,
        SampledMotion,
        ServoModel,
        get_servo,
        read_motion_csv,
        read_motion_json,
        sampled_motion,
        servo_catalog,
        write_motion_csv,
        write_motion_json,
    )
    from armlab.model.loader import SHIPPED_ROBOTS
    from armlab.robot import Robot, load_robot
    from armlab.sim import MujocoPlant, Plant, ServoBank, make_plant
    from armlab.spatial import (
        matrix_from_rpy,
        pose_from_transform,
        rpy_from_matrix,
        transform_from_pose,
    )
    from armlab.trajectory import (
        JointRangeError,
        PeriodTooShortError,
        SpeedLimitError,
        Trajectory,
        TrajectoryError,
        point_to_point,
    )


def _installed_version() -> str:
    """The version pyproject.toml gives, as installed (its one source)."""
    import importlib.metadata
    try:
        return importlib.metadata.version("armlab")
    except importlib.metadata.PackageNotFoundError:     # a source tree, not installed
        return "0+unknown"


__version__ = _installed_version()

__all__ = [
    "SHIPPED_ROBOTS",
    "Arm",
    "ArmlabError",
    "BusError",
    "BusTimeoutError",
    "DriverError",
    "GoalLimitError",
    "IKError",
    "IKSolutions",
    "InputError",
    "InsideInnerLimitError",
    "JointLimitError",
    "JointRangeError",
    "KinematicsError",
    "ModelError",
    "ModelWarning",
    "Motion",
    "MoveStopped",
    "MujocoPlant",
    "NumericIKBatch",
    "NumericIKError",
    "NumericIKResult",
    "OrientationWarning",
    "OutOfReachError",
    "PeriodTooShortError",
    "Plant",
    "Robot",
    "RobotModel",
    "SampledMotion",
    "ServoBank",
    "ServoError",
    "ServoModel",
    "SimulationError",
    "SingularityReport",
    "SpeedLimitError",
    "Tracking",
    "Trajectory",
    "TrajectoryError",
    "__version__",
    "computed_torque",
    "errors",
    "get_servo",
    "load_robot",
    "make_plant",
    "matrix_from_rpy",
    "open_bus",
    "point_to_point",
    "pose_from_transform",
    "read_motion_csv",
    "read_motion_json",
    "rpy_from_matrix",
    "sampled_motion",
    "servo_catalog",
    "servo_feedforward",
    "spatial",
    "track",
    "transform_from_pose",
    "units",
    "write_motion_csv",
    "write_motion_json",
]


#: where each exported name lives; imported on first use (module ``__getattr__``), so
#: ``import armlab`` costs little more than numpy and a command loads only what it uses
_SOURCES = {
    "errors": "armlab", "spatial": "armlab", "units": "armlab",
    **dict.fromkeys(("Arm", "BusError", "BusTimeoutError", "DriverError", "GoalLimitError",
                     "MoveStopped", "ServoError", "open_bus"), "armlab.bus"),
    **dict.fromkeys(("ArmlabError", "IKError", "InputError", "InsideInnerLimitError",
                     "JointLimitError", "KinematicsError", "ModelError", "ModelWarning",
                     "NumericIKError", "OutOfReachError", "SimulationError"),
                    "armlab.errors"),
    **dict.fromkeys(("Tracking", "computed_torque", "servo_feedforward", "track"),
                    "armlab.control"),
    **dict.fromkeys(("IKSolutions", "NumericIKBatch", "NumericIKResult",
                     "OrientationWarning", "SingularityReport"), "armlab.kinematics"),
    **dict.fromkeys(("Motion", "RobotModel", "SampledMotion", "ServoModel", "get_servo",
                     "read_motion_csv", "read_motion_json", "sampled_motion",
                     "servo_catalog", "write_motion_csv", "write_motion_json"),
                    "armlab.model"),
    "SHIPPED_ROBOTS": "armlab.model.loader",
    "Robot": "armlab.robot", "load_robot": "armlab.robot",
    **dict.fromkeys(("MujocoPlant", "Plant", "ServoBank", "make_plant"), "armlab.sim"),
    **dict.fromkeys(("matrix_from_rpy", "pose_from_transform", "rpy_from_matrix",
                     "transform_from_pose"), "armlab.spatial"),
    **dict.fromkeys(("JointRangeError", "PeriodTooShortError", "SpeedLimitError",
                     "Trajectory", "TrajectoryError", "point_to_point"),
                    "armlab.trajectory"),
}


def __getattr__(name: str) -> object:
    source = _SOURCES.get(name)
    if source is None:
        raise AttributeError(f"module 'armlab' has no attribute {name!r}")
    module = importlib.import_module(source if source != "armlab" else f"armlab.{name}")
    value = module if source == "armlab" else getattr(module, name)
    globals()[name] = value          # once: later lookups do not come here
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})

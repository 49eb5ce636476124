"""Layer 2, kinematics: FK, Jacobians, closed-form and numeric IK, targets.

Functions of a :class:`~armlab.model.RobotModel`; batch-first, SI.
"""

from armlab.kinematics.envelope import envelope_violation
from armlab.kinematics.fk import forward_kinematics, forward_kinematics_reference
from armlab.kinematics.ik import FAMILIES, IKSolutions, OrientationWarning, solve_ik
from armlab.kinematics.jacobian import jacobian, manipulability
from armlab.kinematics.numeric_ik import (
    NumericIKBatch,
    NumericIKResult,
    solve_numeric,
    solve_numeric_batch,
    solve_numeric_or_raise,
)
from armlab.kinematics.singularity import (
    SingularityCondition,
    SingularityReport,
    singularity_report,
)
from armlab.kinematics.targets import automatic_orientation, target_pose

__all__ = [
    "FAMILIES",
    "IKSolutions",
    "NumericIKBatch",
    "NumericIKResult",
    "OrientationWarning",
    "SingularityCondition",
    "SingularityReport",
    "automatic_orientation",
    "envelope_violation",
    "forward_kinematics",
    "forward_kinematics_reference",
    "jacobian",
    "manipulability",
    "singularity_report",
    "solve_ik",
    "solve_numeric",
    "solve_numeric_batch",
    "solve_numeric_or_raise",
    "target_pose",
]

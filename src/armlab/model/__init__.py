"""Layer 1, the model: robot descriptions and the servo catalog as validated, frozen data."""

from armlab.model.limits import TOLERANCE, JointLimits
from armlab.model.loader import SHIPPED_ROBOTS, load_model, model_path
from armlab.model.robot import (
    DHRow,
    DHTable,
    Gripper,
    Joint,
    JointKind,
    Link,
    RobotModel,
    ServoBinding,
)
from armlab.model.servos import Rating, ServoModel, get_servo, servo_catalog

__all__ = [
    "SHIPPED_ROBOTS",
    "TOLERANCE",
    "DHRow",
    "DHTable",
    "Gripper",
    "Joint",
    "JointKind",
    "JointLimits",
    "Link",
    "Rating",
    "RobotModel",
    "ServoBinding",
    "ServoModel",
    "get_servo",
    "load_model",
    "model_path",
    "servo_catalog",
]

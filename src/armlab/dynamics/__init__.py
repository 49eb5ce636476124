"""Layer 3, dynamics: Newton-Euler (fast), Lagrange-Euler (as the document), inertia,
URDF export and actuator sizing."""

from armlab.dynamics.friction import friction_torques
from armlab.dynamics.inertia import (
    INERTIA_FLOOR,
    LinkInertia,
    armature,
    link_inertia,
    positive_inertia,
    pseudo_inertia,
)
from armlab.dynamics.lagrange import lagrange_euler, lagrange_terms
from armlab.dynamics.rnea import (
    G,
    coriolis_torques,
    forward_dynamics,
    gravity_torques,
    inverse_dynamics,
    mass_matrix,
)
from armlab.dynamics.sizing import SizingReport, size_actuators
from armlab.dynamics.urdf import to_urdf

__all__ = [
    "INERTIA_FLOOR",
    "G",
    "LinkInertia",
    "SizingReport",
    "armature",
    "coriolis_torques",
    "forward_dynamics",
    "friction_torques",
    "gravity_torques",
    "inverse_dynamics",
    "lagrange_euler",
    "lagrange_terms",
    "link_inertia",
    "mass_matrix",
    "positive_inertia",
    "pseudo_inertia",
    "size_actuators",
    "to_urdf",
]

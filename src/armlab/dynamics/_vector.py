"""Small compiled vector helpers shared by the dynamics kernels."""

from __future__ import annotations

from armlab.kinematics.kernels import kernel

__all__ = ["cross"]


@kernel(cache=True, inline="always")
def cross(a0: float, a1: float, a2: float, b0: float, b1: float, b2: float
           ) -> tuple[float, float, float]:
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0

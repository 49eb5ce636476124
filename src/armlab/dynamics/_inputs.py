"""Checking and broadcasting the joint arrays the dynamics functions take."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armlab.errors import InputError
from armlab.model import RobotModel

__all__ = ["joint_states", "not_finite"]

FloatArray = NDArray[np.float64]


def joint_states(model: RobotModel, names: tuple[str, ...], *arrays: ArrayLike
            ) -> tuple[tuple[int, ...], list[FloatArray]]:
    """Broadcast joint arrays ``(..., n)`` (called ``names``) to one leading shape,
    flattened ``(N, n)``; a wrong shape names the argument. The kernels report NaN and
    infinity (:func:`not_finite` then names the argument)."""
    arrs = [np.asarray(a, dtype=np.float64) for a in arrays]
    n = model.n
    for name, a in zip(names, arrs, strict=True):
        if a.ndim == 0 or a.shape[-1] != n:
            raise InputError(f"{model.name}: {name} must have shape (n,) or (N, n) with "
                             f"n = {n}; got {a.shape}")
    if all(a.ndim == 1 for a in arrs):   # one state: the cheap path
        return (), [np.ascontiguousarray(a).reshape(1, n) for a in arrs]
    try:
        lead = np.broadcast_shapes(*(a.shape[:-1] for a in arrs))
    except ValueError:
        shapes = ", ".join(f"{name} {a.shape}" for name, a in zip(names, arrs, strict=True))
        raise InputError(f"{model.name}: joint arrays of shapes {shapes} do not "
                         f"broadcast") from None
    flat = [np.ascontiguousarray(np.broadcast_to(a, (*lead, model.n)).reshape(-1, model.n))
            for a in arrs]
    return lead, flat


def not_finite(model: RobotModel, names: tuple[str, ...], *arrays: FloatArray
                ) -> InputError:
    for name, a in zip(names, arrays, strict=True):
        if not np.isfinite(a).all():
            return InputError(f"{model.name}: {name} contains NaN or infinite values")
    return InputError(f"{model.name}: joint values contain NaN or infinite values")

"""The safety envelope check: every link frame's origin and the tool point of every sample.

:func:`envelope_violation` is the one check; the planner (``Trajectory.check``), the
driver (``Arm.follow``, before the first byte) and the GUI (through the planner) call it.
The points are the origins of link frames 1..n and the tool point, from the batched
all-frames forward kinematics (``frames=True``), tested against the model's
:class:`~armlab.model.envelope.Envelope` (floor plane, keep-out boxes and cylinders, in
the base frame). Frame 0 is the base itself, fixed where the arm stands, and not checked.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armlab.errors import EnvelopeViolation
from armlab.kinematics.fk import forward_kinematics, joint_array
from armlab.model import RobotModel

__all__ = ["ENVELOPE_TOLERANCE", "envelope_points", "envelope_violation", "point_names"]

FloatArray = NDArray[np.float64]

#: m: a point this close to a region's surface (on the table, say) is still outside it
ENVELOPE_TOLERANCE = 1e-9


def point_names(model: RobotModel) -> tuple[str, ...]:
    """The checked points, in :func:`envelope_points`' order: ``link i (joint name)`` for
    the origin of link frame i = 1..n, then ``tool``."""
    return (*(f"link {i} ({j.name})" for i, j in enumerate(model.joints, start=1)), "tool")


def envelope_points(model: RobotModel, q: ArrayLike) -> FloatArray:
    """``(..., n + 1, 3)`` m, base frame: the origins of link frames 1..n and the tool
    point for joints ``q (..., n)`` (rad, m)."""
    frames = forward_kinematics(model, joint_array(model, q), frames=True)
    return np.asarray(frames[..., 1:, :3, 3])


def envelope_violation(model: RobotModel, q: ArrayLike) -> EnvelopeViolation | None:
    """The first sample of ``q (N, n)`` (or one pose ``(n,)``, sample 0) with a link frame
    or the tool outside ``model.envelope``, or None when every sample stays inside.

    The record names the point deepest inside a region at that sample, the region and the
    depth (m), and the deepest point of the whole motion; ``time`` is left None (the
    caller knows the sample times). An :class:`~armlab.errors.InputError` for a wrong
    shape or a value that is not finite.
    """
    env = model.envelope
    qa = np.atleast_2d(joint_array(model, q))
    if not env.regions:
        return None
    depths = env.depths(envelope_points(model, qa))          # (N, n + 1, R)
    per_point = depths.max(axis=-1)                           # (N, n + 1)
    bad = per_point.max(axis=-1) > ENVELOPE_TOLERANCE         # (N,)
    if not bad.any():
        return None
    k = int(np.argmax(bad))
    # ties go to the last point: the tool rather than a link frame it coincides with
    last = per_point.shape[1] - 1
    p = last - int(np.argmax(per_point[k, ::-1]))
    r = int(np.argmax(depths[k, p]))
    flipped = per_point[:, ::-1]
    wk, wq = np.unravel_index(int(np.argmax(flipped)), flipped.shape)
    wp = last - int(wq)
    names = point_names(model)
    return EnvelopeViolation(robot=model.name, point=names[p], sample=k,
                             depth=float(depths[k, p, r]), region=env.regions[r],
                             worst_point=names[int(wp)], worst_sample=int(wk),
                             worst_depth=float(per_point[wk, wp]))

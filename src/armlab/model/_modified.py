"""Modified (Craig) DH rows as the equivalent standard ones, so one set of kernels serves
both conventions.

A modified row i is ``RotX(α_{i−1})·TransX(a_{i−1})·RotZ(θ_i)·TransZ(d_i)``: the file's
row i carries ``a`` and ``α`` of the link before joint i. The chain's product regroups
(RotX commutes with TransX, RotZ with TransZ) as ::

    base · [RotX(α_1)·TransX(a_1)] · Π_i [TransZ(d_i)·RotZ(θ_i)·TransX(a_{i+1})·RotX(α_{i+1})]

with ``a_{n+1} = α_{n+1} = 0``: the leading RotX·TransX goes into the base, and standard
row i takes row i's d and θ and the next row's a and α. The chain's end (and so FK, the
Jacobian and the tool) is the same to rounding; the intermediate frames are the standard
ones, frame i being modified frame i moved by ``C_i = TransX(a_{i+1})·RotX(α_{i+1})``, so
each link's centre of mass and inertia are re-expressed in it:
``r_std = RotX(−α)(r_mod − a·x)`` and ``I_std = RotX(α)ᵀ·I_mod·RotX(α)``.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from armlab import spatial
from armlab.model.robot import DHRow, Joint, Link, frozen_array

__all__ = ["modified_from_standard", "standard_from_modified"]


def _rot_x(alpha: float) -> np.ndarray:
    c, s = np.cos(alpha), np.sin(alpha)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _moved_link(link: Link, a: float, alpha: float) -> Link:
    """``link`` (COM and inertia in modified frame i) in standard frame i (module doc)."""
    R = _rot_x(alpha)
    com = R.T @ (np.array(link.com) - np.array([a, 0.0, 0.0]))
    inertia = None if link.inertia is None else frozen_array(R.T @ link.inertia @ R)
    return Link(link.mass, frozen_array(com), inertia)


def standard_from_modified(joints: tuple[Joint, ...], base: np.ndarray
                           ) -> tuple[tuple[Joint, ...], np.ndarray]:
    """The joints with modified DH rows and links (as read) and ``T_world_0``, as the
    equivalent standard rows and links and the base that takes the first row's
    ``RotX(α)·TransX(a)`` (module doc)."""
    lead = joints[0].dh
    T_lead = spatial.dh_transform(0.0, 0.0, lead.a, lead.alpha)
    new_base = np.array(base) @ T_lead
    new_base[np.abs(new_base) < 1e-15] = 0.0
    out = []
    for i, joint in enumerate(joints):
        nxt = joints[i + 1].dh if i + 1 < len(joints) else DHRow(0.0, 0.0, 0.0, 0.0)
        row = DHRow(d=joint.dh.d, theta=joint.dh.theta, a=nxt.a, alpha=nxt.alpha)
        out.append(replace(joint, dh=row, link=_moved_link(joint.link, nxt.a, nxt.alpha)))
    return tuple(out), frozen_array(new_base)


def modified_from_standard(joints: tuple[Joint, ...], base: np.ndarray,
                           lead: tuple[float, float]
                           ) -> tuple[list[DHRow], list[Link], np.ndarray]:
    """The inverse of :func:`standard_from_modified`: the modified rows, the links in
    the modified frames and the file's base, given the first row's ``(a, α)``."""
    a0, alpha0 = lead
    rows, links = [], []
    for i, joint in enumerate(joints):
        a, alpha = (a0, alpha0) if i == 0 else (joints[i - 1].dh.a, joints[i - 1].dh.alpha)
        rows.append(DHRow(d=joint.dh.d, theta=joint.dh.theta, a=a, alpha=alpha))
        R = _rot_x(joint.dh.alpha)
        link = joint.link
        com = R @ np.array(link.com) + np.array([joint.dh.a, 0.0, 0.0])
        inertia = None if link.inertia is None else frozen_array(R @ link.inertia @ R.T)
        links.append(Link(link.mass, frozen_array(com), inertia))
    T_lead = spatial.dh_transform(0.0, 0.0, a0, alpha0)
    return rows, links, np.array(base) @ spatial.invert_transform(T_lead)

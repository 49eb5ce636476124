"""Plain-text rendering of the operations' results for the terminal."""

from __future__ import annotations

import math
from collections.abc import Iterable

from armlab import units
from armlab.app.operations import Description, Forward, Inverse, Pose
from armlab.model import Joint

__all__ = ["format_describe", "format_forward", "format_inverse", "format_joints",
           "format_pose"]


def _num(v: float, width: int = 9, digits: int = 3) -> str:
    return f"{v:{width}.{digits}f}"


def _fixed(value: float) -> str:
    """Three decimals, and no "-0.000" for a value that rounds to zero."""
    return f"{round(value, 3) + 0.0:.3f}"


def format_pose(pose: Pose) -> str:
    x, y, z = map(_fixed, pose.xyz)
    r, p, w = map(_fixed, pose.rpy)
    return f"x {x} mm, y {y} mm, z {z} mm; roll {r}°, pitch {p}°, yaw {w}°"


def format_joints(joints: Iterable[Joint], q: Iterable[float]) -> str:
    """Joint values ``q`` (SI) by name, in degrees or mm, one decimal ("theta1 12.3°,
    l5 40.0 mm"); an unread one (NaN) as "—"."""
    return ", ".join(f"{j.name} {units.format_joint(float(v), j.prismatic, 1)}"
                     if math.isfinite(v) else f"{j.name} —"
                     for j, v in zip(joints, q, strict=True))


def format_describe(d: Description) -> str:
    lines = [f"{d.name}: {d.title} ({d.dof} DOF, IK: {d.ik})"]
    if d.source:
        lines.append(f"  model file: {d.source}")
    if d.ik_solver:
        lines.append(f"  inverse kinematics: {d.ik_solver}")
    lines.append(f"  {'joint':<8} {'type':<10} {'d mm':>9} {'θ °':>8} {'a mm':>9} "
                 f"{'α °':>7} {'offset':>8}  {'limits':<20} actuator")
    for j in d.joints:
        dh = j.dh
        d_txt = (f"{'-' if dh.sign < 0 else ''}q" if dh.variable == "d" else f"{dh.d_mm:.2f}")
        th_txt = "q" if dh.variable == "theta" else f"{dh.theta_deg:.1f}"
        lo, hi = j.limits
        limits = f"[{lo:g}, {hi:g}] {j.unit}"
        lines.append(f"  {j.name:<8} {j.type:<10} {d_txt:>9} {th_txt:>8} "
                     f"{dh.a_mm:>9.2f} {dh.alpha_deg:>7.1f} {dh.offset:>8.2f}  "
                     f"{limits:<20} {j.actuator}")
    for name, q in d.poses.items():
        lines.append(f"  pose {name}: {', '.join(f'{v:g}' for v in q)}")
    for name, value in d.placeholders.items():
        lines.append(f"  PLACEHOLDER {name} = {value:g} mm (not given by the document)")
    lines.append(f"  tool at home: {format_pose(d.home_tool_pose)}")
    return "\n".join(lines)


def format_forward(d: Forward) -> str:
    lines = [f"{d.robot} tool pose: {format_pose(d.tool)}"]
    lines += ["  " + " ".join(_num(v, 10, 6) for v in row) for row in d.tool.matrix]
    if d.outside_limits:
        lines.append(f"  warning: outside limits: {', '.join(d.outside_limits)}")
    s = d.singularity
    lines.append(f"  Jacobian rank {s.rank} of {s.full_rank}, condition number "
                 f"{s.condition_number:.3g}, translational manipulability "
                 f"{s.translational_manipulability:.4g}")
    for c in s.conditions:
        state = "SINGULAR" if c.singular else "ok"
        lines.append(f"    {c.name}: {state} ({c.measure:.3g} {c.unit}; {c.meaning})")
    return "\n".join(lines)


def format_inverse(d: Inverse) -> str:
    q = ", ".join(f"{v:.4f}" for v in d.q)
    lines = [f"{d.robot} joints: {q}", f"  reached: {format_pose(d.reached)}"]
    if d.orientation == "automatic":
        lines.append("  orientation: automatic (approach axis down)")
    elif d.orientation_error_deg > 1e-6:
        lines.append(f"  orientation NOT fully honoured: {d.orientation_error_deg:.3f}° "
                     f"of the requested rotation is beyond this arm")
    for s in d.solutions or []:
        flag = "ok    " if s.within_limits else "LIMITS"
        qs = ", ".join(f"{v:9.3f}" for v in s.q)
        extra = " singular" if s.singular else ""
        lines.append(f"  {s.branch:<18} {flag} {qs}{extra}")
    return "\n".join(lines)

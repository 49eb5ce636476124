"""Quickstart: load the PUMA, run its forward kinematics, and solve an IK on every branch.

armlab computes in SI (metres, radians); ``armlab.units`` converts to millimetres and
degrees for printing. Run it with ``python examples/quickstart.py``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

import armlab
from armlab.units import angle_to_user, length_from_user, length_to_user


def mm(x: ArrayLike) -> str:
    return str(np.round(length_to_user(x), 3))


def deg(q: ArrayLike) -> str:
    return str(np.round(angle_to_user(q), 2))


def main() -> None:
    robot = armlab.load_robot("puma")
    print(f"{robot.name}: {robot.n} joints ({', '.join(j.name for j in robot.joints)})")

    # forward kinematics of the home pose ("initial position": every joint at zero)
    T_world_tool = robot.fk(robot.home)
    xyz, rpy = armlab.pose_from_transform(T_world_tool)
    print(f"home: tool at {mm(xyz)} mm, roll-pitch-yaw {deg(rpy)} deg")

    # a target 300 mm out, 100 mm to the side, 200 mm up; without rpy, the automatic
    # orientation (approach axis pointing down)
    T_target = robot.target(length_from_user([300.0, 100.0, 200.0]))
    solutions = robot.ik(T_target, all=True)
    print(f"IK of {mm(T_target[:3, 3])} mm: {len(solutions)} branches")
    for branch, q, ok in zip(solutions.branches, solutions.q, solutions.within_limits,
                             strict=True):
        error = np.abs(robot.fk(q) - T_target).max()
        status = "ok    " if ok else "limits"
        print(f"  {branch:<18} {status} q = {deg(q)} deg (FK error {error:.1e})")

    # the default choice: the in-limits solution nearest home
    q = robot.ik(T_target)
    print(f"chosen: {deg(q)} deg")


if __name__ == "__main__":
    main()

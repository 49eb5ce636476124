"""The Robotics Toolbox's DH zoo as armlab models, built through armlab's own converter.

``zoo_model(name)`` takes ``roboticstoolbox.models.DH.<name>()``, writes its armlab model
file with :func:`armlab.model.from_toolbox` and loads that text with armlab's loader, so
every test that uses a zoo arm also exercises the file format. A test module that uses
it is skipped when the Toolbox is not installed.
"""

from __future__ import annotations

import warnings
from functools import cache
from typing import Any

import pytest

from armlab.model import RobotModel, from_toolbox, model_from_text

#: the Toolbox's serial DH arms that armlab describes (roboticstoolbox.models.DH)
#: (the Panda and the AL5D in modified DH, the others standard)
ZOO = ("Puma560", "Stanford", "IRB140", "KR5", "UR3", "UR5", "UR10", "Cobra600", "Panda",
       "AL5D", "LWR4", "P8", "Jaco", "Mico", "Orion5", "Planar2", "Planar3", "TwoLink",
       "Baxter", "Sawyer", "Ball", "Coil", "Hyper", "Hyper3d")


def toolbox_robot(name: str) -> Any:
    """A fresh ``roboticstoolbox.models.DH.<name>()`` (skips the test without the
    Toolbox), its known data slips repaired (:func:`repair`)."""
    pytest.importorskip("roboticstoolbox")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")     # the Toolbox's own deprecation notices
        from roboticstoolbox.models import DH
        return repair(getattr(DH, name)())


def repair(robot: Any) -> Any:
    """The Toolbox 1.5's IRB 140 gives two centres of mass in the wrong unit (link 2's
    ``[198.29, 9.73, 92.43] mm`` scaled by 1e3 instead of 1e-3, link 3's left in mm; a
    COM 198 km away), which armlab's loader refuses (a length beyond 10 m): they are put
    back in metres, on the Toolbox robot too, so both describe the same arm."""
    if robot.name == "IRB 140" and abs(robot.links[1].r[0]) > 10:
        robot.links[1].r = robot.links[1].r * 1e-6
        robot.links[2].r = robot.links[2].r * 1e-3
    return robot


@cache
def zoo_text(name: str) -> str:
    """The armlab model file (TOML text) armlab's converter writes for the zoo arm."""
    return from_toolbox(toolbox_robot(name))


def zoo_model(name: str) -> RobotModel:
    """The zoo arm ``name`` as an armlab model: Toolbox DHRobot -> armlab TOML text ->
    armlab's loader (skips the test without the Toolbox)."""
    return _loaded(name)


@cache
def _loaded(name: str) -> RobotModel:
    return model_from_text(zoo_text(name))

"""The URDF export's optional visuals (``to_urdf(..., visuals=True)``): armlab's link
shapes, read back by yourdfpy (an independent URDF parser and kinematics) and placed
where armlab's FK puts them; the default export stays without any."""

from __future__ import annotations

import io
import xml.etree.ElementTree as ET
from typing import Any

import numpy as np
import pytest

import armlab
from armlab.dynamics.urdf import to_urdf
from armlab.model import link_shapes

yourdfpy = pytest.importorskip("yourdfpy", reason="yourdfpy reads the URDF independently")

ARMS = ("scara", "anthropomorphic", "puma")
TOL = 1e-12


def _load(text: str) -> Any:
    return yourdfpy.URDF.load(io.StringIO(text), load_meshes=False,
                              build_collision_scene_graph=False, load_collision_meshes=False)


def _world(T: np.ndarray, p: np.ndarray) -> np.ndarray:
    return T[:3, :3] @ p + T[:3, 3]


def _visuals_by_kind(link: Any) -> dict[str, list[Any]]:
    kinds: dict[str, list[Any]] = {"cylinder": [], "sphere": [], "box": []}
    for visual in link.visuals:
        for kind, found in kinds.items():
            if getattr(visual.geometry, kind) is not None:
                found.append(visual)
    return kinds


@pytest.mark.parametrize("name", ARMS)
def test_visuals_sit_where_armlab_fk_puts_the_link_shapes(name: str) -> None:
    robot = armlab.load_robot(name)
    urdf = _load(robot.to_urdf(visuals=True))
    assert urdf.validate()
    rng = np.random.default_rng(17)
    for q in rng.uniform(robot.lower, robot.upper, size=(5, robot.n)):
        urdf.update_cfg(q)
        frames = robot.fk(q, frames=True)        # base, DH frames 1..n, tool
        for i, shapes in enumerate(link_shapes(robot.model)):
            T_dh = frames[i + 1]
            T_link = urdf.get_transform(f"{shapes.joint}_link", "base_link")
            kinds = _visuals_by_kind(urdf.link_map[f"{shapes.joint}_link"])
            assert len(kinds["cylinder"]) == len(shapes.capsules)
            assert len(kinds["sphere"]) == 2 * len(shapes.capsules)
            assert len(kinds["box"]) == (shapes.box is not None)
            for capsule, cylinder in zip(shapes.capsules, kinds["cylinder"], strict=True):
                T = T_link @ cylinder.origin
                half = 0.5 * cylinder.geometry.cylinder.length
                ends = [_world(T, np.array([0.0, 0.0, s * half])) for s in (-1.0, 1.0)]
                expected = [_world(T_dh, capsule.start), _world(T_dh, capsule.end)]
                if np.linalg.norm(ends[0] - expected[0]) > np.linalg.norm(ends[1]
                                                                          - expected[0]):
                    ends.reverse()
                np.testing.assert_allclose(ends, expected, rtol=0, atol=TOL)
                assert cylinder.geometry.cylinder.radius == capsule.radius
            centres = [_world(T_dh, p) for c in shapes.capsules for p in (c.start, c.end)]
            got = [(T_link @ s.origin)[:3, 3] for s in kinds["sphere"]]
            np.testing.assert_allclose(got, centres, rtol=0, atol=TOL)
            if shapes.box is not None:
                T = T_link @ kinds["box"][0].origin
                np.testing.assert_allclose(T[:3, 3], _world(T_dh, shapes.box.centre),
                                           rtol=0, atol=TOL)
                np.testing.assert_allclose(T[:3, :3], T_dh[:3, :3] @ shapes.box.rotation,
                                           rtol=0, atol=TOL)
                np.testing.assert_array_equal(kinds["box"][0].geometry.box.size,
                                              shapes.box.size)


def test_visuals_have_materials_and_the_header_says_so() -> None:
    text = to_urdf(armlab.load_robot("puma").model, visuals=True)
    assert "visuals: armlab's link shapes" in text
    root = ET.fromstring(text)
    declared = {m.get("name") for m in root.findall("material")}
    used = {m.get("name") for m in root.iter("material") if m.find("color") is None}
    assert used and used <= declared
    assert all(m.find("color").get("rgba") for m in root.findall("material"))


@pytest.mark.parametrize("name", ARMS)
def test_default_export_has_no_visuals(name: str) -> None:
    robot = armlab.load_robot(name)
    text = robot.to_urdf()
    assert text == to_urdf(robot.model, visuals=False)
    assert "<visual" not in text and "<material" not in text
    assert "not exported: servo armature, gripper, visuals, collisions." in text
    # the visuals change nothing else: the kinematic and inertial elements are the same
    with_visuals = ET.fromstring(robot.to_urdf(visuals=True))
    for link in with_visuals.findall("link"):
        for visual in link.findall("visual"):
            link.remove(visual)
    for material in with_visuals.findall("material"):
        with_visuals.remove(material)
    plain = ET.fromstring(text)
    ET.indent(with_visuals)
    ET.indent(plain)
    assert ([ET.tostring(e) for e in with_visuals if not callable(e.tag)]
            == [ET.tostring(e) for e in plain if not callable(e.tag)])


def test_the_command_exports_the_visuals_when_asked(capsys: pytest.CaptureFixture[str]
                                                    ) -> None:
    from armlab.app.cli import main
    assert main(["urdf", "scara", "--visuals"]) == 0
    text = capsys.readouterr().out
    assert text == armlab.load_robot("scara").to_urdf(visuals=True)
    assert main(["urdf", "scara"]) == 0
    assert "<visual" not in capsys.readouterr().out

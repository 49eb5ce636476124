"""The safety envelope: the model file's floor and keep-outs, the one check, and its use by
the planner, the driver (before the first byte) and the CLI."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from armlab import load_robot, point_to_point
from armlab.bus import Arm, GoalEnvelopeError
from armlab.bus.sim import VirtualClock
from armlab.errors import ModelError
from armlab.kinematics.envelope import envelope_points, envelope_violation
from armlab.kinematics.fk import forward_kinematics_reference
from armlab.model import load_model, model_path
from armlab.trajectory import Trajectory, cartesian_line
from armlab.trajectory.errors import EnvelopeError
from armlab_testutils import scaled
from test_bus_arm import Spy

# PUMA: shoulder forward level, elbow straight down, wrist straight: the tool hangs
# l1 − l3 − l4 = 219.55 − 196.55 − 162.21 = −139.21 mm below the base plane.
DOWN_DEG = [0.0, 90.0, 90.0, 0.0, 0.0, 0.0]
DOWN = np.radians(DOWN_DEG)
DEPTH = 0.21955 - 0.19655 - 0.16221


@pytest.mark.parametrize("name", ["puma", "anthropomorphic", "scara"])
def test_shipped_arms_stand_on_the_table_and_their_poses_are_legal(name: str) -> None:
    model = load_model(name)
    assert model.envelope.floor == 0.0
    for pose in model.poses.values():
        assert envelope_violation(model, pose) is None


def test_points_are_the_link_origins_and_tool_of_the_reference_fk() -> None:
    model = load_model("puma")
    q = np.random.default_rng(7).uniform(model.lower, model.upper, (50, model.n))
    pts = envelope_points(model, q)
    tool = forward_kinematics_reference(model, q)[:, :3, 3]
    np.testing.assert_allclose(pts[:, -1], tool, atol=1e-12)
    assert pts[0, -1, 2] == pytest.approx(tool[0, 2])
    np.testing.assert_allclose(envelope_points(model, DOWN)[-1], [0.2516, 0, DEPTH],
                               atol=1e-12)


def test_the_139_mm_move_is_refused_by_the_planner() -> None:
    robot = load_robot("puma")
    with pytest.raises(EnvelopeError) as info:
        point_to_point(robot, robot.home, DOWN, profile="min-time")
    v = info.value.violation
    assert v.worst_point == "tool" and v.worst_depth == pytest.approx(-DEPTH)
    assert v.region.startswith("the floor")
    assert v.time == pytest.approx(v.sample * 0.01)
    assert "deepest: tool, 139.2 mm" in str(info.value)


def test_a_given_motion_through_the_table_sends_nothing() -> None:
    robot = load_robot("puma")
    t = np.linspace(0.0, 2.0, 201)
    s = (t / 2.0)[:, None]
    q = robot.home + s * (DOWN - robot.home)
    qd = np.gradient(q, t, axis=0)
    bad = Trajectory.from_samples(robot.model, t, q, qd, np.gradient(qd, t, axis=0))
    with Arm.connect("puma", "sim://puma?servo=ideal", clock=VirtualClock()) as arm:
        spy = Spy(arm)
        with pytest.raises(GoalEnvelopeError) as info:
            arm.follow(bad)
        with pytest.raises(GoalEnvelopeError):
            arm.move_to(DOWN, 2.0)
        assert spy.goals(arm) == []
    v = info.value.violation
    below = envelope_points(robot.model, q)[:, -1, 2] < 0
    assert v.sample == int(np.argmax(below)) and v.point == "tool"
    assert v.worst_sample == 200 and "nothing was sent" in str(info.value)


@pytest.mark.slow
def test_cli_move_exits_2_naming_the_tool_and_the_depth() -> None:
    proc = subprocess.run([sys.executable, "-m", "armlab", "move", "puma", "--to",
                           *map(str, DOWN_DEG)], capture_output=True, text=True,
                          timeout=scaled(600))
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "tool" in lines[0] and "139.2 mm below the floor" in lines[0]
    assert "nothing was sent" in lines[0]


def test_keep_outs_from_a_model_file(tmp_path: Path) -> None:
    text = model_path("puma").read_text().replace("[envelope]\nfloor = 0", """[envelope]
floor = -10
[[envelope.boxes]]
name = "camera"
min = [200, -50, 400]
max = [300, 50, 500]
[[envelope.cylinders]]
name = "column"
centre = [0, 0]
radius = 50
z = [0, 900]""")
    path = tmp_path / "puma_keepout.toml"
    path.write_text(text)
    model = load_model(path)
    box, cyl = model.envelope.boxes[0], model.envelope.cylinders[0]
    assert box.depths(np.array([0.25, 0.0, 0.49])) == pytest.approx(0.01)
    assert cyl.depths(np.array([0.03, 0.0, 0.5])) == pytest.approx(0.02)
    assert model.envelope.floor == pytest.approx(-0.01)
    # home stands upright on the base's axis: link 1's origin is inside the column
    v = envelope_violation(model, model.home)
    assert v is not None and v.region == "keep-out cylinder 'column'"
    assert v.depth == pytest.approx(0.05)


@pytest.mark.parametrize(("entry", "field", "problem"), [
    ('floor = "low"', "envelope.floor", "expected a number"),
    ("floor = 0\nceiling = 1", "envelope", "ceiling"),
    ('[[envelope.boxes]]\nname = "b"\nmin = [0, 0, 0]\nmax = [1, 1, 0]',
     "envelope.boxes[0].max", "must exceed"),
    ('[[envelope.cylinders]]\nname = "c"\ncentre = [0, 0]\nradius = -5\nz = [0, 1]',
     "envelope.cylinders[0].radius", "must be positive"),
    ('[[envelope.cylinders]]\nname = "c"\ncentre = [0, 0]\nradius = 5\nz = [3, 1]',
     "envelope.cylinders[0].z", "bottom < top"),
])
def test_bad_envelope_fields_name_file_and_field(tmp_path: Path, entry: str, field: str,
                                                 problem: str) -> None:
    text = model_path("puma").read_text().replace("[envelope]\nfloor = 0",
                                                  "[envelope]\n" + entry)
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ModelError) as info:
        load_model(path)
    assert str(path) in str(info.value) and field in str(info.value)
    assert problem in str(info.value)


def test_a_cartesian_line_through_the_table_is_refused() -> None:
    robot = load_robot("puma")
    start = np.radians([0.0, 60.0, 60.0, 0.0, 60.0, 0.0])
    T0 = robot.fk(start)
    T1 = T0.copy()
    T1[2, 3] = -0.05                                       # straight down, below the table
    with pytest.raises(EnvelopeError) as info:
        cartesian_line(robot, T0, T1, 2.0, q_start=start)
    v = info.value.violation
    assert v.point == "tool" and v.worst_depth == pytest.approx(0.05)

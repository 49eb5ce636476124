"""The motion protocol (armlab.model.motion) and its files (armlab.model.motion_files): what
conforms, how a motion is validated, and the CSV and JSON round trips of every kind."""

from __future__ import annotations

import functools
import json
import math
import types
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import armlab
from armlab.errors import InputError
from armlab.model import (
    MOTION_FIELDS,
    Motion,
    SampledMotion,
    motion_from_record,
    motion_record,
    read_motion_csv,
    read_motion_json,
    sampled_motion,
    write_motion_csv,
    write_motion_json,
)
from armlab.trajectory import Trajectory, cartesian_line, point_to_point
from armlab_testutils import get_robot

#: degrees and millimetres: one division on the way out, one product on the way in
USER_UNITS_RTOL = 1e-13


def sine_motion(model: armlab.RobotModel, samples: int = 41) -> SampledMotion:
    """q = mid + A sin(ωt) per joint, inside the limits, with exact derivatives."""
    t = np.linspace(0.0, 2.0, samples)
    mid = 0.5 * (model.lower + model.upper)
    amp = 0.3 * (model.upper - model.lower)
    w = math.pi * np.linspace(1.0, 1.5, model.n)
    q = mid + amp * np.sin(np.outer(t, w))
    return sampled_motion(model, t, q, amp * w * np.cos(np.outer(t, w)),
                          -amp * w**2 * np.sin(np.outer(t, w)))


KINDS = ["arrays", "trajectory", "line", "line trajectory"]


@functools.cache
def example(kind: str) -> Motion:
    """One motion of every kind: samples from arrays, a planned trajectory, a Cartesian
    line and its trajectory (the SCARA has a prismatic joint, so mm columns too)."""
    puma, scara = get_robot("puma"), get_robot("scara")
    if kind == "arrays":
        return sine_motion(scara.model)
    if kind == "trajectory":
        return point_to_point(puma, puma.home, np.radians([60, 30, -40, 20, 50, 10]), 2.0)
    line = cartesian_line(scara, np.array([0.3, 0.1, 0.1]), np.array([0.1, 0.35, 0.15]), 2.0,
                          rpy=[0, 0, math.radians(30)])
    return line if kind == "line" else line.trajectory(scara)


def assert_same_motion(a: Motion, b: Motion, rtol: float = 0.0) -> None:
    assert (a.robot, tuple(a.joint_names), tuple(a.prismatic)) == (
        b.robot, tuple(b.joint_names), tuple(b.prismatic))
    np.testing.assert_array_equal(a.t, b.t)
    for x, y in ((a.q, b.q), (a.qd, b.qd), (a.qdd, b.qdd)):
        np.testing.assert_allclose(y, x, rtol=rtol, atol=0.0)


# --------------------------------------------------------------------------------------
# What conforms
# --------------------------------------------------------------------------------------

@pytest.mark.parametrize("kind", KINDS)
def test_every_kind_is_a_motion(kind: str) -> None:
    motion = example(kind)
    assert all(hasattr(motion, name) for name in MOTION_FIELDS)
    record = SampledMotion.of(motion)
    assert_same_motion(record, motion)
    n = len(motion.joint_names)
    assert record.t.shape == (len(record.t),) and record.q.shape == (len(record.t), n)
    assert not record.q.flags.writeable


def test_a_trajectory_is_its_samples() -> None:
    traj = example("trajectory")
    assert isinstance(traj, Trajectory)
    samples = traj.samples()
    assert isinstance(samples, SampledMotion) and SampledMotion.of(samples) is samples
    assert (traj.robot, traj.joint_names, traj.prismatic) == (
        "puma", traj.model.joint_names, (False,) * 6)
    assert samples.source == "quartic-blend trajectory of puma"
    q, qd, qdd = traj(traj.t)            # evaluate: plain arrays at any times
    for got, want in ((q, traj.q), (qd, traj.qd), (qdd, traj.qdd)):
        np.testing.assert_array_equal(got, want)
    assert traj(0.5)[0].shape == (6,)


def test_of_checks_the_motion_against_a_model() -> None:
    puma, scara = get_robot("puma").model, get_robot("scara").model
    motion = sine_motion(scara)
    assert SampledMotion.of(motion, scara) is motion
    with pytest.raises(InputError, match=r"arrays: a motion of 4 joints \(scara\) does not "
                       r"fit puma, which has 6"):
        SampledMotion.of(motion, puma)
    six = sine_motion(puma)
    bent = SampledMotion.build("mine", puma.joint_names, [False, False, True, False, False,
                                                          False], six.t, six.q, six.qd,
                               six.qdd)
    with pytest.raises(InputError, match=r"joint 3 is prismatic in the motion and revolute "
                       r"in puma \(theta3\)"):
        SampledMotion.of(bent, puma)


@pytest.mark.parametrize(("change", "message"), [
    ({"q": np.zeros((3, 2))}, r"q must have shape \(N, n\) = \(5, 4\) to match t and scara"),
    ({"t": np.array([0.0, 1.0, 1.0, 2.0, 3.0])}, "t must increase; sample 2 has t = 1 s"),
    ({"qd": np.full((5, 4), np.nan)}, "qd contains NaN"),
    ({"prismatic": (False,)}, "4 joint names but 1 prismatic flags"),
    ({"t": np.zeros((5, 1))}, r"t must have shape \(N,\)"),
])
def test_a_plain_motion_is_validated(change: dict[str, Any], message: str) -> None:
    scara = get_robot("scara").model
    m = sine_motion(scara, samples=5)
    fields = {name: getattr(m, name) for name in MOTION_FIELDS} | change
    with pytest.raises(InputError, match=message):
        SampledMotion.of(types.SimpleNamespace(**fields))


def test_an_object_without_the_members_is_no_motion() -> None:
    with pytest.raises(InputError, match=r"a motion has robot, joint_names, prismatic, t, "
                       r"q, qd, qdd; this SimpleNamespace has no joint_names, prismatic"):
        SampledMotion.of(types.SimpleNamespace(robot="r", t=[0.0], q=[[0.0]], qd=[[0.0]],
                                               qdd=[[0.0]]))


# --------------------------------------------------------------------------------------
# Files: one CSV writer and reader, one JSON writer and reader, for every kind
# --------------------------------------------------------------------------------------

@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("degrees", [False, True])
def test_csv_round_trip(tmp_path: Path, kind: str, degrees: bool) -> None:
    motion = example(kind)
    path = tmp_path / "motion.csv"
    write_motion_csv(path, motion, degrees=degrees)
    back = read_motion_csv(path, get_robot(motion.robot).model)
    assert back.source == str(path)
    assert_same_motion(back, motion, USER_UNITS_RTOL if degrees else 0.0)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("degrees", [False, True])
def test_json_round_trip(tmp_path: Path, kind: str, degrees: bool) -> None:
    motion = example(kind)
    path = tmp_path / "motion.json"
    write_motion_json(path, motion, degrees=degrees)
    back = read_motion_json(path)
    assert_same_motion(back, motion, USER_UNITS_RTOL if degrees else 0.0)
    assert_same_motion(read_motion_json(path, get_robot(motion.robot).model), back)
    record = json.loads(path.read_text())
    assert record["units"]["qdd"][0] == ("deg/s^2" if degrees else "rad/s^2")
    assert record["samples"] == len(motion.t) == len(record["q"])


def test_the_csv_and_json_writers_agree(tmp_path: Path) -> None:
    scara = get_robot("scara").model
    for kind in ("arrays", "line", "line trajectory"):
        motion = example(kind)
        write_motion_csv(tmp_path / "m.csv", motion, degrees=True)
        write_motion_json(tmp_path / "m.json", motion, degrees=True)
        assert_same_motion(read_motion_csv(tmp_path / "m.csv", scara),
                           read_motion_json(tmp_path / "m.json"), USER_UNITS_RTOL), kind


def test_a_trajectorys_report_reads_back_as_its_motion() -> None:
    """``Trajectory.to_dict`` (``armlab traj --json``) holds the plan and the motion record."""
    traj = example("trajectory")
    assert isinstance(traj, Trajectory)
    for degrees in (False, True):
        data = json.loads(json.dumps(traj.to_dict(degrees=degrees)))
        assert data["profile"] == "quartic-blend" and data["periods_s"] == [2.0]
        back = motion_from_record(data, traj.model)
        assert_same_motion(back, traj, USER_UNITS_RTOL if degrees else 0.0)
    assert motion_record(traj) == {k: v for k, v in traj.to_dict().items()
                                   if k in motion_record(traj)}


@pytest.mark.parametrize(("change", "message"), [
    ({"units": None}, "'units' must give q one unit per joint"),
    ({"joints": ["a"]}, r"'units' must give q one unit per joint \(1\)"),
    ({"joints": "theta1"}, "'joints' must list the joints' names"),
    ({"t": "soon"}, "field 't' must hold numbers only"),
    ({"prismatic": [True, True, True, True]}, "'prismatic' .* disagrees with the units"),
])
def test_a_bad_record_names_its_field(change: dict[str, Any], message: str) -> None:
    record = motion_record(example("arrays")) | change
    with pytest.raises(InputError, match=message):
        motion_from_record(record)


def test_a_record_names_a_missing_field_and_a_unit(tmp_path: Path) -> None:
    record = motion_record(example("arrays"))
    del record["qd"]
    with pytest.raises(InputError, match="no field 'qd'"):
        motion_from_record(record)
    record = motion_record(example("arrays"))
    record["units"]["q"][2] = "inch"
    with pytest.raises(InputError, match="unit 'inch' of joint 3 is neither an angle"):
        motion_from_record(record)
    record["units"]["q"][2] = "mm"
    with pytest.raises(InputError, match=r"units of qd must be \['rad/s', 'rad/s', 'mm/s'"):
        motion_from_record(record)
    path = tmp_path / "broken.json"
    path.write_text("{not json")
    with pytest.raises(InputError, match=f"{path}: not JSON"):
        read_motion_json(path)


def test_the_facade_exports_the_motion() -> None:
    assert armlab.Motion is Motion and armlab.SampledMotion is SampledMotion
    assert armlab.read_motion_csv is read_motion_csv
    assert armlab.write_motion_json is write_motion_json

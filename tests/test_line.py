"""Cartesian straight lines: on the line, slerped, continuous, timed, and their errors.

Checks are independent statements of the path: positions p0 + s·(p1 − p0) with the
quintic s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ typed here, orientations exp(s·φ)·R0 with φ the
rotation vector of R1·R0ᵀ (scipy's Rotation, not Slerp), joint rates against finite
differences of the samples and the tool twist through the Jacobian.
"""

from __future__ import annotations

import json
import math
import re
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import armlab
from armlab.app import cli, cmd_workspace
from armlab.errors import InputError, JointLimitError, KinematicsError, OutOfReachError
from armlab.kinematics import OrientationWarning
from armlab.model import read_motion_csv
from armlab.trajectory import Trajectory, TrajectoryError
from armlab.trajectory.line import CartesianLine, LineError, cartesian_line, quintic_scaling
from armlab_testutils import get_robot

#: lines every arm follows (mm; automatic orientation unless rpy, degrees)
LINES: dict[str, tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...] | None]] = {
    "scara": ((300, 100, 100), (100, 350, 150), (0, 0, 30)),
    # above the table (z = 0, where the arm stands): a line through it is refused
    "anthropomorphic": ((300, 36, 20), (195, 191, 32), None),
    "puma": ((350, 100, 200), (250, -200, 350), None),
}
#: continuity: no step between consecutive samples larger than the peak speed × dt
#: times this (a branch switch would be tens of degrees)
STEP_FACTOR = 1.05


def line_of(arm: str, duration: float = 2.0, dt: float = 0.01) -> CartesianLine:
    p0, p1, rpy = LINES[arm]
    return cartesian_line(get_robot(arm), np.array(p0) * 1e-3, np.array(p1) * 1e-3, duration,
                          dt, rpy=None if rpy is None else np.radians(rpy))


def expected_s(t: np.ndarray, T: float) -> np.ndarray:
    tau = t / T
    return 10 * tau ** 3 - 15 * tau ** 4 + 6 * tau ** 5


@pytest.mark.parametrize("arm", list(LINES))
def test_every_sample_is_on_the_line(arm: str) -> None:
    line = line_of(arm)
    p0, p1 = np.array(LINES[arm][0]) * 1e-3, np.array(LINES[arm][1]) * 1e-3
    assert line.t.shape == (201,) and line.t[-1] == 2.0
    assert np.allclose(line.s, expected_s(line.t, 2.0), atol=1e-15)
    reached = get_robot(arm).fk(line.q)[:, :3, 3]
    assert np.abs(reached - (p0 + line.s[:, None] * (p1 - p0))).max() < 1e-9
    assert np.abs(line.position - (p0 + line.s[:, None] * (p1 - p0))).max() < 1e-12
    assert np.all(get_robot(arm).within_limits(line.q))


@pytest.mark.parametrize("arm", list(LINES))
def test_orientation_is_the_slerp(arm: str) -> None:
    line = line_of(arm)
    robot = get_robot(arm)
    R0, R1 = (Rotation.from_matrix(line.T_world_tool[k, :3, :3]) for k in (0, -1))
    phi = (R1 * R0.inv()).as_rotvec()
    expected = (Rotation.from_rotvec(line.s[:, None] * phi) * R0).as_matrix()
    reached = robot.fk(line.q)[:, :3, :3]
    error = Rotation.from_matrix(np.swapaxes(expected, 1, 2) @ reached).magnitude()
    assert error.max() < 1e-9
    assert line.orientation_error.max() < 1e-9


def test_pose_endpoints_with_a_real_rotation() -> None:
    robot = get_robot("puma")
    q0 = np.radians([10, 20, 30, 40, -50, 20])
    q1 = np.radians([-30, 35, 10, -20, -70, 60])
    line = cartesian_line(robot, robot.fk(q0), robot.fk(q1), 1.5, q_start=q0)
    assert np.allclose(line.q[0], q0, atol=1e-12) and np.allclose(line.q[-1], q1, atol=1e-12)
    R0, R1 = Rotation.from_matrix(robot.fk(q0)[:3, :3]), Rotation.from_matrix(robot.fk(q1)[:3, :3])
    expected = (Rotation.from_rotvec(line.s[:, None] * (R1 * R0.inv()).as_rotvec()) * R0)
    error = (expected.inv() * Rotation.from_matrix(robot.fk(line.q)[:, :3, :3])).magnitude()
    assert error.max() < 1e-9


@pytest.mark.parametrize("arm", list(LINES))
def test_branch_is_continuous(arm: str) -> None:
    line = line_of(arm)
    step = np.abs(np.diff(line.q, axis=0))
    assert np.all(step <= STEP_FACTOR * np.abs(line.qd).max(axis=0) * 0.01 + 1e-12)
    assert step.max() < math.radians(2)


def test_the_elbow_branch_of_the_start_is_kept() -> None:
    robot = get_robot("scara")
    p0, p1, rpy = LINES["scara"]
    for elbow in (1.0, -1.0):
        line = cartesian_line(robot, np.array(p0) * 1e-3, np.array(p1) * 1e-3, 2.0,
                              rpy=np.radians(rpy), q_start=[0, elbow * 1.5, 0.1, 0])
        assert np.all(np.sign(line.q[:, 1]) == elbow)


@pytest.mark.parametrize("arm", list(LINES))
def test_rates_from_the_jacobian(arm: str) -> None:
    line = line_of(arm, dt=0.005)
    robot = get_robot(arm)
    dt = 0.005
    fd_qd = (line.q[2:] - line.q[:-2]) / (2 * dt)
    fd_qdd = (line.qd[2:] - line.qd[:-2]) / (2 * dt)
    assert np.abs(fd_qd - line.qd[1:-1]).max() < 1e-3 * max(1.0, np.abs(line.qd).max())
    assert np.abs(fd_qdd - line.qdd[1:-1]).max() < 2e-3 * max(1.0, np.abs(line.qdd).max())
    assert np.all(line.qd[[0, -1]] == 0.0) and np.abs(line.qdd[[0, -1]]).max() < 1e-12
    # the tool twist J·qd is ṡ·(p1 − p0, φ)
    _, sd, _ = quintic_scaling(line.t, line.duration)
    R0, R1 = (Rotation.from_matrix(line.T_world_tool[k, :3, :3]) for k in (0, -1))
    direction = np.concatenate([line.position[-1] - line.position[0],
                                (R1 * R0.inv()).as_rotvec()])
    twist = np.einsum("nij,nj->ni", robot.jacobian(line.q), line.qd)
    assert np.abs(twist - sd[:, None] * direction).max() < 1e-9


def test_speeds_are_reported_against_the_limits() -> None:
    line = line_of("scara")
    vmax, _ = line.peaks
    assert np.allclose(vmax, np.abs(line.qd).max(axis=0))
    assert line.limits.velocity_source[0] == "AX-12A no-load speed at 12 V"
    assert np.allclose(line.speed_ratio, vmax / line.limits.velocity)
    # the prismatic axis' 50 mm/s default: 50 mm in 2 s peaks at 1.875·25 = 46.9 mm/s
    assert line.speed_ratio[2] == pytest.approx(0.9375)
    fast = line_of("scara", duration=1.0)
    assert fast.speed_ratio[2] == pytest.approx(1.875)


def test_the_samples_wrap_into_a_trajectory() -> None:
    line = line_of("puma")
    traj = line.trajectory(get_robot("puma"))
    assert isinstance(traj, Trajectory)
    assert np.array_equal(traj.t, line.t) and np.array_equal(traj.q, line.q)
    assert np.array_equal(traj.qdd, line.qdd)


# ------------------------------------------------------------------------- errors
def test_a_puma_line_out_of_reach_names_the_sample() -> None:
    """1 m along x: the first sample whose wrist centre is beyond l2 + l3 (independently:
    the approach axis stays down, so the wrist centre is the tool point + l4·z)."""
    robot = get_robot("puma")
    p0, p1 = np.array([0.35, 0.1, 0.2]), np.array([1.35, 0.1, 0.2])
    with pytest.raises(LineError) as info:
        cartesian_line(robot, p0, p1, 2.0)
    e = info.value
    t = 0.01 * np.arange(201)
    wrist = p0 + expected_s(t, 2.0)[:, None] * (p1 - p0) + [0, 0, 0.16221]
    far = np.linalg.norm(wrist - [0, 0, 0.21955], axis=1) > 0.2516 + 0.19655
    k = int(np.argmax(far))
    assert (e.index, e.samples, e.kind) == (k, 201, "workspace")
    assert e.time == pytest.approx(t[k]) and np.allclose(e.position, wrist[k] - [0, 0, 0.16221])
    assert isinstance(e.cause, OutOfReachError) and e.__cause__ is e.cause
    assert isinstance(e, TrajectoryError) and not isinstance(e, KinematicsError)
    assert LineError.__bases__ == (TrajectoryError,)     # one parent; the CLI maps codes
    assert str(e) == (f"puma: line sample {k} of 201 (t = {t[k]:.3f} s, tool at "
                      f"({e.position[0] * 1e3:.1f} mm, 100.0 mm, 200.0 mm)): workspace: "
                      + str(e.cause).removeprefix("puma: "))


def test_a_line_across_the_theta1_limit_names_the_sample_and_joint() -> None:
    """Behind the SCARA, from azimuth 156° to −156° at x = −450 mm: the elbow-right branch
    reaches θ1 = 150° on the way."""
    robot = get_robot("scara")
    with pytest.raises(LineError) as info:
        cartesian_line(robot, np.array([-0.45, 0.2, 0.1]), np.array([-0.45, -0.2, 0.1]), 2.0,
                       rpy=[0, 0, math.pi])
    e = info.value
    assert e.kind == "joint limit" and isinstance(e.cause, JointLimitError)
    violation = e.cause.violations[0]
    assert violation.joint == "theta1" and violation.value > math.radians(150)
    assert f"line sample {e.index} of 201 (t = {e.time:.3f} s" in str(e)
    assert re.search(r"the branch followed so far leaves its limits: theta1 = 150\.\d{3}° on "
                     r"branch right is 0\.\d{3}° outside its limits", str(e))
    # the sample before is still inside: θ1 crosses its limit between them
    s = expected_s(np.array([e.time - 0.01, e.time]), 2.0)
    before, at = (np.array([-0.45, 0.2 - 0.4 * v, 0.1]) for v in s)
    T_before = robot.target(before, [0, 0, math.pi])
    assert robot.ik(T_before, all=True).q[0, 0] <= math.radians(150) + 1e-9
    assert np.allclose(e.position, at)


def test_a_line_into_the_stretched_scara_is_singular() -> None:
    robot = get_robot("scara")
    with pytest.raises(LineError) as info:
        cartesian_line(robot, np.array([0.3, 0.0, 0.1]), np.array([0.4975, 0.0, 0.1]), 2.0)
    e = info.value
    assert (e.index, e.kind, e.cause) == (200, "singularity", None)
    assert str(e).endswith("singularity: singular configuration: elbow (links 1 and 2 "
                           "aligned: no radial motion)")


def test_an_orientation_a_5dof_arm_cannot_take_warns() -> None:
    robot = get_robot("anthropomorphic")
    q0, q1 = np.radians([10, -20, -60, -40, 0]), np.radians([30, -30, -40, -60, 20])
    T0, T1 = robot.fk(q0), robot.fk(q1)
    T1[:3, :3] = T1[:3, :3] @ Rotation.from_euler("x", 30, degrees=True).as_matrix()
    with pytest.warns(OrientationWarning, match="cannot take the line's orientations"):
        line = cartesian_line(robot, T0, T1, 1.0, q_start=q0)
    assert line.orientation_error.max() > math.radians(1)
    assert np.abs(robot.fk(line.q)[:, :3, 3] - line.position).max() < 1e-9


def test_bad_arguments() -> None:
    robot = get_robot("scara")
    with pytest.raises(InputError, match=r"a line end is a position \(3,\) or a pose"):
        cartesian_line(robot, np.zeros(2), np.ones(3), 1.0)
    with pytest.raises(InputError, match="duration must be a positive number"):
        cartesian_line(robot, np.array([0.3, 0, 0.1]), np.array([0.3, 0.1, 0.1]), 0.0)
    with pytest.raises(InputError, match="dt must be a positive number"):
        cartesian_line(robot, np.array([0.3, 0, 0.1]), np.array([0.3, 0.1, 0.1]), 1.0, dt=0)


# ------------------------------------------------------------------------- CLI
def run(capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, *argv: str
        ) -> tuple[int, str, str]:
    """``armlab`` in-process with the workspace commands registered (until cli.py lists
    cmd_workspace among its command modules); no warning may escape."""
    modules = cli._command_modules()
    if cmd_workspace not in modules:
        monkeypatch.setattr(cli, "_command_modules", lambda: [*modules, cmd_workspace])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        code = cli.main(list(argv))
    assert not caught, [str(w.message) for w in caught]
    out, err = capsys.readouterr()
    return code, out, err


def _xyz(arm: str) -> list[str]:
    p0, p1, rpy = LINES[arm]
    argv = ["--from-xyz", *map(str, p0), "--to-xyz", *map(str, p1)]
    return argv + ([] if rpy is None else ["--rpy", *map(str, rpy)])


def test_cli_line_text_csv_and_json(capsys: pytest.CaptureFixture[str],
                                    monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    csv = tmp_path / "line.csv"
    code, out, err = run(capsys, monkeypatch, "line", "scara", *_xyz("scara"), "--csv", str(csv))
    assert (code, err) == (0, "")
    lines = out.splitlines()
    assert lines[0] == ("scara: line (300.0, 100.0, 100.0) mm → (100.0, 350.0, 150.0) mm, "
                        "324.0 mm, rpy (0, 0, 30) deg, 2.000 s, 201 samples every 0.01 s")
    assert lines[1].split()[:3] == ["joint", "start", "end"]
    assert [row.split()[0] for row in lines[2:6]] == ["theta1", "theta2", "l5", "theta3"]
    assert lines[4].split()[5] == "94%"                 # l5: 46.9 of 50 mm/s
    assert lines[-1] == f"  samples written to {csv}"
    line = line_of("scara")
    back = read_motion_csv(csv, get_robot("scara").model)
    assert np.allclose(back.q, line.q, atol=1e-12) and np.allclose(back.qd, line.qd, atol=1e-12)
    code, out, err = run(capsys, monkeypatch, "line", "scara", *_xyz("scara"), "--json")
    d: dict[str, Any] = json.loads(out)
    assert d["samples"] == 201 and d["joints"] == ["theta1", "theta2", "l5", "theta3"]
    assert np.allclose(np.array(d["q"])[:, 2], line.q[:, 2] * 1e3)          # mm
    assert np.allclose(np.array(d["qd"])[:, 0], np.degrees(line.qd[:, 0]))  # deg/s
    assert d["speed_use"][2] == pytest.approx(0.9375)


def test_cli_line_orientation_not_honoured_is_reported(capsys: pytest.CaptureFixture[str],
                                                       monkeypatch: pytest.MonkeyPatch
                                                       ) -> None:
    code, out, _ = run(capsys, monkeypatch, "line", "anthropomorphic", "--from-xyz", "241",
                       "67", "25", "--to-xyz", "184", "39", "120", "--rpy", "170", "0", "0")
    assert code == 0
    last = out.splitlines()[-1]
    prefix = "  the arm cannot take the requested orientation: up to "
    assert last.startswith(prefix)
    # the figure itself is checked against scipy in test_orientation_is_the_slerp; here:
    # a 170° roll request is not honoured by a sizable angle
    figure = re.match(r"([0-9.]+)", last[len(prefix):])
    assert figure is not None and 1.0 < float(figure.group(1)) < 180.0


@pytest.mark.parametrize("json_flag", [[], ["--json"]], ids=["text", "json"])
def test_cli_line_out_of_reach_exits_1(capsys: pytest.CaptureFixture[str],
                                       monkeypatch: pytest.MonkeyPatch, json_flag: list[str]
                                       ) -> None:
    code, out, err = run(capsys, monkeypatch, "line", "puma", "--from-xyz", "350", "100", "200",
                         "--to-xyz", "1350", "100", "200", *json_flag)
    assert (code, out) == (1, "")
    # derived by hand: the tool moves along x on a quintic over 2 s with the approach
    # axis down, so the wrist centre sits l4 above it; the first sample whose wrist is
    # beyond l2 + l3 from the shoulder (0, 0, l1) is the one named
    l1, l2, l3, l4 = 0.21955, 0.2516, 0.19655, 0.16221
    t = np.arange(201) * 0.01
    tau = t / 2.0
    x = 0.35 + 1.0 * (10 * tau**3 - 15 * tau**4 + 6 * tau**5)
    dist = np.sqrt(x**2 + 0.1**2 + (0.2 + l4 - l1) ** 2)
    k = int(np.argmax(dist > l2 + l3 + 1e-10))
    assert err == (f"armlab: puma: line sample {k} of 201 (t = {t[k]:.3f} s, tool at "
                   f"({x[k] * 1e3:.1f} mm, 100.0 mm, 200.0 mm)): workspace: target out of "
                   f"reach: the wrist centre is {dist[k] * 1e3:.3f} mm from the shoulder, "
                   f"{(dist[k] - l2 - l3) * 1e3:.3f} mm beyond the maximum reach "
                   f"{(l2 + l3) * 1e3:.3f} mm\n")


def test_cli_line_bad_input_exits_2(capsys: pytest.CaptureFixture[str],
                                    monkeypatch: pytest.MonkeyPatch) -> None:
    code, out, err = run(capsys, monkeypatch, "line", "puma", *_xyz("puma"), "--duration", "0")
    assert (code, out) == (2, "")
    assert err == ("armlab line: error: argument --duration: expected a positive number (s), "
                   "got '0' (usage: armlab line --help)\n")
    assert armlab.load_robot("puma").n == 6


@pytest.mark.parametrize("bad", [{"rpy": [math.nan, 0.0, 0.0]}, {"rpy": [0.0, math.inf, 0.0]},
                                 {"start": [math.nan, 0.1, 0.1]}])
def test_a_line_with_nan_or_inf_is_an_input_error(bad: dict[str, Any]) -> None:
    """rpy = NaN reached scipy's Rotation and came out as LinAlgError."""
    robot = get_robot("scara")
    args: dict[str, Any] = {"start": [0.3, 0.15, 0.15], "goal": [0.3, 0.1, 0.15],
                            "rpy": [0.0, 0.0, 0.0], **bad}
    with pytest.raises(InputError, match="NaN or infinite"):
        cartesian_line(robot, args["start"], args["goal"], 2.0, rpy=args["rpy"])

"""``armlab simulate ... --record DIR``: the simulated move as a recording on the
simulation's clock, read back with armlab.recording.load and, independently, with mcap's
own reader. The measured joints must be the very values the command returns (its series),
stamped at their simulated times; the commanded ones the goals the servos were given."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from armlab import load_robot, units
from armlab.app import cmd_simulate
from armlab.app.simulation import settled
from armlab.model import SampledMotion
from armlab.recording import messages as msg
from armlab.trajectory import point_to_point
from armlab_testutils import run_cli
from recording_testutils import mcap_read, read_back

GOAL_DEG = [20.0, 10.0, -10.0, 0.0, 15.0, 0.0]
MOVE = ("simulate", "puma", "--to", *map(str, GOAL_DEG), "--period", "0.6", "--settle",
        "0.2", "--payload", "0.1")


@pytest.mark.slow   # simulates a 0.8 s move on the plant
def test_the_recorded_simulation_is_what_the_command_returns(
        capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    out = tmp_path / "sim-bag"
    code, stdout, err = run_cli(capsys, *MOVE, "--record", str(out), "--json")
    assert (code, err) == (0, ""), err
    data = json.loads(stdout)
    assert data["recording"] == str(out)
    series = data["series"]
    rec = read_back(out)
    robot = load_robot("puma")
    assert rec.robot == "puma" and rec.joints == tuple(j.name for j in robot.joints)

    # measured: the simulated joints of the returned series, exactly, at their sim times
    prismatic = robot.model.prismatic
    np.testing.assert_array_equal(units.joints_to_user(rec.measured.q, prismatic),
                                  np.array(series["simulated"]))
    assert (rec.measured.stamp_ns - rec.start_ns).tolist() == \
        [round(t * 1e9) for t in series["t"]]

    # commanded: the goals the servos were given, the plan then its goal held
    plan = point_to_point(robot, robot.home, np.radians(GOAL_DEG), period=0.6,
                          profile="quartic-blend")
    goals = SampledMotion.of(settled(robot.model, plan, 0.2), robot.model)
    np.testing.assert_array_equal(rec.commanded.q, goals.q)
    assert (rec.commanded.stamp_ns - rec.start_ns).tolist() == \
        [round(t * 1e9) for t in goals.t]
    (planned,) = rec.trajectories
    np.testing.assert_array_equal(planned.q, plan.q)
    assert planned.stamp_ns == rec.start_ns

    bag = mcap_read(out)
    counts, times = bag.counts, bag.times
    assert counts == {msg.DESCRIPTION: 1, msg.TRAJECTORY: 1,
                      msg.COMMANDED: len(goals.t), msg.JOINT_STATES: len(series["t"]),
                      msg.TF: len(series["t"])}
    assert times[msg.JOINT_STATES] == rec.measured.stamp_ns.tolist()   # in time order
    assert times[msg.COMMANDED] == rec.commanded.stamp_ns.tolist()

    code, stdout, err = run_cli(capsys, *MOVE, "--record", str(tmp_path / "again"))
    assert code == 0 and f"recording written to {tmp_path / 'again'}" in stdout


def test_an_existing_directory_is_refused_before_the_simulation_runs(
        capsys: pytest.CaptureFixture[str], tmp_path: Path,
        monkeypatch: pytest.MonkeyPatch) -> None:
    ran: list[object] = []
    monkeypatch.setattr(cmd_simulate, "simulate_motion", lambda *a, **k: ran.append(a))
    taken = tmp_path / "taken"
    taken.mkdir()
    code, out, err = run_cli(capsys, *MOVE, "--record", str(taken))
    assert (code, out) == (2, "") and err.count("\n") == 1, err
    assert f"{taken}: already exists" in err
    assert ran == [] and list(taken.iterdir()) == []

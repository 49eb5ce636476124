"""``armlab replay``: a recording drives the arm with the goals the recorded arm was sent,
after the checks (the robot's joints, commanded samples, every sample inside the limits)
have passed; a refused replay sends nothing.

The recording is made by the real writer on the simulated PUMA on a virtual clock
(``Arm.record`` then two moves); the replay runs on a fresh simulated arm, its own
recording read back: the goals it streamed are the recorded ones, value for value, at the
recorded times to the nanosecond. The command line runs in-process against a simulated
arm served on TCP (127.0.0.1) whose server keeps every packet it was sent.
"""

from __future__ import annotations

import dataclasses
import re
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from armlab import SpeedLimitError, load_robot
from armlab.app.replay import MAX_SPEED, replay, replay_plan
from armlab.bus import (
    Arm,
    Decoder,
    GoalLimitError,
    Instruction,
    MoveStopped,
    UnsupportedError,
)
from armlab.bus.conversions import JointMap
from armlab.bus.sim import VirtualClock
from armlab.errors import InputError
from armlab.recording import Recording, RecordingError, ReplayMismatchError
from armlab_testutils import run_cli, shipped_model_text
from bus_testutils import DEADLINE, STARTUP, Tcp, serve_tcp
from recording_testutils import read_back

EPOCH = 1_765_000_000_000_000_000
WRITES = (Instruction.WRITE, Instruction.REG_WRITE, Instruction.SYNC_WRITE)


class Writes:
    """Every packet an in-process arm's driver sends that changes a register."""

    def __init__(self, arm: Arm):
        self.packets: list[int] = []
        transport = arm.link.transport
        original, decoder = transport.write, Decoder()

        def write(data: bytes) -> None:
            self.packets += [p.code for p in decoder.feed(data) if p.code in WRITES]
            original(data)

        transport.write = write  # type: ignore[method-assign]


def connect(name: str = "puma") -> Arm:
    return Arm.connect(name, clock=VirtualClock())


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The simulated PUMA recorded on its virtual clock through two moves."""
    path = tmp_path_factory.mktemp("replay") / "puma"
    with connect() as arm:
        arm.record(path, epoch_ns=EPOCH)
        goal = arm.model.home + np.array([0.5, 0.3, -0.2, 0.0, 0.4, 0.0])
        arm.move_to(goal, 0.5)
        arm.move_to(arm.model.home, 0.3)
    return path


def test_a_replay_streams_the_recorded_goals_at_their_times(recorded: Path,
                                                            tmp_path: Path) -> None:
    """The replay moves to the first sample (saying so), then sends every recorded goal,
    one per stamp (the last where the driver sent two at one time), at its time."""
    source = read_back(recorded)
    plan = replay_plan(source, load_robot("puma"))
    stamps = source.commanded.stamp_ns
    repeated = int(np.sum(np.diff(stamps) == 0))
    assert repeated > 0 and len(plan.rows) == len(stamps) - repeated   # the case occurs
    said: list[str] = []
    with connect() as arm:
        arm.link.simulator.set_joint_positions(arm.model.pose("rest"))   # elsewhere first
        arm.record(tmp_path / "again", epoch_ns=EPOCH)
        approach, stream = replay(arm, plan, say=said.append)
    assert said[0].startswith("moving to the first sample: theta1 0.0°, theta2 ")
    assert said[1] == f"replaying {len(plan.rows)} samples over {plan.motion.duration:.3f} s " \
                      f"from {recorded}"
    assert approach.arrived and stream.arrived and stream.sent == len(plan.rows)
    again = read_back(tmp_path / "again")
    start = again.trajectories[-1].stamp_ns       # the replayed stream's plan, then its goals
    k = int(np.searchsorted(again.commanded.stamp_ns, start))
    n = len(plan.rows)
    kept = stamps[plan.rows]
    np.testing.assert_array_equal(again.commanded.stamp_ns[k:k + n] - start, kept - kept[0])
    np.testing.assert_array_equal(again.commanded.q[k:k + n], source.commanded.q[plan.rows])


def test_a_half_speed_replay_streams_the_goals_at_twice_their_intervals(
        recorded: Path, tmp_path: Path) -> None:
    source = read_back(recorded)
    plan = replay_plan(source, load_robot("puma"), speed=0.5)
    full = replay_plan(source, load_robot("puma"))
    assert plan.motion.duration == pytest.approx(2 * full.motion.duration, rel=1e-12)
    said: list[str] = []
    with connect() as arm:
        arm.link.simulator.set_joint_positions(arm.model.pose("rest"))   # elsewhere first
        arm.record(tmp_path / "slow", epoch_ns=EPOCH)
        _, stream = replay(arm, plan, say=said.append)
    assert stream.arrived and stream.sent == len(plan.rows)
    assert said[1].endswith(f" s (0.5× the recorded pace) from {recorded}")
    again = read_back(tmp_path / "slow")
    start = again.trajectories[-1].stamp_ns
    k = int(np.searchsorted(again.commanded.stamp_ns, start))
    kept = source.commanded.stamp_ns[plan.rows]
    np.testing.assert_allclose(again.commanded.stamp_ns[k:k + len(kept)] - start,
                               2 * (kept - kept[0]), rtol=0, atol=2)     # ns: rounding
    np.testing.assert_array_equal(again.commanded.q[k:k + len(kept)],
                                  source.commanded.q[plan.rows])
    # a stop's time is the recording's: 1 s into the half-speed replay is 0.5 s in
    assert plan.recording_time(1.0) == pytest.approx(source.commanded.t[plan.rows[0]] + 0.5)


def test_a_replay_faster_than_a_servo_is_refused_naming_the_joint(recorded: Path) -> None:
    """Faster than recorded, the speed between two streamed goals (the driver's) stays
    within each servo's no-load speed: the fastest factor that does is found from the
    recorded goals and the data sheets, independently of the replay."""
    source, robot = read_back(recorded), load_robot("puma")
    rows = replay_plan(source, robot).rows
    t, q = source.commanded.t[rows], source.commanded.q[rows]
    step = np.abs(np.diff(q, axis=0)) / np.diff(t)[:, None]
    no_load = np.array([j.servo.model.rating_at(robot.model.servo_supply).no_load_speed
                        for j in robot.model.joints])
    ratio = step.max(axis=0) / no_load          # joints 4 and 6 stay still: 0
    fastest = float(1 / ratio.max())
    assert 1 < fastest < MAX_SPEED                                  # the case occurs
    replay_plan(source, robot, speed=0.99 * fastest)                # within every servo
    j = int(np.argmax(ratio))
    with pytest.raises(SpeedLimitError, match=rf"theta{j + 1} .*speed") as caught:
        replay_plan(source, robot, speed=1.02 * fastest)
    assert caught.value.joint == f"theta{j + 1}"
    for bad in (0, -1, float("nan"), MAX_SPEED * 2, "2"):
        with pytest.raises(InputError, match="the replay speed"):
            replay_plan(source, robot, speed=bad)      # type: ignore[arg-type]


def test_a_recording_of_another_robot_is_refused_naming_both_joint_lists(
        recorded: Path) -> None:
    source = read_back(recorded)
    with pytest.raises(ReplayMismatchError) as info:
        replay_plan(source, load_robot("scara"))
    assert str(info.value) == (
        f"{recorded}: recorded on puma with 6 joints ['theta1', 'theta2', 'theta3', "
        "'theta4', 'theta5', 'theta6'], but scara has 4 joints ['theta1', 'theta2', 'l5', "
        "'theta3']: a recording of another robot; nothing was sent")
    renamed = dataclasses.replace(source, joints=("j1", "j2", "j3", "j4", "j5", "j6"))
    with pytest.raises(ReplayMismatchError, match=r"with 6 joints \['j1', .*but puma has 6 "
                       r"joints \['theta1'"):
        replay_plan(renamed, load_robot("puma"))


def outside_limits(path: Path) -> tuple[int, float]:
    """A PUMA recording whose commanded theta2 passes its upper limit at one sample;
    that sample's row and time."""
    robot = load_robot("puma")
    clock = [0.0]
    with Recording(path, robot, clock=lambda: clock[0], epoch_ns=EPOCH) as rec:
        for k in range(8):
            q = robot.home.copy()
            q[1] = robot.upper[1] - 0.02 + 0.005 * k        # 0.005 rad = 0.286° past at k = 5
            rec.commanded(0.01 * k, q)
    return 5, 0.05


def test_a_sample_outside_the_limits_names_joint_sample_and_time_and_sends_nothing(
        tmp_path: Path) -> None:
    row, t = outside_limits(tmp_path / "far")
    plan = replay_plan(read_back(tmp_path / "far"), load_robot("puma"))
    with connect() as arm:
        writes = Writes(arm)
        with pytest.raises(GoalLimitError) as info:
            replay(arm, plan)
        assert writes.packets == []
    v = info.value.violation
    assert (v.joint, v.sample, v.time) == ("theta2", row, pytest.approx(t))
    assert re.search(rf"puma: goal theta2 = 90\.286° at sample {row} \(t = {t:.3f} s\) is "
                     r"0\.286° outside its limits \[-90\.000, 90\.000\]°.*; nothing was sent",
                     str(info.value)), str(info.value)


def test_a_replay_that_moves_the_axis_behind_the_legacy_board_sends_nothing(
        tmp_path: Path) -> None:
    """The legacy board neither drives nor reads the SCARA's prismatic axis: a recording
    that moves it after a first sample at home is refused whole, not after the approach."""
    robot = load_robot("scara")
    with Recording(tmp_path / "axis", robot, clock=lambda: 0.0, epoch_ns=EPOCH) as rec:
        for k in range(10):
            q = robot.home.copy()
            q[2] += 0.002 * k                     # l5 moves from its home value
            rec.commanded(0.01 * k, q)
    plan = replay_plan(read_back(tmp_path / "axis"), robot)
    with Arm.connect("scara", "legacy+sim://scara", clock=VirtualClock()) as arm:
        sent: list[bytes] = []                    # the board's own protocol: every byte
        transport = arm.link.transport
        original = transport.write
        transport.write = lambda data: (sent.append(data), original(data))[1]  # type: ignore[method-assign]
        with pytest.raises(UnsupportedError, match="l5"):
            replay(arm, plan)
        assert sent == []


def test_a_recording_without_commanded_samples_is_refused(tmp_path: Path) -> None:
    robot = load_robot("puma")
    with Recording(tmp_path / "watched", robot, clock=lambda: 0.0, epoch_ns=EPOCH) as rec:
        rec.measured(0.0, robot.home)
    with pytest.raises(RecordingError, match=r"no commanded joint samples "
                       r"\(/joint_states/commanded\) to replay, 1 measured ones only"):
        replay_plan(read_back(tmp_path / "watched"), robot)


def test_a_stop_request_holds_the_arm_and_names_the_recordings_sample(recorded: Path) -> None:
    """Stopped at the replay's 20th sample: the error gives that sample's row in
    ``load(DIR).commanded`` and its recorded time, and the arm holds."""
    plan = replay_plan(read_back(recorded), load_robot("puma"))
    with connect() as arm:
        streamed: list[np.ndarray] = []
        send = arm._send

        def counting_send(q: np.ndarray, speed: np.ndarray) -> None:
            if streamed or said:
                streamed.append(q)
                if len(streamed) == 20:        # as if a GUI's stop button were pressed now
                    arm.request_stop()
            send(q, speed)

        said: list[str] = []
        arm._send = counting_send  # type: ignore[method-assign]
        with pytest.raises(MoveStopped) as info:
            replay(arm, plan, say=lambda line: said.extend(
                [line] if line.startswith("replaying") else []))
    row = int(plan.rows[20])
    assert info.value.sample == row and 20 <= row < len(plan.commanded)
    assert info.value.time == pytest.approx(float(plan.commanded.t[row]), abs=1e-9)
    assert info.value.held is not None
    assert f"stopped on request at sample {row} (t = {plan.commanded.t[row]:.3f} s)" in str(
        info.value)


# --------------------------------------------------------------------------------------
# the command line, against a simulated arm on TCP that keeps every packet
# --------------------------------------------------------------------------------------

@pytest.fixture
def tcp_puma() -> Iterator[Tcp]:
    yield from serve_tcp("puma")


def refused(capsys: pytest.CaptureFixture[str], *argv: str) -> str:
    code, out, err = run_cli(capsys, "replay", *argv)
    assert (code, out) == (2, ""), (code, out, err)
    assert err.startswith("armlab: error: ") and err.count("\n") == 1, err
    return err


def test_armlab_replay_refuses_bad_recordings_in_one_line_sending_nothing(
        capsys: pytest.CaptureFixture[str], tmp_path: Path, tcp_puma: Tcp,
        recorded: Path) -> None:
    (tmp_path / "plain").mkdir()
    outside_limits(tmp_path / "far")
    with Recording(tmp_path / "watched", load_robot("puma"), clock=lambda: 0.0) as rec:
        rec.measured(0.0, load_robot("puma").home)
    cases = {
        "no such recording directory": [str(tmp_path / "absent")],
        "not a rosbag2 directory, or a recording that was never closed": [
            str(tmp_path / "plain")],
        "but scara has 4 joints": [str(recorded), "--robot", "scara"],
        "goal theta2 = 90.286° at sample 5 (t = 0.050 s) is 0.286° outside": [
            str(tmp_path / "far")],
        "no commanded joint samples": [str(tmp_path / "watched")],
        "the replay speed (times the recorded pace) must be positive; got 0": [
            str(recorded), "--speed", "0"],
        "theta": [str(recorded), "--speed", "9.5"],
    }
    for said, argv in cases.items():
        assert said in refused(capsys, *argv, "--bus", tcp_puma.url)
    assert tcp_puma.recorder.writes() == []
    assert all(tcp_puma.sim.devices[i].value("goal_position") == 512 for i in range(1, 7))
    # a refused replay starts no recording either
    refused(capsys, str(tmp_path / "far"), "--bus", tcp_puma.url, "--record",
            str(tmp_path / "kept"))
    assert not (tmp_path / "kept").exists()


def test_a_model_files_recording_asks_for_the_file(capsys: pytest.CaptureFixture[str],
                                                  tmp_path: Path) -> None:
    """A recording names its robot by the model's name; a model file's arm is not found
    by it, so the message asks for the file, which then replays it."""
    model = tmp_path / "lab_arm.toml"
    model.write_text(shipped_model_text("puma").replace('name = "puma"', 'name = "lab_arm"',
                                                        1))
    robot = load_robot(str(model))
    with Recording(tmp_path / "lab", robot, clock=lambda: 0.0, epoch_ns=EPOCH) as rec:
        rec.commanded(0.0, robot.home)
    err = refused(capsys, str(tmp_path / "lab"))
    assert f"{tmp_path / 'lab'}: recorded on lab_arm: no robot 'lab_arm'" in err
    assert err.endswith("give its model file with --robot FILE\n"), err
    assert len(replay_plan(read_back(tmp_path / "lab"), robot).rows) == 1


@pytest.mark.slow
def test_armlab_replay_drives_the_arm_and_records_the_replay(
        capsys: pytest.CaptureFixture[str], tmp_path: Path, tcp_puma: Tcp,
        recorded: Path) -> None:
    again = tmp_path / "again"
    code, out, err = run_cli(capsys, "replay", str(recorded), "--bus", tcp_puma.url,
                             "--record", str(again))
    assert code == 0, err
    assert err.startswith(f"armlab: recorded {again}: ") and err.count("\n") == 1, err
    lines = out.splitlines()
    plan = replay_plan(read_back(recorded), load_robot("puma"))
    assert lines[0].startswith("moving to the first sample: theta1 0.0°")
    assert lines[1].startswith(f"replaying {len(plan.rows)} samples over ")
    assert lines[2].startswith(f"replayed {recorded} on {tcp_puma.url}: ")
    # real time: a busy machine skips a late sample (counted); whatever was streamed,
    # and the settling after it, is one of the recording's goals
    sent, samples, skipped = map(int, re.search(
        r"(\d+) of (\d+) samples sent .*, (\d+) skipped", lines[2]).groups())
    assert samples == len(plan.rows) and sent + skipped == samples and sent > 0
    replay_of = read_back(again)
    start = replay_of.trajectories[-1].stamp_ns
    streamed = replay_of.commanded.q[replay_of.commanded.stamp_ns >= start]
    wanted = {tuple(q) for q in plan.motion.q}
    assert len(streamed) >= sent and all(tuple(q) in wanted for q in streamed)
    sag = np.radians(33.5 * 300 / 1024)        # the driver's sag tolerance (margin + slope)
    assert np.allclose(tcp_puma.sim.joint_positions(), plan.motion.q[-1], atol=sag)


@pytest.mark.slow
def test_ctrl_c_during_a_replay_holds_the_arm_and_says_so_in_one_line(
        tcp_puma: Tcp, recorded: Path) -> None:
    proc = subprocess.Popen([sys.executable, "-m", "armlab", "replay", str(recorded),
                             "--bus", tcp_puma.url],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + STARTUP          # the program starts, then streams
        while sum(p[1] == Instruction.SYNC_WRITE for p in tcp_puma.recorder.packets) < 5:
            assert time.monotonic() < deadline, "the replay never started streaming"
            time.sleep(0.005)       # a poll's pause, not a wait for something
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=DEADLINE)
    finally:
        proc.kill()
        proc.wait()
    from armlab.app.cli import EXIT_STATUS
    assert proc.returncode == EXIT_STATUS["armlab.bus.errors.MoveStopped"], err
    assert out.startswith("moving to the first sample: ")
    assert "Traceback" not in err and err.count("\n") == 1, err
    assert re.fullmatch(rf"armlab: puma: stopped by the user \(Ctrl-C\) replaying "
                        rf"{re.escape(str(recorded))} at sample \d+ \(t = [\d.]+ s\); the "
                        r"arm holds at theta1 -?[\d.]+°, theta2 .*, theta6 -?[\d.]+°\n",
                        err), err
    # the hold: every servo's goal is where the arm was when it stopped, which the
    # message says (to its rounding)
    sim = tcp_puma.sim
    joints = JointMap.of(sim.model)
    said = np.radians([float(v) for v in re.findall(r"theta\d (-?[\d.]+)°", err)])
    goals = {sid: sim.devices[sid].value("goal_position") for sid in joints.servo_ids}
    reported = joints.raw_positions(said)
    assert all(abs(goals[sid] - reported[sid]) <= 1 for sid in goals), (goals, reported)

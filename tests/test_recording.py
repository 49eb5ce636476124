"""Recordings as rosbag2 directories, read back by readers that are not armlab's writer:
``mcap``'s own reader (counts, exact nanosecond log times, schemas) and rosbags' (values),
and ``metadata.yaml`` as ``ros2 bag info`` reads it. Then the driver's recording, and the
bad cases: a directory that exists, a disk that fills, a write that fails."""

from __future__ import annotations

import errno
import subprocess
import sys
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore
from ruamel.yaml import YAML

from armlab import load_robot
from armlab.bus import Arm, Instruction, RecordingStopped
from armlab.bus.recorder import MEASURE_PERIOD
from armlab.bus.sim import VirtualClock
from armlab.bus.watching import watch
from armlab.recording import Recording, RecordingError, load
from armlab.recording import messages as msg
from recording_testutils import mcap_read, read_back
from test_bus_arm import Spy

EPOCH = 1_765_000_000_123_456_789
TYPES = get_typestore(Stores.ROS2_KILTED)     # a typestore of our own, not armlab's


def metadata(path: Path) -> dict[str, Any]:
    info: dict[str, Any] = YAML(typ="safe").load((path / "metadata.yaml").read_text())
    return info["rosbag2_bagfile_information"]


class Clock:
    """A clock the test sets."""

    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def written(path: Path, clock: Clock | None = None, **options: Any) -> tuple[Recording, Any]:
    """A PUMA recording with 50 commanded and 25 measured samples at known times."""
    robot = load_robot("puma")
    clock = clock or Clock()
    rec = Recording(path, robot, clock=clock, epoch_ns=EPOCH, **options)
    rng = np.random.default_rng(3)
    for k in range(50):
        clock.t = 100.0 + 0.01 * k
        rec.commanded(clock.t, robot.home + 0.001 * k)
        if k % 2:
            rec.measured(clock.t + 0.0005, rng.uniform(robot.lower, robot.upper))
    rec.trajectory(100.0, np.arange(50) * 0.01, np.tile(robot.home, (50, 1)))
    return rec, robot


def test_mcaps_own_reader_finds_every_message_with_its_exact_stamp(tmp_path: Path) -> None:
    path = tmp_path / "bag"
    rec, _ = written(path)
    rec.close()
    found = mcap_read(path).messages
    counts = Counter(topic for topic, *_ in found)
    assert counts == {msg.DESCRIPTION: 1, msg.COMMANDED: 50, msg.JOINT_STATES: 25,
                      msg.TF: 25, msg.TRAJECTORY: 1}
    assert {(topic, name, enc) for topic, name, enc, *_ in found} == {
        (msg.DESCRIPTION, "std_msgs/msg/String", "ros2msg"),
        (msg.COMMANDED, "sensor_msgs/msg/JointState", "ros2msg"),
        (msg.JOINT_STATES, "sensor_msgs/msg/JointState", "ros2msg"),
        (msg.TF, "tf2_msgs/msg/TFMessage", "ros2msg"),
        (msg.TRAJECTORY, "trajectory_msgs/msg/JointTrajectory", "ros2msg")}
    commanded = [(log, pub, data) for topic, _, _, log, pub, data in found
                 if topic == msg.COMMANDED]
    # clock 100.00 .. 100.49 s from 100.0 s: stamps EPOCH + 10 ms * k, exactly
    assert [log for log, _, _ in commanded] == [EPOCH + 10_000_000 * k for k in range(50)]
    assert all(log == pub for log, pub, _ in commanded)
    for k, (log, _, data) in enumerate(commanded):
        state = TYPES.deserialize_cdr(data, "sensor_msgs/msg/JointState")
        assert state.header.stamp.sec * 10**9 + state.header.stamp.nanosec == log
        assert state.name == [f"theta{i}" for i in range(1, 7)]
        np.testing.assert_array_equal(state.position, load_robot("puma").home + 0.001 * k)
    measured = [log for topic, _, _, log, _, _ in found if topic == msg.JOINT_STATES]
    assert measured == [EPOCH + 10_000_000 * k + 500_000 for k in range(1, 50, 2)]


def test_the_urdf_is_latched_and_the_metadata_is_what_ros2_bag_info_reads(
        tmp_path: Path) -> None:
    path = tmp_path / "bag"
    rec, robot = written(path)
    rec.close()
    info = metadata(path)
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["relative_file_paths"] == [f.name for f in path.glob("*.mcap")]
    found = mcap_read(path).messages
    logs = [log for *_, log, _, _ in found]
    assert info["message_count"] == len(found) == 102
    assert info["starting_time"]["nanoseconds_since_epoch"] == min(logs) == EPOCH
    assert info["duration"]["nanoseconds"] == max(logs) - min(logs)
    by_topic = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    counts = Counter(topic for topic, *_ in found)
    for topic, entry in by_topic.items():
        meta = entry["topic_metadata"]
        assert entry["message_count"] == counts.get(topic, 0)
        assert meta["type"] == msg.TOPICS[topic]
        assert meta["serialization_format"] == "cdr"
    (latched,) = by_topic[msg.DESCRIPTION]["topic_metadata"]["offered_qos_profiles"]
    assert latched["durability"] == "transient_local" and latched["reliability"] == "reliable"
    assert info["custom_data"]["armlab.robot"] == "puma"
    assert info["custom_data"]["armlab.joints"] == ",".join(j.name for j in robot.joints)
    (urdf,) = [d for topic, *_, d in found if topic == msg.DESCRIPTION]
    assert TYPES.deserialize_cdr(urdf, "std_msgs/msg/String").data == robot.to_urdf(visuals=True)


def test_load_gives_a_notebook_the_samples_as_arrays(tmp_path: Path) -> None:
    path = tmp_path / "bag"
    rec, robot = written(path)
    rec.close()
    data = read_back(path)
    assert data.robot == "puma" and data.joints == tuple(j.name for j in robot.joints)
    assert data.commanded.q.shape == (50, 6) and data.measured.q.shape == (25, 6)
    assert data.commanded.stamp_ns.dtype == np.int64
    assert data.commanded.stamp_ns.tolist() == [EPOCH + 10_000_000 * k for k in range(50)]
    np.testing.assert_allclose(data.commanded.t, 0.01 * np.arange(50), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(data.commanded.q[7], robot.home + 0.007)
    (plan,) = data.trajectories
    assert plan.q.shape == (50, 6) and plan.t[-1] == pytest.approx(0.49)
    assert data.urdf == robot.to_urdf(visuals=True)     # shapes: a viewer draws the arm


def foreign_plan(path: Path, names: list[str], times: list[float], q: Any) -> Path:
    """A bag written by rosbags alone: the PUMA's joints in its metadata and one plan
    naming ``names``, its points at ``times``."""
    robot = load_robot("puma")
    writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.set_custom_data("armlab.joints", ",".join(j.name for j in robot.joints))
    with writer:
        conn = writer.add_connection(msg.TRAJECTORY, msg.TOPICS[msg.TRAJECTORY],
                                     typestore=msg.TYPESTORE)
        writer.write(conn, EPOCH, msg.serialize(msg.joint_trajectory(EPOCH, names, times, q)))
    return path


def test_a_plan_is_read_in_the_recordings_joint_order_and_checked(tmp_path: Path) -> None:
    names = [f"theta{i}" for i in range(1, 7)]
    q = np.arange(12.0).reshape(2, 6) / 10
    path = foreign_plan(tmp_path / "shuffled", names[::-1], [0.0, 0.5], q)
    (plan,) = read_back(path).trajectories
    np.testing.assert_array_equal(plan.q, q[:, ::-1])          # columns put in order
    assert plan.t.tolist() == [0.0, 0.5] and plan.qd.shape == (2, 0)
    path = foreign_plan(tmp_path / "other", ["a", "b"], [0.0, 0.5], q[:, :2])
    with pytest.raises(RecordingError, match=r"other: /planned_trajectory: joint_names "
                                             r"must be the recording's joints"):
        load(path)
    path = foreign_plan(tmp_path / "backwards", names, [0.5, 0.5], q)
    with pytest.raises(RecordingError, match=r"backwards: /planned_trajectory: "
                                             r"time_from_start must increase; point 1"):
        load(path)


def test_a_directory_that_exists_is_refused_and_left_alone(tmp_path: Path) -> None:
    path = tmp_path / "bag"
    path.mkdir()
    (path / "keep.txt").write_text("mine")
    with pytest.raises(RecordingError, match=r"bag: already exists; a recording never "
                                             r"overwrites one"):
        Recording(path, load_robot("scara"))
    assert [p.name for p in path.iterdir()] == ["keep.txt"]


def test_a_disk_that_fills_stops_the_recording_and_leaves_it_readable(tmp_path: Path) -> None:
    path = tmp_path / "bag"
    free = [10**9]
    rec = Recording(path, load_robot("puma"), clock=Clock(), epoch_ns=EPOCH,
                    free_space=lambda p: free[0], reserve=10**6)
    payload = load_robot("puma").home
    k = 0
    while rec.error is None:
        rec.commanded(100.0 + k * 0.01, payload)
        k += 1
        if k == 9000:
            free[0] = 10**5        # the disk fills while it records
        assert k < 20000
    assert rec.closed
    assert "the disk is nearly full (0.1 MiB free, 1.0 MiB kept in reserve): the recording " \
           "stopped" in str(rec.error)
    rec.commanded(0.0, payload)                   # ignored once stopped: no exception
    counted = rec.counts[msg.COMMANDED]
    found = mcap_read(path).messages
    assert sum(topic == msg.COMMANDED for topic, *_ in found) == counted >= 9000
    assert len(read_back(path).commanded) == counted


def test_no_recording_starts_on_a_disk_already_full(tmp_path: Path) -> None:
    with pytest.raises(RecordingError, match=r"nearly full .*: the recording cannot start"):
        Recording(tmp_path / "bag", load_robot("scara"), free_space=lambda p: 0)
    assert not (tmp_path / "bag").exists()


def test_a_write_that_fails_stops_the_recording_and_keeps_what_was_written(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "bag"
    rec, _ = written(path)
    writer = rec._writer                     # the rosbags writer this test breaks
    def full(*args: object) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(writer, "write", full)
    rec.commanded(101.0, load_robot("puma").home)
    assert "cannot write: No space left on device; the recording stopped" in str(rec.error)
    assert rec.closed
    assert len(read_back(path).commanded) == 50


# --- the driver's recording -----------------------------------------------------------

def connect(name: str) -> Arm:
    return Arm.connect(name, f"sim://{name}?servo=physics", clock=VirtualClock())


@pytest.mark.parametrize("name", ["puma", "puma_x", "scara"])
def test_a_recorded_move_keeps_every_goal_sent_and_the_arm_read(name: str,
                                                                 tmp_path: Path) -> None:
    path = tmp_path / "bag"
    with connect(name) as arm:
        spy = Spy(arm) if name != "puma_x" else None
        goal = arm.model.home.copy()
        goal[0] += 0.3
        with arm.record(path, epoch_ns=EPOCH) as rec:
            report = arm.move_to(goal, 1.0)
            final = arm.joints()
        first = arm.map.servo_ids[0]       # every send writes a goal to each servo
        sent = None if spy is None else sum(sid == first for sid, _ in spy.goals(arm))
    data = read_back(path)
    (plan,) = data.trajectories
    assert plan.q.shape == (report.samples, arm.model.n)
    # the first report.samples commanded samples are the plan, in order, then settling
    np.testing.assert_array_equal(data.commanded.q[:report.samples], plan.q)
    if sent is not None:
        assert len(data.commanded) == sent
    np.testing.assert_array_equal(data.measured.q[-1], final)
    assert np.all(np.diff(data.measured.stamp_ns) >= 0)     # the virtual clock: reads take no time
    streaming = ((data.measured.stamp_ns >= plan.stamp_ns)
                 & (data.measured.stamp_ns < plan.stamp_ns + round(plan.t[-1] * 1e9)))
    # all joints every MEASURE_PERIOD as it streams; every 10 ms tick on a group-read bus
    assert streaming.sum() >= plan.t[-1] / (0.01 if arm.group_read else MEASURE_PERIOD)
    assert [len(d[1]) for d in data.diagnostics] == [len(arm.map.servo_ids)
                                                     + arm.board_present] * 2
    assert {e.hardware_id for e in data.diagnostics[0][1]} >= {
        f"dynamixel:{sid}" for sid in arm.map.servo_ids}
    assert rec.error is None and rec.closed


def test_a_recording_that_stops_mid_move_stops_the_move_and_the_arm_holds(
        tmp_path: Path) -> None:
    path = tmp_path / "bag"
    free = [10**9]
    with connect("puma") as arm:
        rec = arm.record(path, free_space=lambda p: free[0], reserve=10**6)
        goal = arm.model.home.copy()
        goal[0] += 1.0
        original = rec.commanded
        sent = [0]
        def filling(t: float, q: Any) -> None:
            sent[0] += 1
            if sent[0] == 40:
                free[0] = 0          # the next check of the space finds the disk full
                rec._since_check = 10**9
            original(t, q)
        rec.commanded = filling      # type: ignore[method-assign]
        with pytest.raises(RecordingStopped) as info:
            arm.move_to(goal, 2.0)
        assert "the disk is nearly full" in str(info.value)
        assert "the move stopped at sample" in str(info.value)
        assert "the arm holds where it is" in str(info.value)
        assert arm.recording is None
        held = arm.last_goal
        assert held is not None and abs(held[0] - goal[0]) > 0.3   # stopped well short
        arm.move_to(arm.holding(), 0.1)       # the arm still moves, unrecorded
    assert rec.closed and len(read_back(path).commanded) >= 39


def test_watching_reads_and_never_writes(tmp_path: Path) -> None:
    with connect("anthropomorphic") as arm:
        spy = Spy(arm)
        arm.record(tmp_path / "bag", epoch_ns=EPOCH)
        watched = watch(arm, 0.04, duration=2.0)
        arm.recording.close() if arm.recording else None
        writes = {Instruction.WRITE, Instruction.REG_WRITE, Instruction.ACTION,
                  Instruction.RESET, Instruction.SYNC_WRITE}
        assert [code for _, code, _ in spy.packets if code in writes] == []
        assert spy.packets            # it did read
    assert watched.readings == 51 and watched.missed == 0
    data = read_back(tmp_path / "bag")
    assert len(data.measured) == 51 and len(data.commanded) == 0
    np.testing.assert_allclose(np.diff(data.measured.stamp_ns), 40_000_000, atol=1)
    assert len(data.diagnostics) == 4     # when the recording starts, then at 0, 1 and 2 s


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    from armlab_testutils import scaled
    return subprocess.run([sys.executable, "-m", "armlab", *args], capture_output=True,
                          text=True, timeout=scaled(120), check=False)


@pytest.mark.slow
def test_move_record_refuses_a_directory_that_exists_before_connecting(
        tmp_path: Path) -> None:
    path = tmp_path / "bag"
    path.mkdir()
    done = run_cli("move", "puma", "--to", "10", "0", "0", "0", "0", "0", "--record",
                   str(path), "--bus", "socket://127.0.0.1:9")      # nothing listens there
    assert done.returncode == 2
    assert done.stderr.strip() == (f"armlab: error: {path}: already exists; a recording "
                                   "never overwrites one (choose a new directory)")


@pytest.mark.slow
def test_move_record_writes_a_recording(tmp_path: Path) -> None:
    path = tmp_path / "bag"
    done = run_cli("move", "scara", "--to", "20", "0", "50", "0", "--record", str(path))
    assert done.returncode == 0, done.stderr
    assert f"armlab: recorded {path}:" in done.stderr
    data = read_back(path)
    assert data.robot == "scara" and len(data.commanded) > 10
    assert np.degrees(data.commanded.q[-1, 0]) == pytest.approx(20.0)

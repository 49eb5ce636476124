"""armlab's data as ROS 2 messages: the frames against an independent URDF reader
(yourdfpy), the bytes against rosbags' own deserialiser, stamps to the nanosecond."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from armlab import load_robot
from armlab.recording import messages as msg

yourdfpy = pytest.importorskip("yourdfpy", reason="yourdfpy (test extra) reads the URDF")

ROBOTS = ["scara", "anthropomorphic", "puma", "puma_x"]


@pytest.mark.parametrize("name", ROBOTS)
def test_tf_frames_are_the_urdfs_links_where_an_independent_reader_puts_them(
        name: str, tmp_path: Path) -> None:
    robot = load_robot(name)
    path = tmp_path / f"{name}.urdf"
    path.write_text(robot.to_urdf())
    urdf = yourdfpy.URDF.load(str(path), load_meshes=False)
    builder = msg.TfBuilder(robot)
    rng = np.random.default_rng(17)
    for q in rng.uniform(robot.lower, robot.upper, size=(20, robot.n)):
        urdf.update_cfg({j.name: v for j, v in zip(robot.joints, q, strict=True)})
        frames = builder.link_frames(q)
        for k, link in enumerate([*builder.parents, builder.children[-1]]):
            np.testing.assert_allclose(frames[k], urdf.get_transform(link, "base_link"),
                                       atol=1e-12)
        np.testing.assert_allclose(frames[-1], robot.fk(q), atol=1e-12)


def test_a_tf_message_chains_parent_to_child_and_composes_to_the_tool() -> None:
    robot = load_robot("puma")
    q = robot.home + 0.3
    back = msg.deserialize(msg.serialize(msg.TfBuilder(robot).message(1_234_567_890_123, q)),
                           "tf2_msgs/msg/TFMessage")
    names = [t.child_frame_id for t in back.transforms]
    assert names == [f"{j.name}_link" for j in robot.joints] + ["tool"]
    assert [t.header.frame_id for t in back.transforms] == ["base_link", *names[:-1]]
    assert {msg.stamp_ns(t.header.stamp) for t in back.transforms} == {1_234_567_890_123}
    T = np.eye(4)
    for t in back.transforms:
        r, p = t.transform.rotation, t.transform.translation
        step = np.eye(4)
        step[:3, :3] = Rotation.from_quat([r.x, r.y, r.z, r.w]).as_matrix()
        step[:3, 3] = [p.x, p.y, p.z]
        T = T @ step
    np.testing.assert_allclose(T, robot.fk(q), atol=1e-12)


def test_joint_state_round_trips_with_exact_stamp_and_values() -> None:
    names = ["a", "b", "c"]
    q = np.array([0.1, -2.5, 1e-9])
    back = msg.deserialize(msg.serialize(msg.joint_state(1_700_000_000_999_999_999, names, q,
                                                         velocity=[1.0, 2.0, 3.0])),
                           msg.TOPICS[msg.JOINT_STATES])
    assert back.name == names
    assert back.header.stamp.sec == 1_700_000_000 and back.header.stamp.nanosec == 999_999_999
    assert back.position.tolist() == q.tolist()
    assert back.velocity.tolist() == [1.0, 2.0, 3.0] and back.effort.size == 0


def test_a_trajectory_keeps_times_from_its_start_and_points() -> None:
    t = np.array([10.0, 10.01, 10.5])
    q = np.arange(6.0).reshape(3, 2)
    back = msg.deserialize(msg.serialize(msg.joint_trajectory(5, ["x", "y"], t, q, qd=q * 2)),
                           msg.TOPICS[msg.TRAJECTORY])
    assert back.joint_names == ["x", "y"]
    starts = [(p.time_from_start.sec, p.time_from_start.nanosec) for p in back.points]
    assert starts == [(0, 0), (0, 10_000_000), (0, 500_000_000)]
    assert np.array([p.positions for p in back.points]).tolist() == q.tolist()
    assert np.array([p.velocities for p in back.points]).tolist() == (q * 2).tolist()


def test_diagnostics_carry_level_ids_and_values_as_text() -> None:
    entry = msg.DiagnosticEntry("theta1 (ID 1)", "dynamixel:1", msg.Level.ERROR,
                                "Overload", {"voltage": "12.1", "errors": "Overload"})
    back = msg.deserialize(msg.serialize(msg.diagnostic_array(7, [entry])),
                           msg.TOPICS[msg.DIAGNOSTICS])
    (status,) = back.status
    assert (status.level, status.name, status.hardware_id, status.message) == (
        2, "theta1 (ID 1)", "dynamixel:1", "Overload")
    assert {kv.key: kv.value for kv in status.values} == {"voltage": "12.1",
                                                          "errors": "Overload"}


def test_topic_types_are_in_the_typestore() -> None:
    for topic, msgtype in msg.TOPICS.items():
        assert topic.startswith("/")
        assert msgtype in msg.TYPESTORE.types


@pytest.mark.parametrize("name", ["puma", "scara"])
def test_the_fast_paths_write_the_same_bytes_as_rosbags_serialiser(name: str) -> None:
    robot = load_robot(name)
    builder = msg.TfBuilder(robot)
    rng = np.random.default_rng(5)
    q = rng.uniform(robot.lower, robot.upper, size=(20, robot.n))
    q[3] = -0.0                            # signed zeros keep their sign
    stamps = [1_765_000_000_000_000_000 + 10_000_000 * k + k for k in range(20)]
    fast = builder.cdr(stamps, q)
    assert fast == [msg.serialize(builder.message(ns, q_k)) for ns, q_k in zip(stamps, q,
                                                                               strict=True)]
    names = [j.name for j in robot.joints]
    states = msg.JointStates(names)
    for ns, q_k in zip(stamps, q, strict=True):
        assert states.cdr(ns, q_k) == msg.serialize(msg.joint_state(ns, names, q_k))
    # with velocities and efforts (current control's readings), and efforts alone
    full = msg.JointStates(names, velocity=True, effort=True)
    torques = msg.JointStates(names, effort=True)
    qd, tau = rng.normal(size=(2, 20, robot.n))
    for ns, q_k, v, e in zip(stamps, q, qd, tau, strict=True):
        assert full.cdr(ns, q_k, v, e) == msg.serialize(msg.joint_state(ns, names, q_k, v, e))
        assert torques.cdr(ns, q_k, effort=e) == msg.serialize(
            msg.joint_state(ns, names, q_k, effort=e))
    with pytest.raises(ValueError, match="velocity given to a builder made without it"):
        torques.cdr(stamps[0], q[0], velocity=qd[0], effort=tau[0])
    with pytest.raises(ValueError, match="effort given to a builder made without it"):
        states.cdr(stamps[0], q[0], effort=tau[0])

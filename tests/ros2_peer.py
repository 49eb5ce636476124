"""A ROS 2 node in a process of its own, for the bridge's tests (rclpy's own message
classes: an encoder and a decoder independent of armlab's).

``python ros2_peer.py listen``: prints ``state <stamp ns> <position,...>`` for each
``/joint_states`` message and ``description <characters>`` for ``/robot_description``,
one line each, until its standard input closes (or a scaled 600 s pass).

``python ros2_peer.py send TOPIC``: prints ``matched`` once a subscriber has matched, then
for each line of its standard input publishes one ``JointTrajectory``
(``{"names": [...], "points": [{"t": s, "q": [...], "qd": [...]?}, ...]}``), waits until
it is acknowledged and prints ``sent``; exits when the input closes.
"""

from __future__ import annotations

import json
import sys
import threading
import time

import rclpy
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from armlab_testutils import DEADLINE, STARTUP, scaled

RELIABLE = ReliabilityPolicy.RELIABLE


def listen(node: rclpy.node.Node) -> None:
    def state(m: JointState) -> None:
        ns = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
        print(f"state {ns} {','.join(repr(v) for v in m.position)}", flush=True)

    node.create_subscription(JointState, "/joint_states", state,
                             QoSProfile(depth=100, reliability=RELIABLE))
    node.create_subscription(String, "/robot_description",
                             lambda m: print(f"description {len(m.data)}", flush=True),
                             QoSProfile(depth=1, reliability=RELIABLE,
                                        durability=DurabilityPolicy.TRANSIENT_LOCAL))
    closed = threading.Event()
    threading.Thread(target=lambda: (sys.stdin.read(), closed.set()), daemon=True).start()
    print("ready", flush=True)
    end = time.monotonic() + scaled(600.0)
    while not closed.is_set() and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)


def trajectory(spec: dict) -> JointTrajectory:
    msg = JointTrajectory()
    msg.joint_names = list(spec["names"])
    for p in spec["points"]:
        point = JointTrajectoryPoint()
        point.positions = [float(v) for v in p["q"]]
        point.velocities = [float(v) for v in p.get("qd", [])]
        sec = int(p["t"])
        point.time_from_start.sec = sec
        point.time_from_start.nanosec = round((p["t"] - sec) * 1e9)
        msg.points.append(point)
    return msg


def send(node: rclpy.node.Node, topic: str) -> None:
    matched = threading.Event()      # the DDS writer has matched a reader, not just the graph

    def on_match(info: object) -> None:
        if getattr(info, "current_count", 0) > 0:
            matched.set()

    pub = node.create_publisher(JointTrajectory, topic,
                                QoSProfile(depth=10, reliability=RELIABLE),
                                event_callbacks=PublisherEventCallbacks(matched=on_match))
    end = time.monotonic() + STARTUP
    while not matched.is_set():
        if time.monotonic() > end:
            sys.exit("no subscriber matched")
        rclpy.spin_once(node, timeout_sec=0.05)
    print("matched", flush=True)
    for line in sys.stdin:
        pub.publish(trajectory(json.loads(line)))
        if not pub.wait_for_all_acked(rclpy.duration.Duration(seconds=DEADLINE)):
            sys.exit("not acknowledged")
        print("sent", flush=True)


def main() -> None:
    rclpy.init()
    node = rclpy.create_node("armlab_test_peer")
    if sys.argv[1] == "listen":
        listen(node)
    else:
        send(node, sys.argv[2])
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == "__main__":
    main()

"""Reading a recording back as the tests must: with mcap's own reader (neither armlab's
nor rosbags'), beside :func:`armlab.recording.load`.

:func:`mcap_read` iterates a bag's one MCAP file with ``mcap.reader``: every message with
its channel, schema and times, and the counts its summary states. :func:`read_back` is
``load(path)`` after mcap has read the same bag: every message on one of the six topics
with its ROS 2 type (typed here, from the ROS 2 interfaces, not taken from armlab), the
``ros2msg`` schemas and CDR messages ``ros2 bag`` expects, log time equal to publish time,
the summary's counts equal to the messages iterated, and as many samples in ``load``'s
arrays, at the same nanosecond stamps, as mcap found messages.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from armlab.recording import Recorded, load

__all__ = ["ROS2_TYPES", "McapBag", "mcap_read", "read_back"]

#: the topics of a recording and their ROS 2 message types
ROS2_TYPES = {
    "/joint_states": "sensor_msgs/msg/JointState",
    "/joint_states/commanded": "sensor_msgs/msg/JointState",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/robot_description": "std_msgs/msg/String",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
    "/planned_trajectory": "trajectory_msgs/msg/JointTrajectory",
}


@dataclass
class McapBag:
    """What mcap's reader found: ``messages`` (topic, schema name, schema encoding, log
    time, publish time, data) in file order; ``counts`` per topic; ``times``: the log
    times per topic; ``stated``: the summary's message count per topic."""

    messages: list[tuple[str, str, str, int, int, bytes]] = field(default_factory=list)
    counts: Counter[str] = field(default_factory=Counter)
    times: dict[str, list[int]] = field(default_factory=dict)
    stated: dict[str, int] = field(default_factory=dict)


def mcap_read(path: Path) -> McapBag:
    """The bag in directory ``path`` (one MCAP file) through mcap's reader."""
    mcap = pytest.importorskip("mcap.reader", reason="mcap (test extra) reads the bags")
    files = list(Path(path).glob("*.mcap"))
    assert len(files) == 1, files
    bag = McapBag()
    with files[0].open("rb") as stream:
        reader = mcap.make_reader(stream)
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            assert schema is not None
            bag.messages.append((channel.topic, schema.name, schema.encoding,
                                 message.log_time, message.publish_time, message.data))
            bag.counts[channel.topic] += 1
            bag.times.setdefault(channel.topic, []).append(message.log_time)
            assert channel.message_encoding == "cdr", channel
        summary = reader.get_summary()
    assert summary is not None and summary.statistics is not None
    bag.stated = {summary.channels[c].topic: n
                  for c, n in summary.statistics.channel_message_counts.items() if n}
    return bag


def read_back(path: Path) -> Recorded:
    """``load(path)``, once mcap's reader has found the same bag (module docstring)."""
    bag = mcap_read(path)
    for topic, schema, encoding, log_time, publish_time, _ in bag.messages:
        assert ROS2_TYPES.get(topic) == schema and encoding == "ros2msg", (topic, schema)
        assert log_time == publish_time, topic
    assert bag.stated == dict(bag.counts)
    rec = load(path)
    for topic, samples in (("/joint_states/commanded", rec.commanded),
                           ("/joint_states", rec.measured)):
        assert samples.stamp_ns.tolist() == sorted(bag.times.get(topic, [])), topic
    assert len(rec.trajectories) == bag.counts["/planned_trajectory"]
    assert len(rec.diagnostics) == bag.counts["/diagnostics"]
    assert bag.counts["/robot_description"] <= 1                  # latched, written once
    assert bool(rec.urdf) == (bag.counts["/robot_description"] == 1)
    return rec

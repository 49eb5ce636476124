"""A recording read back as arrays, for a notebook, a plot or a replay.

``load(path)`` reads a rosbag2 directory that armlab wrote (or any with armlab's
topics, :mod:`armlab.recording.messages`) through rosbags' reader and returns a
:class:`Recorded`: the commanded and measured joint samples as ``(N,)`` stamps and
``(N, n)`` arrays in SI, the planned trajectories, the diagnostics and the URDF. Every
joint state must name the recording's joints in order (a bag whose messages disagree is
refused with the message's topic and index): a recording is one robot's.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any
from xml.etree import ElementTree

import numpy as np
from numpy.typing import NDArray
from rosbags.rosbag2 import Reader, ReaderError

from armlab.errors import InputError
from armlab.recording import messages as msg
from armlab.recording.errors import RecordingError
from armlab.recording.ros_trajectory import point_positions

__all__ = ["Planned", "Recorded", "Samples", "is_closed", "load"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class Samples:
    """Joint samples: ``stamp_ns (N,)`` int64 ns since the epoch, ``t (N,)`` s since the
    recording's start, ``q (N, n)`` rad/m (NaN: a joint not read); ``qd`` and
    ``effort (N, n)``, rad/s (m/s) and N·m (N), where a message carries them (current
    control records the torques asked and the velocities and torques read), NaN in the
    rows of those that do not (position control records positions only)."""

    stamp_ns: IntArray
    t: FloatArray
    q: FloatArray
    qd: FloatArray
    effort: FloatArray

    def __len__(self) -> int:
        return len(self.t)


@dataclass(frozen=True)
class Planned:
    """One planned move: it starts at ``stamp_ns``; ``t (N,)`` s from its start,
    ``q (N, n)``, ``qd (N, n)`` (empty ``(N, 0)`` when not recorded)."""

    stamp_ns: int
    t: FloatArray
    q: FloatArray
    qd: FloatArray


@dataclass(frozen=True)
class Recorded:
    """What :func:`load` returns. ``robot``: the model's name; ``joints``: the joint
    names in order; ``start_ns``: the recording's first stamp; ``diagnostics``:
    ``(stamp_ns, [DiagnosticEntry, ...])`` in time order."""

    path: Path
    robot: str
    joints: tuple[str, ...]
    start_ns: int
    commanded: Samples
    measured: Samples
    trajectories: tuple[Planned, ...]
    diagnostics: tuple[tuple[int, tuple[msg.DiagnosticEntry, ...]], ...]
    urdf: str
    custom: dict[str, str]

    @property
    def n(self) -> int:
        return len(self.joints)

    @property
    def prismatic(self) -> tuple[bool, ...]:
        """Each joint's kind from the recording's URDF: True for a length (m), False for
        an angle (rad); :class:`RecordingError` when the URDF does not describe one."""
        kinds = _joint_kinds(self.urdf)
        missing = [name for name in self.joints if name not in kinds]
        if missing:
            raise RecordingError(f"{self.path}: its URDF ({msg.DESCRIPTION}) does not "
                                 f"describe joint {missing[0]!r}: whether it is an angle "
                                 "or a length is unknown")
        return tuple(kinds[name] == "prismatic" for name in self.joints)


def is_closed(path: Path) -> bool:
    """``path`` is a closed recording: a rosbag2 directory with its ``metadata.yaml``
    (written when a recording closes)."""
    return path.is_dir() and (path / "metadata.yaml").is_file()


def load(path: str | Path) -> Recorded:
    """Read the recording in directory ``path``; :class:`RecordingError` naming the path
    when it is no rosbag2 directory, cannot be read or mixes joint lists."""
    path = Path(path)
    if not path.is_dir():
        raise RecordingError(f"{path}: no such recording directory")
    if not is_closed(path):
        raise RecordingError(f"{path}: no metadata.yaml: not a rosbag2 directory, or a "
                             "recording that was never closed")
    try:
        with Reader(path) as reader:
            # the directory's metadata.yaml, as rosbags' directory storage parsed it
            custom = dict(getattr(getattr(reader.storage, "metadata", None), "custom", None)
                          or {})
            by_topic = _messages(reader)
    except (ReaderError, OSError, KeyError, ValueError) as exc:
        raise RecordingError(f"{path}: cannot read the recording: {exc}") from exc
    return _recorded(path, custom, by_topic)


def _joint_kinds(urdf: str) -> dict[str, str]:
    """``{joint name: URDF type}`` of a URDF text (none when it is empty or not XML)."""
    try:
        root = ElementTree.fromstring(urdf)
    except ElementTree.ParseError:
        return {}
    return {j.get("name", ""): j.get("type", "") for j in root.iter("joint")}


def _messages(reader: Reader) -> dict[str, list[tuple[int, Any]]]:
    # /tf is left unread: nothing here returns it, and it is the bulk of a recording
    wanted = [c for c in reader.connections if msg.TOPICS.get(c.topic) == c.msgtype
              and c.topic != msg.TF]
    out: dict[str, list[tuple[int, Any]]] = {topic: [] for topic in msg.TOPICS}
    for conn, log_ns, raw in reader.messages(connections=wanted):
        out[conn.topic].append((log_ns, msg.deserialize(raw, conn.msgtype)))
    return out


def _recorded(path: Path, custom: dict[str, str],
              by_topic: dict[str, list[tuple[int, Any]]]) -> Recorded:
    states = by_topic[msg.JOINT_STATES] + by_topic[msg.COMMANDED]
    joints = tuple(custom["armlab.joints"].split(",")) if custom.get("armlab.joints") else (
        tuple(states[0][1].name) if states else ())
    stamps = [ns for items in by_topic.values() for ns, _ in items]
    start = min(stamps) if stamps else 0
    descriptions = by_topic[msg.DESCRIPTION]
    return Recorded(
        path=path, robot=custom.get("armlab.robot", ""), joints=joints, start_ns=start,
        commanded=_samples(path, msg.COMMANDED, by_topic[msg.COMMANDED], joints, start),
        measured=_samples(path, msg.JOINT_STATES, by_topic[msg.JOINT_STATES], joints, start),
        trajectories=tuple(_planned(path, m, joints) for _, m in by_topic[msg.TRAJECTORY]),
        diagnostics=tuple((msg.stamp_ns(m.header.stamp), tuple(_entries(m)))
                          for _, m in by_topic[msg.DIAGNOSTICS]),
        urdf=descriptions[-1][1].data if descriptions else "", custom=custom)


def _samples(path: Path, topic: str, items: list[tuple[int, Any]], joints: tuple[str, ...],
             start: int) -> Samples:
    n = len(joints)
    stamp = np.empty(len(items), dtype=np.int64)
    q, qd, effort = (np.full((len(items), n), np.nan) for _ in range(3))
    for k, (_, m) in enumerate(items):
        if tuple(m.name) != joints or len(m.position) != n:
            raise RecordingError(f"{path}: {topic} message {k} names joints {list(m.name)}, "
                                 f"not the recording's {list(joints)}")
        stamp[k] = msg.stamp_ns(m.header.stamp)
        q[k] = m.position
        for field, rows in (("velocity", qd), ("effort", effort)):
            values = getattr(m, field)
            if len(values) == n:
                rows[k] = values
            elif len(values):
                raise RecordingError(f"{path}: {topic} message {k} has {len(values)} "
                                     f"{field} values for {n} joints")
    order = np.argsort(stamp, kind="stable")
    return Samples(stamp_ns=stamp[order], t=(stamp[order] - start) / 1e9, q=q[order],
                   qd=qd[order], effort=effort[order])


def _planned(path: Path, m: Any, joints: tuple[str, ...]) -> Planned:
    try:
        t, q, qd = point_positions(m, joints, owner="the recording",
                                   source=f"{path}: {msg.TRAJECTORY}")
    except InputError as exc:
        raise RecordingError(str(exc)) from None
    return Planned(stamp_ns=msg.stamp_ns(m.header.stamp), t=t, q=q,
                   qd=np.zeros((len(t), 0)) if qd is None else qd)


def _entries(m: Any) -> list[msg.DiagnosticEntry]:
    return [msg.DiagnosticEntry(s.name, s.hardware_id, int(s.level), s.message,
                                {kv.key: kv.value for kv in s.values}) for s in m.status]

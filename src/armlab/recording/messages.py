"""armlab's data as ROS 2 messages, and their CDR bytes (what a rosbag2 holds).

The message classes and their serialisers are rosbags' typestore for ROS 2 Kilted
(:data:`TYPESTORE`); the definitions are ROS 2's own, so ``ros2 bag``, Foxglove and a
ROS 2 node read what is written here. Everything in SI: rad and m for joints, m for
translations, nanoseconds since the Unix epoch for stamps.

Topics (:data:`TOPICS`, the one place their names and types are written):

- ``/joint_states``: the measured joints (``sensor_msgs/msg/JointState``), names as the
  model's joints;
- ``/joint_states/commanded``: the goals the driver sent (same type);
- ``/tf`` (``tf2_msgs/msg/TFMessage``): one transform per DH row and the tool, from
  armlab's forward kinematics. A row's child frame is the URDF link that row's joint
  moves (``<joint>_link``), its parent the previous link (``base_link`` first), and the
  tool's parent is the last link: the frames ``robot_state_publisher`` would publish from
  the URDF below, so a URDF viewer draws the arm where armlab computes it. DH frame i is
  link frame i times the row's constant ``RotZ(θc)·TransX(a)·RotX(α)``
  (:func:`armlab.dynamics.urdf.dh_to_link`);
- ``/robot_description`` (``std_msgs/msg/String``): the URDF, offered transient-local
  (latched: a late subscriber still gets it);
- ``/diagnostics`` (``diagnostic_msgs/msg/DiagnosticArray``): one status per device;
- ``/planned_trajectory`` (``trajectory_msgs/msg/JointTrajectory``): each move's plan.
"""

from __future__ import annotations

import functools
import struct
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from rosbags.typesys import Stores, get_typestore

from armlab.dynamics.urdf import dh_to_link, link_names
from armlab.robot import Robot
from armlab.spatial import invert_transform, quaternion_from_matrix

__all__ = [
    "COMMANDED",
    "DESCRIPTION",
    "DIAGNOSTICS",
    "JOINT_STATES",
    "TF",
    "TOPICS",
    "TRAJECTORY",
    "TYPESTORE",
    "DiagnosticEntry",
    "JointStates",
    "Level",
    "TfBuilder",
    "deserialize",
    "diagnostic_array",
    "joint_state",
    "joint_trajectory",
    "robot_description",
    "serialize",
    "stamp",
    "stamp_ns",
    "warm",
]

FloatArray = NDArray[np.float64]

TYPESTORE = get_typestore(Stores.ROS2_KILTED)
_T = TYPESTORE.types

JOINT_STATES = "/joint_states"
COMMANDED = "/joint_states/commanded"
TF = "/tf"
DESCRIPTION = "/robot_description"
DIAGNOSTICS = "/diagnostics"
TRAJECTORY = "/planned_trajectory"

#: topic → message type, in the order a recording opens them
TOPICS: dict[str, str] = {
    DESCRIPTION: "std_msgs/msg/String",
    JOINT_STATES: "sensor_msgs/msg/JointState",
    COMMANDED: "sensor_msgs/msg/JointState",
    TF: "tf2_msgs/msg/TFMessage",
    DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray",
    TRAJECTORY: "trajectory_msgs/msg/JointTrajectory",
}

_EMPTY = np.zeros(0)
_NS = 1_000_000_000


def stamp(ns: int) -> Any:
    """``builtin_interfaces/msg/Time`` of ``ns`` nanoseconds since the epoch."""
    sec, nanosec = divmod(int(ns), _NS)
    return _T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)


def stamp_ns(time: Any) -> int:
    """Nanoseconds of a ``Time`` (or the ``header.stamp`` of a message)."""
    return int(time.sec) * _NS + int(time.nanosec)


def _header(ns: int, frame: str = "") -> Any:
    return _T["std_msgs/msg/Header"](stamp=stamp(ns), frame_id=frame)


def _duration(seconds: float) -> Any:
    sec, nanosec = divmod(round(seconds * _NS), _NS)
    return _T["builtin_interfaces/msg/Duration"](sec=sec, nanosec=nanosec)


def _row(values: ArrayLike | None) -> FloatArray:
    return _EMPTY if values is None else np.ascontiguousarray(values, dtype=np.float64)


def joint_state(ns: int, names: Sequence[str], position: ArrayLike,
                velocity: ArrayLike | None = None, effort: ArrayLike | None = None) -> Any:
    """``sensor_msgs/msg/JointState`` at ``ns``: ``position (n,)`` in rad/m, optional
    velocity (rad/s, m/s) and effort (N·m, N); an omitted one is empty, as ROS allows."""
    return _T["sensor_msgs/msg/JointState"](
        header=_header(ns), name=list(names), position=_row(position),
        velocity=_row(velocity), effort=_row(effort))


def robot_description(urdf: str) -> Any:
    """``std_msgs/msg/String`` holding the URDF text."""
    return _T["std_msgs/msg/String"](data=urdf)


class TfBuilder:
    """``/tf`` messages of one robot: :meth:`message` (a new message at ``q (n,)``) and
    :meth:`cdr` (the bytes of a batch of them: the recorder's fast path, equal to
    ``serialize(message(...))``, tested).

    The link frames are the DH frames of :meth:`Robot.fk` times each row's constant
    ``E_i⁻¹``; each transform is the child link in its parent's frame.
    """

    def __init__(self, robot: Robot):
        self.robot = robot
        names = link_names(robot.model)
        self.parents, self.children = list(names[:-1]), list(names[1:])
        self._to_link = dh_to_link(robot.model)
        self._template = _Template(self.message(0, robot.home), _fill_tf,
                                   "iIddddddd" * (robot.n + 1))

    def link_frames(self, q: ArrayLike) -> FloatArray:
        """``(..., n + 2, 4, 4)``: ``T_world_link`` of base_link, each row's link, the tool."""
        frames = self.robot.fk(q, frames=True)
        out = frames.copy()
        out[..., 0, :, :] = np.eye(4)         # base_link is armlab's world frame
        out[..., 1:-1, :, :] = frames[..., 1:-1, :, :] @ self._to_link
        return out

    def relative(self, q: ArrayLike) -> FloatArray:
        """``(..., n + 1, 4, 4)``: each child link in its parent link's frame."""
        L = self.link_frames(q)
        return invert_transform(L[..., :-1, :, :]) @ L[..., 1:, :, :]

    def _values(self, q: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """``(..., n + 1, 3)`` translations and ``(..., n + 1, 4)`` quaternions (x, y, z,
        w) of each child link in its parent's frame."""
        T = self.relative(q)
        return T[..., :3, 3], quaternion_from_matrix(T[..., :3, :3])

    def message(self, ns: int, q: ArrayLike) -> Any:
        """``tf2_msgs/msg/TFMessage`` of the arm at ``q (n,)``, stamped ``ns``."""
        p, quat = (v.tolist() for v in self._values(q))
        V, Q = _T["geometry_msgs/msg/Vector3"], _T["geometry_msgs/msg/Quaternion"]
        TS, Tr = _T["geometry_msgs/msg/TransformStamped"], _T["geometry_msgs/msg/Transform"]
        return _T["tf2_msgs/msg/TFMessage"](transforms=[
            TS(header=_header(ns, parent), child_frame_id=child,
               transform=Tr(translation=V(x=xyz[0], y=xyz[1], z=xyz[2]),
                            rotation=Q(x=xyzw[0], y=xyzw[1], z=xyzw[2], w=xyzw[3])))
            for parent, child, xyz, xyzw in zip(self.parents, self.children, p, quat,
                                                strict=True)])

    def cdr(self, stamps: Sequence[int], q: ArrayLike) -> list[bytes]:
        """``[serialize(self.message(ns, q_k)) ...]`` for ``q (N, n)`` stamped
        ``stamps (N,)``, faster: the frames of all N in one batch, the numbers written
        into the message's bytes in place (:class:`_Template`)."""
        P, QUAT = self._values(np.asarray(q, dtype=np.float64))
        rows = np.concatenate([P, QUAT], axis=-1).tolist()       # (N, n + 1, 7)
        out = []
        for ns, row in zip(stamps, rows, strict=True):
            sec, nanosec = divmod(int(ns), _NS)
            out.append(self._template.fill(
                [v for values in row for v in (sec, nanosec, *values)]))
        return out


def _fill_tf(message: Any, values: Sequence[Any]) -> None:
    """Set a TFMessage's stamps and numbers from ``values``, 9 a transform: sec,
    nanosec, x, y, z of the translation, x, y, z, w of the rotation."""
    for k, ts in enumerate(message.transforms):
        v = values[9 * k:9 * k + 9]
        ts.header.stamp.sec, ts.header.stamp.nanosec = v[0], v[1]
        t, r = ts.transform.translation, ts.transform.rotation
        t.x, t.y, t.z, r.x, r.y, r.z, r.w = v[2:]


class JointStates:
    """Joint states of fixed ``names`` as bytes: :meth:`cdr` writes the stamp and the
    positions (with ``velocity``, also the velocities; with ``effort``, the efforts) into
    the message's bytes in place (the recorder's fast path, equal to
    ``serialize(joint_state(ns, names, q, ...))``, tested)."""

    def __init__(self, names: Sequence[str], *, velocity: bool = False,
                 effort: bool = False):
        n = self._n = len(names)
        self._fields = ("position", *(("velocity",) if velocity else ()),
                        *(("effort",) if effort else ()))
        zero = np.zeros(n)
        self._template = _Template(
            joint_state(0, names, zero, zero if velocity else None, zero if effort else None),
            lambda m, values: _fill_state(m, values, self._fields, n),
            "iI" + "d" * (n * len(self._fields)))

    def cdr(self, ns: int, position: ArrayLike, velocity: ArrayLike | None = None,
            effort: ArrayLike | None = None) -> bytes:
        """The message at ``ns``; ``velocity`` and ``effort`` are given exactly when this
        builder was made with them."""
        sec, nanosec = divmod(int(ns), _NS)
        values = [sec, nanosec, *np.asarray(position, dtype=float).tolist()]
        for name, row in (("velocity", velocity), ("effort", effort)):
            if (row is not None) != (name in self._fields):
                raise ValueError(f"JointStates: {name} given to a builder made without it"
                                 if row is not None else
                                 f"JointStates: no {name} for a builder made with it")
            if row is not None:
                values += np.asarray(row, dtype=float).tolist()
        return self._template.fill(values)


def _fill_state(message: Any, values: Sequence[Any], fields: Sequence[str], n: int) -> None:
    message.header.stamp.sec, message.header.stamp.nanosec = values[0], values[1]
    for k, name in enumerate(fields):
        setattr(message, name, np.array(values[2 + k * n:2 + (k + 1) * n], dtype=np.float64))


class _Template:
    """The CDR bytes of one message whose strings and array lengths never change, with
    its numbers written in place: one ``struct`` call instead of rosbags' serialiser.

    Where each number goes is found, not computed: rosbags serialises the message once
    with a distinct sentinel in every number (``fill(message, values)`` puts ``values``,
    of struct ``formats``, into it), and each sentinel's bytes are found exactly once in
    the result, in order. So the layout is rosbags', and a test holds :meth:`fill` to
    ``serialize`` for random values."""

    def __init__(self, message: Any, fill: Callable[[Any, Sequence[Any]], None],
                 formats: str):
        sentinels = [0x3A5C0000 + k if f in "iI" else 1.2345678901234567e-200 * (k + 2)
                     for k, f in enumerate(formats)]
        fill(message, sentinels)
        data = serialize(message)
        order = "<" if data[1] == 1 else ">"       # the encapsulation header's byte order
        offsets = []
        for f, value in zip(formats, sentinels, strict=True):
            packed = struct.pack(order + f, value)
            at = data.find(packed)
            if at < 0 or data.find(packed, at + 1) >= 0:
                raise AssertionError(f"{message.__msgtype__}: sentinel {value!r} found "
                                     f"{data.count(packed)} times")     # pragma: no cover
            offsets.append(at)
        if offsets != sorted(offsets):
            raise AssertionError(f"{message.__msgtype__}: fields out of order")  # pragma: no cover
        # runs of adjacent numbers, one struct each (a pad byte would overwrite a string)
        self._runs: list[tuple[int, struct.Struct, int, int]] = []
        first, end = 0, offsets[0]
        for k, (f, at) in enumerate(zip(formats, offsets, strict=True)):
            if at != end:
                self._runs.append(self._run(order, formats, offsets, first, k))
                first = k
            end = at + struct.calcsize(order + f)
        self._runs.append(self._run(order, formats, offsets, first, len(formats)))
        self._bytes = data

    @staticmethod
    def _run(order: str, formats: str, offsets: list[int], first: int, stop: int
             ) -> tuple[int, struct.Struct, int, int]:
        return offsets[first], struct.Struct(order + formats[first:stop]), first, stop

    def fill(self, values: Sequence[Any]) -> bytes:
        """The message's bytes with ``values`` (in the ``formats``' order) in place."""
        out = bytearray(self._bytes)
        for at, packer, first, stop in self._runs:
            packer.pack_into(out, at, *values[first:stop])
        return bytes(out)


class Level:
    """``diagnostic_msgs/msg/DiagnosticStatus`` levels, as its definition gives them."""

    _STATUS: Any = _T["diagnostic_msgs/msg/DiagnosticStatus"]
    OK: int = _STATUS.OK
    WARN: int = _STATUS.WARN
    ERROR: int = _STATUS.ERROR
    STALE: int = _STATUS.STALE


@dataclass(frozen=True)
class DiagnosticEntry:
    """One device's condition: ``name`` (e.g. ``"theta1 (ID 1)"``), ``hardware_id``,
    ``level`` (:class:`Level`), a one-line ``message`` and named ``values`` (strings, as
    ``diagnostic_msgs/KeyValue`` holds them)."""

    name: str
    hardware_id: str
    level: int
    message: str
    values: Mapping[str, str] = field(default_factory=dict)


def diagnostic_array(ns: int, entries: Sequence[DiagnosticEntry]) -> Any:
    """``diagnostic_msgs/msg/DiagnosticArray`` of ``entries`` at ``ns``."""
    KV, Status = _T["diagnostic_msgs/msg/KeyValue"], _T["diagnostic_msgs/msg/DiagnosticStatus"]
    return _T["diagnostic_msgs/msg/DiagnosticArray"](header=_header(ns), status=[
        Status(level=int(e.level), name=e.name, message=e.message, hardware_id=e.hardware_id,
               values=[KV(key=k, value=v) for k, v in e.values.items()]) for e in entries])


def joint_trajectory(ns: int, names: Sequence[str], t: ArrayLike, q: ArrayLike,
                     qd: ArrayLike | None = None) -> Any:
    """``trajectory_msgs/msg/JointTrajectory`` stamped ``ns`` (its start): ``t (N,)`` s
    from the start, ``q (N, n)`` and optional ``qd (N, n)``."""
    Point = _T["trajectory_msgs/msg/JointTrajectoryPoint"]
    t_arr, q_arr = np.asarray(t, dtype=float), np.asarray(q, dtype=float)
    qd_arr = None if qd is None else np.asarray(qd, dtype=float)
    points = [Point(positions=np.ascontiguousarray(q_arr[k]),
                    velocities=_EMPTY if qd_arr is None else np.ascontiguousarray(qd_arr[k]),
                    accelerations=_EMPTY, effort=_EMPTY,
                    time_from_start=_duration(float(t_arr[k] - t_arr[0])))
              for k in range(len(t_arr))]
    return _T["trajectory_msgs/msg/JointTrajectory"](header=_header(ns),
                                                      joint_names=list(names), points=points)


@functools.cache
def warm() -> None:
    """Serialise one message of every topic's type but ``/tf`` (:class:`TfBuilder` does
    its own) once: rosbags generates each type's serialiser on first use (tens of ms),
    which must not happen inside a streaming tick."""
    names, q = ["a"], np.zeros(1)
    for message in (joint_state(0, names, q), robot_description(""),
                    diagnostic_array(0, [DiagnosticEntry("a", "a", Level.OK, "OK", {"k": "v"})]),
                    joint_trajectory(0, names, [0.0], [q], [q])):
        serialize(message)


def serialize(message: Any) -> bytes:
    """The CDR bytes of ``message`` (little-endian, with its encapsulation header)."""
    return bytes(TYPESTORE.serialize_cdr(message, message.__msgtype__))


def deserialize(data: bytes | memoryview, msgtype: str) -> Any:
    """A message of type ``msgtype`` from its CDR bytes."""
    return TYPESTORE.deserialize_cdr(data, msgtype)

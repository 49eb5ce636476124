"""A recording being made: a rosbag2 directory (MCAP storage) that ``ros2 bag`` opens.

``Recording(path, robot)`` creates ``path`` (it must not exist: a recording never
overwrites one), writes the URDF (with the links' shapes as visuals, so a viewer such as
Foxglove draws the arm) on ``/robot_description`` and then takes what the driver
sends and reads: :meth:`~Recording.commanded` and :meth:`~Recording.measured` joints (the
measured ones with their ``/tf``, computed and written :data:`TF_BATCH` readings at a time,
each with its own stamp), :meth:`~Recording.diagnostics`, planned
:meth:`~Recording.trajectory`\\ s. :meth:`~Recording.close` writes the MCAP summary and
``metadata.yaml``. The topics and messages are :mod:`armlab.recording.messages`'.

Stamps are nanoseconds since the Unix epoch: ``epoch_ns`` (default: the wall clock when
the recording starts) plus the time the ``clock`` (the arm's, simulated or real) has run
since then, so a recording on the simulated clock is exact and reproducible. Each
message is logged at its stamp.

A full disk does not corrupt what was recorded: the free space is checked before the
recording starts and after every :data:`CHECK_BYTES` written; below ``reserve`` bytes
the recording stops and closes (the summary and metadata fit in the reserve), and
:attr:`Recording.error` says why. A write that fails all the same (the disk filled
faster) stops it the same way. The recording never raises from the calls the driver makes
as it streams: the driver looks at :attr:`~Recording.error` between samples and decides
(it stops the move and holds the arm).

The directory's ``metadata.yaml`` carries in ``custom_data`` the robot (``armlab.robot``),
its joints in order (``armlab.joints``, comma-separated) and armlab's version, which
:func:`armlab.recording.load` and ``armlab replay`` check.
"""

from __future__ import annotations

import shutil
import threading
import time
from collections.abc import Callable, Sequence
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability
from rosbags.interfaces import QosTime as _QosTime
from rosbags.rosbag2 import StoragePlugin, Writer, WriterError

from armlab.recording import messages as msg
from armlab.recording.errors import RecordingError
from armlab.robot import Robot

__all__ = ["CHECK_BYTES", "RESERVE", "TF_BATCH", "Recording", "check_destination"]

FloatArray = NDArray[np.float64]

#: free bytes below which a recording stops and closes (its summary needs far less)
RESERVE = 16 * 1024 * 1024
#: message bytes written between two checks of the free space
CHECK_BYTES = 1024 * 1024
#: readings whose /tf is computed and written together (they keep their own stamps)
TF_BATCH = 16

_FOREVER = _QosTime(sec=2_147_483_647, nsec=4_294_967_295)   # rmw's "infinite"
#: a latched topic: a late subscriber (``ros2 bag play``) still gets the last message
LATCHED = Qos(QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE,
              QosDurability.TRANSIENT_LOCAL, _FOREVER, _FOREVER, QosLiveliness.AUTOMATIC,
              _FOREVER, False)


def _armlab_version() -> str:
    try:
        return version("armlab")
    except PackageNotFoundError:     # pragma: no cover - running from a bare checkout
        return "unknown"


class Recording:
    """A rosbag2 directory being written; not thread-safe except its lock-guarded writes.

    ``clock``: the time source of the stamps (s, any origin; the arm's clock);
    ``epoch_ns``: the stamp of ``clock()``'s value now (default: the wall clock);
    ``reserve``: free bytes below which it stops; ``free_space(path) -> bytes``: how it
    asks (default :func:`shutil.disk_usage`; a test gives its own).
    """

    def __init__(self, path: str | Path, robot: Robot, *,
                 clock: Callable[[], float] = time.monotonic, epoch_ns: int | None = None,
                 reserve: int = RESERVE, free_space: Callable[[Path], int] | None = None):
        self.path = Path(path)
        self.robot = robot
        self.names = tuple(j.name for j in robot.joints)
        self._clock = clock
        self._t0 = clock()
        self.epoch_ns = time.time_ns() if epoch_ns is None else int(epoch_ns)
        self.reserve = int(reserve)
        self._free = free_space or (lambda p: shutil.disk_usage(p).free)
        #: why the recording stopped early (a RecordingError), or None
        self.error: RecordingError | None = None
        self.counts: dict[str, int] = dict.fromkeys(msg.TOPICS, 0)
        self.closed = False
        self._lock = threading.Lock()
        self._since_check = 0
        msg.warm()
        self._tf = msg.TfBuilder(robot)
        self._pending_tf: list[tuple[int, FloatArray]] = []
        # joint-state builders by the fields they carry beyond the positions (velocity,
        # effort), all made now (0.2 ms), none inside a tick
        self._states = {(v, e): msg.JointStates(self.names, velocity=v, effort=e)
                        for v in (False, True) for e in (False, True)}
        self._writer, self._conn = self._open()
        self._write(msg.DESCRIPTION, self.stamp(),
                    msg.serialize(msg.robot_description(robot.to_urdf(visuals=True))))

    # --- opening ----------------------------------------------------------------------
    def _open(self) -> tuple[Writer, dict[str, Any]]:
        check_destination(self.path)
        self._check_space(_existing_parent(self.path), before=True)
        writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        for key, value in (("armlab.robot", self.robot.name),
                           ("armlab.joints", ",".join(self.names)),
                           ("armlab.version", _armlab_version())):
            writer.set_custom_data(key, value)
        try:
            writer.open()
        except (OSError, WriterError) as exc:
            raise RecordingError(f"{self.path}: cannot create the recording: "
                                 f"{getattr(exc, 'strerror', None) or exc}") from exc
        conn = {topic: writer.add_connection(topic, msgtype, typestore=msg.TYPESTORE,
                                             offered_qos_profiles=(
                                                 [LATCHED] if topic == msg.DESCRIPTION
                                                 else []))
                for topic, msgtype in msg.TOPICS.items()}
        return writer, conn

    def _check_space(self, where: Path, before: bool = False) -> None:
        try:
            free = int(self._free(where))
        except OSError as exc:
            raise RecordingError(f"{self.path}: cannot tell the free space: "
                                 f"{exc.strerror or exc}") from exc
        if free < self.reserve:
            what = "cannot start" if before else "stopped"
            raise RecordingError(
                f"{self.path}: the disk is nearly full ({free / 2**20:.1f} MiB free, "
                f"{self.reserve / 2**20:.1f} MiB kept in reserve): the recording {what}")

    # --- time -------------------------------------------------------------------------
    def stamp(self, t: float | None = None) -> int:
        """The stamp (ns since the epoch) of clock time ``t`` (default: now)."""
        now = self._clock() if t is None else t
        return self.epoch_ns + round((now - self._t0) * 1e9)

    # --- what the driver records ------------------------------------------------------
    def commanded(self, t: float, q: ArrayLike, effort: ArrayLike | None = None) -> None:
        """The goals ``q (n,)`` (rad, m) sent at clock time ``t``; ``effort (n,)``: the
        torques (N·m, N) asked of the joints with them (current control)."""
        ns = self.stamp(t)
        self._write(msg.COMMANDED, ns, self._state_bytes(ns, q, None, effort))

    def measured(self, t: float, q: ArrayLike, velocity: ArrayLike | None = None,
                 effort: ArrayLike | None = None) -> None:
        """The joints ``q (n,)`` read at clock time ``t`` (NaN: a joint not read), with
        their ``velocity`` and ``effort (n,)`` where those were read too (current
        control), and the frames there (skipped when a joint is unread)."""
        ns = self.stamp(t)
        q_arr = np.asarray(q, dtype=np.float64)
        self._write(msg.JOINT_STATES, ns, self._state_bytes(ns, q_arr, velocity, effort))
        if not np.isnan(q_arr).any():
            self._pending_tf.append((ns, q_arr.copy()))
            if len(self._pending_tf) >= TF_BATCH:
                self._flush_tf()

    def _state_bytes(self, ns: int, q: ArrayLike, velocity: ArrayLike | None,
                     effort: ArrayLike | None) -> bytes:
        builder = self._states[velocity is not None, effort is not None]
        return builder.cdr(ns, q, velocity, effort)

    def _flush_tf(self) -> None:
        """Write the frames of the readings waiting (one batch: the FK and the rotations
        of up to :data:`TF_BATCH` readings cost about what one does)."""
        if not self._pending_tf:
            return
        stamps = [ns for ns, _ in self._pending_tf]
        blobs = self._tf.cdr(stamps, np.array([q for _, q in self._pending_tf]))
        self._pending_tf.clear()
        for ns, data in zip(stamps, blobs, strict=True):
            self._write(msg.TF, ns, data)

    def diagnostics(self, t: float, entries: Sequence[msg.DiagnosticEntry]) -> None:
        """Every device's condition read at clock time ``t``."""
        ns = self.stamp(t)
        self._write(msg.DIAGNOSTICS, ns, msg.serialize(msg.diagnostic_array(ns, entries)))

    def trajectory(self, t: float, times: ArrayLike, q: ArrayLike,
                   qd: ArrayLike | None = None) -> None:
        """A move planned to start at clock time ``t``: samples ``times (N,)`` s,
        ``q (N, n)`` and optional ``qd (N, n)``."""
        ns = self.stamp(t)
        self._write(msg.TRAJECTORY, ns,
                    msg.serialize(msg.joint_trajectory(ns, self.names, times, q, qd)))

    def _write(self, topic: str, ns: int, data: bytes) -> None:
        with self._lock:
            if self.closed or self.error is not None:
                return
            try:
                self._writer.write(self._conn[topic], ns, data)
                self.counts[topic] += 1
                self._since_check += len(data)
                if self._since_check >= CHECK_BYTES:
                    self._since_check = 0
                    self._check_space(self.path)
            except RecordingError as exc:
                self._stop(exc)
                return
            except OSError as exc:
                self._stop(RecordingError(f"{self.path}: cannot write: "
                                          f"{exc.strerror or exc}; the recording stopped"))

    def _stop(self, error: RecordingError) -> None:
        """Stop early: keep the error, close what was written (called under the lock)."""
        self.error = error
        self._close_writer()

    # --- closing ----------------------------------------------------------------------
    def close(self) -> None:
        """Write the frames still waiting, the summary and ``metadata.yaml``; idempotent."""
        self._flush_tf()
        with self._lock:
            self._close_writer()

    def _close_writer(self) -> None:
        if self.closed:
            return
        self.closed = True
        try:
            self._writer.close()
        except (OSError, WriterError) as exc:
            self._writer.abort()
            if self.error is None:
                self.error = RecordingError(f"{self.path}: cannot finish the recording: "
                                            f"{getattr(exc, 'strerror', None) or exc}")

    def summary(self) -> str:
        """One line: where, how many messages of each kind, and any early stop."""
        kinds = ", ".join(f"{n} {topic}" for topic, n in self.counts.items() if n)
        text = f"recorded {self.path}: {kinds}"
        return text if self.error is None else f"{text}; {self.error}"

    def __enter__(self) -> Recording:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def check_destination(path: str | Path) -> None:
    """A recording can be made in ``path``: it does not exist (not even as a dangling
    link) and the nearest directory above it is one; else :class:`RecordingError`. A
    command checks this before it connects to an arm, so a bad path sends nothing."""
    path = Path(path)
    if path.exists() or path.is_symlink():
        raise RecordingError(f"{path}: already exists; a recording never overwrites one "
                             "(choose a new directory)")
    _existing_parent(path)


def _existing_parent(path: Path) -> Path:
    """The nearest directory of ``path`` that exists (where its bytes will go)."""
    for parent in path.absolute().parents:
        if parent.is_dir():
            return parent
        if parent.exists():
            raise RecordingError(f"{path}: {parent} is a file, not a directory")
    raise RecordingError(f"{path}: no existing directory above it")     # pragma: no cover

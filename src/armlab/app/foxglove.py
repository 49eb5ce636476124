"""The live view in Foxglove: an arm's measured joints served over Foxglove's websocket.

:class:`LiveView` starts a Foxglove server (``foxglove-sdk``, the optional extra
``pip install 'armlab[foxglove]'``; without it an :class:`~armlab.errors.InputError`
names the extra) on 127.0.0.1, subprotocol ``foxglove.sdk.v1``, and advertises three
channels, each as its ROS 2 message type (schema encoding ``ros2msg``, the definition
rosbags' typestore writes) with CDR messages, the same bytes a rosbag2 holds
(:mod:`armlab.recording.messages` builds them):

- ``/joint_states`` (``sensor_msgs/msg/JointState``): the measured joints, names as the
  model's, rad and m;
- ``/tf`` (``tf2_msgs/msg/TFMessage``): every URDF link in its parent's frame, from
  armlab's forward kinematics;
- ``/robot_description`` (``std_msgs/msg/String``): the URDF with the link shapes as
  visuals (:func:`armlab.dynamics.to_urdf` ``visuals=True``: Foxglove's 3D panel draws a
  URDF's geometry and shows nothing for a link without it), sent to every client as it
  subscribes (latched), and again to all when the arm changes.

Foxglove's 3D panel then shows the moving arm: its URDF layer reads the description
from the topic and poses the links by ``/tf``. Stamps are the wall clock (ns since the
epoch), as a live source has them. A joint the arm could not read (NaN) is sent as NaN
in ``/joint_states``; ``/tf`` keeps that joint's last value read (the arm's home before
any), since a transform cannot be NaN.

Two feeds: :func:`watch` reads an :class:`~armlab.bus.Arm` at a rate, never writing to
it (``armlab foxglove``), :func:`follow_session` publishes a GUI session's measured arm as it
arrives (``armlab gui --foxglove``).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armlab import checks
from armlab.bus.watching import MAX_RATE, Watched, check_rate
from armlab.bus.watching import watch as watch_arm
from armlab.errors import InputError
from armlab.recording import messages as msg
from armlab.robot import Robot

if TYPE_CHECKING:
    from armlab.app.gui.session import Session
    from armlab.bus import Arm

__all__ = ["DEFAULT_PORT", "FOXGLOVE_EXTRA", "HOST", "MAX_RATE", "SUBPROTOCOL", "LiveView",
           "check_port", "check_rate", "follow_session", "import_foxglove", "watch"]

FloatArray = NDArray[np.float64]

#: what to install for the live view
FOXGLOVE_EXTRA = "pip install 'armlab[foxglove]'"
#: the websocket subprotocol the server speaks
SUBPROTOCOL = "foxglove.sdk.v1"
#: the address the server binds: this machine only
HOST = "127.0.0.1"
#: Foxglove's usual port for a live connection
DEFAULT_PORT = 8765
_TOPICS = (msg.JOINT_STATES, msg.TF, msg.DESCRIPTION)


def import_foxglove() -> Any:
    """The ``foxglove`` module (foxglove-sdk 0.30), or an InputError naming the extra."""
    try:
        import foxglove
        import foxglove.websocket
    except ImportError:
        raise InputError(f"the live view needs the Foxglove SDK: {FOXGLOVE_EXTRA}") from None
    return foxglove


def check_port(port: object, option: str = "port") -> int:
    """A server port: a whole number 0..65535 (0: any free port)."""
    value = checks.count(option, port, minimum=0)
    if value > 65535:
        raise InputError(f"{option} takes 0..65535 (0: any free port); got {value}")
    return value


class LiveView:
    """A Foxglove server showing one arm (see the module doc); :meth:`close` stops it.

    ``port``: 0..65535, 0 for any free port (:attr:`port` says which). One that cannot be
    bound (in use) is an InputError naming it. A context manager.
    """

    def __init__(self, robot: Robot, *, port: int = DEFAULT_PORT, name: str = "armlab"):
        port = check_port(port)
        fox = import_foxglove()
        self._lock = threading.Lock()
        self._context = fox.Context()
        self._channels = {topic: _channel(fox, self._context, topic) for topic in _TOPICS}
        self._set_robot(robot)
        try:
            self._server = fox.start_server(name=name, host=HOST, port=port,
                                            context=self._context,
                                            server_listener=_latch(fox, self))
        except RuntimeError as exc:     # the SDK's error: "Failed to bind port: ..."
            self._close_channels()
            raise InputError(f"cannot serve the live view on {HOST}:{port}: "
                             f"{str(exc).removeprefix('FoxgloveError: ')}") from None
        self.port: int = self._server.port
        self.published = 0      # JointState messages sent

    @property
    def url(self) -> str:
        """The websocket URL a Foxglove client opens."""
        return f"ws://{HOST}:{self.port}"

    def app_url(self) -> str | None:
        """The Foxglove app's address that opens this server (None once stopped)."""
        url: str | None = self._server.app_url()
        return url

    def set_robot(self, robot: Robot) -> None:
        """Show ``robot`` from now on: its URDF goes to every client."""
        self._set_robot(robot)
        self._channels[msg.DESCRIPTION].log(self.description)

    def _set_robot(self, robot: Robot) -> None:
        with self._lock:
            self.robot = robot
            self._tf = msg.TfBuilder(robot)
            self._states = msg.JointStates(robot.model.joint_names)
            self._last = np.array(robot.home, dtype=float)
            self.description = msg.serialize(msg.robot_description(
                robot.to_urdf(visuals=True)))

    def subscribed(self, topic: str) -> bool:
        """Whether a client subscribes to ``topic`` now."""
        return bool(self._channels[topic].has_sinks())

    def publish(self, q: ArrayLike, stamp_ns: int | None = None) -> None:
        """The arm measured at ``q (n,)`` (rad, m; NaN: not read), stamped ``stamp_ns``
        (default: now): one ``/joint_states`` and one ``/tf`` message, each built only
        when a client subscribes to it (:attr:`published` counts the readings sent)."""
        ns = time.time_ns() if stamp_ns is None else int(stamp_ns)
        states, tf = (self._channels[t] for t in (msg.JOINT_STATES, msg.TF))
        with self._lock:        # the builders refill one message object each
            q_arr = np.asarray(q, dtype=float)
            if q_arr.shape != (self.robot.n,):
                raise InputError(f"q: expected {self.robot.n} joint values of "
                                 f"{self.robot.name}, got shape {q_arr.shape}")
            read = ~np.isnan(q_arr)
            self._last[read] = q_arr[read]
            if states.has_sinks():
                states.log(self._states.cdr(ns, q_arr), log_time=ns)
            if tf.has_sinks():
                tf.log(self._tf.cdr([ns], self._last[None])[0], log_time=ns)
        self.published += 1

    def close(self) -> None:
        """Stop the server (its clients are disconnected) and close the channels."""
        self._server.stop()
        self._close_channels()

    def _close_channels(self) -> None:
        for channel in self._channels.values():
            channel.close()

    def __enter__(self) -> LiveView:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _channel(fox: Any, context: Any, topic: str) -> Any:
    """A CDR channel of ``topic``'s ROS 2 type, its schema the ros2msg definition."""
    msgtype = msg.TOPICS[topic]
    text, _ = msg.TYPESTORE.generate_msgdef(msgtype, ros_version=2)
    schema = fox.Schema(name=msgtype, encoding="ros2msg", data=text.encode())
    return fox.Channel(topic, schema=schema, message_encoding="cdr", context=context)


def _latch(fox: Any, view: LiveView) -> Any:
    """The server's listener: a client that subscribes to ``/robot_description`` is sent
    the URDF at once, to it alone (a live server keeps no history). The SDK's
    ``ServerListener`` answers every other callback with nothing."""

    class Latch(fox.websocket.ServerListener):  # type: ignore[misc]
        def on_subscribe(self, client: Any, channel: Any) -> None:
            if channel.topic == msg.DESCRIPTION:
                view._channels[msg.DESCRIPTION].log(view.description, sink_id=client.id)

    return Latch()


def watch(arm: Arm, view: LiveView, rate: float, stop: threading.Event) -> Watched:
    """Publish ``arm``'s joints on ``view``, read ``rate`` times a second on the arm's
    clock, until ``stop`` is set: :func:`armlab.bus.watching.watch`, which only reads
    (a read that fails is counted and the watch goes on)."""
    period = 1.0 / check_rate(rate)
    return watch_arm(arm, period, stop=stop, on_reading=lambda t, q: view.publish(q))


def follow_session(view: LiveView, session: Session) -> Callable[[], None]:
    """Publish ``session``'s measured arm on ``view`` each time it arrives, and the new
    arm when the session switches; returns the function that stops this.

    The session calls its listeners holding its lock, so the listener only leaves the
    latest reading (or arm) and a thread of this feed builds and sends the messages: a
    slow view never holds the GUI up, and a reading superseded before it is sent is
    dropped.
    """
    feed = _Feed(view)

    def on_change(what: str) -> None:
        if what == "robot":
            feed.post(robot=session.robot)
        elif what == "measured":
            q = session.measured
            if q is not None:
                feed.post(q=q)

    session.subscribe(on_change)

    def stop() -> None:
        session.unsubscribe(on_change)
        feed.close()

    return stop


class _Feed:
    """The latest reading and arm for a view, published on a thread of their own."""

    def __init__(self, view: LiveView):
        self._view = view
        self._lock = threading.Lock()
        self._ready = threading.Event()
        self._closed = False
        self._q: FloatArray | None = None
        self._robot: Robot | None = None
        self._thread = threading.Thread(target=self._run, name="armlab-foxglove",
                                        daemon=True)
        self._thread.start()

    def post(self, *, q: FloatArray | None = None, robot: Robot | None = None) -> None:
        with self._lock:
            if robot is not None:
                self._robot, self._q = robot, None      # a reading of the old arm: gone
            if q is not None:
                self._q = np.array(q, dtype=float)
        self._ready.set()

    def close(self) -> None:
        with self._lock:
            self._closed = True
            self._ready.set()
        self._thread.join()

    def _run(self) -> None:
        while True:
            self._ready.wait()
            # the flag is read under the lock, after the clear: a close that comes while
            # a reading is published sets the event again, so the next wait sees it
            with self._lock:
                self._ready.clear()
                if self._closed:
                    return
                robot, q, self._robot, self._q = self._robot, self._q, None, None
            if robot is not None:
                self._view.set_robot(robot)
            if q is not None and q.shape == (self._view.robot.n,):
                self._view.publish(q)

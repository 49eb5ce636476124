"""The live view in Foxglove (armlab.app.foxglove, ``armlab foxglove``, ``armlab gui
--foxglove``), through a loopback websocket client written from the protocol
(foxglove_testutils): the handshake, the advertised channels and their schemas, one
JointState and one TFMessage decoded with the advertised schemas, the URDF sent to each
client as it subscribes, bad input."""

from __future__ import annotations

import queue
import select
import signal
import socket
import subprocess
import sys
import threading
import time
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

pytest.importorskip("foxglove", reason="the live view needs the Foxglove SDK (armlab[foxglove])")
pytest.importorskip("websockets", reason="the test client speaks websocket")

import armlab
from armlab.app import cli
from armlab.app import foxglove as fox
from armlab.errors import InputError
from armlab_testutils import DEADLINE, STARTUP, stop_process
from foxglove_testutils import SUBPROTOCOL, Client

TOPICS = {"/joint_states": "sensor_msgs/msg/JointState", "/tf": "tf2_msgs/msg/TFMessage",
          "/robot_description": "std_msgs/msg/String"}


def subscribe(client: Client, view: fox.LiveView, *topics: str) -> None:
    """Subscribe and wait until the server has the subscriptions (a message published
    before that goes to nobody)."""
    client.subscribe(*topics)
    deadline = time.monotonic() + DEADLINE
    while not all(view.subscribed(t) for t in topics):
        assert time.monotonic() < deadline, f"no subscription to {topics} registered"
        time.sleep(0.001)


@pytest.fixture(scope="module")
def puma() -> armlab.Robot:
    return armlab.load_robot("puma")


@pytest.fixture
def view(puma: armlab.Robot) -> Iterator[fox.LiveView]:
    with fox.LiveView(puma, port=0) as v:
        yield v


def test_handshake_advertises_the_three_topics_as_ros2_cdr(view: fox.LiveView) -> None:
    assert view.url == f"ws://127.0.0.1:{view.port}" and view.port > 0
    with Client(view.url) as client:
        assert client.subprotocol == SUBPROTOCOL
        assert client.server_info["op"] == "serverInfo"
        client.wait_channels(*TOPICS)
        for topic, msgtype in TOPICS.items():
            channel = client.channels[topic]
            assert (channel["schemaName"], channel["encoding"],
                    channel["schemaEncoding"]) == (msgtype, "cdr", "ros2msg")


def test_joint_state_decodes_to_the_arm(view: fox.LiveView, puma: armlab.Robot) -> None:
    q = np.random.default_rng(3).uniform(puma.lower, puma.upper)
    stamp = 1_797_000_000_123_456_789
    with Client(view.url) as client:
        subscribe(client, view, "/joint_states")
        view.publish(q, stamp_ns=stamp)
        _, log_time, state = client.message("/joint_states")
    assert state.name == list(puma.model.joint_names)
    np.testing.assert_array_equal(state.position, q)
    assert (state.header.stamp.sec, state.header.stamp.nanosec) == divmod(stamp, 10**9)
    assert log_time == stamp


def _compose(transforms: list[Any]) -> dict[str, np.ndarray]:
    """World transforms of every child frame, chaining each parent's (base_link: I)."""
    world = {"base_link": np.eye(4)}
    for t in transforms:
        T = np.eye(4)
        r, p = t.transform.rotation, t.transform.translation
        T[:3, :3] = Rotation.from_quat([r.x, r.y, r.z, r.w]).as_matrix()
        T[:3, 3] = [p.x, p.y, p.z]
        world[t.child_frame_id] = world[t.header.frame_id] @ T
    return world


def test_tf_chains_the_urdf_links_to_armlab_fk(view: fox.LiveView, puma: armlab.Robot
                                               ) -> None:
    q = np.random.default_rng(4).uniform(puma.lower, puma.upper)
    with Client(view.url) as client:
        subscribe(client, view, "/tf")
        view.publish(q)
        _, _, tf = client.message("/tf")
    frames = [t.child_frame_id for t in tf.transforms]
    assert frames == [f"{j}_link" for j in puma.model.joint_names] + ["tool"]
    assert tf.transforms[0].header.frame_id == "base_link"
    world = _compose(tf.transforms)
    np.testing.assert_allclose(world["tool"], puma.fk(q), rtol=0, atol=1e-12)
    # each link frame sits on its joint's axis: the DH frame before it has it as z
    dh = puma.fk(q, frames=True)
    for i, joint in enumerate(puma.model.joint_names):
        origin = world[f"{joint}_link"][:3, 3] - dh[i][:3, 3]
        assert np.linalg.norm(np.cross(origin, dh[i][:3, 2])) < 1e-12


def test_a_joint_not_read_is_nan_in_joint_states_and_its_last_value_in_tf(
        view: fox.LiveView, puma: armlab.Robot) -> None:
    q = puma.home + 0.2
    with Client(view.url) as client:
        subscribe(client, view, "/joint_states", "/tf")
        view.publish(q)
        view.publish(np.where(np.arange(puma.n) == 2, np.nan, q - 0.1))
        states = [client.message("/joint_states")[2] for _ in range(2)]
        tfs = [client.message("/tf")[2] for _ in range(2)]
    assert np.isnan(states[1].position[2])
    expected = q - 0.1
    expected[2] = q[2]
    np.testing.assert_allclose(_compose(tfs[1].transforms)["tool"], puma.fk(expected),
                               rtol=0, atol=1e-12)


def _urdf_of(message: Any) -> ET.Element:
    return ET.fromstring(message.data)


def test_urdf_with_visuals_is_sent_to_each_client_as_it_subscribes(
        view: fox.LiveView, puma: armlab.Robot) -> None:
    with Client(view.url) as first:
        subscribe(first, view, "/robot_description", "/joint_states")
        topic, _, description = first.message()
        assert topic == "/robot_description"
        assert description.data == puma.to_urdf(visuals=True)
        assert _urdf_of(description).find("link/visual/geometry/cylinder") is not None
        with Client(view.url) as second:         # a late subscriber: latched
            second.subscribe("/robot_description")
            assert second.message("/robot_description")[2].data == description.data
        # the second's copy went to it alone: the first's next message is the reading
        view.publish(puma.home)
        assert first.message()[0] == "/joint_states"


def test_a_new_arm_goes_to_every_subscriber(view: fox.LiveView) -> None:
    scara = armlab.load_robot("scara")
    with Client(view.url) as client:
        subscribe(client, view, "/robot_description", "/joint_states")
        client.message("/robot_description")
        view.set_robot(scara)
        assert _urdf_of(client.message("/robot_description")[2]).get("name") == "scara"
        view.publish(scara.home)
        assert client.message("/joint_states")[2].name == list(scara.model.joint_names)


# -- bad input --------------------------------------------------------------------------

def test_a_port_in_use_is_an_input_error_naming_it(puma: armlab.Robot) -> None:
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        with pytest.raises(InputError, match=rf"cannot serve the live view on "
                                             rf"127\.0\.0\.1:{port}: .*in use"):
            fox.LiveView(puma, port=port)


@pytest.mark.parametrize("port", [-1, 65536, 1.5, "8765", True])
def test_a_bad_port_is_an_input_error(puma: armlab.Robot, port: Any) -> None:
    with pytest.raises(InputError, match="port"):
        fox.LiveView(puma, port=port)


@pytest.mark.parametrize("rate", [0.0, -1.0, float("nan"), 1e3, "25"])
def test_a_bad_rate_is_an_input_error(rate: Any) -> None:
    with pytest.raises(InputError, match="--rate"):
        fox.check_rate(rate, "--rate")


def test_a_reading_of_the_wrong_size_is_an_input_error(view: fox.LiveView) -> None:
    with pytest.raises(InputError, match="expected 6 joint values of puma, got shape"):
        view.publish([0.0, 0.0])
    assert view.published == 0


def test_without_the_sdk_the_error_names_the_extra(monkeypatch: pytest.MonkeyPatch,
                                                   capsys: pytest.CaptureFixture[str]
                                                   ) -> None:
    monkeypatch.setitem(sys.modules, "foxglove", None)     # import foxglove fails
    with pytest.raises(InputError, match=r"pip install 'armlab\[foxglove\]'"):
        fox.import_foxglove()
    for argv in (["foxglove", "puma"], ["gui", "--foxglove", "--no-browser"]):
        assert cli.main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "pip install 'armlab[foxglove]'" in err, err


@pytest.mark.slow
def test_cli_port_in_use_is_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    """``armlab gui --foxglove`` refuses before it opens the arm; ``armlab foxglove``
    after (a bad bus URL is found before any server starts), closing the arm again."""
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = str(busy.getsockname()[1])
        for argv in (["foxglove", "puma", "--port", port],
                     ["gui", "--no-browser", "--foxglove", "--foxglove-port", port]):
            assert cli.main(argv) == 2
            out, err = capsys.readouterr()
            assert err.count("\n") == 1 and f"127.0.0.1:{port}" in err, err
            assert out == ""


# -- the feeds --------------------------------------------------------------------------

class _FakeClock:
    def __init__(self) -> None:
        self.t = 100.0
        self.sleeps: list[float] = []

    def now(self) -> float:
        return self.t

    def sleep_until(self, t: float) -> None:
        self.sleeps.append(t)
        self.t = max(self.t, t)


class _FakeArm:
    """Joint readings from a list; the last one sets ``stop``."""

    recording = None

    def __init__(self, readings: list[np.ndarray], stop: threading.Event):
        self.clock = _FakeClock()
        self._readings, self._stop = list(readings), stop

    def joints(self) -> np.ndarray:
        q = self._readings.pop(0)
        if not self._readings:
            self._stop.set()
        return q


def test_watch_reads_at_the_rate_and_publishes_each_reading(view: fox.LiveView,
                                                            puma: armlab.Robot) -> None:
    readings = [puma.home + 0.01 * k for k in range(4)]
    stop = threading.Event()
    arm = _FakeArm(readings, stop)
    with Client(view.url) as client:
        subscribe(client, view, "/joint_states")
        watched = fox.watch(arm, view, 20.0, stop)      # type: ignore[arg-type]
        assert (watched.readings, watched.missed) == (4, 0)
        got = [client.message("/joint_states")[2].position for _ in readings]
    np.testing.assert_array_equal(got, readings)
    np.testing.assert_allclose(arm.clock.sleeps, 100.0 + 0.05 * np.arange(1, 5),
                               rtol=0, atol=1e-12)


def _wait_measured(session: Any, robot: str) -> None:
    deadline = time.monotonic() + STARTUP       # the physics' kernels may compile first
    while session.measured is None or session.robot.name != robot:
        assert time.monotonic() < deadline, f"the session read no joints of {robot}"
        time.sleep(0.005)


@pytest.mark.slow
def test_gui_session_publishes_its_measured_arm_and_a_new_one(puma: armlab.Robot) -> None:
    from armlab.app.gui.session import Session
    from armlab.bus.sim import VirtualClock
    session = Session("puma", connect_options={"clock": VirtualClock()})
    try:
        _wait_measured(session, "puma")
        with fox.LiveView(session.robot, port=0) as view, Client(view.url) as client:
            subscribe(client, view, "/joint_states", "/robot_description")
            stop = fox.follow_session(view, session)
            state = client.message("/joint_states")[2]
            assert state.name == list(puma.model.joint_names)
            # the simulated arm powers up held at home, resting in its gravity sag
            np.testing.assert_allclose(state.position, puma.home, rtol=0, atol=0.05)
            assert session.set_robot("scara")
            _wait_measured(session, "scara")
            while True:             # the URDFs: the first subscriber's, then the new arm's
                description = client.message("/robot_description")[2]
                if _urdf_of(description).get("name") == "scara":
                    break
            scara = armlab.load_robot("scara")
            while (state := client.message("/joint_states")[2]).name != list(
                    scara.model.joint_names):
                assert state.name == list(puma.model.joint_names)
            stop()
    finally:
        session.close()


@pytest.mark.slow
def test_cli_serves_the_simulated_arm_until_ctrl_c() -> None:
    proc = subprocess.Popen([sys.executable, "-m", "armlab", "foxglove", "puma", "--port",
                             "0", "--rate", "50"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    try:
        if not select.select([proc.stdout], [], [], STARTUP)[0]:
            pytest.fail(f"armlab foxglove printed nothing in {STARTUP:.0f} s")
        url = proc.stdout.readline().strip()
        assert url.startswith("ws://127.0.0.1:"), (url, proc.poll())
        with Client(url) as client:
            client.subscribe("/joint_states", "/robot_description")
            assert "<robot name=\"puma\"" in client.message("/robot_description")[2].data
            state = client.message("/joint_states")[2]
        assert state.name == list(armlab.load_robot("puma").model.joint_names)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=DEADLINE)
    finally:
        stop_process(proc)
    assert proc.returncode == 0, err
    assert out.splitlines()[-1].startswith("armlab foxglove: stopped after "), out
    assert "Traceback" not in err


@pytest.mark.slow
def test_gui_foxglove_serves_the_measured_arm_until_ctrl_c() -> None:
    proc = subprocess.Popen([sys.executable, "-m", "armlab", "gui", "puma", "--no-browser",
                             "--http-port", "0", "--foxglove", "--foxglove-port", "0"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    stdout = proc.stdout
    lines: queue.Queue[str] = queue.Queue()
    # a thread reads the lines: both may arrive in one read, which select cannot see
    threading.Thread(target=lambda: [lines.put(line.strip()) for line in stdout],
                     daemon=True).start()
    try:
        got = []
        for _ in range(2):
            try:
                got.append(lines.get(timeout=STARTUP))
            except queue.Empty:
                pytest.fail(f"armlab gui printed {got} in {STARTUP:.0f} s")
        lines_ = got
        assert lines_[0].startswith("http://127.0.0.1:"), (lines_, proc.poll())
        assert lines_[1].startswith("ws://127.0.0.1:"), (lines_, proc.poll())
        with Client(lines_[1]) as client:
            client.subscribe("/joint_states")
            state = client.message("/joint_states", timeout=STARTUP)[2]
        assert state.name == list(armlab.load_robot("puma").model.joint_names)
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=DEADLINE)
        last = ""
        while last != "armlab gui: stopped":     # the result line, after any others
            try:
                last = lines.get(timeout=DEADLINE)
            except queue.Empty:
                pytest.fail(f"armlab gui ended without its result line (last: {last!r})")
        assert proc.stderr is not None
        err = proc.stderr.read()
    finally:
        stop_process(proc)
    assert proc.returncode == 0, err
    assert "Traceback" not in err

"""The ROS 2 bridge against a ROS 2 node in another process (tests/ros2_peer.py, rclpy's
own message classes), on the simulated arm. Needs the ``ros2`` extra; DDS stays on this
host (localhost discovery, a domain of this test run's own)."""

from __future__ import annotations

import json
import os
import queue
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from armlab_testutils import DEADLINE, STARTUP, scaled, stop_process

pytest.importorskip("rclpy", reason="the ROS 2 bridge needs the ros2 extra (rclpy wheels)")

from armlab.app.ros2_bridge import Outcome, Ros2Bridge
from armlab.bus import Arm

PEER = Path(__file__).with_name("ros2_peer.py")
ROBOT = "scara"


@pytest.fixture(autouse=True)
def _private_domain(monkeypatch: pytest.MonkeyPatch) -> None:
    """Localhost discovery on a domain of this process's own (1..100)."""
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.setenv("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))
    monkeypatch.delenv("ROS_LOCALHOST_ONLY", raising=False)


class Peer:
    """tests/ros2_peer.py in its own process; its lines on a queue."""

    def __init__(self, *argv: str):
        self.proc = subprocess.Popen([sys.executable, str(PEER), *argv], text=True,
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE)
        self.lines: queue.Queue[str] = queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.put(line.rstrip("\n"))

    def expect(self, prefix: str, timeout: float = DEADLINE) -> str:
        """The next line that starts with ``prefix`` (others skipped)."""
        while True:
            line = self.lines.get(timeout=timeout)
            if line.startswith(prefix):
                return line

    def write(self, line: str) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()

    def close(self) -> None:
        if self.proc.stdin is not None:
            self.proc.stdin.close()
        try:
            self.proc.wait(timeout=DEADLINE)
        except subprocess.TimeoutExpired:
            stop_process(self.proc)


class Served:
    """A bridge on the simulated arm, served from a thread; each state published kept."""

    def __init__(self, rate: float):
        self.arm = Arm.connect(ROBOT)
        # holding its home pose (torque on): the SCARA's ultrasonic axis, unpowered,
        # drifts and its readings scatter by a mm, more than a start is allowed to differ
        self.arm.home()
        self.home = np.array(self.arm.model.home, dtype=float)
        self.states: queue.Queue[tuple[int, np.ndarray]] = queue.Queue()
        self.bridge = Ros2Bridge(self.arm, rate=rate,
                                 on_state=lambda ns, q: self.states.put((ns, q.copy())))
        self.thread = threading.Thread(target=self.bridge.run, daemon=True)
        self.thread.start()

    def outcome(self) -> Outcome:
        return self.bridge.outcomes.get(timeout=scaled(30.0))

    def latest(self) -> np.ndarray:
        """The next joint state published (the arm belongs to the bridge's thread: a test
        reads it from /joint_states, as a ROS 2 node does)."""
        while not self.states.empty():
            self.states.get_nowait()
        return self.states.get(timeout=STARTUP)[1]


    def close(self) -> None:
        self.bridge.stop()
        self.thread.join(timeout=DEADLINE)
        self.bridge.close()
        self.arm.close()


@pytest.fixture
def served() -> Iterator[Served]:
    s = Served(rate=25.0)
    yield s
    s.close()


def _trajectory(names: list[str], points: list[tuple[float, Any]]) -> str:
    return json.dumps({"names": names,
                       "points": [{"t": t, "q": list(map(float, q))} for t, q in points]})


@pytest.fixture
def sender(served: Served) -> Iterator[Peer]:
    peer = Peer("send", served.bridge.topic)
    peer.expect("matched", STARTUP)
    yield peer
    peer.close()


@pytest.mark.slow
def test_a_trajectory_from_another_process_moves_the_arm(served: Served,
                                                         sender: Peer) -> None:
    model = served.arm.model
    start = served.home                   # where the arm holds
    goal = start + np.array([0.4, -0.3, 0.01, 0.2])   # within every joint's speed
    names = list(model.joint_names)
    order = [2, 0, 3, 1]             # any order of the model's joints
    points = [(0.5 * k, (start + (goal - start) * k / 4)[order]) for k in range(5)]
    sender.write(_trajectory([names[j] for j in order], points))
    sender.expect("sent", STARTUP)
    outcome = served.outcome()
    assert outcome.followed, outcome.reason
    assert outcome.report is not None
    np.testing.assert_allclose(served.arm.last_goal, goal, atol=1e-12)
    # the states published after the move come to rest at the goal, by the servos' own
    # rule (a loaded servo rests short by up to its sag) and nearer it than the start by
    # far; the SCARA's heavy first joint may swing a while on its soft compliance
    deadline = time.monotonic() + scaled(10.0)
    while True:
        here = served.latest()
        near = np.all(np.abs(here - goal) <= served.arm.sag_tolerance) and \
            np.all(np.abs(here - goal) < 0.1 * np.abs(goal - start))
        if near or time.monotonic() > deadline:
            break
    assert near, (here, goal, start)


@pytest.mark.slow
def test_bad_trajectories_are_refused_and_the_arm_stays(served: Served,
                                                        sender: Peer) -> None:
    model = served.arm.model
    measured = served.latest()
    here = served.home
    held = served.arm.last_goal
    names = list(model.joint_names)
    beyond = here.copy()
    beyond[0] = model.joints[0].upper + 0.1
    elsewhere = here + np.array([0.3, 0.0, 0.0, 0.0])
    cases = [
        (_trajectory(names[:3], [(0.0, here[:3]), (1.0, here[:3])]),
         ["joint_names must be", "missing: theta3"]),
        (_trajectory([*names[:3], "wrist"], [(0.0, here), (1.0, here)]),
         ["not scara's: wrist"]),
        (_trajectory(names, [(0.0, here), (1.0, beyond), (2.0, here)]),
         ["theta1", "limit"]),
        (_trajectory(names, [(0.0, elsewhere), (1.0, here)]), ["theta1"]),
        (_trajectory(names, [(1.0, here), (1.0, here)]),
         ["time_from_start must increase", "point 1"]),
        (json.dumps({"names": names, "points": []}), ["no points"]),
    ]
    for text, words in cases:
        sender.write(text)
        sender.expect("sent", STARTUP)
        outcome = served.outcome()
        assert not outcome.followed
        for word in words:
            assert word in outcome.reason, (word, outcome.reason)
        assert "\n" not in outcome.reason
        assert served.arm.last_goal is held            # no goal was sent since home
    assert np.all(np.abs(served.latest() - measured) <= served.arm.tolerance)


@pytest.mark.slow
def test_the_description_is_latched_for_a_late_subscriber(served: Served) -> None:
    for _ in range(3):                     # it was published before the listener existed
        served.states.get(timeout=STARTUP)
    listener = Peer("listen")
    try:
        line = listener.expect("description", STARTUP)
        assert int(line.split()[1]) == len(served.arm.robot.to_urdf())
        state = listener.expect("state", STARTUP).split()
        assert len(state[2].split(",")) == served.arm.model.n
    finally:
        listener.close()


@pytest.mark.slow
def test_every_joint_state_at_25_hz_for_60_s_reaches_another_process() -> None:
    rate, seconds = 25.0, 60.0
    count = round(rate * seconds)
    served = Served(rate=rate)
    listener = Peer("listen")
    try:
        _, ns, values = listener.expect("state", STARTUP).split()
        first = int(ns)
        received = {first: [float(v) for v in values.split(",")]}
        published: list[tuple[int, np.ndarray]] = []
        while len([ns for ns, _ in published if ns >= first]) < count:
            published.append(served.states.get(timeout=DEADLINE))
        window = [(ns, q) for ns, q in published if ns >= first][:count]
        last = window[-1][0]
        while last not in received:
            _, ns, values = listener.expect("state", DEADLINE).split()
            received[int(ns)] = [float(v) for v in values.split(",")]
    finally:
        listener.close()
        served.close()
    missing = [ns for ns, _ in window if ns not in received]
    assert missing == [], f"{len(missing)} of {count} joint states lost"
    for ns, q in window:
        assert received[ns] == q.tolist()
    stamps = np.array([ns for ns, _ in window])
    assert np.all(np.diff(stamps) > 0)
    # published on deadlines 1/rate apart, never early: the window spans the 60 s
    assert stamps[-1] - stamps[0] >= (count - 1) / rate * 1e9 - 0.5e9 / rate


@pytest.mark.slow
def test_the_command_serves_for_its_duration_and_says_what_it_did() -> None:
    run = subprocess.run([sys.executable, "-m", "armlab", "ros2", ROBOT, "--bus",
                          f"sim://{ROBOT}", "--rate", "10", "--duration", "1", "--json"],
                         capture_output=True, text=True, timeout=STARTUP)
    assert run.returncode == 0, run.stderr
    first, rest = run.stdout.split("\n", 1)
    serving, report = json.loads(first), json.loads(rest)
    assert serving["node"] == report["node"] == f"armlab_{ROBOT}"
    assert serving["trajectory"] == f"/{ROBOT}/joint_trajectory"
    assert serving["discovery"] == "LOCALHOST" and serving["rate_hz"] == 10
    assert report["joint_states"] >= 10 and report["followed"] == report["refused"] == 0


def test_a_read_that_fails_is_skipped_and_the_bridge_serves_on() -> None:
    # a lossy line with no retries: some readings time out; none may end the bridge
    arm = Arm.connect(ROBOT, check=False, faults="drop=0.05", retries=0, seed=7)
    published: list[int] = []
    try:
        with Ros2Bridge(arm, rate=25.0, on_state=lambda ns, q: published.append(ns)) as b:
            b.run(duration=2.0)
            assert b.missed > 0 and b.published == len(published) > 0, (b.missed, published)
    finally:
        arm.close()


@pytest.mark.slow
def test_a_trajectory_while_one_runs_is_refused_and_the_first_goes_on(
        served: Served, sender: Peer) -> None:
    names = list(served.arm.model.joint_names)
    start = served.home
    goal = start + np.array([0.3, 0.0, 0.0, 0.0])
    long = scaled(6.0)                   # far longer than a message takes to arrive
    sender.write(_trajectory(names, [(0.0, start), (long, goal)]))
    sender.expect("sent", STARTUP)       # acknowledged: the bridge has it, and is busy
    sender.write(_trajectory(names, [(0.0, start), (1.0, start)]))
    sender.expect("sent", STARTUP)
    second, first = served.outcome(), served.outcome()
    assert not second.followed and "a trajectory is being followed" in second.reason
    assert first.followed, first.reason
    np.testing.assert_allclose(served.arm.last_goal, goal, atol=1e-12)

"""Our Arm driver against the simulated arm outside its own call stack, in real time:
``armlab sim-bus puma --pty`` as a separate program (clean, and with dropped and
corrupted packets), a TCP server in a thread (``socket://127.0.0.1:PORT``), and the
legacy board emulated in-process (``legacy+sim://scara``).

Expected values come from ROBOTIS's manuals (model numbers, addresses, 512 = centre;
the project's board: the board at ID 100, model number 2816, lengths in 0.1 mm, the gripper in
degrees) and from the model files (which servo sits at which ID, limits, the gripper's
linear calibration 0..180° ↔ 0..80 mm and pulses 600..2400 µs). Each move lasts under a
second of real time; waits poll with a deadline. Nothing here depends on the host being
fast: a loaded host's late ticks, skipped samples and retried reads are bench_bus.py's to
measure, and the clean link's zero retries is checked on the simulated clock
(test_bus_arm.py).
"""

from __future__ import annotations

import socket
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from armlab import load_robot, point_to_point
from armlab.bus import (
    Arm,
    BusError,
    DriverError,
    Feature,
    FollowReport,
    GoalLimitError,
    UnsupportedError,
    open_bus,
)
from armlab.bus.sim import Faults, FaultyBus, VirtualClock
from armlab.model import Motion
from bus_testutils import DEADLINE, Tcp, poll, serve_tcp, start_sim_bus, stop_sim_bus

pytestmark = pytest.mark.slow   # sim-bus processes on a pty and TCP

MODEL_NUMBERS = {"AX-12A": 12, "RX-28": 28, "RX-64": 64}   # ROBOTIS's Protocol 1.0 manual
BOARD_ID, BOARD_MODEL_NUMBER = 100, 2816                    # the project's board
GOAL_POSITION, PRESENT_POSITION = 30, 36                    # servo and board alike
GRIPPER_GOAL, GRIPPER_PULSE = 34, 44                        # board registers
TORQUE_ENABLE = 24
BOARD_UNIT = 1e-4                                           # m per board length unit
FAULTS = "drop=0.05,corrupt=0.01"

PUMA = load_robot("puma").model
PUMA_GOALS = (np.radians([20, 15, -25, 30, -20, 40]),
              np.radians([-15, -10, 20, -25, 35, -30]))
# s the driver waits after the stream for the servos to arrive (its default, 1 s, is a
# claim about the host: behind a lost packet's timeouts on a loaded machine, a hang guard)
SETTLE = DEADLINE


# --------------------------------------------------------------------------------------
# The servers
# --------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def pty_path() -> Iterator[str]:
    proc, path = start_sim_bus("--pty")
    try:
        assert path.startswith("/dev/"), path
        yield path
    finally:
        stop_sim_bus(proc, quiet=False)


@pytest.fixture(scope="module")
def faulty_pty_path() -> Iterator[str]:
    proc, path = start_sim_bus("--pty", "--faults", FAULTS, "--seed", "5")
    try:
        assert path.startswith("/dev/"), path
        yield path
    finally:
        stop_sim_bus(proc, quiet=False)


@pytest.fixture
def tcp_puma() -> Iterator[Tcp]:
    yield from serve_tcp("puma")


@pytest.fixture
def tcp_scara() -> Iterator[Tcp]:
    yield from serve_tcp("scara")


@pytest.fixture(params=["pty", "tcp"])
def remote(request: pytest.FixtureRequest) -> tuple[str, Tcp | None]:
    """(URL, the TCP server or None) of a simulated PUMA in another thread or program."""
    if request.param == "pty":
        return request.getfixturevalue("pty_path"), None
    tcp: Tcp = request.getfixturevalue("tcp_puma")
    return tcp.url, tcp


# --------------------------------------------------------------------------------------
# Helpers written from the manuals
# --------------------------------------------------------------------------------------

def servos(model: Any) -> dict[int, tuple[int, Any]]:
    """{servo ID: (joint index, binding)} from the model file."""
    return {j.servo.bus_id: (i, j.servo) for i, j in enumerate(model.joints)
            if j.servo is not None}


def raw_of(binding: Any, q: float) -> float:
    """Raw position for joint value ``q``: centre (or the file's zero) + q / resolution."""
    sign = -1.0 if binding.reversed else 1.0
    return binding.zero_position + sign * q / binding.model.resolution


def read_registers(arm: Arm, address: int, ids: list[int]) -> dict[int, int]:
    return {sid: arm.link.read_value(sid, address, 2) for sid in ids}


def followed(arm: Arm) -> list[Motion]:
    """Every motion ``arm`` is asked to follow from now on (by follow or move_to, which
    share the driver's _follow), kept in the list returned."""
    plans: list[Motion] = []
    follow = arm._follow

    def keeping(plan: Motion, **options: Any) -> FollowReport:
        plans.append(plan)
        return follow(plan, **options)

    arm._follow = keeping  # type: ignore[method-assign]
    return plans


def other_goal(arm: Arm) -> np.ndarray:
    """The PUMA goal further from where the arm is now (so every test really moves it)."""
    here = arm.joints()
    return max(PUMA_GOALS, key=lambda g: float(np.max(np.abs(g - here))))


def assert_servos_at(arm: Arm, goal: np.ndarray) -> None:
    """Read back over the bus: goal registers = the rounded goal, present within the
    servo's sag tolerance of it (a loaded compliance servo rests short of its goal)."""
    ids = servos(arm.model)
    expected = {sid: raw_of(b, float(goal[j])) for sid, (j, b) in ids.items()}
    goals = read_registers(arm, GOAL_POSITION, list(ids))
    present = read_registers(arm, PRESENT_POSITION, list(ids))
    sag = arm.sag_tolerance
    for sid, raw in expected.items():
        j, b = ids[sid]
        assert abs(goals[sid] - raw) <= 0.5 + 1e-9, (sid, goals[sid], raw)
        assert abs(present[sid] - raw) * b.model.resolution <= sag[j] + 1e-12, (
            sid, present[sid], raw)


# --------------------------------------------------------------------------------------
# Over a pty (sim-bus as a subprocess) and over TCP (a server in a thread)
# --------------------------------------------------------------------------------------

def test_connect_checks_the_model_numbers_and_reads_the_joints(
        remote: tuple[str, Tcp | None]) -> None:
    url, tcp = remote
    with Arm.connect("puma", url) as arm:
        assert arm.link.url == url and arm.drives_axis is False    # the PUMA has none
        assert arm.link.capabilities.supports(Feature.PRISMATIC_AXIS)
        numbers = {sid: arm.link.model_number(sid) for sid in [*servos(PUMA), BOARD_ID]}
        assert numbers == {1: 12, 2: 64, 3: 28, 4: 12, 5: 12, 6: 12,        # puma.toml
                           BOARD_ID: BOARD_MODEL_NUMBER}
        assert all(numbers[sid] == MODEL_NUMBERS[b.model.model]
                   for sid, (_, b) in servos(PUMA).items())
        q = arm.joints()
        assert q.shape == (6,) and np.all(np.isfinite(q))
        present = read_registers(arm, PRESENT_POSITION, list(servos(PUMA)))
        for sid, (j, b) in servos(PUMA).items():
            assert abs(raw_of(b, float(q[j])) - present[sid]) < 1e-9
        if tcp is not None:
            # a fresh server: the arm powers up held at home (goal 512), resting in its
            # sag, within margin + slope of it; the reading rounds the true position
            ids = list(servos(PUMA))
            assert read_registers(arm, GOAL_POSITION, ids) == dict.fromkeys(ids, 512)
            sag = arm.sag_tolerance
            for sid, (j, b) in servos(PUMA).items():
                assert abs(present[sid] - 512) * b.model.resolution <= sag[j], (sid, present)
            res = np.array([j.servo.model.resolution for j in PUMA.joints])
            assert np.all(np.abs(tcp.sim.joint_positions() - q) <= 0.5 * res + 1e-12)


def test_wrong_model_file_is_refused_at_connect(pty_path: str) -> None:
    # the SCARA's file wants AX-12A at IDs 1..3; the PUMA has RX-64 at 2 and RX-28 at 3
    with pytest.raises(DriverError) as info:
        Arm.connect("scara", pty_path)
    text = str(info.value)
    assert "servo 2 reports model number 64" in text and "AX-12A (12)" in text
    assert "servo 3 reports model number 28" in text


def test_move_to_arrives_and_the_servos_are_there(remote: tuple[str, Tcp | None]) -> None:
    url, tcp = remote
    with Arm.connect("puma", url) as arm:
        goal = other_goal(arm)
        report = arm.move_to(goal, 0.6, settle=SETTLE)
        assert report.arrived, report.summary()
        assert np.allclose(report.goal, goal)
        sag = arm.sag_tolerance            # a loaded servo rests within margin + slope
        assert report.error <= float(np.max(sag))
        assert report.sent + report.ticks.skipped == report.samples
        assert_servos_at(arm, goal)
        assert np.all(np.abs(arm.joints() - goal) <= sag)
        if tcp is not None:
            # the simulated servos themselves, not what the bus says about them: "arrived"
            # is at rest within the sag tolerance (and half a unit of the reading)
            res = np.array([j.servo.model.resolution for j in PUMA.joints])
            poll(tcp.sim.joint_positions,
                 lambda q: bool(np.all(np.abs(q - goal) <= sag + 0.5 * res)),
                 "the simulated servos at the goal")
            assert all(tcp.sim.devices[sid].value("torque_enable") == 1 for sid in range(1, 7))


def test_socket_urls_send_each_packet_at_once(tcp_puma: Tcp) -> None:
    """Nagle's algorithm off on ``socket://``: with it, a streamed tick's READ right after
    its unanswered SYNC_WRITE waits for a delayed ACK (~40 ms, past the client's timeout).
    How fast a link answers is bench_bus.py's business; here, that the option is set and
    the tick's exchange is answered."""
    with Arm.connect("puma", tcp_puma.url) as arm:
        sock = arm.link.transport.port._socket       # type: ignore[union-attr]
        assert sock.getsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY) != 0
        arm.torque(True)
        held = arm.stop()                             # one SYNC_WRITE of the present pose
        present = arm.link.read_value(1, PRESENT_POSITION, 2)
        binding = servos(PUMA)[1][1]
        assert abs(present - raw_of(binding, float(held[0]))) <= 0.5 + 1e-9


def test_out_of_limit_goal_raises_and_nothing_moves(remote: tuple[str, Tcp | None]) -> None:
    url, tcp = remote
    with Arm.connect("puma", url) as arm:
        ids = list(servos(PUMA))
        goals_before = read_registers(arm, GOAL_POSITION, ids)
        present_before = read_registers(arm, PRESENT_POSITION, ids)
        # held at power-up: the arm rests in its sag, off home (the shoulder ~4 units)
        resting = None if tcp is None else tcp.sim.joint_positions()
        goal = arm.joints()
        goal[1] = PUMA.upper[1] + np.radians(5)               # theta2 limit: +90°
        with pytest.raises(GoalLimitError) as info:
            arm.move_to(goal, 0.5)
        assert info.value.violation.joint == "theta2"
        text = str(info.value)
        assert "theta2 = 95.000°" in text and "[-90.000, 90.000]°" in text
        assert "nothing was sent" in text
        assert read_registers(arm, GOAL_POSITION, ids) == goals_before
        present = read_registers(arm, PRESENT_POSITION, ids)
        assert all(abs(present[s] - present_before[s]) <= 1 for s in ids)
        if tcp is not None:
            assert tcp.recorder.writes() == []
            res = np.array([j.servo.model.resolution for j in PUMA.joints])
            assert np.all(np.abs(tcp.sim.joint_positions() - resting) <= 0.5 * res)


def test_gripper_goes_through_the_board(remote: tuple[str, Tcp | None]) -> None:
    url, tcp = remote
    with Arm.connect("puma", url) as arm:
        arm.torque(True)                  # the board's gripper PWM runs with torque on
        arm.gripper(0.020)                # 20 of 80 mm, linear: 45°
        assert arm.link.read_value(BOARD_ID, GRIPPER_GOAL, 1) == 45
        pulse = poll(lambda: arm.link.read_value(BOARD_ID, GRIPPER_PULSE, 2),
                     lambda v: v == 1050, "gripper pulse")      # 600 + 1800 · 45 / 180
        assert pulse == 1050
        if tcp is not None:
            assert tcp.sim.devices[BOARD_ID].value("gripper_goal") == 45


def test_scara_prismatic_axis_through_the_board_over_tcp(tcp_scara: Tcp) -> None:
    goal = np.array([0.2, -0.3, 0.040, 0.1])     # l5 from 20 mm (home) to 40 mm
    with Arm.connect("scara", tcp_scara.url) as arm:
        assert arm.link.model_number(BOARD_ID) == BOARD_MODEL_NUMBER
        assert abs(arm.joints()[2] - 0.020) <= 2e-3         # the ultrasonic sensor is noisy
        plans = followed(arm)
        report = arm.move_to(goal, 0.5, fit=True, settle=SETTLE)  # 50 mm/s: ~0.75 s
        assert report.arrived, report.summary()
        (plan,) = plans
        assert plan.t[-1] - plan.t[0] > 0.5 and report.samples == len(plan.t)
        assert np.max(np.abs(plan.qd[:, 2])) <= 0.050 + 1e-12   # the axis's 50 mm/s
        assert arm.link.read_value(BOARD_ID, GOAL_POSITION, 2) == 400     # 0.1 mm units
        length = poll(lambda: arm.link.read_value(BOARD_ID, PRESENT_POSITION, 2),
                      lambda v: abs(v - 400) <= 20, "board's present length")
        assert abs(length * BOARD_UNIT - 0.040) <= 2e-3
        assert_servos_at(arm, goal)
    true_l5 = poll(lambda: tcp_scara.sim.joint_positions()[2],
                   lambda v: abs(v - 0.040) <= 1e-4, "the simulated axis")
    assert abs(true_l5 - 0.040) <= 1e-4
    assert tcp_scara.sim.devices[BOARD_ID].value("prismatic_goal") == 400


def test_scara_prismatic_goal_beyond_the_sensor_range_is_refused(tcp_scara: Tcp) -> None:
    with Arm.connect("scara", tcp_scara.url) as arm:
        goal = np.array([0.0, 0.0, 0.210, 0.0])           # l5 limits 20..200 mm
        with pytest.raises(GoalLimitError) as info:
            arm.move_to(goal, 0.5, fit=True)
    assert info.value.violation.joint == "l5" and "nothing was sent" in str(info.value)
    assert tcp_scara.recorder.writes() == []


# --------------------------------------------------------------------------------------
# With faults: 5 % of packets dropped, 1 % corrupted (each way)
# --------------------------------------------------------------------------------------

def test_streamed_moves_with_faults_arrive_or_name_the_servo(faulty_pty_path: str) -> None:
    try:
        arm = Arm.connect("puma", faulty_pty_path)
    except BusError as exc:           # connect itself may lose a read three times running
        assert "servo" in str(exc), exc
        pytest.fail(f"connect failed with seed 5 (pick another): {exc}")
    outcomes = []
    with arm:
        for _ in range(2):
            goal = other_goal(arm)
            try:
                report = arm.move_to(goal, 0.8, settle=SETTLE)
            except (DriverError, BusError) as exc:
                text = str(exc)
                assert "servo" in text, text
                outcomes.append("error")
                continue
            assert report.arrived, report.summary()
            assert report.error <= float(np.max(arm.sag_tolerance))   # a loaded servo's rest
            assert report.retries > 0 and report.retries <= arm.link.stats.retries
            assert f"{report.retries} retries" in report.summary()
            outcomes.append("arrived")
        assert arm.link.stats.retries > 0
    assert "arrived" in outcomes, outcomes


def test_a_late_reply_is_never_taken_for_the_next_reads_answer() -> None:
    bus = open_bus("sim://puma", clock=VirtualClock())
    sim = bus.simulator
    bus.transport.endpoint = FaultyBus(sim, Faults(delay=1.0, delay_time=0.004))
    assert bus.read_value(1, PRESENT_POSITION, 2) == 512   # 4 ms late: one retry
    assert bus.stats.retries == 1
    bus.transport.endpoint = sim                           # the line is clean again
    assert bus.read_value(1, 0, 2) == 12                   # the AX-12A's model number


# --------------------------------------------------------------------------------------
# The legacy board, emulated in-process (virtual clock)
# --------------------------------------------------------------------------------------

def legacy_scara() -> Arm:
    return Arm.connect("scara", "legacy+sim://scara", clock=VirtualClock())


def test_legacy_board_connects_and_moves_the_revolute_joints() -> None:
    with legacy_scara() as arm:
        assert not arm.drives_axis
        assert not arm.link.capabilities.supports(Feature.PRISMATIC_AXIS)
        q = arm.joints()
        assert np.isnan(q[2])                      # the old board cannot read the axis
        assert np.allclose(q[[0, 1, 3]], 0.0)
        goal = np.array([0.3, -0.2, 0.020, 0.1])   # l5 stays where it is (home, 20 mm)
        # 2 s: the SCARA's base (0.3 kg·m² on the AX-12A's compliance ramp, about 0.9 Hz,
        # damping ratio 0.07) overshoots a 1 s move and rings for seconds
        report = arm.move_to(goal, 2.0)
        assert report.arrived, report.summary()
        sim = arm.link.simulator
        # at rest inside the margin (no gravity load on these joints), to the reading's unit
        near = arm.tolerance[[0, 1, 3]] + 0.5 * np.radians(300 / 1024)
        assert np.all(np.abs(sim.joint_positions()[[0, 1, 3]] - goal[[0, 1, 3]]) <= near)
        assert sim.joint_positions()[2] == pytest.approx(0.020)


def test_legacy_board_refuses_a_trajectory_that_moves_the_prismatic_axis() -> None:
    with legacy_scara() as arm:
        start = np.array([0.0, 0.0, 0.020, 0.0])
        plan = point_to_point(arm.robot, start, np.array([0.0, 0.0, 0.060, 0.0]), 1.0,
                              fit=True)
        with pytest.raises(UnsupportedError) as info:
            arm.follow(plan)
        assert "the legacy board cannot drive the prismatic axis (l5)" in str(info.value)
        assert np.allclose(arm.link.simulator.joint_positions(), start)


def test_legacy_board_refuses_move_to_a_new_prismatic_goal() -> None:
    with legacy_scara() as arm, pytest.raises(UnsupportedError,
                                              match="cannot drive the prismatic axis"):
        arm.move_to(np.array([0.3, -0.2, 0.100, 0.1]), 1.0, fit=True)

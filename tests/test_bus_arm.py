"""The arm driver against the simulated arm in-process (virtual clock, so moves take no
wall time): reading joints, moves, streaming, limits, errors, faults."""

from __future__ import annotations

import types
from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from armlab import load_robot, point_to_point
from armlab.bus import (
    Arm,
    BusError,
    Decoder,
    DriverError,
    GoalEnvelopeError,
    GoalLimitError,
    Instruction,
    MoveStopped,
)
from armlab.bus.control_table import BOARD_ID
from armlab.bus.conversions import BOARD_LENGTH_UNIT, JointMap, raw_to_joint
from armlab.bus.sim import VirtualClock
from armlab.dynamics import gravity_torques
from armlab.errors import InputError
from armlab.model import sampled_motion
from armlab.trajectory import Trajectory, cartesian_line
from armlab.trajectory.errors import EnvelopeError

ROBOTS = ["puma", "anthropomorphic", "scara"]


def connect(name: str, servo: str = "physics", **options: object) -> Arm:
    """The simulated arm on the virtual clock, on the physics unless ``servo="ideal"``:
    the driver's behaviour is checked against arms that sag, lag and overload."""
    return Arm.connect(name, f"sim://{name}?servo={servo}", clock=VirtualClock(), **options)


Packet = tuple[int, int, bytes]      # (device id, instruction, parameters)


class Spy:
    """Every packet the driver writes, decoded; those ``drop`` says are lost never reach
    the bus (:attr:`dropped`)."""

    def __init__(self, arm: Arm, drop: Callable[[Packet], bool] = lambda _: False):
        self.packets: list[Packet] = []
        self.dropped: list[Packet] = []
        transport = arm.link.transport
        original = transport.write
        decoder = Decoder()

        def write(data: bytes) -> None:
            packets = [(p.id, p.code, p.params) for p in decoder.feed(data)]
            self.packets += packets
            lost = [p for p in packets if drop(p)]
            self.dropped += lost
            if not lost:
                original(data)

        transport.write = write  # type: ignore[method-assign]

    def goals(self, arm: Arm) -> list[tuple[int, int]]:
        """(device id, raw goal) of every goal-position item sent (WRITE or SYNC_WRITE)."""
        out = []
        for pid, code, params in self.packets:
            if code == Instruction.SYNC_WRITE and params[0] <= 30 < params[0] + params[1]:
                size, at = params[1], 30 - params[0]
                for k in range(2, len(params), size + 1):
                    item = params[k + 1:k + 1 + size]
                    out.append((params[k], item[at] | item[at + 1] << 8))
            elif code == Instruction.WRITE and params[0] <= 30 < params[0] + len(params) - 1:
                at = 30 - params[0] + 1
                out.append((pid, params[at] | params[at + 1] << 8))
        return out


def goal_joint_values(arm: Arm, goals: list[tuple[int, int]]) -> list[tuple[int, float]]:
    """(joint index, joint value) of each raw goal."""
    jm = JointMap.of(arm.model)
    by_id = dict(zip(jm.servo_ids, zip(jm.bindings, jm.servo_joints, strict=True),
                     strict=True))
    out = []
    for sid, raw in goals:
        if sid == BOARD_ID:
            assert jm.board_joint is not None
            out.append((jm.board_joint, raw * BOARD_LENGTH_UNIT))
        else:
            binding, j = by_id[sid]
            out.append((j, raw_to_joint(binding, raw)))
    return out


@pytest.mark.slow
@pytest.mark.parametrize("name", ROBOTS)
def test_joints_read_back_the_simulated_pose(name: str) -> None:
    with connect(name) as arm:
        q = arm.model.pose("rest")
        arm.link.simulator.set_joint_positions(q)
        jm = JointMap.of(arm.model)
        tol = np.full(arm.model.n, 1e-4)
        for b, j in zip(jm.bindings, jm.servo_joints, strict=True):
            tol[j] = 0.5 * b.model.resolution + 1e-12      # one raw unit's rounding
        assert np.all(np.abs(arm.joints() - q) <= tol)


@pytest.mark.parametrize("servo", ["physics", "ideal"])
@pytest.mark.parametrize("name", ROBOTS)
def test_move_to_arrives(name: str, servo: str) -> None:
    """The ideal servo stops within its compliance margin (Arm.tolerance); the physical one
    holding gravity rests on its compliance ramp, within margin + slope (sag_tolerance),
    and does not move on."""
    with connect(name, servo) as arm:
        arm.torque(True)
        rng = np.random.default_rng(7)
        lo, hi = arm.model.lower, arm.model.upper
        goal = lo + (hi - lo) * rng.uniform(0.2, 0.8, arm.model.n)
        report = arm.move_to(goal, 3.0, fit=True)     # fit: the SCARA's axis is slow
        assert report.arrived, report.summary()
        tol = arm.tolerance if servo == "ideal" else arm.sag_tolerance
        assert np.all(np.abs(report.final - goal) <= tol), report.summary()
        assert report.ticks.late == 0 and report.sent == report.samples
        sim = arm.link.simulator
        rest = sim.joint_positions()
        assert np.all(np.abs(rest - goal) <= tol + 1e-3)
        sim.clock.sleep_until(sim.clock.now() + 1.0)
        assert np.all(np.abs(sim.joint_positions() - rest) <= arm.tolerance), "still moving"


@pytest.mark.parametrize("name", ROBOTS)
def test_a_stream_on_a_clean_link_needs_no_retries(name: str) -> None:
    """Every exchange of a streamed move (torque on, each tick's SYNC_WRITE and READ, the
    settling reads) is answered within the client's timeout, at the wire time of 1 Mbps
    and the servos' return delay: a clean link costs no retry. On the simulated clock, so
    this is the driver's and the client's doing, not the host's speed."""
    with connect(name, pace=True) as arm:
        stats = arm.link.stats
        arm.torque(True)
        report = arm.move_to(arm.model.pose("rest"), 1.0, fit=True)
        assert report.arrived, report.summary()
        assert report.ticks.late == 0 and report.sent == report.samples
        assert (stats.retries, stats.timeouts, stats.corrupted) == (0, 0, 0), stats


def test_follow_streams_one_sync_write_per_sample() -> None:
    with connect("puma") as arm:
        arm.torque(True)
        spy = Spy(arm)
        start = arm.joints()
        plan = point_to_point(arm.robot, start, np.zeros(6), 1.0, profile="quintic")
        arm.follow(plan)
        syncs = [p for p in spy.packets if p[1] == Instruction.SYNC_WRITE]
        n = plan.samples().t.size
        assert len(syncs) >= n                     # plus re-sends while settling, if any
        first = syncs[0][2]
        assert first[:2] == bytes((30, 4))         # goal position + moving speed
        assert sorted(first[2::5]) == [1, 2, 3, 4, 5, 6]


def test_speed_that_rounds_to_zero_is_sent_as_one() -> None:
    with connect("puma") as arm:
        arm.torque(True)
        spy = Spy(arm)
        here = arm.joints()
        plan = point_to_point(arm.robot, here, here, 0.5, profile="quintic")  # no motion
        arm.follow(plan)
        speeds = [p[2][k + 3] | p[2][k + 4] << 8 for p in spy.packets
                  if p[1] == Instruction.SYNC_WRITE for k in range(2, len(p[2]), 5)]
        assert speeds and min(speeds) == 1


@pytest.mark.parametrize("name", ROBOTS)
def test_out_of_limit_goal_raises_and_sends_nothing(name: str) -> None:
    with connect(name) as arm:
        spy = Spy(arm)
        goal = arm.model.home.copy()
        goal[1] = arm.model.upper[1] + 0.01
        with pytest.raises(GoalLimitError) as info:
            arm.move_to(goal, 2.0)
        assert info.value.violation.joint == arm.model.joints[1].name
        assert "nothing was sent" in str(info.value)
        assert spy.goals(arm) == []


def test_trajectory_with_one_bad_sample_sends_nothing() -> None:
    with connect("puma") as arm:
        robot = arm.robot
        plan = point_to_point(robot, robot.home, robot.home, 1.0, profile="quintic")
        s = plan.samples()
        q = s.q.copy()
        q[37, 4] = robot.model.upper[4] + 1e-3
        bad = Trajectory.from_samples(robot.model, s.t, q, s.qd, s.qdd)
        spy = Spy(arm)
        with pytest.raises(GoalLimitError) as info:
            arm.follow(bad)
        v = info.value.violation
        assert v.sample == 37 and v.joint == "theta5" and v.index == 4
        assert "goal theta5 = 150.057° at sample 37 is 0.057° outside its limits" in str(
            info.value)
        assert spy.goals(arm) == []


def test_follow_takes_any_motion() -> None:
    """A Cartesian line, its trajectory, the same samples from plain arrays and a plain
    object with the motion's members are streamed alike: every sample sent, the arm at
    the line's end."""
    robot = load_robot("scara")
    line = cartesian_line(robot, np.array([0.3, 0.1, 0.1]), np.array([0.1, 0.35, 0.15]), 2.0,
                          rpy=[0, 0, np.radians(30)])
    plain = types.SimpleNamespace(robot="scara", joint_names=line.joint_names,
                                  prismatic=line.prismatic, t=line.t, q=line.q, qd=line.qd,
                                  qdd=line.qdd)
    motions = [line, line.trajectory(robot),
               sampled_motion(robot.model, line.t, line.q, line.qd, line.qdd), plain]
    streamed = []
    for motion in motions:
        with connect("scara") as arm:
            arm.link.simulator.set_joint_positions(line.q[0])
            spy = Spy(arm)
            report = arm.follow(motion)
            unit = max(b.model.resolution for b in arm.map.bindings)
            assert report.samples == report.sent == line.t.size and report.arrived
            assert report.error <= 1.5 * unit
            streamed.append(goal_joint_values(arm, spy.goals(arm))[:robot.n * line.t.size])
    goals = np.array([value for _, value in streamed[0]]).reshape(line.t.size, robot.n)
    order = [j for j, _ in streamed[0][:robot.n]]
    assert np.allclose(goals, line.q[:, order], atol=unit)     # raw rounding: ≤ one unit
    assert all(s == streamed[0] for s in streamed[1:])


def test_follow_refuses_a_motion_of_another_arm() -> None:
    puma = load_robot("puma")
    with connect("scara") as arm:
        spy = Spy(arm)
        motion = sampled_motion(puma.model, [0.0, 1.0], np.tile(puma.home, (2, 1)),
                                np.zeros((2, 6)), np.zeros((2, 6)))
        with pytest.raises(InputError, match=r"a motion of 6 joints \(puma\) does not fit "
                           r"scara, which has 4"):
            arm.follow(motion)
        bent = types.SimpleNamespace(robot="scara", joint_names=arm.model.joint_names,
                                     prismatic=arm.model.prismatic, t=[0.0, 0.0],
                                     q=np.tile(arm.model.home, (2, 1)), qd=np.zeros((2, 4)),
                                     qdd=np.zeros((2, 4)))
        with pytest.raises(InputError, match="t must increase; sample 1 has t = 0 s"):
            arm.follow(bent)
        assert spy.goals(arm) == []


@pytest.mark.slow
@settings(max_examples=25, deadline=None)
@given(name=st.sampled_from(ROBOTS), data=st.data())
def test_no_goal_outside_the_limits_ever_leaves_the_driver(name: str,
                                                            data: st.DataObject) -> None:
    """Random goals, inside, on and beyond the limits: whatever is sent is inside them."""
    robot = load_robot(name)
    lo, hi = robot.lower, robot.upper
    frac = data.draw(st.lists(st.floats(-0.2, 1.2), min_size=robot.n, max_size=robot.n))
    edge = data.draw(st.lists(st.sampled_from([None, 0.0, 1.0]), min_size=robot.n,
                              max_size=robot.n))
    f = np.array([e if e is not None else x for x, e in zip(frac, edge, strict=True)])
    goal = lo + (hi - lo) * f
    with connect(name) as arm:
        arm.torque(True)
        spy = Spy(arm)
        # the driver's tolerance, 1e-9 (rad or m): a goal that close is taken as on the limit
        inside = bool(np.all((goal >= lo - 1e-9) & (goal <= hi + 1e-9)))
        # 3 s: in 1 s the SCARA's theta1 needs 6.2 N·m to go from home to its limit (the
        # quintic's inverse dynamics); its AX-12A stalls at 1.5 N·m, and overloads
        # a goal (or the move to it) inside the limits may still go through the table:
        # the safety envelope refuses it and nothing is sent either
        refused = False
        if inside:
            try:
                arm.move_to(goal, 3.0, fit=True)
            except (GoalEnvelopeError, EnvelopeError):
                refused = True
        else:
            with pytest.raises(GoalLimitError):
                arm.move_to(goal, 3.0, fit=True)
        sent = goal_joint_values(arm, spy.goals(arm))
        assert bool(sent) == (inside and not refused)
        for j, value in sent:
            assert lo[j] <= value <= hi[j], (arm.model.joints[j].name, value)


def test_overload_stops_the_move_and_the_arm_holds() -> None:
    """On the ideal servo (deliberately: it pins the driver's hold, and an ideal tripped
    servo stays where it is; the physical one falls, below)."""
    with connect("puma", "ideal") as arm:
        arm.torque(True)
        sim = arm.link.simulator
        # a torque limit far below what holding the shoulder needs: the servo overloads
        arm.link.write(2, 34, (5).to_bytes(2, "little"))
        plan = point_to_point(arm.robot, arm.joints(), np.zeros(6), 2.0, profile="quintic")
        with pytest.raises(DriverError) as info:
            arm.follow(plan)
        text = str(info.value)
        assert "servo 2" in text and "overload" in text and "holds where it is" in text
        held = sim.joint_positions()
        sim.clock.sleep_until(sim.clock.now() + 1.0)
        assert np.allclose(sim.joint_positions(), held)


def test_an_overloaded_physical_servo_goes_limp_and_its_joint_falls_to_its_stop() -> None:
    """The physical shoulder at a torque limit of 5/1023 cannot hold the arm: it trips,
    the move stops naming it, the other joints hold, and the limp shoulder falls the way
    gravity pulls it onto its mechanical stop (the end of the servo's range)."""
    with connect("puma") as arm:
        arm.torque(True)
        sim = arm.link.simulator
        arm.link.write(2, 34, (5).to_bytes(2, "little"))
        plan = point_to_point(arm.robot, arm.joints(), np.zeros(6), 2.0, profile="quintic")
        with pytest.raises(DriverError, match=r"servo 2: overload.*holds where it is"):
            arm.follow(plan)
        held = sim.joint_positions()
        j = arm.map.servo_joints[arm.map.servo_ids.index(2)]
        pull = -np.sign(gravity_torques(arm.model, held)[j])   # it holds −pull
        assert pull != 0
        sim.clock.sleep_until(sim.clock.now() + 2.0)
        after = sim.joint_positions()
        stop = sim.physics.bank.stops[j, 1 if pull > 0 else 0]
        assert after[j] == pytest.approx(stop, abs=1e-9)
        others = np.arange(arm.model.n) != j
        assert np.all(np.abs(after - held)[others] <= arm.sag_tolerance[others])


@pytest.mark.slow
def test_streamed_moves_with_faults_arrive_or_say_why() -> None:
    """5 % of packets dropped and 1 % corrupted, each way: a move ends at the goal, or stops
    with an error that names the servo and leaves the arm holding. On the ideal servo,
    deliberately: this pins the link's recovery, and a move refused before every servo's
    torque is on leaves a physical arm's unpowered joints drooping, not holding."""
    goal = np.radians([40, 30, -20, 60, -45, 90])
    arrived = 0
    for seed in range(1, 11):
        with connect("puma", "ideal", faults="drop=0.05,corrupt=0.01", seed=seed) as arm:
            try:
                report = arm.move_to(goal, 2.0)
            except DriverError as exc:
                assert "servo" in str(exc) and "holds where it is" in str(exc)
                sim = arm.link.simulator
                held = sim.joint_positions()
                sim.clock.sleep_until(sim.clock.now() + 1.0)
                assert np.allclose(sim.joint_positions(), held)
                continue
            assert report.arrived, report.summary()
            assert np.all(np.abs(report.final - goal) <= arm.sag_tolerance)
            assert report.retries > 0
            arrived += 1
    assert arrived >= 9      # measured: 40 of 40 seeds arrive


def test_torque_on_rearms_a_servo_after_an_overload() -> None:
    with connect("puma") as arm:
        arm.torque(True)
        arm.link.write(2, 34, (5).to_bytes(2, "little"))        # provoke the overload
        plan = point_to_point(arm.robot, arm.joints(), np.zeros(6), 1.0, profile="quintic")
        with pytest.raises(DriverError, match="overload"):
            arm.follow(plan)
        arm.torque(True)          # the shutdown dropped the torque limit to 0: restored
        goal = np.radians([10, 20, 10, 0, 0, 0])
        report = arm.move_to(goal, 1.0)
        assert report.arrived, report.summary()


def test_late_ticks_are_counted_and_skipped() -> None:
    class SlowClock(VirtualClock):
        """Every reading costs 4 ms: the 10 ms loop falls behind."""

        slow = True

        def now(self) -> float:
            if self.slow:
                self.sleep_until(super().now() + 0.004)
            return super().now()

    clock = SlowClock()
    with Arm.connect("puma", "sim://puma?servo=physics", clock=clock) as arm:
        # the clock slows once the torque is on: a physical arm connected on a slow clock
        # has drooped with its torque off (as a real one does) before the driver holds it
        clock.slow = False
        arm.torque(True)
        clock.sleep_until(clock.now() + 1.0)     # caught and held
        clock.slow = True
        plan = point_to_point(arm.robot, arm.joints(), np.zeros(6), 1.0, profile="quintic")
        report = arm.follow(plan, settle=5.0)
        assert report.ticks.late > 0 and report.ticks.skipped > 0
        assert report.sent + report.ticks.skipped == report.samples
        assert report.arrived


def test_stop_request_holds() -> None:
    with connect("puma") as arm:
        arm.torque(True)
        send = arm._send
        sent = []

        def counting_send(q: np.ndarray, speed: np.ndarray) -> None:
            sent.append(q)
            if len(sent) == 20:            # as if a GUI's stop button were pressed now
                arm.request_stop()
            send(q, speed)

        arm._send = counting_send  # type: ignore[method-assign]
        plan = point_to_point(arm.robot, arm.joints(), np.zeros(6), 1.0, profile="quintic")
        with pytest.raises(MoveStopped, match=r"puma: stopped on request at sample 20 "
                           r"\(t = 0\.200 s\); the arm holds where it is") as info:
            arm.follow(plan)
        assert info.value.sample == 20 and info.value.time == pytest.approx(0.2)
        assert not isinstance(info.value, BusError)     # a user's stop is no bus failure
        # the stop's hold is the goal = the reading then; the moving physical arm runs on
        # past it, swings back and rests on its compliance within margin + slope of it
        sim = arm.link.simulator
        sim.clock.sleep_until(sim.clock.now() + 1.5)
        rest = sim.joint_positions()
        assert np.all(np.abs(rest - info.value.held) <= arm.sag_tolerance)
        sim.clock.sleep_until(sim.clock.now() + 1.0)
        assert np.all(np.abs(sim.joint_positions() - rest) <= arm.tolerance)


def test_gripper_goes_through_the_board() -> None:
    with connect("puma") as arm:
        arm.torque(True)
        arm.gripper(0.040)                 # half open: 90° on the linear calibration
        assert arm.link.read_value(BOARD_ID, 34, 1) == 90


def test_scara_prismatic_axis_moves_with_the_servos() -> None:
    with connect("scara") as arm:
        arm.torque(True)
        goal = np.array([0.3, -0.5, 0.150, 0.2])
        report = arm.move_to(goal)                    # the shortest move: l5 at 50 mm/s
        assert report.arrived, report.summary()
        assert report.duration >= (0.150 - 0.020) / 0.05
        assert abs(arm.link.simulator.joint_positions()[2] - 0.150) < 1e-3
        # arrived within 1 mm: the board says so too, though its PI loop, closed on
        # the sensor's 0.3 mm noise, never stops dithering at more than a speed unit
        assert arm.link.read_value(BOARD_ID, 46, 1) == 0


def test_a_device_left_behind_within_its_tolerance_does_not_crawl_after_arriving() -> None:
    """The stream's last samples barely move, so their speeds round to the slowest units
    (0.1 mm/s each on the board's axis). When the goals that took the axis through its
    last 0.3 mm are lost, it stops short and those last samples send it on at that crawl
    (the ideal board: it moves at the speed it is sent from where it is); it is within
    its 1 mm arrival tolerance, so the move arrives at once, and the goal sent again then
    must bring it in, not over seconds with the board's moving flag up."""
    with connect("scara", "ideal") as arm:
        arm.torque(True)
        goal = np.array([0.3, -0.5, 0.080, 0.2])
        last = round(goal[2] / BOARD_LENGTH_UNIT)
        crawl: list[int] = []

        def lost(packet: Packet) -> bool:
            _, code, params = packet
            if code != Instruction.SYNC_WRITE or crawl:
                return False
            k = 2 + 5 * params[2::5].index(BOARD_ID)
            to, speed = params[k + 1] | params[k + 2] << 8, params[k + 3] | params[k + 4] << 8
            if to == last and speed <= 3:
                crawl.append(speed)          # the tail, and the loss is over
            return not crawl and to >= last - 3

        spy = Spy(arm, drop=lost)
        report = arm.move_to(goal, 0.8, fit=True)    # quintic: the tail barely moves
        assert spy.dropped and crawl and report.arrived, report.summary()
        sim = arm.link.simulator
        sim.clock.sleep_until(sim.clock.now() + 0.5)
        assert arm.link.read_value(BOARD_ID, 46, 1) == 0          # the board's moving flag
        assert sim.joint_positions()[2] == pytest.approx(goal[2], abs=1e-9)


def test_wrong_servo_model_is_reported() -> None:
    with connect("puma") as arm:
        sim = arm.link.simulator
        robot = arm.robot
    # the SCARA's file (AX-12A at IDs 1..3) against the PUMA's bus (RX-64 at 2, RX-28 at 3)
    from armlab.bus.client import Bus
    from armlab.bus.transport import SimTransport
    bus = Bus(SimTransport(sim, "sim://puma", 1_000_000))
    arm = Arm(load_robot("scara"), bus)
    with pytest.raises(DriverError, match="model number"):
        arm.check()
    assert robot.name == "puma"


def test_a_joint_at_the_end_of_a_swing_has_not_arrived() -> None:
    """The SCARA's first joint (0.3 kg·m² on the compliance ramp's 9 N·m/rad) overshoots a
    1 s move of 30° and swings back at about 0.9 Hz; at the end of a swing two readings
    50 ms apart agree to a unit. Arrived means it rests there: where the report says it
    is, it still is a second later, within margin + slope of the goal."""
    with connect("scara") as arm:
        arm.torque(True)
        goal = arm.model.home + np.radians([30.0, -20.0, 0.0, 10.0])
        report = arm.move_to(goal, 1.0, settle=10.0)     # lightly damped: it swings a while
        assert report.arrived, report.summary()
        assert np.all(np.abs(report.final - goal) <= arm.sag_tolerance)
        sim = arm.link.simulator
        sim.clock.sleep_until(sim.clock.now() + 1.0)
        assert np.all(np.abs(sim.joint_positions() - report.final) <= arm.tolerance)

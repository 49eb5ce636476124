"""``sim://ROBOT`` on the physics: the URL's options, the AX/RX registers as the servo
model's SI joint-space inputs (ROBOTIS's e-Manual: compliance margin and slope, punch,
torque limit, moving speed, the shutdown mask), and the physical servo on the arm's plant:
a payload sags by the compliance law's amount, a too-short move lags, an overload trips
and latches; ``?servo=ideal`` keeps the closed-form servo."""

from __future__ import annotations

import math

import numpy as np
import pytest

from armlab.bus import Arm, open_bus
from armlab.bus.control_table import control_table
from armlab.bus.conversions import slope_step
from armlab.bus.errors import TransportError
from armlab.bus.protocol import Decoder, ErrorBit, Packet, encode_read, encode_write, le16
from armlab.bus.sim import SimBus, VirtualClock
from armlab.bus.sim.options import SimOptions, split_options
from armlab.bus.sim.physical import PhysicalServo
from armlab.bus.sim.servo import Servo
from armlab.bus.sim.servo_registers import joint_registers
from armlab.dynamics import gravity_torques
from armlab.model import ServoBinding, get_servo, load_model
from armlab.trajectory import point_to_point

AX = get_servo("AX-12A")
TABLE = control_table("AX-12A")
RES = math.radians(300) / 1023          # rad per AX position unit
RPM = 2 * math.pi / 60


# --- the URL's options -------------------------------------------------------------------

def test_options_default_to_the_physics_held_at_power_up() -> None:
    assert SimOptions.parse("") == SimOptions() == SimOptions("physics", "own", 0.0, "held")
    assert SimOptions.parse("payload=0.5") == SimOptions("physics", "own", 0.5)
    assert SimOptions.parse("engine=mujoco") == SimOptions("physics", "mujoco", 0.0)
    assert SimOptions.parse("power=limp") == SimOptions("physics", "own", 0.0, "limp")
    assert split_options("puma") == ("puma", "")
    assert split_options("puma?servo=ideal&payload=0") == ("puma", "servo=ideal&payload=0")
    assert SimOptions.parse("servo=physics") == SimOptions("physics", "own", 0.0)
    assert SimOptions.parse("servo=ideal") == SimOptions("ideal", "own", 0.0)
    assert (SimOptions.parse("servo=physics&engine=mujoco&payload=0.25")
            == SimOptions("physics", "mujoco", 0.25))


@pytest.mark.parametrize(("query", "words"), [
    ("servo=perfect", ["servo", "'perfect'", "physics, ideal"]),
    ("engine=ode", ["engine", "'ode'", "own, mujoco"]),
    ("payload=heavy", ["payload", "'heavy'", "kg"]),
    ("payload=-1", ["payload", "'-1'"]),
    ("payload=nan", ["payload", "'nan'"]),
    ("payload=1e9", ["payload", "0..100"]),
    ("speed=2", ["unknown option speed", "servo=physics|ideal"]),
    ("servo", ["'servo'", "name=value"]),
    ("servo=ideal&servo=physics", ["servo", "twice"]),
    ("servo=ideal&payload=0.5", ["payload", "ideal servo", "servo=physics"]),
    ("servo=ideal&engine=mujoco", ["engine", "ideal servo"]),
    ("servo=ideal&power=limp", ["power", "ideal servo"]),
    ("power=off", ["power", "'off'", "held, limp"]),
])
def test_bad_options_are_refused_naming_the_option(query: str, words: list[str]) -> None:
    with pytest.raises(TransportError) as info:
        open_bus(f"sim://puma?{query}", clock=VirtualClock())
    message = str(info.value)
    assert "\n" not in message and message.startswith(f"sim://puma?{query}: ")
    for word in words:
        assert word in message


def test_the_ideal_servo_is_the_closed_form_one() -> None:
    bus = open_bus("sim://puma?servo=ideal", clock=VirtualClock())
    sim = bus.transport.endpoint           # type: ignore[union-attr]
    assert sim.physics is None and sim.options.servo == "ideal"
    assert all(isinstance(d, Servo) for i, d in sim.devices.items() if i != 100)


# --- the registers in joint space ---------------------------------------------------------

@pytest.mark.parametrize(("value", "step"), [(1, 2), (2, 2), (3, 2), (4, 4), (7, 4), (8, 8),
                                             (31, 16), (32, 32), (63, 32), (64, 64),
                                             (127, 64), (128, 128), (254, 128)])
def test_the_slope_acts_in_powers_of_two(value: int, step: int) -> None:
    """The e-Manual's 7 steps: 1..3 → 2, 4..7 → 4, …, 128..254 → 128."""
    assert slope_step(value) == step


def _mem(**registers: int) -> bytearray:
    mem = TABLE.defaults()
    addresses = {"cw_limit": 6, "ccw_limit": 8, "shutdown": 18, "torque": 24,
                 "cw_margin": 26, "ccw_margin": 27, "cw_slope": 28, "ccw_slope": 29,
                 "goal": 30, "speed": 32, "limit": 34, "punch": 48}
    registers.setdefault("ccw_limit", 1023)
    for name, value in registers.items():
        a = addresses[name]
        mem[a] = value & 0xFF
        if name in ("cw_limit", "ccw_limit", "goal", "speed", "limit", "punch"):
            mem[a + 1] = value >> 8
    return mem


def test_registers_map_to_joint_space_si() -> None:
    no_load = 59 * RPM
    mem = _mem(torque=1, cw_margin=3, ccw_margin=5, cw_slope=40, ccw_slope=8, goal=600,
               speed=100, limit=512, punch=64, shutdown=0x24)
    r = joint_registers(ServoBinding(AX, 1), TABLE, mem, no_load)
    assert r.torque_enable and r.shutdown_on_overload
    assert r.goal == pytest.approx(88 * RES)
    assert r.speed_cap == pytest.approx(100 * 0.111 * RPM, rel=1e-3)
    # present below the goal (CW of it) is a positive error: the CW margin and slope
    assert (r.margin_pos, r.margin_neg) == pytest.approx((3 * RES, 5 * RES))
    assert (r.slope_pos, r.slope_neg) == pytest.approx((32 * RES, 8 * RES))
    assert r.punch == pytest.approx(64 / 1023)
    assert r.torque_limit == pytest.approx(512 / 1023)


def test_a_reversed_servo_maps_ccw_to_the_joint_s_positive_error() -> None:
    mem = _mem(torque=1, cw_margin=3, ccw_margin=5, cw_slope=40, ccw_slope=8, goal=600)
    r = joint_registers(ServoBinding(AX, 1, reversed=True), TABLE, mem, 1.0)
    assert r.goal == pytest.approx(-88 * RES)
    assert (r.margin_pos, r.margin_neg) == pytest.approx((5 * RES, 3 * RES))
    assert (r.slope_pos, r.slope_neg) == pytest.approx((8 * RES, 32 * RES))


def test_moving_speed_zero_is_no_cap_and_a_fast_one_is_capped_by_no_load() -> None:
    binding = ServoBinding(AX, 1)
    assert joint_registers(binding, TABLE, _mem(speed=0), 6.0).speed_cap == 0.0
    assert joint_registers(binding, TABLE, _mem(speed=1023), 6.0).speed_cap == 6.0


def test_shutdown_mask_without_overload_and_wheel_mode() -> None:
    binding = ServoBinding(AX, 1)
    r = joint_registers(binding, TABLE, _mem(torque=1, shutdown=0x04), 6.0)
    assert r.torque_enable and not r.shutdown_on_overload
    wheel = joint_registers(binding, TABLE, _mem(torque=1, ccw_limit=0), 6.0)
    assert not wheel.torque_enable         # no position control in wheel mode
    assert not joint_registers(binding, TABLE, _mem(torque=0), 6.0).torque_enable


def test_sim_bus_refuses_bad_options_as_arguments() -> None:
    with pytest.raises(TransportError, match="option servo='fast'"):
        SimBus(load_model("puma"), clock=VirtualClock(), options=SimOptions("fast"))


# --- the physical servo on the plant ------------------------------------------------------

PUMA = load_model("puma")
POSE = np.radians([0.0, 30.0, -10.0, 0.0, 45.0, 0.0])
SHOULDER = 1                       # joint 2, the RX-64 that holds the arm up


def _sim(url_options: str = "servo=physics",
         pose: np.ndarray = POSE) -> tuple[SimBus, VirtualClock]:
    clock = VirtualClock()
    options = SimOptions.parse(url_options)
    return SimBus(PUMA, clock=clock, pose=pose, options=options), clock


def _status(bus: SimBus, data: bytes) -> Packet:
    (reply,) = bus.transact(data)
    (packet,) = Decoder().feed(reply.data)
    return packet


def _read(bus: SimBus, sid: int, address: int) -> tuple[int, int]:
    """(value, error bits) of a two-byte READ."""
    p = _status(bus, encode_read(sid, address, 2))
    return p.value(), p.code


def _torque_on(bus: SimBus) -> None:
    for sid in range(1, 7):
        assert _status(bus, encode_write(sid, 24, b"\x01")).code == 0


def test_the_physics_url_runs_on_the_physics() -> None:
    bus = open_bus("sim://puma?servo=physics", clock=VirtualClock())
    sim = bus.transport.endpoint           # type: ignore[union-attr]
    assert sim.options == SimOptions("physics", "own", 0.0) and sim.physics is not None
    assert all(isinstance(d, PhysicalServo) for i, d in sim.devices.items() if i != 100)


def test_a_payload_sags_by_the_compliance_law() -> None:
    """At rest the drive holds the gravity torque u·τs on the compliance ramp, so the
    joint rests |e| = margin + slope·(u − punch)/(1 − punch) from its goal (e-Manual
    defaults: margin 1, slope 32, punch 32/1023, torque limit 1023), toward gravity."""
    payload = 0.25
    bus, clock = _sim(f"payload={payload}")
    goal = {sid: _read(bus, sid, 30)[0] for sid in range(1, 7)}
    _torque_on(bus)
    clock.advance(3.0)
    present = _read(bus, 2, 36)[0]
    binding = PUMA.joints[SHOULDER].servo
    assert binding is not None
    q = bus.joint_positions()
    tau = gravity_torques(PUMA, q, payload=payload)[SHOULDER]
    stall = binding.model.rating_at(PUMA.supply_voltage).stall_torque
    u, p = abs(tau) / stall, 32 / 1023
    assert u > p                                    # on the ramp, not inside the margin
    sag = 1 + 32 * (u - p) / (1 - p)                # raw units
    assert sag > 3
    error = binding.direction * (goal[2] - present)  # joint-space error, raw units
    assert abs(abs(error) - sag) <= 0.5 + 1e-6      # the reading's rounding
    assert np.sign(error) == np.sign(tau)           # it sags the way gravity pulls
    load = _read(bus, 2, 40)[0]
    assert abs((load & 1023) - u * 1023) <= 1.0     # the drive's torque, 1/1023 stall
    # the ideal servo has no sag: it stops on its goal
    ideal, clock = _sim("servo=ideal")
    _torque_on(ideal)
    clock.advance(3.0)
    assert _read(ideal, 2, 36)[0] == goal[2]


def test_an_overload_trips_after_the_overload_time_and_latches() -> None:
    bus, clock = _sim()
    _torque_on(bus)
    clock.advance(2.0)
    held = bus.joint_positions()[SHOULDER]                   # resting, sagging
    tau = gravity_torques(PUMA, bus.joint_positions())[SHOULDER]
    binding = PUMA.joints[SHOULDER].servo
    assert binding is not None
    stall = binding.model.rating_at(PUMA.supply_voltage).stall_torque
    limit = round(0.5 * abs(tau) / stall * 1023)              # half what holding needs
    assert limit > 32                                         # above the punch
    assert _status(bus, encode_write(2, 34, le16(limit))).code == 0
    overload = int(ErrorBit.OVERLOAD)
    written, tripped = clock.now(), None
    while tripped is None and clock.now() < written + 0.5:
        clock.advance(0.005)
        value, bits = _read(bus, 2, 34)
        if bits & overload:
            tripped = clock.now() - written
            assert value == 0                               # shutdown: limp
        else:
            assert value == limit
    # the drive first saturates as the joint gives way, then 50 ms of that trip it
    assert tripped is not None and 0.050 <= tripped <= 0.150
    clock.advance(1.0)
    assert _read(bus, 2, 36)[1] & overload                    # latched
    fell = abs(bus.joint_positions()[SHOULDER] - held)
    assert fell > math.radians(5)                             # a limp joint falls
    # writing the torque limit re-arms it: it lifts the arm back
    assert _status(bus, encode_write(2, 34, le16(1023))).code == 0
    clock.advance(2.0)
    assert not _read(bus, 2, 36)[1] & overload
    assert abs(bus.joint_positions()[SHOULDER] - held) < math.radians(0.5)


def test_arrived_is_settled_short_of_the_goal_under_a_payload() -> None:
    """A sagging servo never comes within its margin: 'arrived' is 'settled within
    margin + slope' (Arm.sag_tolerance), not a fixed 1.5 units."""
    with Arm.connect("puma", "sim://puma?payload=0.25", clock=VirtualClock()) as arm:
        report = arm.move_to(POSE, 1.0)
        off = np.abs(report.final - report.goal)
        assert report.arrived
        assert off[SHOULDER] > arm.tolerance[SHOULDER]        # it sags past the margin
        assert np.all(off <= arm.sag_tolerance)
        # a trajectory may start at the goal the arm holds, sagging as it does
        plan = point_to_point(arm.robot, POSE, POSE + np.radians([10, 0, 0, 0, 0, 0]), 0.5)
        # the base joint swings about its goal (±5 units) for 1.5 s after it: settle longer
        assert arm.follow(plan, settle=3.0).arrived


def test_a_too_short_move_lags() -> None:
    """60° of the base joint in 0.35 s asks 1.875·60°/0.35 s = 321°/s at the peak, 91 % of
    the AX-12A's 59 rpm (354°/s) no-load speed, where its speed-torque line leaves 9 % of
    the stall torque to accelerate the arm: the physical servo falls behind; the ideal one
    (no inertia) ends the stream on its goal."""
    goal = np.radians([60.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    lag = {servo: _stream_lag(f"sim://puma?servo={servo}", goal)
           for servo in ("physics", "ideal")}
    assert lag["physics"] > math.radians(5)
    assert lag["physics"] > 3 * abs(lag["ideal"])


def _stream_lag(url: str, goal: np.ndarray) -> float:
    """The most the base joint falls behind a 0.35 s move while it is streamed (rad)."""
    with Arm.connect("puma", url, clock=VirtualClock()) as arm:
        plan = point_to_point(arm.robot, arm.joints(), goal, 0.35)
        seen: list[tuple[float, float]] = []
        start = arm.clock.now()
        arm.follow(plan, settle=0.0, measure_period=0.01,
                   on_measure=lambda q: seen.append((arm.clock.now() - start, q[0])))
        ref = np.interp([t for t, _ in seen], plan.t - plan.t[0], plan.q[:, 0])
        if "ideal" not in url:
            assert arm.move_to(goal, 0.35).arrived          # it gets there, late
        return float(np.max(ref - np.array([q for _, q in seen])))


def test_the_power_up_settle_is_integrated_at_construction_and_a_server_keeps_up() -> None:
    # the first packet must not pay for the 3 s power-up settle (sim-bus's first reply was
    # late for a scan's timeout), nor a packet after a quiet spell for the whole spell
    from armlab.bus.sim.physics import POWER_UP_SETTLE
    from armlab.bus.sim.serving import BaseServer
    clock = VirtualClock()
    bus = SimBus(load_model("puma"), clock=clock)
    assert bus.physics is not None
    assert bus.physics.plant.t >= POWER_UP_SETTLE - 1e-9
    assert bus.physics.plant_time(clock.now()) == pytest.approx(bus.physics.plant.t)
    clock.advance(0.5)
    before = bus.physics.plant.t
    BaseServer(bus, None).idle()                  # what the servers call while idle
    assert bus.physics.plant.t == pytest.approx(before + 0.5, abs=1e-3)


@pytest.mark.parametrize("wrapper", ["legacy board", "fault injector"])
def test_a_server_keeps_the_physics_up_through_what_wraps_the_bus(wrapper: str) -> None:
    # the legacy board's emulator hid keep_up from sim-bus --legacy's idle loop
    from armlab.bus.legacy import emulated_board
    from armlab.bus.sim.faults import Faults, FaultyBus
    from armlab.bus.sim.serving import BaseServer
    clock = VirtualClock()
    model = load_model("puma")
    if wrapper == "legacy board":
        served = emulated_board(model, clock=clock)
        inner = served.bus
    else:
        inner = SimBus(model, clock=clock)
        served = FaultyBus(inner, Faults())
    assert isinstance(inner, SimBus) and inner.physics is not None
    clock.advance(0.5)
    before = inner.physics.plant.t
    BaseServer(served, None).idle()
    assert inner.physics.plant.t == pytest.approx(before + 0.5, abs=1e-3)


def test_a_server_catches_the_physics_up_before_it_takes_clients() -> None:
    # sim-bus makes its bus, then spends a second or so (compiling the gravity torques)
    # before it serves: the SDK's first PING timed out while that gap was integrated
    import threading

    from armlab.bus.sim.server import serve
    clock = VirtualClock()
    bus = SimBus(load_model("puma"), clock=clock)
    assert bus.physics is not None
    clock.advance(1.0)
    seen: list[float] = []
    stop = threading.Event()

    def ready(url: str) -> None:
        assert bus.physics is not None
        seen.append(bus.physics.plant.t - bus.physics.plant_time(clock.now()))
        stop.set()

    serve(bus, stop, tcp=0, ready=ready)
    assert seen and abs(seen[0]) <= 1e-3


def test_the_feed_forward_drives_the_arm_through_the_bus() -> None:
    """Model-based control of the position servos on the arm itself: the goals
    armlab.control.servo_feedforward pre-compensates for the sag its servo model predicts,
    streamed by the driver as any motion, end the move closer to the reference than the
    plain goals (the PUMA with 250 g: the shoulder's sag is most of the plain error)."""
    from armlab import sampled_motion
    from armlab.control import servo_feedforward
    from armlab.sim import ServoBank
    from armlab.trajectory import point_to_point

    ends = {}
    for control in ("none", "feedforward"):
        with Arm.connect("puma", "sim://puma?payload=0.25", clock=VirtualClock()) as arm:
            plan = point_to_point(arm.robot, arm.model.home, POSE, 2.0, "quintic", 0.01)
            s = plan.samples()
            goals = s.q
            if control == "feedforward":
                goals, _ = servo_feedforward(arm.model, ServoBank(arm.model), s.q, s.qd,
                                             s.qdd, payload=0.25)
            arm.move_to(goals[0], 1.0)      # the arm holds the stream's first goal
            motion = sampled_motion(arm.model, s.t, goals, np.gradient(goals, s.t, axis=0),
                                    np.zeros_like(goals))
            report = arm.follow(motion, settle=2.0)
            ends[control] = np.abs(arm.joints() - POSE)[SHOULDER]
            assert report.sent == len(s.t)
    assert ends["none"] > 5 * RES                       # the plain goal leaves it sagging
    assert ends["feedforward"] < ends["none"] / 3        # the compensated one does not

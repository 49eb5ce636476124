"""The simulated servos and board move, load and fail as ROBOTIS's manuals and the founding
document say, on a virtual clock: arrival time = distance / speed, speed 0 = the no-load speed,
present speed and the moving flag, load = gravity torque / stall torque, overload shutdown, the
board's prismatic axis, its noisy 20 ms sensor, and the gripper's pulses."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from armlab.bus.protocol import Decoder, ErrorBit, encode_ping, encode_read, encode_write, le16
from armlab.bus.sim import SimBus, VirtualClock
from armlab.bus.sim.options import SimOptions
from armlab.dynamics import gravity_torques
from armlab.model import RobotModel, load_model

# ROBOTIS's units, typed here: position 300° over 0..1023, speed 0.111 rpm
POSITION_UNIT = math.radians(300) / 1023
SPEED_UNIT = 0.111 * 2 * math.pi / 60
ARMS = ("puma", "scara", "anthropomorphic")


def make(model: str | RobotModel = "puma", **kw: object) -> tuple[SimBus, VirtualClock]:
    """The IDEAL servos (``sim://ROBOT?servo=ideal``), deliberately: these tests pin the
    closed-form motion (distance over speed, the gravity load register, the board's
    constant-speed axis); the physical servos are tests/test_bus_sim_physics.py's."""
    clock = VirtualClock()
    robot = load_model(model) if isinstance(model, str) else model
    kw.setdefault("options", SimOptions("ideal"))
    return SimBus(robot, clock=clock, **kw), clock  # type: ignore[arg-type]


def status(bus: SimBus, data: bytes) -> tuple[ErrorBit, bytes]:
    (reply,) = bus.transact(data)
    (packet,) = Decoder().feed(reply.data)
    return packet.error, packet.params


def read(bus: SimBus, sid: int, address: int, count: int = 2) -> int:
    err, params = status(bus, encode_read(sid, address, count))
    assert err == 0, err.describe()
    return int.from_bytes(params, "little")


def write(bus: SimBus, sid: int, address: int, data: bytes) -> ErrorBit:
    return status(bus, encode_write(sid, address, data))[0]


def signed(value: int) -> int:
    """Bits 0-9 magnitude, bit 10 clockwise → signed (typed from the spec)."""
    return -(value & 1023) if value & 1024 else value & 1023


# --------------------------------------------------------------------------------------
# Servo motion
# --------------------------------------------------------------------------------------

def test_arrives_in_distance_over_speed() -> None:
    bus, clock = make()
    assert write(bus, 1, 24, b"\x01") == 0
    assert write(bus, 1, 30, le16(812) + le16(100)) == 0
    duration = 300 * POSITION_UNIT / (100 * SPEED_UNIT)          # ≈ 1.32 s
    clock.sleep_until(duration / 2)
    assert abs(read(bus, 1, 36) - 662) <= 1
    assert read(bus, 1, 46, 1) == 1
    assert read(bus, 1, 38) == 100                    # counter-clockwise: bit 10 clear
    clock.sleep_until(duration - 1e-3)
    assert read(bus, 1, 46, 1) == 1 and read(bus, 1, 36) in (811, 812)
    clock.sleep_until(duration + 1e-3)
    assert (read(bus, 1, 36), read(bus, 1, 46, 1), read(bus, 1, 38)) == (812, 0, 0)
    assert bus.joint_positions()[0] == pytest.approx(300 * POSITION_UNIT)


def test_clockwise_motion_sets_bit_10() -> None:
    bus, clock = make()
    write(bus, 1, 24, b"\x01")
    write(bus, 1, 30, le16(400) + le16(50))
    clock.advance(0.1)
    assert read(bus, 1, 38) == 1024 + 50
    expected = 512 - 0.1 * 50 * SPEED_UNIT / POSITION_UNIT
    assert abs(read(bus, 1, 36) - expected) <= 0.5


@pytest.mark.parametrize("speed", [0, 1023])
def test_speed_0_and_too_fast_are_the_no_load_speed(speed: int) -> None:
    """AX-12A at 12 V: 59 rpm no-load (the data sheet), whatever the register asks above."""
    bus, clock = make()
    write(bus, 1, 24, b"\x01")
    write(bus, 1, 30, le16(1000) + le16(speed))
    no_load = 59 * 2 * math.pi / 60
    duration = 488 * POSITION_UNIT / no_load
    clock.advance(duration / 2)
    assert read(bus, 1, 38) == round(59 / 0.111)
    clock.sleep_until(duration - 1e-4)
    assert read(bus, 1, 46, 1) == 1
    clock.sleep_until(duration + 1e-4)
    assert read(bus, 1, 46, 1) == 0 and read(bus, 1, 36) == 1000


def test_rx_speed_capped_at_the_rating_at_the_model_supply() -> None:
    model = load_model("puma")
    rating = model.joints[1].servo.model.rating_at(model.supply_voltage)   # type: ignore
    bus, clock = make(model)
    write(bus, 2, 24, b"\x01")
    write(bus, 2, 30, le16(800))
    clock.advance(0.01)
    assert read(bus, 2, 38) == round(rating.no_load_speed / SPEED_UNIT)


def test_torque_off_holds_still_and_on_sets_out() -> None:
    bus, clock = make()
    write(bus, 1, 30, le16(600) + le16(200))
    clock.advance(2.0)
    assert (read(bus, 1, 36), read(bus, 1, 46, 1), read(bus, 1, 38)) == (512, 0, 0)
    write(bus, 1, 24, b"\x01")
    t0 = clock.now()
    clock.sleep_until(t0 + 88 * POSITION_UNIT / (200 * SPEED_UNIT) + 1e-3)
    assert read(bus, 1, 36) == 600
    write(bus, 1, 30, le16(700))
    clock.advance(0.05)
    write(bus, 1, 24, b"\x00")                         # off mid-move: it stops there
    stopped = read(bus, 1, 36)
    clock.advance(1.0)
    assert read(bus, 1, 36) == stopped and 600 < stopped < 700
    assert read(bus, 1, 46, 1) == 0


def test_a_new_speed_mid_move_continues_from_where_it_is() -> None:
    bus, clock = make()
    write(bus, 1, 24, b"\x01")
    write(bus, 1, 30, le16(900) + le16(100))
    clock.advance(0.5)
    p = 512 + 0.5 * 100 * SPEED_UNIT / POSITION_UNIT
    write(bus, 1, 32, le16(300))
    clock.advance(0.2)
    p += 0.2 * 300 * SPEED_UNIT / POSITION_UNIT
    assert abs(read(bus, 1, 36) - p) <= 0.5


def test_present_position_is_rounded_to_the_resolution() -> None:
    bus, _ = make()
    q = bus.model.home.copy()
    q[0] = 0.3
    bus.set_joint_positions(q)
    raw = 512 + 0.3 / POSITION_UNIT
    assert read(bus, 1, 36) == round(raw) == read(bus, 1, 30)
    assert bus.joint_positions()[0] == pytest.approx(0.3)


def test_wheel_mode_holds_still() -> None:
    bus, clock = make()
    write(bus, 1, 6, le16(0) + le16(0))
    write(bus, 1, 24, b"\x01")
    assert write(bus, 1, 30, le16(900)) == 0
    clock.advance(1.0)
    assert read(bus, 1, 36) == 512


# --------------------------------------------------------------------------------------
# Load
# --------------------------------------------------------------------------------------

def _reversed(model: RobotModel, index: int) -> RobotModel:
    joints = list(model.joints)
    binding = joints[index].servo
    assert binding is not None
    joints[index] = dataclasses.replace(joints[index],
                                        servo=dataclasses.replace(binding, reversed=True))
    return dataclasses.replace(model, joints=tuple(joints))


def _torque_on(bus: SimBus) -> None:
    for joint in bus.model.joints:
        if joint.servo is not None:
            write(bus, joint.servo.bus_id, 24, b"\x01")


def _loads_agree(bus: SimBus) -> None:
    """Every servo's present load, converted back to N·m, is the gravity torque."""
    model = bus.model
    tau = gravity_torques(model, bus.joint_positions())
    for i, joint in enumerate(model.joints):
        if joint.servo is None:
            continue
        stall = joint.servo.model.rating_at(model.supply_voltage).stall_torque
        direction = -1 if joint.servo.reversed else 1
        load = signed(read(bus, joint.servo.bus_id, 40)) * stall / 1023 * direction
        assert load == pytest.approx(tau[i], abs=stall / 1023), (joint.name, load, tau[i])


@pytest.mark.parametrize("arm", ARMS)
def test_load_is_the_gravity_torque_at_random_poses(arm: str) -> None:
    bus, clock = make(arm)
    rng = np.random.default_rng(5)
    _torque_on(bus)
    for _ in range(40):
        bus.set_joint_positions(rng.uniform(bus.model.lower, bus.model.upper))
        clock.advance(0.01)
        _loads_agree(bus)


def test_reversed_joint_flips_the_load_direction_and_the_scale() -> None:
    model = _reversed(load_model("puma"), 1)
    bus, _ = make(model)
    q = model.home.copy()
    q[1] = 0.5
    bus.set_joint_positions(q)
    assert read(bus, 2, 36) == round(512 - 0.5 / POSITION_UNIT)
    _torque_on(bus)
    assert gravity_torques(model, bus.joint_positions())[1] < 0
    assert read(bus, 2, 40) & 1024 == 0         # negative joint torque, reversed: CCW
    _loads_agree(bus)


def test_load_is_zero_with_torque_off() -> None:
    bus, _ = make()
    q = bus.model.home.copy()
    q[1] = 1.2
    bus.set_joint_positions(q)
    assert read(bus, 2, 40) == 0


def test_load_follows_a_moving_arm() -> None:
    bus, clock = make()
    _torque_on(bus)
    write(bus, 2, 30, le16(800) + le16(60))
    for _ in range(10):
        clock.advance(0.13)
        _loads_agree(bus)


# --------------------------------------------------------------------------------------
# Overload and the other conditions
# --------------------------------------------------------------------------------------

def _loaded_puma() -> tuple[SimBus, VirtualClock, float]:
    """PUMA with θ2 at 1.2 rad: the RX-64 holds ≈ 2.27 N·m; returns its stall torque."""
    bus, clock = make()
    q = bus.model.home.copy()
    q[1] = 1.2
    bus.set_joint_positions(q)
    write(bus, 2, 24, b"\x01")
    stall = bus.model.joints[1].servo.model.rating_at(12.0).stall_torque  # type: ignore
    return bus, clock, stall


def test_overload_sets_the_bit_and_drops_the_torque_limit() -> None:
    bus, clock, stall = _loaded_puma()
    tau = abs(gravity_torques(bus.model, bus.joint_positions())[1])
    limit = math.floor(0.8 * tau / stall * 1023)        # 80 % of what the pose needs
    assert write(bus, 2, 34, le16(limit)) == 0            # it takes 50 ms to trip
    clock.advance(0.049)
    assert status(bus, encode_ping(2))[0] == 0
    assert read(bus, 2, 34) == limit
    clock.advance(0.002)
    assert status(bus, encode_ping(2))[0] == ErrorBit.OVERLOAD
    err, params = status(bus, encode_read(2, 34, 2))
    assert (err, int.from_bytes(params, "little")) == (ErrorBit.OVERLOAD, 0)
    assert bus.devices[2].alarm                         # alarm LED mask 36 has overload
    # limp: a new goal does not move it, and it exerts nothing
    before = bus.joint_positions()
    assert write(bus, 2, 30, le16(600)) == ErrorBit.OVERLOAD
    clock.advance(1.0)
    assert np.array_equal(bus.joint_positions(), before)
    assert status(bus, encode_read(2, 40, 2))[1] == b"\x00\x00"
    # writing the torque limit again re-arms it
    assert write(bus, 2, 34, le16(1023)) == 0
    clock.advance(1.0)
    assert read(bus, 2, 36) == 600
    # the other servos were never affected
    assert status(bus, encode_ping(3))[0] == 0


def test_overload_without_shutdown_is_reported_while_it_lasts() -> None:
    bus, clock, _ = _loaded_puma()
    write(bus, 2, 18, b"\x04")                           # shutdown on overheating only
    write(bus, 2, 17, b"\x00")                           # no alarm LED
    write(bus, 2, 34, le16(100))
    clock.advance(0.05)
    err, params = status(bus, encode_read(2, 34, 2))
    assert (err, int.from_bytes(params, "little")) == (ErrorBit.OVERLOAD, 100)
    assert not bus.devices[2].alarm
    assert write(bus, 2, 34, le16(1023)) == 0
    clock.advance(0.1)
    assert status(bus, encode_ping(2))[0] == 0


def test_a_brief_overload_does_not_trip() -> None:
    """The overload must last 50 ms: relieved in between, the timer starts again."""
    bus, clock, _ = _loaded_puma()
    for _ in range(5):
        write(bus, 2, 34, le16(10))
        clock.advance(0.03)
        assert status(bus, encode_ping(2))[0] == 0
        write(bus, 2, 34, le16(1023))
        clock.advance(0.03)
        assert status(bus, encode_ping(2))[0] == 0


def test_torque_off_is_never_overloaded() -> None:
    bus, clock, _ = _loaded_puma()
    write(bus, 2, 24, b"\x00")
    assert write(bus, 2, 34, le16(1)) == 0
    clock.advance(1.0)
    assert status(bus, encode_ping(2))[0] == 0
    assert read(bus, 2, 34) == 1


def test_overheating_and_input_voltage() -> None:
    bus, _ = make()
    assert write(bus, 1, 11, b"\x1e") == ErrorBit.OVERHEATING      # limit 30 °C < 32 °C
    err, params = status(bus, encode_read(1, 34, 2))
    assert (err, params) == (ErrorBit.OVERHEATING, b"\x00\x00")     # shut down
    write(bus, 1, 11, b"\x46")
    assert write(bus, 1, 34, le16(1023)) == 0                       # re-armed
    assert write(bus, 1, 13, b"\x6e") == ErrorBit.INPUT_VOLTAGE     # max 11 V < 12 V
    err, params = status(bus, encode_read(1, 34, 2))
    assert (err, params) == (ErrorBit.INPUT_VOLTAGE, le16(1023))    # not in the mask


# --------------------------------------------------------------------------------------
# The board: prismatic axis, sensor, gripper
# --------------------------------------------------------------------------------------

def test_prismatic_axis_moves_at_the_micromotor_speed() -> None:
    bus, clock = make("scara")
    assert read(bus, 100, 6, 4) == 200 | 2000 << 16        # limits from the joint: 20..200 mm
    assert read(bus, 100, 30) == 200                         # home: l5 = 20 mm
    write(bus, 100, 24, b"\x01")
    assert write(bus, 100, 30, le16(1000) + le16(0)) == 0    # 0 = maximum, 50 mm/s
    clock.sleep_until(0.8)
    assert read(bus, 100, 38) == 500 and read(bus, 100, 46, 1) == 1
    assert bus.joint_positions()[2] == pytest.approx(0.060)
    clock.sleep_until(1.6 + 1e-4)
    assert read(bus, 100, 46, 1) == 0 and read(bus, 100, 38) == 0
    assert bus.joint_positions()[2] == pytest.approx(0.100)
    write(bus, 100, 30, le16(800) + le16(100))              # 10 mm/s back up
    clock.advance(1.0)
    assert read(bus, 100, 38) == 1024 + 100
    assert bus.joint_positions()[2] == pytest.approx(0.090)
    write(bus, 100, 32, le16(1023))                          # capped at 50 mm/s
    clock.advance(0.01)
    assert read(bus, 100, 38) == 1024 + 500


def test_prismatic_goal_checks() -> None:
    bus, clock = make("scara")
    write(bus, 100, 8, le16(1500))
    assert write(bus, 100, 30, le16(1600)) == ErrorBit.ANGLE_LIMIT
    assert write(bus, 100, 30, le16(2001)) == ErrorBit.RANGE
    assert write(bus, 100, 30, le16(199)) == ErrorBit.RANGE
    assert read(bus, 100, 30) == 200
    clock.advance(1.0)                                        # torque off: no motion
    assert write(bus, 100, 30, le16(1500)) == 0
    clock.advance(1.0)
    assert bus.joint_positions()[2] == pytest.approx(0.020)


def test_board_without_an_axis() -> None:
    bus, _ = make("puma")
    assert write(bus, 100, 30, le16(500)) == ErrorBit.RANGE
    assert write(bus, 100, 32, le16(5)) == ErrorBit.RANGE
    assert read(bus, 100, 36) == 0 and read(bus, 100, 40) == 0
    assert write(bus, 100, 34, b"\x10") == 0                 # the gripper still works


def _hold_and_sample(seed: int, n: int) -> np.ndarray:
    bus, clock = make("scara", seed=seed)
    q = bus.model.home.copy()
    q[2] = 0.1
    bus.set_joint_positions(q)
    out = []
    for k in range(n):
        clock.sleep_until(k * 0.020 + 0.005)
        out.append(read(bus, 100, 36))
    return np.array(out)


def test_sensor_noise_statistics() -> None:
    n = 4000
    samples = _hold_and_sample(11, n)
    sigma = 3.0                                   # 0.3 mm in 0.1 mm units
    spread = math.sqrt(sigma ** 2 + 1 / 12)       # plus the rounding to whole units
    assert abs(samples.mean() - 1000) < 4 * spread / math.sqrt(n)
    assert samples.std() == pytest.approx(spread, rel=0.06)
    assert np.array_equal(samples[:50], _hold_and_sample(11, 50))
    assert not np.array_equal(samples[:50], _hold_and_sample(12, 50))


def test_sensor_updates_every_20_ms_and_echo_matches() -> None:
    bus, clock = make("scara", seed=3)
    q = bus.model.home.copy()
    q[2] = 0.15
    bus.set_joint_positions(q)
    readings = []
    for slot in range(20):
        clock.sleep_until(slot * 0.020 + 0.001)
        first = read(bus, 100, 36, 6)
        clock.sleep_until(slot * 0.020 + 0.019)
        assert read(bus, 100, 36, 6) == first                # held within the slot
        length = first & 0xFFFF
        echo = first >> 32
        assert echo == pytest.approx(2 * length * 1e-4 / 343 * 1e6, abs=1)
        readings.append(length)
    assert len(set(readings)) > 5                            # a new measurement each slot
    assert abs(np.mean(readings) - 1500) < 4


def test_sensor_follows_the_moving_axis() -> None:
    bus, clock = make("scara", seed=1)
    write(bus, 100, 24, b"\x01")
    write(bus, 100, 30, le16(2000) + le16(200))              # 20 mm/s
    for k in range(1, 40):
        clock.sleep_until(k * 0.05)
        # the reading is from the slot's start: up to 20 ms (0.4 mm) behind, plus noise
        true = 200 + 200 * (math.floor(k * 0.05 / 0.02) * 0.02)
        assert abs(read(bus, 100, 36) - true) < 5 * 3


def test_gripper_pulses() -> None:
    bus, _ = make("scara")
    assert read(bus, 100, 34, 1) == 90
    assert read(bus, 100, 44) == 0                 # PWM off with torque off
    write(bus, 100, 24, b"\x01")
    assert read(bus, 100, 44) == 1500
    for angle, pulse in ((0, 600), (180, 2400), (45, 1050)):
        assert write(bus, 100, 34, bytes((angle,))) == 0
        assert read(bus, 100, 44) == pulse
    assert write(bus, 100, 34, bytes((181,))) == ErrorBit.RANGE
    write(bus, 100, 10, le16(1000))
    write(bus, 100, 34, b"\x00")
    assert read(bus, 100, 44) == 1000
    assert read(bus, 100, 42, 1) == 120             # 12 V supply


@pytest.mark.parametrize(("pulse_min", "pulse_max", "pulse"), [(500, 501, 501), (501, 500, 501)])
def test_gripper_pulse_rounds_an_exact_half_up(pulse_min: int, pulse_max: int,
                                               pulse: int) -> None:
    """90° halfway between pulses 1 µs apart is an exact .5: up, as the firmware rounds
    (round() would give the even 500)."""
    bus, _ = make("scara")
    assert write(bus, 100, 10, le16(pulse_min) + le16(pulse_max)) == 0
    write(bus, 100, 24, b"\x01")
    assert read(bus, 100, 34, 1) == 90
    assert read(bus, 100, 44) == pulse


# --------------------------------------------------------------------------------------
# The gravity cache (the one numpy call of the per-packet path)
# --------------------------------------------------------------------------------------

def test_gravity_is_evaluated_at_most_once_a_millisecond_while_streaming() -> None:
    from armlab.bus.protocol import encode_sync_write
    bus, clock = make()
    _torque_on(bus)
    reads = [encode_read(sid, 36, 2) for sid in range(1, 7)]
    start = bus.load.evaluations
    cycles = 300
    for k in range(cycles):
        goal = le16(512 + k % 50) + le16(300)
        bus.transact(encode_sync_write(30, 4, {sid: goal for sid in range(1, 7)}))
        for data in reads:
            bus.transact(data)
        clock.advance(0.5e-3)                  # two cycles a millisecond
    assert bus.load.evaluations - start <= cycles // 2 + 1
    # at rest, once is enough however long it stays
    clock.advance(1.0)
    bus.transact(reads[0])
    rest = bus.load.evaluations
    for _ in range(100):
        clock.advance(0.1)
        for sid in range(1, 7):
            read(bus, sid, 40)
    assert bus.load.evaluations == rest

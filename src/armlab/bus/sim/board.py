"""The new controller board as a simulated bus device (ID 100, model number 2816; a project
decision, since the founding document's PIC board is not a bus device): the SCARA's prismatic axis,
its ultrasonic sensor, the gripper.

- **Prismatic axis** (the model's board-driven prismatic joint, the SCARA's ``l5``): with
  torque on it moves at constant speed toward the goal, at the moving speed (0.1 mm/s
  units; 0 = maximum) capped by the micromotor's 50 mm/s. The limit registers are set from
  the joint's limits (rounded outward, kept inside the registers' 200..2000); a goal
  outside them answers the ANGLE_LIMIT bit and is not taken, as a servo does.
  ``prismatic_present_speed`` is the motor's speed (not differentiated from the sensor),
  bit 10 set while retracting (decreasing length), as a servo's present speed.
- **Arms without a board-driven axis**: the axis registers exist, read 0, and refuse
  writes to ``prismatic_goal`` and ``prismatic_speed`` with the RANGE bit (there is
  nothing to drive), as a reserved address would.
- **SRF05-like sensor**: it measures every 20 ms of clock time (on the grid t = k·20 ms)
  the true length plus Gaussian noise, σ = 0.3 mm, from a seeded
  :class:`numpy.random.Generator`; ``prismatic_present`` is that reading and
  ``echo_time`` its echo in µs (distance = echo · 343 m/s / 2; the sensor is taken to
  measure ``l5`` itself). Between measurements the registers hold the last reading.
- **Gripper**: the goal angle 0..180° maps linearly onto the pulse registers (600..2400 µs
  by default, programmed from the model's gripper); ``gripper_present_pulse`` is that pulse
  while torque is on (the PWM runs) and 0 when it is off. The hobby servo is taken to
  follow its pulse at once.
"""

from __future__ import annotations

import math

import numpy as np

from armlab.bus.control_table import BOARD_ID, ControlTable, board_table
from armlab.bus.conversions import DIRECTION_BIT
from armlab.bus.protocol import ErrorBit
from armlab.bus.sim.device import Device, Motion, baud_code
from armlab.bus.sim.gravity import GravityLoad
from armlab.model import RobotModel

__all__ = ["MAX_SPEED", "SENSOR_NOISE", "SENSOR_PERIOD", "SPEED_OF_SOUND", "Board",
           "board_axis"]

MAX_SPEED = 0.050          # m/s, the 6 V micromotor's top speed on the axis
SENSOR_PERIOD = 0.020      # s between SRF05 measurements (the SRF05 needs ≥ 20 ms between pings)
SENSOR_NOISE = 0.3e-3      # m, standard deviation of one measurement
SPEED_OF_SOUND = 343.0     # m/s
ECHO_UNIT = 1e-6           # s per echo_time unit (µs)
GRIPPER_SPAN = 180         # degrees of the gripper goal's scale
VOLTAGE_UNIT = 0.1         # V per voltage-register unit
_RANGE = int(ErrorBit.RANGE)
_ANGLE = int(ErrorBit.ANGLE_LIMIT)

# board register addresses (the project's register map); the table test checks them against the data
LOWER, UPPER, PULSE_MIN, PULSE_MAX, TORQUE_ENABLE = 6, 8, 10, 12, 24
GOAL, SPEED, GRIPPER_GOAL, PRESENT, PRESENT_SPEED = 30, 32, 34, 36, 38
ECHO, VOLTAGE, GRIPPER_PULSE, MOVING = 40, 42, 44, 46


def board_axis(model: RobotModel) -> int | None:
    """Index of the board-driven prismatic joint, or None."""
    for i, j in enumerate(model.joints):
        if j.servo is None and j.prismatic:
            return i
    return None


class Board(Device):
    """The board of ``model`` (module docstring).

    ``q``: the axis' power-up length (m; ignored without an axis); ``t``: the clock time
    now (s); ``baud``: the bus's baud rate; ``seed``: the sensor noise's generator;
    ``load``: the arm's shared gravity load (None: a subclass moves the axis).
    """

    def __init__(self, model: RobotModel, *, load: GravityLoad | None, baud: int, t: float,
                 q: float, seed: int | None = None, table: ControlTable | None = None):
        super().__init__(table or board_table(), baud=baud,
                         supply_voltage=model.servo_supply)
        self.index = board_axis(model)
        self._unit = self.table.position_unit                     # m per length unit
        self._max_speed = MAX_SPEED / self._unit                  # units/s
        self._rng = np.random.default_rng(seed)
        self._sample_k: int | None = None
        self.mem[3] = BOARD_ID                # the table's default too; said once here
        self.mem[4] = baud_code(baud)
        if self.index is not None:
            self._program_limits(model)
        if model.gripper is not None:
            lo, hi = model.gripper.pulse_range
            self._put(PULSE_MIN, 2, round(lo))
            self._put(PULSE_MAX, 2, round(hi))
        self._load = load
        self.motion = Motion(q / self._unit if self.index is not None else 0.0, t)
        self._power_up(t)
        if self.index is not None and load is not None:
            load.attach(self.index, self.joint_value)

    def _program_limits(self, model: RobotModel) -> None:
        assert self.index is not None
        joint = model.joints[self.index]
        reg = self.table.register("prismatic_lower_limit")
        assert reg.lo is not None and reg.hi is not None
        lower = max(reg.lo, math.floor(joint.lower / self._unit + 1e-6))
        upper = min(reg.hi, math.ceil(joint.upper / self._unit - 1e-6))
        self._put(LOWER, 2, lower)
        self._put(UPPER, 2, upper)

    @property
    def has_axis(self) -> bool:
        return self.index is not None

    # -- state --------------------------------------------------------------------------
    def joint_value(self, t: float) -> float:
        """The axis' true length at ``t`` (m)."""
        return self.motion.at(t) * self._unit

    def place(self, q: float, t: float) -> None:
        """Put the axis at ``q`` (m), at rest, goal = present."""
        if self.index is None:
            return
        self.motion.place(q / self._unit, t)
        assert self._load is not None
        self._load.jumped()
        self._put(GOAL, 2, round(self.motion.p1))
        self._sample_k = None
        self._restart(t)

    def moved_by_hand(self, q: float, t: float) -> None:
        """A hand put the axis at ``q`` (m), still there; the registers are left alone (a
        board whose torque is on drives it back to its goal)."""
        if self.index is None:
            return
        self.motion.place(q / self._unit, t)
        assert self._load is not None
        self._load.jumped()
        self._restart(t)

    def _restart(self, t: float) -> None:
        driving = bool(self.mem[TORQUE_ENABLE]) and self.index is not None
        speed = 0.0
        if driving:
            v = self._get(SPEED)
            speed = self._max_speed if v == 0 else min(
                v * self.table.speed_unit / self._unit, self._max_speed)
        self.motion.go(t, float(self._get(GOAL)), speed)
        assert self._load is not None
        self._load.moved(self.motion.t1)

    def _power_up(self, t: float) -> None:
        if self.index is not None:
            self._put(GOAL, 2, round(self.motion.at(t)))
        self.mem[VOLTAGE] = round(self.supply_voltage / VOLTAGE_UNIT)
        self._sample_k = None
        self._restart(t)

    def observe(self, t: float) -> None:
        if self.index is not None:
            self._sample(t)

    def _sample(self, t: float) -> None:
        """The sensor's latest measurement by ``t`` (one per 20 ms grid slot)."""
        k = math.floor(t / SENSOR_PERIOD)
        if k == self._sample_k:
            return
        self._sample_k = k
        # the length when that echo was taken (not before the present motion began:
        # every change of motion observes first, so that slot is already measured)
        taken = max(k * SENSOR_PERIOD, self.motion.t0)
        measured = max(self.motion.at(taken) * self._unit
                       + float(self._rng.normal(0.0, SENSOR_NOISE)), 0.0)
        self._put(PRESENT, 2, min(round(measured / self._unit), 0xFFFF))
        echo = 2.0 * measured / SPEED_OF_SOUND / ECHO_UNIT
        self._put(ECHO, 2, min(round(echo), 0xFFFF))

    # -- registers ----------------------------------------------------------------------
    def gripper_pulse(self) -> int:
        """µs of the pulse the gripper goal angle asks for, an exact half rounded up (in
        integers, as the firmware computes it, not round()'s half to even)."""
        lo, hi = self._get(PULSE_MIN), self._get(PULSE_MAX)
        span = GRIPPER_SPAN
        return (lo * span + (hi - lo) * self.mem[GRIPPER_GOAL] + span // 2) // span

    def _check(self, trial: bytearray, start: int, end: int) -> int:
        if start < SPEED + 2 and end > GOAL:         # the axis' goal or speed
            if self.index is None:
                return _RANGE
            goal = trial[GOAL] | trial[GOAL + 1] << 8
            lower = trial[LOWER] | trial[LOWER + 1] << 8
            upper = trial[UPPER] | trial[UPPER + 1] << 8
            if start < GOAL + 2 and not lower <= goal <= upper:
                return _ANGLE
        return 0

    def _written(self, t: float, start: int, end: int) -> None:
        if start < SPEED + 2 and end > TORQUE_ENABLE:
            self._restart(t)

    def _refresh(self, t: float, start: int, end: int) -> None:
        if end <= PRESENT or start > MOVING:
            return
        m = self.motion
        rate = m.speed(t)
        value = round(abs(rate) * self._unit / self.table.speed_unit)
        self._put(PRESENT_SPEED, 2, value | (DIRECTION_BIT if rate < 0 else 0))
        self.mem[MOVING] = 1 if m.moving(t) else 0
        pulse = self.gripper_pulse() if self.mem[TORQUE_ENABLE] else 0
        self._put(GRIPPER_PULSE, 2, pulse)

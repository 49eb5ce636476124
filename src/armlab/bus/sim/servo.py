"""One simulated AX/RX servo: its control table (see :mod:`.device`), motion and load.

:class:`ServoDevice` is what every simulated AX/RX servo shares: the set-up, the
conditions and the goal check. :class:`Servo` is the *ideal* servo (``sim://ROBOT?servo=
ideal``), in closed form; the physical one, on the arm's dynamics, is
:class:`armlab.bus.sim.physical.PhysicalServo`.

Set-up, as the lab programs a servo: the ID from the model's :class:`ServoBinding`, the
baud-rate register from the bus's baud, the CW/CCW angle limits from the joint's limits
(rounded outward to whole positions, so a goal at the joint limit is accepted). At
power-up the goal is the present position and the torque limit is the max torque.

Ideal motion (torque on, torque limit > 0, not wheel mode): the position moves at constant
speed toward the goal, evaluated in closed form at each clock reading. The speed is the
moving speed × the table's speed unit, 0 meaning as fast as the motor can, and never more
than the servo's no-load speed at the model's supply voltage
(``ServoModel.rating_at(model.supply_voltage)``). ``present_position`` is the position
rounded to whole units; ``present_speed`` the speed in speed units with bit 10 set when
clockwise (decreasing position); ``moving`` 1 until the goal is reached. Compliance
margins, slopes and punch are stored but not simulated: the servo stops exactly on the
goal. Wheel mode (both angle limits 0) accepts any goal and holds still.

Ideal load: the arm's gravity torque at the present pose (:class:`.gravity.GravityLoad`) over
the stall torque at the supply voltage, in load units (1/1023 of stall), bit 10 set when
the torque the servo exerts is clockwise (a positive joint torque is counter-clockwise on
a joint that is not reversed). 0 when the servo does not drive.

Conditions, checked whenever the servo handles an instruction:

- overload (ideal servo): while driving, |gravity torque| > torque limit / 1023 × stall torque for
  50 ms (a real servo filters its load before it trips; here: seen at two instructions
  50 ms apart and at none in between without it, from a gravity sample at most 1 ms old),
  so the reply to the write that lowers the torque limit is still clean;
- input voltage outside [min_voltage, max_voltage];
- overheating: the (constant 32 °C) temperature above the temperature limit.

A condition in the shutdown mask drops the torque limit to 0 (the servo goes limp: the
ideal servo stays where it is, it has no falling; the physical one falls) and latches its
bit into every status until the torque limit is written again; a condition in the
alarm-LED mask sets :attr:`Servo.alarm` (the LED register is left alone).
"""

from __future__ import annotations

import math

from armlab.bus.control_table import ControlTable, control_table
from armlab.bus.conversions import DIRECTION_BIT, joint_to_raw, raw_to_joint
from armlab.bus.protocol import ErrorBit
from armlab.bus.sim.device import Device, Motion, baud_code
from armlab.bus.sim.gravity import GravityLoad
from armlab.model import Joint, ServoBinding

__all__ = ["TEMPERATURE", "Servo", "ServoDevice"]

TEMPERATURE = 32                # °C, what present_temperature reports (the manual's READ 43)
OVERLOAD_SAMPLE = 1e-3          # s, the oldest gravity sample the overload check uses
OVERLOAD_TIME = 0.050           # s an overload must last before the servo reports it
VOLTAGE_UNIT = 0.1              # V per voltage-register unit
_OVERLOAD = int(ErrorBit.OVERLOAD)
_VOLTAGE = int(ErrorBit.INPUT_VOLTAGE)
_HEAT = int(ErrorBit.OVERHEATING)
_ANGLE = int(ErrorBit.ANGLE_LIMIT)

# control-table addresses (ROBOTIS's Protocol 1.0 manual); the table test checks them against the
# data
CW_LIMIT, CCW_LIMIT, TEMP_LIMIT, MIN_VOLT, MAX_VOLT, MAX_TORQUE = 6, 8, 11, 12, 13, 14
ALARM_LED, SHUTDOWN, TORQUE_ENABLE, GOAL, SPEED, TORQUE_LIMIT = 17, 18, 24, 30, 32, 34
PRESENT, PRESENT_SPEED, LOAD, VOLTAGE, TEMP, MOVING = 36, 38, 40, 42, 43, 46


def angle_limits(binding: ServoBinding, joint: Joint) -> tuple[int, int]:
    """(cw, ccw) raw limits for the joint's [lower, upper], rounded outward."""
    a, b = sorted((joint_to_raw(binding, joint.lower), joint_to_raw(binding, joint.upper)))
    top = binding.model.position_max
    # the 1e-6 keeps float noise (511.9999999) from widening a limit by a whole unit
    return max(0, math.floor(a + 1e-6)), min(top, math.ceil(b - 1e-6))


class ServoDevice(Device):
    """What every simulated servo of joint ``index`` shares (module docstring): set-up,
    conditions, the goal's angle-limit check. Subclasses say how the joint moves.

    ``t``: the clock time now (s); ``baud``: the bus's baud rate; ``supply_voltage``: V.
    """

    def __init__(self, binding: ServoBinding, joint: Joint, index: int, *, baud: int,
                 supply_voltage: float, table: ControlTable | None = None):
        super().__init__(table or control_table(binding.model.model), baud=baud,
                         supply_voltage=supply_voltage)
        self.binding = binding
        self.joint = joint
        self.index = index
        rating = binding.model.rating_at(supply_voltage)
        self.stall_torque = rating.stall_torque                  # N·m
        self._resolution = self.table.position_unit               # rad per unit
        self._max_speed = rating.no_load_speed / self._resolution  # units/s
        self._top = binding.model.position_max
        self._sign = -1.0 if binding.reversed else 1.0
        self.alarm = False
        self._latched = 0
        self.mem[3] = binding.bus_id
        self.mem[4] = baud_code(baud)
        cw, ccw = angle_limits(binding, joint)
        self._put(CW_LIMIT, 2, cw)
        self._put(CCW_LIMIT, 2, ccw)

    def _raw(self, q: float) -> float:
        return min(max(joint_to_raw(self.binding, q), 0.0), float(self._top))

    # -- hooks ----------------------------------------------------------------------------
    def place(self, q: float, t: float) -> None:
        """Put the joint at ``q`` (rad), at rest, with goal = present (a power-up pose)."""
        raise NotImplementedError

    def moved_by_hand(self, q: float, t: float) -> None:
        """A hand put the joint at ``q`` (rad), still there; the registers are left alone
        (a servo whose torque is on drives it back to its goal)."""
        raise NotImplementedError

    def _overload(self, t: float) -> bool:
        """Whether the overload condition holds at ``t`` (its time already lasted)."""
        return False

    def _limp(self, t: float) -> None:
        """The torque limit just dropped to 0 (a shutdown): stop driving."""

    def _rearm(self, t: float) -> None:
        """The torque limit was written: an overload shutdown is over."""

    # -- conditions ---------------------------------------------------------------------
    def observe(self, t: float) -> None:
        self._conditions(t)

    def _conditions(self, t: float) -> int:
        mem = self.mem
        bits = _OVERLOAD if self._overload(t) else 0
        if not mem[MIN_VOLT] <= mem[VOLTAGE] <= mem[MAX_VOLT]:
            bits |= _VOLTAGE
        if mem[TEMP] > mem[TEMP_LIMIT]:
            bits |= _HEAT
        fired = bits & mem[SHUTDOWN]
        if fired:
            self._latched |= fired
            if self._get(TORQUE_LIMIT):
                self._put(TORQUE_LIMIT, 2, 0)
                self._limp(t)
        bits |= self._latched
        self.alarm = bool(bits & mem[ALARM_LED])
        return bits

    def _status_bits(self, t: float) -> int:
        return self._conditions(t)

    def _power_up_registers(self, t: float, present: float) -> None:
        """The RAM a power-up sets: goal = ``present`` (raw), torque limit = max torque."""
        self._put(GOAL, 2, round(present))
        self._put(TORQUE_LIMIT, 2, self._get(MAX_TORQUE))
        self.mem[VOLTAGE] = round(self.supply_voltage / VOLTAGE_UNIT)
        self.mem[TEMP] = TEMPERATURE
        self._latched = 0
        self.alarm = False

    # -- registers ----------------------------------------------------------------------
    def _check(self, trial: bytearray, start: int, end: int) -> int:
        if start < GOAL + 2 and end > GOAL:
            goal = trial[GOAL] | trial[GOAL + 1] << 8
            cw = trial[CW_LIMIT] | trial[CW_LIMIT + 1] << 8
            ccw = trial[CCW_LIMIT] | trial[CCW_LIMIT + 1] << 8
            if (cw or ccw) and not cw <= goal <= ccw:
                return _ANGLE
        return 0

    def _written(self, t: float, start: int, end: int) -> None:
        if start < TORQUE_LIMIT + 2 and end > TORQUE_LIMIT:
            self._latched = 0               # a new torque limit re-arms the servo
            self._rearm(t)

    def _load_units(self, exerted: float) -> int:
        """The present-load register of joint torque ``exerted`` (N·m, positive drives the
        joint positive): magnitude in load units, bit 10 when clockwise."""
        raw = self._sign * exerted
        units = round(abs(raw) / self.stall_torque / self.table.load_unit)
        return min(units, 1023) | (DIRECTION_BIT if raw < 0 else 0)

    def _speed_register(self, rate: float) -> int:
        """The present-speed register of raw ``rate`` (units/s)."""
        value = min(round(abs(rate) * self._resolution / self.table.speed_unit), 1023)
        return value | (DIRECTION_BIT if rate < 0 else 0)


class Servo(ServoDevice):
    """The ideal servo that drives joint ``index`` of the arm (module docstring).

    ``q``: the joint's power-up value (rad); ``t``: the clock time now (s); ``baud``: the
    bus's baud rate; ``supply_voltage``: V. ``load`` is the arm's shared gravity load.
    """

    def __init__(self, binding: ServoBinding, joint: Joint, index: int, *, load: GravityLoad,
                 baud: int, supply_voltage: float, t: float, q: float,
                 table: ControlTable | None = None):
        super().__init__(binding, joint, index, baud=baud, supply_voltage=supply_voltage,
                         table=table)
        self._load = load
        self._over_since: float | None = None   # since when the torque has been too much
        self._driving = False
        self.motion = Motion(self._raw(q), t)
        self._power_up(t)
        load.attach(index, self.joint_value)

    # -- state --------------------------------------------------------------------------
    def joint_value(self, t: float) -> float:
        """Where the joint is at time ``t`` (rad)."""
        return raw_to_joint(self.binding, self.motion.at(t))

    def place(self, q: float, t: float) -> None:
        """Put the joint at ``q`` (rad), at rest, with goal = present (a power-up pose)."""
        self.motion.place(self._raw(q), t)
        self._load.jumped()
        self._put(GOAL, 2, round(self.motion.p1))
        self._restart(t)

    def moved_by_hand(self, q: float, t: float) -> None:
        self.motion.place(self._raw(q), t)
        self._load.jumped()
        self._restart(t)

    def _speed(self) -> float:
        """units/s the servo moves at: the moving speed, 0 = maximum, capped by no-load."""
        v = self._get(SPEED)
        if v == 0:
            return self._max_speed
        return min(v * self.table.speed_unit / self._resolution, self._max_speed)

    def _restart(self, t: float) -> None:
        """Something that decides the motion changed at ``t``: set out again from here."""
        mem = self.mem
        wheel = self._get(CW_LIMIT) == 0 and self._get(CCW_LIMIT) == 0
        self._driving = bool(mem[TORQUE_ENABLE]) and self._get(TORQUE_LIMIT) > 0 and not wheel
        goal = float(self._get(GOAL))
        self.motion.go(t, goal, self._speed() if self._driving else 0.0)
        self._load.moved(self.motion.t1)

    def _power_up(self, t: float) -> None:
        self._power_up_registers(t, self.motion.at(t))
        self._over_since = None
        self._restart(t)

    # -- conditions ---------------------------------------------------------------------
    def _overload(self, t: float) -> bool:
        if self._driving and self._overloaded(t):
            if self._over_since is None:
                self._over_since = t
            return t - self._over_since >= OVERLOAD_TIME
        self._over_since = None
        return False

    def _limp(self, t: float) -> None:
        self._restart(t)             # limp: it stops where it is

    def _rearm(self, t: float) -> None:
        self._over_since = None

    def _overloaded(self, t: float) -> bool:
        tau = self._load.torques(t, OVERLOAD_SAMPLE)[self.index]
        return abs(tau) > self._get(TORQUE_LIMIT) * self.table.load_unit * self.stall_torque

    # -- registers ----------------------------------------------------------------------
    def _written(self, t: float, start: int, end: int) -> None:
        super()._written(t, start, end)
        # torque, goal, speed or limit decide the motion; both angle limits 0 = wheel mode
        if (start < TORQUE_LIMIT + 2 and end > TORQUE_ENABLE) or (
                start < CCW_LIMIT + 2 and end > CW_LIMIT):
            self._restart(t)

    def _refresh(self, t: float, start: int, end: int) -> None:
        if end <= PRESENT or start > MOVING:
            return
        m = self.motion
        self._put(PRESENT, 2, int(m.at(t) + 0.5))
        self._put(PRESENT_SPEED, 2, self._speed_register(m.speed(t)))
        self.mem[MOVING] = 1 if m.moving(t) else 0
        if start < LOAD + 2 and end > LOAD:
            self._put(LOAD, 2, self.present_load(t))

    def present_load(self, t: float) -> int:
        """The present-load register at ``t``: magnitude in load units, bit 10 clockwise."""
        if not self._driving:
            return 0
        return self._load_units(self._load.torques(t)[self.index])

"""The physical servo and board: the same control tables, the joints from the arm's plant.

With ``sim://ROBOT?servo=physics`` every device reads and drives its
joint of one :class:`~.physics.ArmPhysics`:

- a write updates the servo model's registers in joint space, SI (goal, speed cap,
  compliance margins and slopes, punch, torque limit, torque enable, overload shutdown:
  :func:`.servo_registers.joint_registers`); switching the torque on (or re-arming after
  an overload) sets the speed-capped setpoint out from where the joint is;
- present position, speed and load come from the plant at the packet's clock time: load
  is the drive's output torque over the stall torque (1/1023 units, bit 10 clockwise);
  ``moving`` is 1 while the servo drives and the joint turns at one speed unit or more,
  its setpoint has not reached the goal, or it is outside the compliance margin (a servo
  that sags under a load beyond its margin keeps reporting it);
- overload: the servo model trips (the drive at its torque limit without progress for
  the overload time, 50 ms by default); the status then carries the overload bit and,
  when the shutdown mask holds it, the torque limit drops to 0, latched until the torque
  limit is written again, which re-arms the servo. A tripped servo is limp: the joint
  falls under gravity to its mechanical stop.

The board's prismatic axis is the plant's board-axis joint: the micromotor through the
L293D with the PI loop on the SRF05 reading every 20 ms; ``prismatic_present`` and
``echo_time`` are that loop's readings. Its ``moving`` is the firmware's: 1 while the
speed-capped setpoint has not reached the goal or the axis is more than 1 mm from it.
The gripper slews to the commanded pulse at the HS-82MG's speed instead of jumping there.
"""

from __future__ import annotations

from armlab.bus.control_table import ControlTable
from armlab.bus.conversions import DIRECTION_BIT
from armlab.bus.sim import board as bd
from armlab.bus.sim.board import Board
from armlab.bus.sim.device import Motion
from armlab.bus.sim.physics import ArmPhysics
from armlab.bus.sim.servo import (
    GOAL,
    LOAD,
    MOVING,
    PRESENT,
    PRESENT_SPEED,
    TORQUE_ENABLE,
    ServoDevice,
)
from armlab.bus.sim.servo_registers import JointRegisters, joint_registers
from armlab.model import Joint, RobotModel, ServoBinding

__all__ = ["GRIPPER_SPEED", "PhysicalBoard", "PhysicalServo"]

# The HS-82MG's speed: 0.10 s per 60° at 6.0 V, Hitec's data sheet (an estimate of the
# loaded gripper's speed: the sheet's figure is at no load). deg/s.
GRIPPER_SPEED = 60.0 / 0.10
AXIS_MARGIN = 1e-3     # m: the axis has arrived within 1 mm (its sensor's σ is 0.3 mm)


class PhysicalServo(ServoDevice):
    """The servo of joint ``index`` on the arm's plant (module docstring)."""

    def __init__(self, binding: ServoBinding, joint: Joint, index: int, *,
                 physics: ArmPhysics, baud: int, supply_voltage: float, t: float,
                 table: ControlTable | None = None):
        super().__init__(binding, joint, index, baud=baud, supply_voltage=supply_voltage,
                         table=table)
        from armlab.sim import servo_laws as law

        self._law = law
        self._physics = physics
        self._regs = physics.bank.regs[index]        # views of the bank's row
        self._state = physics.bank.state[index]
        self._no_load = self._max_speed * self._resolution     # rad/s
        self._enabled = False
        self._power_up(t)

    # -- state --------------------------------------------------------------------------
    def joint_value(self, t: float) -> float:
        """Where the joint is at clock time ``t`` (rad)."""
        self._physics.advance(t)
        return float(self._physics.q[self.index])

    def place(self, q: float, t: float) -> None:
        """The plant was put at a power-up pose: goal = present."""
        self._put(GOAL, 2, round(self._raw(q)))
        self._sync()

    def moved_by_hand(self, q: float, t: float) -> None:
        self._physics.move_joint(self.index, q, t)

    def _power_up(self, t: float) -> None:
        present = self._raw(self.joint_value(t))
        if self._physics.held:
            # held since power-up at the goal the servo model has (the power-up pose, or
            # after a power cycle the goal it held), not at the sagged present position
            goal = self._raw(float(self._regs[self._law.R_GOAL]))
            self._power_up_registers(t, goal)
            self.mem[TORQUE_ENABLE] = 1
            self._enabled = True
        else:
            self._power_up_registers(t, present)
        self._rearm(t)
        self._sync()
        if self._physics.held:
            # it has held for seconds: its setpoint reached the goal long ago (set out from
            # the sagged joint, it would report moving and run back to the goal at t = 0)
            self._state[self._law.S_SETPOINT] = self._regs[self._law.R_GOAL]

    def registers(self) -> JointRegisters:
        """The registers as the servo model's SI inputs."""
        return joint_registers(self.binding, self.table, self.mem, self._no_load)

    def _sync(self) -> None:
        """Write the registers into the servo model's row."""
        law, regs, r = self._law, self._regs, self.registers()
        regs[law.R_TORQUE_ENABLE] = float(r.torque_enable)
        regs[law.R_GOAL] = r.goal
        regs[law.R_SPEED_CAP] = r.speed_cap
        regs[law.R_MARGIN_POS], regs[law.R_MARGIN_NEG] = r.margin_pos, r.margin_neg
        regs[law.R_SLOPE_POS], regs[law.R_SLOPE_NEG] = r.slope_pos, r.slope_neg
        regs[law.R_PUNCH] = r.punch
        regs[law.R_TORQUE_LIMIT] = r.torque_limit
        regs[law.R_SHUTDOWN_ON_OVERLOAD] = float(r.shutdown_on_overload)
        if r.torque_enable and not self._enabled:
            self._set_out()                       # torque on: set out from here
        self._enabled = r.torque_enable

    def _set_out(self) -> None:
        self._state[self._law.S_SETPOINT] = self._physics.q[self.index]

    # -- conditions ---------------------------------------------------------------------
    def observe(self, t: float) -> None:
        self._physics.advance(t)
        super().observe(t)

    def _overload(self, t: float) -> bool:
        law, state = self._law, self._state
        return bool(state[law.S_OVERLOADED] >= 0.5 or state[law.S_TRIPPED] >= 0.5)

    def _limp(self, t: float) -> None:
        self._sync()

    def _rearm(self, t: float) -> None:
        self._physics.bank.rearm(self.index)
        self._set_out()

    # -- registers ----------------------------------------------------------------------
    def _written(self, t: float, start: int, end: int) -> None:
        super()._written(t, start, end)
        self._sync()

    def _driving(self) -> bool:
        law, regs = self._law, self._regs
        return bool(regs[law.R_TORQUE_ENABLE] and regs[law.R_TORQUE_LIMIT] > 0
                    and self._state[law.S_TRIPPED] < 0.5)

    def moving(self) -> bool:
        """The moving register now (module docstring)."""
        law, regs, state = self._law, self._regs, self._state
        if not self._driving():
            return False
        q, qd = self._physics.q[self.index], self._physics.qd[self.index]
        error = regs[law.R_GOAL] - q
        return bool(abs(qd) >= self.table.speed_unit
                    or state[law.S_SETPOINT] != regs[law.R_GOAL]
                    or error > regs[law.R_MARGIN_POS] or -error > regs[law.R_MARGIN_NEG])

    def _refresh(self, t: float, start: int, end: int) -> None:
        if end <= PRESENT or start > MOVING:
            return
        physics = self._physics
        physics.advance(t)
        q, qd = float(physics.q[self.index]), float(physics.qd[self.index])
        self._put(PRESENT, 2, int(self._raw(q) + 0.5))
        self._put(PRESENT_SPEED, 2, self._speed_register(self._sign * qd / self._resolution))
        self.mem[MOVING] = 1 if self.moving() else 0
        if start < LOAD + 2 and end > LOAD:
            self._put(LOAD, 2, self.present_load(t))

    def present_load(self, t: float) -> int:
        """The present-load register at ``t``: the drive's output torque in load units."""
        self._physics.advance(t)
        return self._load_units(float(self._state[self._law.S_MOTOR_TORQUE]))


class PhysicalBoard(Board):
    """The board of ``model`` with its axis on the arm's plant (module docstring)."""

    def __init__(self, model: RobotModel, *, physics: ArmPhysics, baud: int, t: float,
                 seed: int | None = None, table: ControlTable | None = None):
        from armlab.sim import servo_laws as law

        self._law = law
        self._physics = physics
        index = bd.board_axis(model)
        q = 0.0 if index is None else float(physics.q[index])
        self._gripper = Motion(0.0, t)
        super().__init__(model, load=None, baud=baud, t=t, q=q, seed=seed, table=table)
        self._gripper.place(float(self.gripper_pulse()), t)

    # -- the axis -----------------------------------------------------------------------
    def joint_value(self, t: float) -> float:
        """The axis' true length at ``t`` (m)."""
        self._physics.advance(t)
        return 0.0 if self.index is None else float(self._physics.q[self.index])

    def place(self, q: float, t: float) -> None:
        if self.index is None:
            return
        self._put(bd.GOAL, 2, round(q / self._unit))
        self._restart(t)

    def moved_by_hand(self, q: float, t: float) -> None:
        if self.index is not None:
            self._physics.move_joint(self.index, q, t)

    def _power_up(self, t: float) -> None:
        if self.index is not None:     # the base sets the goal from where the axis is
            held = self._physics.held
            regs = self._physics.bank.regs[self.index]
            at = float(regs[self._law.R_GOAL]) if held else self.joint_value(t)
            self.motion.place(at / self._unit, t)
        if self._physics.held:
            self.mem[TORQUE_ENABLE] = 1
        super()._power_up(t)

    def _restart(self, t: float) -> None:
        """Registers → the servo model (axis) and the gripper's slew."""
        law = self._law
        on = bool(self.mem[TORQUE_ENABLE])
        if self.index is not None:
            regs = self._physics.bank.regs[self.index]
            regs[law.R_TORQUE_ENABLE] = float(on)
            regs[law.R_GOAL] = self._get(bd.GOAL) * self._unit
            regs[law.R_SPEED_CAP] = self._get(bd.SPEED) * self.table.speed_unit
        pulse_speed = GRIPPER_SPEED * (self._get(bd.PULSE_MAX) - self._get(bd.PULSE_MIN)) \
            / bd.GRIPPER_SPAN
        self._gripper.go(t, float(self.gripper_pulse()), pulse_speed if on else 0.0)

    def observe(self, t: float) -> None:
        self._physics.advance(t)
        if self.index is not None:
            self._sample(t)

    def _written(self, t: float, start: int, end: int) -> None:
        self._restart(t)               # the gripper's goal and pulse range too

    def _sample(self, t: float) -> None:
        """The SRF05's latest reading, as the axis' PI loop took it."""
        assert self.index is not None
        measured = max(float(self._physics.bank.state[self.index, self._law.S_READING]), 0.0)
        self._put(bd.PRESENT, 2, min(round(measured / self._unit), 0xFFFF))
        echo = 2.0 * measured / bd.SPEED_OF_SOUND / bd.ECHO_UNIT
        self._put(bd.ECHO, 2, min(round(echo), 0xFFFF))

    def _refresh(self, t: float, start: int, end: int) -> None:
        if end <= bd.PRESENT or start > bd.MOVING:
            return
        rate = 0.0 if self.index is None else float(self._physics.qd[self.index])
        value = round(abs(rate) / self.table.speed_unit)
        self._put(bd.PRESENT_SPEED, 2, min(value, 0xFFFF) | (
            DIRECTION_BIT if rate < 0 else 0))
        self.mem[bd.MOVING] = 1 if self._axis_moving() else 0
        on = self.mem[TORQUE_ENABLE]
        self._put(bd.GRIPPER_PULSE, 2, round(self._gripper.at(t)) if on else 0)

    def _axis_moving(self) -> bool:
        if self.index is None or not self.mem[TORQUE_ENABLE]:
            return False
        law = self._law
        regs, state = self._physics.bank.regs[self.index], self._physics.bank.state[self.index]
        error = regs[law.R_GOAL] - self._physics.q[self.index]
        # the firmware's rule: no speed test, since the PI loop dithers on the sensor's
        # noise at more than a speed unit for as long as it holds
        return bool(state[law.S_SETPOINT] != regs[law.R_GOAL] or abs(error) > AXIS_MARGIN)


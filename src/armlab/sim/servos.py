"""The servo bank: one model's drives as the arrays the servo laws take.

A :class:`ServoBank` holds, per joint, its actuator kind, the motor's constants
(``params``, read-only), the registers the bus writes (``regs``, SI and joint space) and the
laws' state (``state``); the columns are the ``P_*``, ``R_*`` and ``S_*`` constants of
:mod:`armlab.sim.servo_laws`, where the laws themselves are documented. The plant calls the
laws on these arrays from its compiled loop; :meth:`ServoBank.control` and
:meth:`ServoBank.torques` are the same laws one call at a time, for Python callers.

Which law drives a joint: a Dynamixel with the catalog's ``controller = "compliance"``
(AX/RX) takes ACT_COMPLIANCE, ``"pid"`` (MX/X) ACT_PID, the board-driven prismatic axis
ACT_BOARD_AXIS, anything else ACT_NONE (torque input only). A generic actuator is ACT_NONE
with its effort as P_STALL (the input torque saturates there) and its friction.

Registers at construction are the servos' power-up values: torque enabled, goal = home,
compliance margin 1 position unit and slope 32 units on both sides, punch 32/1023, torque
limit 1 (of stall), no speed cap, overload shutdown on after 50 ms. PID gains are the
firmware defaults through ROBOTIS's conversions (an interpretation: full duty = the PWM
register's full scale): MX (Protocol 1.0) P gain 32, Kp = P/8 PWM units (of 1023) per
position unit; X series Position P Gain 800, Kp = P/128 PWM units (of 885) per unit; I and
D gains 0.

The board's axis (ESTIMATES, no data sheet): a micromotor giving 50 mm/s at 6 V with a
stall force of 10 N on the axis (about 2.4 times the weight of the SCARA's moving parts,
0.43 kg: it lifts them at about 29 mm/s; a stiffer motor would make the axis' electrical
time constant, m·v0/F, too short for a 1 ms step) and 0.5 N of Coulomb friction in its
screw; its PI gains, kp = 500 duty/m (full
duty at 2 mm of error: the loop's gain kp·v0·20 ms = 0.5 keeps the 50 Hz sampled loop well
damped) and ki = 2500 duty/(m·s) (a 0.2 s integral time), are chosen, not measured. The
board does not shut down on overload.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armlab import checks
from armlab.errors import InputError
from armlab.model import Joint, RobotModel
from armlab.model.servos import SUPPLY_VOLTAGE_RANGE
from armlab.sim import servo_laws as laws

__all__ = ["BOARD_COULOMB", "BOARD_GAINS", "BOARD_NO_LOAD_SPEED", "BOARD_STALL_FORCE",
           "BOARD_VOLTAGE", "SENSOR_NOISE", "SENSOR_PERIOD", "ServoBank"]

FloatArray = NDArray[np.float64]

BOARD_VOLTAGE = 6.0          # V, the micromotor's supply through the L293D
BOARD_NO_LOAD_SPEED = 0.050  # m/s, the axis' top speed
BOARD_STALL_FORCE = 10.0     # N, estimate (see the module doc)
BOARD_COULOMB = 0.5          # N, estimate
BOARD_GAINS = (500.0, 2500.0)   # kp duty/m, ki duty/(m·s), chosen
SENSOR_PERIOD = 0.020        # s between SRF05 readings
SENSOR_NOISE = 0.3e-3        # m, σ of one reading
_PUNCH = 32 / 1023
_OVERLOAD_TIME = 0.050       # s


def _motor_row(voltage: float, stall: float, no_load: float, viscous: float,
               coulomb: float) -> list[float]:
    """One ``params`` row from a rating and friction (see servo_laws)."""
    back_emf = voltage / no_load
    smooth = coulomb * no_load / stall
    row = [0.0] * laws.NP
    row[laws.P_VOLTAGE], row[laws.P_STALL], row[laws.P_NO_LOAD] = voltage, stall, no_load
    row[laws.P_BACK_EMF], row[laws.P_RESISTANCE] = back_emf, back_emf * voltage / stall
    row[laws.P_VISCOUS], row[laws.P_COULOMB], row[laws.P_SMOOTH] = viscous, coulomb, smooth
    row[laws.P_COULOMB_NEG] = coulomb
    row[laws.P_DAMPING] = stall / no_load + viscous + (stall / no_load if coulomb > 0 else 0.0)
    return row


def _pid_gain(joint: Joint) -> float:
    """The firmware's default P gain as duty per joint unit (module doc)."""
    assert joint.servo is not None
    servo = joint.servo.model
    per_unit = 800 / 128 / 885 if servo.protocol == 2 else 32 / 8 / 1023
    return per_unit / servo.resolution


class ServoBank:
    """The drives of ``model``'s joints as the servo laws' arrays (module doc).

    ``supply_voltage`` (V) defaults to the model's; ``friction=False`` drops the gear
    train's friction (the motor's line alone); ``seed`` seeds the board sensor's noise
    (None: fresh entropy)."""

    def __init__(self, model: RobotModel, *, supply_voltage: float | None = None,
                 friction: bool = True, seed: int | None = 0) -> None:
        lo, hi = SUPPLY_VOLTAGE_RANGE
        if supply_voltage is not None:
            volts = checks.real("supply_voltage", supply_voltage, lo=lo, hi=hi, unit="V")
        else:   # a model without servos nor board has no supply, and nothing reads one
            volts = model.supply_voltage if model.supply_voltage is not None else 0.0
        friction = checks.flag("friction", friction)
        if seed is not None:
            seed = checks.count("seed", seed)
        self.model = model
        self.n = model.n
        self._rng = np.random.default_rng(seed)
        self.kind = np.zeros(self.n, dtype=np.int64)
        params = np.zeros((self.n, laws.NP))
        self.regs = np.zeros((self.n, laws.NR))
        self.state = np.zeros((self.n, laws.NS))
        self.stops = np.array([[j.lower, j.upper] for j in model.joints], dtype=float)
        for i, joint in enumerate(model.joints):
            self._bind(i, joint, volts, friction, params)
        if int(np.sum(self.kind == laws.ACT_BOARD_AXIS)) > 1:
            raise InputError(f"{model.name}: the board drives one prismatic axis; the "
                             "model has several")
        params.setflags(write=False)
        self.params = params
        self.noise = np.zeros(0)
        self.reset(model.home)

    @classmethod
    def torque_only(cls, model: RobotModel) -> ServoBank:
        """A bank whose every joint is ACT_NONE: the plant's torque input alone drives."""
        bank = cls.__new__(cls)
        bank.model, bank.n = model, model.n
        bank._rng = np.random.default_rng(0)
        bank.kind = np.zeros(model.n, dtype=np.int64)
        bank.params = np.zeros((model.n, laws.NP))
        bank.params.setflags(write=False)
        bank.regs = np.zeros((model.n, laws.NR))
        bank.state = np.zeros((model.n, laws.NS))
        bank.stops = np.array([[j.lower, j.upper] for j in model.joints], dtype=float)
        bank.noise = np.zeros(0)
        bank.reset(model.home)
        return bank

    def _bind(self, i: int, joint: Joint, volts: float, friction: bool,
              params: FloatArray) -> None:
        regs = self.regs[i]
        regs[laws.R_TORQUE_ENABLE], regs[laws.R_TORQUE_LIMIT] = 1.0, 1.0
        regs[laws.R_OVERLOAD_TIME], regs[laws.R_PUNCH] = _OVERLOAD_TIME, _PUNCH
        if joint.servo is None and joint.actuator == "board" and joint.prismatic:
            self.kind[i] = laws.ACT_BOARD_AXIS
            params[i] = _motor_row(BOARD_VOLTAGE, BOARD_STALL_FORCE, BOARD_NO_LOAD_SPEED,
                                   0.0, BOARD_COULOMB if friction else 0.0)
            params[i, laws.P_SAMPLE], params[i, laws.P_NOISE] = SENSOR_PERIOD, SENSOR_NOISE
            regs[laws.R_KP], regs[laws.R_KI] = BOARD_GAINS
            return
        if joint.drive is not None:
            drive = joint.drive
            params[i, laws.P_STALL] = 0.0 if drive.effort is None else drive.effort
            if friction:
                params[i, laws.P_VISCOUS] = drive.viscous
                params[i, laws.P_COULOMB], params[i, laws.P_COULOMB_NEG] = drive.coulomb
                params[i, laws.P_SMOOTH] = laws.GENERIC_SMOOTH
            return
        if joint.servo is None:
            return
        servo = joint.servo.model
        kinds = {"compliance": laws.ACT_COMPLIANCE, "pid": laws.ACT_PID}
        if servo.controller not in kinds:
            raise InputError(f"joint {joint.name}: servo {servo.model} has controller "
                             f"{servo.controller!r}; a joint takes 'compliance' or 'pid'")
        self.kind[i] = kinds[servo.controller]
        m = servo.motor(volts)
        params[i] = _motor_row(m.voltage, m.stall_torque, m.no_load_speed,
                               m.viscous if friction else 0.0,
                               m.coulomb if friction else 0.0)
        regs[laws.R_SHUTDOWN_ON_OVERLOAD] = 1.0
        regs[laws.R_MARGIN_POS] = regs[laws.R_MARGIN_NEG] = servo.resolution
        regs[laws.R_SLOPE_POS] = regs[laws.R_SLOPE_NEG] = 32 * servo.resolution
        if self.kind[i] == laws.ACT_PID:
            regs[laws.R_KP] = _pid_gain(joint)
        ends = [joint.servo.joint_value(0), joint.servo.joint_value(servo.position_max)]
        self.stops[i] = sorted(ends)

    # ------------------------------------------------------------------ state

    def reset(self, q: ArrayLike) -> None:
        """Start afresh at joint values ``q`` (n,): setpoints and goals = q, integrals,
        timers and trips cleared, the board's reading = q (its next one on the grid)."""
        q = self._vector("q", q)
        s = self.state
        s[:] = 0.0
        s[:, laws.S_SETPOINT] = q
        s[:, laws.S_READING] = q
        s[:, laws.S_OVER_SINCE] = np.inf
        s[:, laws.S_NEXT_SAMPLE] = np.nan
        s[:, laws.S_LAST_SPEED] = np.nan       # no speed read yet: no acceleration known
        self.regs[:, laws.R_GOAL] = q

    def rearm(self, i: int) -> None:
        """Clear joint ``i``'s overload trip (the bus does this when the torque limit is
        written, as the firmware does)."""
        i = checks.count("joint index", i)
        if i >= self.n:
            raise InputError(f"joint index {i} is out of range for {self.n} joints")
        self.state[i, laws.S_TRIPPED] = 0.0
        self.state[i, laws.S_OVERLOADED] = 0.0
        self.state[i, laws.S_OVER_SINCE] = np.inf

    def prepare(self, duration: float, dt: float) -> None:
        """Have board-sensor noise ready for ``duration`` s more of plant time at step
        ``dt``: the unread samples kept, new ones drawn after them, so the noise stream is
        the same whatever the chunks."""
        duration = checks.real("duration", duration, lo=0.0, unit="s")
        dt = checks.real("dt", dt, positive=True, unit="s")
        if not np.any(self.kind == laws.ACT_BOARD_AXIS):
            return
        i = int(np.flatnonzero(self.kind == laws.ACT_BOARD_AXIS)[0])
        read = int(self.state[i, laws.S_NOISE_INDEX])
        need = math.ceil((duration + dt) / SENSOR_PERIOD) + 1
        left = self.noise[read:]
        fresh = self._rng.standard_normal(max(need - left.size, 0))
        self.noise = np.ascontiguousarray(np.concatenate([left, fresh]))
        self.state[i, laws.S_NOISE_INDEX] = 0.0

    # ------------------------------------------------------------------ Python entries

    def control(self, q: ArrayLike, qd: ArrayLike, t: float, dt: float) -> FloatArray:
        """One control tick (servo_control) at time ``t`` with step ``dt``; the duties (n,)."""
        q, qd = self._vector("q", q), self._vector("qd", qd)
        t = checks.real("t", t, unit="s")
        dt = checks.real("dt", dt, positive=True, unit="s")
        board = np.flatnonzero(self.kind == laws.ACT_BOARD_AXIS)
        if board.size and int(self.state[board[0], laws.S_NOISE_INDEX]) >= self.noise.size:
            self.prepare(1.0, dt)
        laws.servo_control(self.kind, self.params, self.regs, self.state, self.noise, q, qd,
                        t, dt)
        return self.state[:, laws.S_DUTY].copy()

    def torques(self, qd: ArrayLike) -> FloatArray:
        """The actuators' torques (n,) at speeds ``qd`` (servo_torque), the duties held."""
        tau = np.zeros(self.n)
        laws.servo_torque(self.kind, self.params, self.regs, self.state,
                       self._vector("qd", qd), tau)
        return tau

    def damping(self) -> FloatArray:
        """Each drive's linearised damping at rest (n,), N·m·s/rad (N·s/m): the friction's
        b + c/v_s, and with torque on the motor's K²/R and, for PID, kd·τs (what bounds
        a stable step together with the joint's inertia)."""
        stall, no_load = self.params[:, laws.P_STALL], self.params[:, laws.P_NO_LOAD]
        back_emf = np.divide(stall, no_load, out=np.zeros(self.n), where=no_load > 0)
        friction = self.params[:, laws.P_DAMPING] - back_emf
        kd = np.where(self.kind == laws.ACT_PID, self.regs[:, laws.R_KD], 0.0)
        on = self.regs[:, laws.R_TORQUE_ENABLE] != 0
        return friction + np.where(on, back_emf + kd * stall, 0.0)

    def stiffness(self) -> FloatArray:
        """Each drive's steepest position stiffness (n,), N·m/rad (N/m): the compliance
        ramp's τs·(limit − punch)/slope (the steeper side), PID's kp·τs; 0 for the board's
        axis and undriven joints. The duty is held over a step, so this is a loop sampled
        at the step, not part of the integrated equations."""
        r, stall = self.regs, self.params[:, laws.P_STALL]
        limit = r[:, laws.R_TORQUE_LIMIT]
        rise = limit - np.minimum(r[:, laws.R_PUNCH], limit)
        slope = np.minimum(r[:, laws.R_SLOPE_POS], r[:, laws.R_SLOPE_NEG])
        ramp = np.divide(rise * stall, slope, out=np.zeros(self.n), where=slope > 0)
        on = r[:, laws.R_TORQUE_ENABLE] != 0
        out = np.where(self.kind == laws.ACT_COMPLIANCE, ramp, 0.0)
        out = np.where(self.kind == laws.ACT_PID, r[:, laws.R_KP] * stall, out)
        return np.where(on, out, 0.0)

    def _vector(self, name: str, value: ArrayLike) -> FloatArray:
        a = checks.real_array(name, value)
        if a.shape != (self.n,):
            raise InputError(f"{name} must have shape ({self.n},) for {self.model.name}; "
                             f"got {a.shape}")
        if not np.all(np.isfinite(a)):
            bad = int(np.flatnonzero(~np.isfinite(a))[0])
            raise InputError(f"{name}[{bad}] ({self.model.joints[bad].name}) must be "
                             f"finite; got {a[bad]}")
        return np.ascontiguousarray(a, dtype=np.float64)
